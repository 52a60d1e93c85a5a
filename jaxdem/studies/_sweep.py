r"""Sweeps: every impact of a parameter grid, as a tidy table.

`sweep` runs `jaxdem.impact` (vectorised with `vmap`) over the flattened broadcast of its
inputs in fixed-size chunks — one compiled function reused for every chunk, sharded over all
devices, resumable after an interruption (`jaxdem.io._checkpoints.run_chunks`) — and returns a
`SweepTable` (`jaxdem.io._tables`) with one row per impact. Grids come from `jaxdem.io._grids`.

**Sizes.** A grid whose results would not fit is refused at once, with the estimate, before
anything is computed (`sweep_size`, `check_size`): a table in memory needs
`SWEEP_BYTES_PER_IMPACT` bytes per impact (more to write JSON or NetCDF, `WRITE_BYTES`), set
against the memory available (`available_memory`: `MemAvailable` and the cgroup's limit);
each file its `DISK_BYTES` per impact, set against the free space of its disk. `sweep_to_zarr`
holds one block at a time: its memory is that block's and its axes', whatever the grid.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from typing import Any

import jax
import numpy as np

from .._params import PARAM_NAMES, Params, check_params, check_velocity, scale_adhesion
from .._runtime.threads import flat_inputs
from .._runtime.traces import persistent_jit
from ..contact import ContactModel
from ..io import Axis, SweepTable, run_chunks
from ._impact import (
    DEFAULT_STEPS_PER_CONTACT,
    impact,
    impact_options,
    options_meta,
    traced_steps,
)
from ._outcome import OUTCOME_FIELDS

Array = jax.Array

#: The columns of a sweep table after the parameters and v0, in order.
OUTCOME_COLUMNS = ("status", *OUTCOME_FIELDS, "energy_final", "n_steps")


# ----------------------------------------------------------------------------------------------
# Sizes: refuse at once what would not fit.

#: The input columns of a sweep table (the `Params` fields and v0).
N_INPUTS = len(PARAM_NAMES) + 1

#: Bytes of memory per impact of a sweep held in memory (`sweep`): every input as a flat
#: column (and the grid's columns it is made from) and every outcome twice (the finished
#: chunks and their concatenation), 8 bytes a value. (Measured: 184 bytes per impact at the
#: peak of a 4e6-impact CSV sweep on a 2-axis grid; this bound is larger.)
SWEEP_BYTES_PER_IMPACT = 8 * (2 * N_INPUTS + 2 * len(OUTCOME_COLUMNS))

#: Extra bytes of memory per impact to write a table in a format: JSON holds every value as
#: a Python float in a list (32 bytes; measured 1085 bytes per impact in all), NetCDF and an
#: at-once Zarr store a grid copy of every outcome (measured 216 in all); CSV and NPZ stream.
WRITE_BYTES = {
    ".csv": 0,
    ".npz": 0,
    ".json": 32 * (N_INPUTS + len(OUTCOME_COLUMNS)),
    ".nc": 8 * (N_INPUTS + len(OUTCOME_COLUMNS)),
    ".zarr": 8 * (N_INPUTS + len(OUTCOME_COLUMNS)),
}

#: Bytes per impact on disk: CSV and JSON about 25 characters a value (`repr` of a float,
#: and CSV's settings columns), NPZ, NetCDF and Zarr 8 bytes a value (uncompressed: an upper
#: bound), the checkpoint's chunks (`OUT.partial/`) 8 bytes an outcome.
DISK_BYTES = {
    ".csv": 25 * (N_INPUTS + len(OUTCOME_COLUMNS)) + 100,
    ".json": 25 * (N_INPUTS + len(OUTCOME_COLUMNS)),
    ".npz": 8 * (N_INPUTS + len(OUTCOME_COLUMNS)),
    ".nc": 8 * (N_INPUTS + len(OUTCOME_COLUMNS)),
    ".zarr": 8 * len(OUTCOME_COLUMNS),
    ".partial": 8 * len(OUTCOME_COLUMNS),
}

#: Bytes a grid axis of the streamed path costs per value: its values, sorted, as coordinate
#: and as the open mesh of the inputs (a few copies of 8 bytes).
AXIS_BYTES = 32

#: The most of the available memory a sweep may count on.
MEMORY_FRACTION = 0.9


def available_memory() -> int:
    """The bytes of memory this process can still take: `MemAvailable` (/proc/meminfo), at most
    what the cgroup allows (`memory.max - memory.current`, a container's limit); the physical
    memory (`os.sysconf`) where neither can be read."""
    import os
    import pathlib

    limits = []
    try:
        for line in pathlib.Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                limits.append(int(line.split()[1]) * 1024)
    except (OSError, ValueError, IndexError):
        pass
    try:
        cgroup = pathlib.Path("/sys/fs/cgroup")
        limit = (cgroup / "memory.max").read_text().strip()
        if limit != "max":
            limits.append(int(limit) - int((cgroup / "memory.current").read_text()))
    except (OSError, ValueError):
        pass
    if not limits:
        try:
            limits.append(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
        except (AttributeError, OSError, ValueError):  # pragma: no cover - not POSIX
            return 1 << 62
    return max(0, min(limits))


def free_disk(path: str) -> int:
    """The free bytes of the disk that holds `path` (or its nearest existing folder)."""
    import os
    import shutil

    folder = os.path.abspath(path)
    while not os.path.isdir(folder) and os.path.dirname(folder) != folder:
        folder = os.path.dirname(folder)
    return shutil.disk_usage(folder).free


def _gb(n: float) -> str:
    return f"{n / 1e9:.3g} GB" if n >= 1e8 else f"{n / 1e6:.3g} MB"


def sweep_size(
    n_impacts: int,
    outputs: Sequence[str],
    *,
    axis_lengths: Sequence[int] = (),
    block: int | None = None,
    checkpoint: bool = True,
) -> tuple[int, dict[str, int]]:
    """`(memory, {output: disk})`, the bytes a sweep of `n_impacts` impacts writing `outputs`
    (file names; their extensions say the formats) needs, by the module's per-impact figures.
    A `.zarr` output alone streams: its memory is one `block` of impacts and the values of
    its `axis_lengths`, not the grid's. `checkpoint`: the chunks kept in `OUT.partial/` beside
    the first output while the run goes."""
    suffixes = [_suffix(path) for path in outputs]
    if suffixes == [".zarr"]:
        lanes = min(n_impacts, block or n_impacts)
        memory = lanes * SWEEP_BYTES_PER_IMPACT + AXIS_BYTES * int(sum(axis_lengths))
    else:
        memory = n_impacts * (
            SWEEP_BYTES_PER_IMPACT + max([WRITE_BYTES[s] for s in suffixes] or [0])
        )
    disk = {path: n_impacts * DISK_BYTES[s] for path, s in zip(outputs, suffixes, strict=True)}
    if checkpoint and outputs:
        first = outputs[0]
        # Zarr: one small marker file per block (a disk block each); else the chunks' outcomes.
        per = 4096 * -(-n_impacts // (block or n_impacts)) if suffixes[0] == ".zarr" else 0
        disk[first] += per if per else n_impacts * DISK_BYTES[".partial"]
    return memory, disk


def _suffix(path: str) -> str:
    lower = str(path).lower().rstrip("/")
    for suffix in WRITE_BYTES:
        if lower.endswith(suffix):
            return suffix
    raise ValueError(f"unknown output format {path!r}: give .csv, .npz, .json, .nc or .zarr")


#: What to do about a grid too large for memory (`check_size`'s default advice).
SPLIT_OR_STREAM = (
    "split it into smaller sweeps, or write --out F.zarr alone (sweep_to_zarr), which holds "
    "one block at a time"
)


def check_size(
    what: str, memory: int, disk: dict[str, int] | None = None, advice: str = SPLIT_OR_STREAM
) -> None:
    """Refuse (`ValueError`, one line with the estimate) `what` (e.g. "a grid of 1e9 impacts")
    when its `memory` exceeds `MEMORY_FRACTION` of `available_memory()`, or the bytes it
    writes on a disk (`disk`: output path -> bytes; outputs on one disk add up) exceed that
    disk's free space."""
    import os

    available = available_memory()
    if memory > MEMORY_FRACTION * available:
        raise ValueError(
            f"{what} needs about {_gb(memory)} of memory, more than the "
            f"{_gb(MEMORY_FRACTION * available)} this machine has available (90 % of its "
            f"free memory): {advice}"
        )
    by_disk: dict[int, tuple[list[str], int]] = {}
    for path, n in (disk or {}).items():
        folder = os.path.dirname(os.path.abspath(path))
        while not os.path.isdir(folder) and os.path.dirname(folder) != folder:
            folder = os.path.dirname(folder)
        device = os.stat(folder).st_dev
        paths, total = by_disk.get(device, ([], 0))
        by_disk[device] = ([*paths, path], total + n)
    for paths, total in by_disk.values():
        free = free_disk(paths[0])
        if total > free:
            raise ValueError(
                f"{what} needs about {_gb(total)} on disk for {', '.join(map(repr, paths))} "
                f"(with its checkpoint), more than the {_gb(free)} free there: split it "
                "into smaller sweeps, or write elsewhere"
            )


@functools.partial(persistent_jit, static_argnums=(3,))
def _outcome_arrays(params: Params, v0: Array, steps: Array, options: tuple) -> dict[str, Array]:
    """One batched impact (1-D lanes) as a dict of arrays at `steps` steps per contact time (a
    traced scalar); `options` are `impact`'s other keywords."""
    out = impact(params, v0, steps_per_contact=steps, **dict(options))
    return {
        "status": out.status,
        **{name: getattr(out, name) for name in OUTCOME_FIELDS},
        "energy_final": out.energy_final,
        "n_steps": out.n_steps,
    }


def sweep(
    params: Params,
    v0: Any,
    model: str | ContactModel = "elastic-plastic",
    *,
    adhesion_scaling: str = "fixed",
    chunk_size: int | None = 4096,
    steps_per_contact: int = DEFAULT_STEPS_PER_CONTACT,
    progress: bool = False,
    devices: Sequence[Any] | None = None,
    checkpoint: str | None = None,
    **options: Any,
) -> SweepTable:
    r"""Every impact of a batch, as a `SweepTable` (one row per impact).

    `params` fields and `v0` (m/s) are broadcast together, as in `jaxdem.impact`; use `grid` for
    an outer product. The flattened batch runs in chunks of `chunk_size` impacts (the last one
    padded, so one compiled function serves all), each sharded over `devices` (default all);
    `progress=True` shows a tqdm bar when there is more than one chunk. `checkpoint`: a folder
    where every finished chunk is written at once, so that the same call after an interruption
    resumes from it (`jaxdem.io._checkpoints.run_chunks`). `adhesion_scaling`: see `scale_adhesion`.
    Other keywords (`yield_law`, `damping_overlap`, `locate_events`, `max_steps`) go to
    `jaxdem.impact`.
    """
    if "trajectory" in options:
        raise ValueError("sweep() records no trajectories; call impact(..., trajectory=True)")
    check_params(params)
    check_velocity(v0)
    n = math.prod(np.broadcast_shapes(*(np.shape(x) for x in params), np.shape(v0)))
    check_size(f"a sweep of {n} impacts", n * SWEEP_BYTES_PER_IMPACT)
    params = scale_adhesion(params, adhesion_scaling)
    flat, _ = flat_inputs((*params, v0))
    static, meta = _settings(params, model, steps_per_contact, adhesion_scaling, options)
    out = run_chunks(
        functools.partial(_kernel, static),
        flat,
        chunk_size=chunk_size,
        devices=devices,
        progress=progress,
        desc="sweep",
        checkpoint=checkpoint,
        settings=meta,
    )
    columns = {name: x for name, x in zip((*PARAM_NAMES, "v0"), flat, strict=True)}
    for name in OUTCOME_COLUMNS:
        columns[name] = out[name]
    return SweepTable(columns, meta)


def sweep_to_zarr(
    path: str,
    axes: dict[str, Any],
    params: Params,
    model: str | ContactModel = "elastic-plastic",
    *,
    adhesion_scaling: str = "fixed",
    chunk_size: int = 4096,
    steps_per_contact: int = DEFAULT_STEPS_PER_CONTACT,
    progress: bool = False,
    devices: Sequence[Any] | None = None,
    overwrite: bool = False,
    **options: Any,
) -> Any:
    r"""Every impact of the outer product of `axes`, written to the Zarr store `path` chunk by
    chunk; returns the store opened by `xarray.open_zarr` (lazily: nothing is read).

    `axes` maps `"v0"` (m/s) and any `Params` fields to 1-D values; the other fields come from
    `params`. Each axis of more than one value is a dimension of the store (its values sorted,
    as coordinates with units); the outcomes are variables on those dimensions, the fixed
    inputs, model, options and versions attributes — the dataset `sweep(...).to_xarray()`
    gives for the same grid. The grid runs in blocks of at most `chunk_size` impacts (whole
    trailing axes, part of the one before), each written to the store as soon as it is done
    and never held with the others, so a sweep larger than memory runs; an interrupted call,
    repeated, computes only the blocks not yet written (`jaxdem.io._datasets.ZarrGrid`). An
    existing store is replaced only with `overwrite`, and only if jaxdem wrote it; a folder
    jaxdem did not write is never touched (`jaxdem.io._datasets.prepare_store`). A grid whose
    axes or store would not fit in memory or on disk is refused at once (`check_size`). Other
    keywords as in `sweep`. Needs the `[io]` extra (zarr, xarray).
    """
    from .._runtime.threads import run_blocks
    from ..io import INPUTS, ZarrGrid, block_shape, dataset_attrs, fingerprint

    xr = _require_zarr()
    _check_zarr_arguments(axes, chunk_size, adhesion_scaling, options)
    dtype = jax.dtypes.canonicalize_dtype(np.float64)  # float32 unless x64 is on, as `sweep`
    for name in axes:
        if name not in INPUTS:
            raise ValueError(f"unknown axis {name!r}: give 'v0' or a Params field")
    lengths = [len(v) if isinstance(v, Axis) else int(np.size(v)) for v in axes.values()]
    n_impacts = math.prod(lengths)
    memory, disk = sweep_size(n_impacts, [path], axis_lengths=lengths, block=chunk_size)
    check_size(
        f"a grid of {n_impacts} impacts",
        memory,
        disk,
        advice="give its axes fewer values, or a smaller chunk_size (--chunk-size)",
    )
    values = _sorted_axes(axes, dtype)
    swept = {n: v for n, v in values.items() if v.size > 1}
    dims = list(swept) or ["impact"]
    shape = tuple(v.size for v in swept.values()) or (1,)

    # Every input as an open mesh: an axis varies along its own dimension only.
    def open_mesh(name: str, value: Any) -> np.ndarray:
        value = np.asarray(value, dtype=dtype)
        if name in swept:
            return value.reshape([-1 if d == name else 1 for d in dims])
        return value.reshape([1] * len(dims))

    leaves = {n: open_mesh(n, values.get(n, np.asarray(getattr(params, n, 0.0)))) for n in INPUTS}
    mesh_params = Params(*(leaves[n] for n in PARAM_NAMES))
    check_params(mesh_params)
    check_velocity(leaves["v0"])
    mesh_params = scale_adhesion(mesh_params, adhesion_scaling)
    leaves.update(zip(PARAM_NAMES, (np.asarray(x, dtype=dtype) for x in mesh_params), strict=True))
    static, meta = _settings(mesh_params, model, steps_per_contact, adhesion_scaling, options)

    fixed = {n: float(v.reshape(-1)[0]) for n, v in leaves.items() if v.size == 1}
    constants = {
        n: (tuple(d for d, k in zip(dims, v.shape, strict=True) if k > 1), np.squeeze(v))
        for n, v in leaves.items()
        if v.size > 1 and n not in swept
    }
    block = block_shape(shape, chunk_size)
    grid_store = ZarrGrid(
        path,
        {n: swept[n] for n in swept} if swept else {"impact": np.arange(1)},
        OUTCOME_COLUMNS,
        block,
        constants=constants,
        attrs=dataset_attrs(meta, fixed),
        key=fingerprint(list(leaves.values()), ("sweep_to_zarr", dims, block, dtype.str, meta)),
        overwrite=overwrite,
    )
    run_blocks(
        functools.partial(_kernel, static),
        functools.partial(_block_leaves, grid_store, leaves),
        [int(np.prod(grid_store.extent(c))) for c in range(len(grid_store.slices))],
        devices=devices,
        progress=progress,
        desc="sweep",
        store=grid_store,
        keep=False,
    )
    grid_store.finish()
    return xr.open_zarr(grid_store.path)


def _check_zarr_arguments(
    axes: dict[str, Any], chunk_size: Any, adhesion_scaling: str, options: dict[str, Any]
) -> None:
    """Refuse the arguments `sweep_to_zarr` cannot run with, before anything is made."""
    if "trajectory" in options:
        raise ValueError("sweep_to_zarr() records no trajectories")
    if jax.process_count() > 1:
        raise ValueError(
            "sweep_to_zarr() runs on one host (sharded over its devices); across hosts use "
            "sweep(..., checkpoint=DIR)"
        )
    if "v0" not in axes:
        raise ValueError("axes must include 'v0' (m/s), e.g. axes={'v0': [0.1, 1.0]}")
    if not isinstance(chunk_size, int) or chunk_size < 1:
        raise ValueError(f"chunk_size must be an integer >= 1, got {chunk_size!r}")
    if adhesion_scaling == "proportional" and np.size(axes.get("adhesion_force", 0.0)) > 1:
        raise ValueError(
            "adhesion_scaling='proportional' rescales every adhesion_force by R_eff/0.3 um, so "
            "a swept adhesion_force would not be the force used: sweep it with 'fixed'"
        )


def _sorted_axes(axes: dict[str, Any], dtype) -> dict[str, np.ndarray]:
    """Each axis of `sweep_to_zarr` as a sorted 1-D array of `dtype` (refused if not 1-D or
    if a value repeats)."""
    values = {}
    for name, value in axes.items():
        value = np.atleast_1d(np.asarray(value, dtype=dtype))
        if value.ndim != 1:
            raise ValueError(f"axis {name} must be 1-D, got shape {value.shape}")
        if np.unique(value).size != value.size:
            raise ValueError(f"axis {name} has repeated values: {value.tolist()}")
        values[name] = np.sort(value)
    return values


def _block_leaves(grid_store: Any, leaves: dict[str, np.ndarray], c: int) -> list[np.ndarray]:
    """The flat inputs of block `c` of the store: each input's open mesh cut to the block's
    slices along its own dimensions and broadcast to the block's extent."""
    from ..io import INPUTS

    sl = grid_store.slices[c]
    extent = grid_store.extent(c)
    out = []
    for name in INPUTS:
        x = leaves[name]
        x = x[tuple(s if k > 1 else slice(None) for s, k in zip(sl, x.shape, strict=True))]
        out.append(np.broadcast_to(x, extent).reshape(-1))
    return out


def _settings(params, model, steps_per_contact, adhesion_scaling, options):
    """`impact`'s static keywords for a sweep (the model checked against the scaled
    `params`), and the settings a table or dataset records (`meta`)."""
    static = impact_options(model, steps_per_contact, **options)
    dict(static)["model"].check_params(params)
    settings = options_meta(static)
    return static, {
        "model": settings.pop("model"),
        "adhesion_scaling": adhesion_scaling,
        **settings,
    }


def _kernel(static: tuple, *leaves) -> dict[str, Array]:
    """One batched impact of flat lanes: the `Params` fields, then v0 (the step count a traced
    argument: one compiled kernel for every count)."""
    steps, options = traced_steps(static)
    return _outcome_arrays(Params(*leaves[:-1]), leaves[-1], steps, options)


def _require_zarr():
    from ..io import import_xarray, import_zarr

    import_zarr()
    return import_xarray()
