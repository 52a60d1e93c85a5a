r"""Sweeps as labelled datasets: a `SweepTable` as an `xarray.Dataset`, and NetCDF files.

`to_dataset(table)` (also `SweepTable.to_xarray()`): when the varying inputs form a full grid
(as `jaxdem.grid` builds it) they become the dimensions, with their values as coordinates;
otherwise one dimension `impact` carries them as coordinates. Every outcome is a data variable;
every variable and coordinate has its SI unit in `attrs["units"]`; the fixed parameters, the
model and its options, the adhesion scaling and the versions of jaxdem and JAX are attributes.
Booleans stay booleans (xarray writes them to NetCDF as int8 marked `dtype: bool` and reads
them back as bool).

`write_netcdf(table, path)`: NetCDF-4 via h5netcdf when it is installed (the `[io]` extra),
NetCDF-3 via scipy otherwise; plain `xarray.open_dataset(path)` reads either.

`ZarrGrid`: the same dataset as a Zarr store written block by block while a sweep runs (one
Zarr chunk per block and variable), resumable (`jaxdem.sweep_to_zarr`, `--out F.zarr`);
`write_zarr` writes a dataset at once. xarray and zarr are imported only here, when a dataset
is asked for.
"""

from __future__ import annotations

import contextlib
import pathlib
from typing import Any

import numpy as np

from .._params import PARAM_NAMES, UNITS

#: SI units of the outcome columns.
OUTCOME_UNITS = {
    "status": "1",
    "stuck": "1",
    "restitution": "1",
    "max_overlap": "m",
    "detachment_overlap": "m",
    "yielded": "1",
    "contact_time": "s",
    "energy_damping": "J",
    "energy_plastic": "J",
    "energy_final": "J",
    "escape_energy": "J",
    "energy_residual": "1",
    "valid": "1",
    "invalid": "1",
    "n_steps": "1",
}

#: The input columns (possible dimensions).
INPUTS = (*PARAM_NAMES, "v0")


def import_xarray():
    try:
        import xarray
    except ImportError:
        raise ValueError(
            "labelled datasets need xarray: pip install 'jaxdem[io]' (CSV, NPZ and JSON need "
            "nothing more)"
        ) from None
    return xarray


def _unit(name: str) -> str:
    if name == "v0":
        return "m/s"
    unit = UNITS.get(name) or OUTCOME_UNITS.get(name, "1")
    return "1" if unit == "-" else unit


def _attrs(name: str) -> dict[str, Any]:
    """A variable's attributes: its unit; for the impact status also its codes, as CF flags."""
    attrs: dict[str, Any] = {"units": _unit(name)}
    if name == "status":
        from ..integrate import STATUS_NAMES

        attrs["flag_values"] = np.array(sorted(STATUS_NAMES), dtype=np.int32)
        attrs["flag_meanings"] = " ".join(STATUS_NAMES[k] for k in sorted(STATUS_NAMES))
    return attrs


def grid_axes(table: Any) -> tuple[list[str], list[str], bool]:
    """The dimensions of `table`, the varying inputs that are functions of them (e.g. the
    adhesion force scaled with the radius), and whether every combination of the dimensions'
    values appears exactly once (a full grid). Dimensions come in the order the rows run
    through them, slowest first (as `jaxdem.grid` builds them)."""
    varying = [n for n in INPUTS if np.unique(table[n]).size > 1]
    changes = {n: int(np.count_nonzero(np.diff(table[n]))) for n in varying}
    varying.sort(key=changes.__getitem__)

    def n_rows(names: list[str]) -> int:
        return np.unique(np.stack([table[n] for n in names], axis=1), axis=0).shape[0]

    derived = []
    for name in reversed(INPUTS):  # an input determined by the others is no dimension
        others = [n for n in varying if n != name and n not in derived]
        if name in varying and others and n_rows(others) == n_rows([*others, name]):
            derived.append(name)
    dims = [n for n in varying if n not in derived]
    if not dims:
        return [], derived, len(table) == 1
    sizes = [np.unique(table[n]).size for n in dims]
    return dims, derived, int(np.prod(sizes)) == len(table) == n_rows(dims)


def _reduce(cube: np.ndarray, dims: list[str]) -> tuple[list[str], np.ndarray]:
    """`cube` on only the dimensions it varies along."""
    keep = [i for i in range(cube.ndim) if np.any(cube != np.take(cube, [0], axis=i))]
    index = tuple(slice(None) if i in keep else 0 for i in range(cube.ndim))
    return [dims[i] for i in keep], cube[index]


def dataset_attrs(meta: dict[str, Any], fixed: dict[str, float]) -> dict[str, Any]:
    """A sweep dataset's attributes: title, the versions of jaxdem and JAX, the settings `meta`
    (as strings) and every fixed input with its unit (`NAME`, `NAME_units`)."""
    import jax

    from .._version import __version__

    attrs: dict[str, Any] = {
        "title": "jaxdem sweep",
        "jaxdem_version": __version__,
        "jax_version": jax.__version__,
        **{k: str(v) for k, v in meta.items()},
    }
    for name, value in fixed.items():
        attrs[name] = value
        attrs[f"{name}_units"] = _unit(name)
    return attrs


def to_dataset(table: Any) -> Any:
    """The `xarray.Dataset` of a sweep (module docstring)."""
    xr = import_xarray()
    dims, derived, full = grid_axes(table)
    varying = dims + derived
    outcomes = [n for n in table.columns if n not in INPUTS]
    fixed = {n: float(table[n][0]) for n in INPUTS if n not in varying}
    attrs = dataset_attrs(table.meta, fixed)

    if full and dims:
        coords = {n: np.unique(table[n]) for n in dims}
        index = tuple(np.searchsorted(coords[n], table[n]) for n in dims)
        shape = tuple(coords[n].size for n in dims)
        data = {}
        for name in [*derived, *outcomes]:
            values = np.asarray(table[name])
            cube = np.empty(shape, values.dtype)
            cube[index] = values
            var_dims, cube = _reduce(cube, dims) if name in derived else (dims, cube)
            data[name] = (var_dims, cube, _attrs(name))
        coord_vars = {n: (n, coords[n], {"units": _unit(n)}) for n in dims}
    else:
        dim = "impact"
        data = {}
        for name in outcomes:
            data[name] = (dim, np.asarray(table[name]), _attrs(name))
        coord_vars = {n: (dim, np.asarray(table[n]), {"units": _unit(n)}) for n in varying}
        coord_vars[dim] = (dim, np.arange(len(table)), {"units": "1"})
    return xr.Dataset(data_vars=data, coords=coord_vars, attrs=attrs)


def grid_dataset(
    axes: dict[str, np.ndarray], variables: dict[str, np.ndarray], attrs: dict[str, Any]
) -> Any:
    """A dataset on the outer-product grid of `axes` (name → 1-D values, in order): every
    variable has the grid's shape; units from the field names (`jaxdem vcs --out F.nc`)."""
    xr = import_xarray()
    dims = list(axes) or ["point"]
    coords = {n: (n, np.asarray(v, float), {"units": _unit(n)}) for n, v in axes.items()}
    data = {}
    for name, values in variables.items():
        unit = "m/s" if name.startswith(("v_cs", "estimate")) else _unit(name)
        values = np.asarray(values).reshape([len(v) for v in axes.values()] or [-1])
        data[name] = (dims, values, {"units": unit})
    return xr.Dataset(data_vars=data, coords=coords, attrs=attrs)


def write_netcdf(table: Any, path: str) -> None:
    """Write the dataset of a `SweepTable` (or an `xarray.Dataset`) to a NetCDF file."""
    ds = table if hasattr(table, "to_netcdf") else to_dataset(table)
    try:
        import h5netcdf  # noqa: F401
        import h5py  # noqa: F401

        engine = "h5netcdf"
    except ImportError:
        engine = "scipy"
    if engine == "scipy":  # NetCDF-3 has no 64-bit integers
        ds = ds.map(lambda v: v.astype(np.int32) if v.dtype == np.int64 else v)
    ds.to_netcdf(path, engine=engine)


# ----------------------------------------------------------------------------------------------
# Zarr: a grid written block by block, resumable.


def block_shape(shape: tuple[int, ...], size: int) -> tuple[int, ...]:
    """The block of the grid `shape` with at most `size` points (at least one) whose points are
    consecutive in C order: whole trailing axes, a part of the axis before them, one point of
    each axis before that."""
    block = [1] * len(shape)
    lanes = 1
    for i in reversed(range(len(shape))):
        if lanes * shape[i] <= size:
            block[i] = shape[i]
            lanes *= shape[i]
        else:
            block[i] = max(1, size // lanes)
            break
    return tuple(block)


def grid_blocks(shape: tuple[int, ...], block: tuple[int, ...]) -> list[tuple[slice, ...]]:
    """The blocks of `block_shape` that tile the grid, in C order of their first points (the
    zarr chunks of the store)."""
    counts = [-(-n // b) for n, b in zip(shape, block, strict=True)]
    return [
        tuple(
            slice(i * b, min((i + 1) * b, n)) for i, b, n in zip(index, block, shape, strict=True)
        )
        for index in np.ndindex(*counts)
    ]


def import_zarr():
    try:
        import zarr
    except ImportError:
        raise ValueError(
            "Zarr stores need zarr and xarray: pip install 'jaxdem[io]' (NetCDF, CSV, NPZ and "
            "JSON need no zarr)"
        ) from None
    return zarr


#: The attribute of a Zarr store while a run writes it: the run's fingerprint (`ZarrGrid`).
RUN_KEY = "jaxdem_run_key"


class ZarrGrid:
    r"""A Zarr store holding one variable per outcome on a grid, written block by block.

    `axes` (name → 1-D coordinate values) are the dimensions, in order; `fields` the names of
    the outcome variables, each chunked in `block` (`block_shape`) and created with the dtype
    of the first block saved; `constants` (name →
    (dims, values)) variables known in full beforehand (e.g. an adhesion force scaled with the
    radius); `attrs` the dataset's attributes. Unwritten points read as NaN (floats), 0 (the
    status: not computed) or False.

    Resuming: next to the store, `PATH.partial/` holds a manifest (the fingerprint `key` of
    the run, as `jaxdem._runtime.threads.Checkpoint`) and a marker file per finished block, written
    after the block's data, atomically; the store being written carries the same key as its
    attribute `RUN_KEY`. The same run, started again, opens the store and computes only the
    blocks without a marker — only if the store carries its key (a store replaced meanwhile
    is an existing output); another run finding the folder is refused. Both folders are jaxdem's own (`prepare_store`, the checkpoint's
    `claim_folder`): an existing store is replaced only with `overwrite` and only if jaxdem
    wrote it; a folder jaxdem did not write is never written into. `finish()` drops the key,
    consolidates the metadata and removes the checkpoint folder. `PATH` is normalised
    (`sweep.zarr/` is `sweep.zarr`). Used by `jaxdem._runtime.threads.run_blocks` as its `store`.
    """

    def __init__(
        self,
        path: str,
        axes: dict[str, np.ndarray],
        fields: tuple[str, ...],
        block: tuple[int, ...],
        *,
        constants: dict[str, tuple[tuple[str, ...], np.ndarray]],
        attrs: dict[str, Any],
        key: str,
        overwrite: bool = False,
    ) -> None:
        import os

        from ._checkpoints import Checkpoint
        from ._files import OutputError, is_owned

        zarr = import_zarr()
        xr = import_xarray()
        self.path = os.path.normpath(os.fspath(path))
        self.dims = tuple(axes)
        self.shape = tuple(len(v) for v in axes.values())
        self.slices = grid_blocks(self.shape, block)
        self.fields = tuple(fields)
        self.block = tuple(block)
        size = int(np.prod(block))
        partial = self.path + ".partial"
        self.checkpoint = Checkpoint(partial, key, len(self.slices), size)
        self.folder = self.checkpoint.folder
        ours = is_owned(self.path) and self._run_key() == key  # this run's store, interrupted
        if ours and self.checkpoint.done():
            self.group = zarr.open_group(self.path, mode="r+")
            return
        try:
            prepare_store(self.path, overwrite=overwrite, resuming=ours)
        except OutputError:
            if not self.checkpoint.done():
                self.checkpoint.remove()
            raise
        # A fresh run (or one killed before its first block): a new store, no markers.
        if self.checkpoint.done():
            self.checkpoint.remove()
            self.checkpoint = Checkpoint(partial, key, len(self.slices), size)
        coords = {n: (n, np.asarray(v), {"units": _unit(n)}) for n, v in axes.items()}
        data = {}
        for name, (dims, values) in constants.items():
            data[name] = (dims, np.asarray(values), _attrs(name))
        template = xr.Dataset(data_vars=data, coords=coords, attrs={**attrs, RUN_KEY: key})
        with _quiet_marker():
            template.to_zarr(self.path, mode="a", consolidated=False)
        self.group = zarr.open_group(self.path, mode="r+")

    def _run_key(self) -> str | None:
        """The key of the run writing the store at `path` (None: no store, or a finished one)."""
        try:
            return import_zarr().open_group(self.path, mode="r").attrs.get(RUN_KEY)
        except Exception:  # no store there, or not a Zarr group
            return None

    def done(self) -> list[int]:
        return self.checkpoint.done()

    def extent(self, c: int) -> tuple[int, ...]:
        return tuple(s.stop - s.start for s in self.slices[c])

    def save(self, c: int, part: dict[str, np.ndarray]) -> None:
        for name in self.fields:
            values = np.asarray(part[name])
            if name not in self.group:  # the first block: the variable, with its dtype
                kind = values.dtype.kind
                self.group.create_array(
                    name,
                    shape=self.shape,
                    chunks=self.block,
                    dtype=values.dtype,
                    fill_value=np.nan if kind == "f" else (False if kind == "b" else 0),
                    dimension_names=self.dims,
                    attributes=_json_attrs(_attrs(name)),
                )
            self.group[name][self.slices[c]] = values.reshape(self.extent(c))
        self.checkpoint.save(c, {})  # the marker, after the data

    def load(self, c: int) -> dict[str, np.ndarray]:
        return {name: np.ravel(self.group[name][self.slices[c]]) for name in self.fields}

    def finish(self) -> None:
        import warnings

        zarr = import_zarr()
        del self.group.attrs[RUN_KEY]
        with warnings.catch_warnings():  # "consolidated metadata is not in the v3 spec (yet)"
            warnings.simplefilter("ignore", UserWarning)
            zarr.consolidate_metadata(self.path)
        self.checkpoint.remove()


def _json_attrs(attrs: dict[str, Any]) -> dict[str, Any]:
    return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in attrs.items()}


#: The entries of a Zarr store that zarr writes at its root: the metadata of v3 (and of v2).
_ZARR_ROOT_FILES = frozenset({"zarr.json", ".zgroup", ".zattrs", ".zmetadata"})


def _zarr_entry(store: Any, name: str) -> bool:
    """Whether the entry `name` of the store folder `store` is zarr's: its root metadata, or a
    node of it (a folder with zarr's metadata: an array or a group)."""
    if name in _ZARR_ROOT_FILES:
        return True
    entry = pathlib.Path(store) / name
    return entry.is_dir() and any(
        (entry / m).is_file() for m in ("zarr.json", ".zarray", ".zgroup")
    )


def prepare_store(path: str, *, overwrite: bool = False, resuming: bool = False) -> None:
    """Make `path` ready for a Zarr store jaxdem writes: a new folder of jaxdem's own (with its
    `jaxdem._runtime.threads.OWNER_MARKER`, `claim_folder`), or an empty one. A store jaxdem wrote is
    emptied of zarr's entries only with `overwrite` (or `resuming`: this run's own store, left
    by an interruption), and only if nothing else is in it; a file, or a folder jaxdem did not
    write, is refused (`jaxdem._runtime.threads.OutputError`), never touched."""
    from ._files import OWNER_MARKER, OutputError, claim_folder, remove_owned

    if claim_folder(path, "Zarr store"):
        return
    if not (overwrite or resuming):
        raise OutputError(
            f"{str(path)!r} exists (a Zarr store jaxdem wrote); give --overwrite to replace it "
            "(in Python overwrite=True), or choose another output"
        )
    folder = pathlib.Path(path)
    foreign = sorted(
        e.name
        for e in folder.iterdir()
        if e.name != OWNER_MARKER and not _zarr_entry(folder, e.name)
    )
    if foreign:
        raise OutputError(
            f"the Zarr store {str(path)!r} also holds files jaxdem did not write "
            f"({', '.join(foreign[:5])}{', ...' if len(foreign) > 5 else ''}); jaxdem replaces "
            "only what it wrote: move them away first"
        )
    remove_owned(folder, lambda name: _zarr_entry(folder, name), keep_folder=True)


def write_zarr(ds: Any, path: str, overwrite: bool = False) -> None:
    """Write an `xarray.Dataset` to a Zarr store at `path` at once, in a folder of jaxdem's own
    (`prepare_store`: an existing store jaxdem wrote is replaced only with `overwrite`)."""
    import os
    import warnings

    import_zarr()
    path = os.path.normpath(os.fspath(path))
    prepare_store(path, overwrite=overwrite)
    with warnings.catch_warnings(), _quiet_marker():
        warnings.simplefilter("ignore", UserWarning)  # "consolidated metadata is not in v3"
        ds.to_zarr(path, mode="a")


@contextlib.contextmanager
def _quiet_marker():
    """A context without zarr's warning that the marker of jaxdem's store
    (`jaxdem._runtime.threads.OWNER_MARKER`) "is not recognized as a component of a Zarr hierarchy"
    (zarr lists a store's entries to append to it)."""
    import warnings

    with warnings.catch_warnings():
        warnings.filterwarnings(
            "ignore", message=".*not recognized as a component", category=UserWarning
        )
        yield
