"""The `jaxdem sweep` and `jaxdem vcs` subcommands (an edge: imports the core, never the reverse).

`jaxdem sweep --v0-range 1e-3:10:64 --r-eff-range 0.1e-6:1e-6:32 --out table.csv` writes one
row per impact of the outer product of the ranges. `jaxdem vcs --model elastic --alpha-d 0.3
--r-eff-range 0.1e-6:1e-6:32 --json` prints the critical sticking velocity of each radius.
Bad input: one line on stderr, exit status 2.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from .._params import PARAM_NAMES, UNITS
from ._common import (
    UserError,
    add_model_arguments,
    add_overwrite_argument,
    claim_outputs,
    json_number,
    model_options,
    params_dict,
    params_from_args,
    print_json,
    quantity,
    range_spec,
    warn_invalid,
    writing,
)

_RANGE_HELP = (
    "A:B:N (N log-spaced values), A:B:N:lin (linear), or a list x1,x2,...; "
    "write --flag=SPEC when SPEC starts with '-'"
)


def _add_range_arguments(parser: argparse.ArgumentParser, names: tuple[str, ...]) -> None:
    for name in names:
        unit = UNITS.get(name, "m/s")
        parser.add_argument(
            f"--{name.replace('_', '-')}-range",
            type=range_spec(unit),
            default=None,
            metavar="SPEC",
            help=f"grid of {name} ({unit}): {_RANGE_HELP}",
        )


def _add_common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--adhesion-scaling",
        choices=["fixed", "proportional"],
        default="fixed",
        help="F_h0 the same for every radius (fixed, the paper's) or F_h0 * R_eff / 0.3 um",
    )
    parser.add_argument(
        "--chunk-size", type=int, default=None, metavar="N", help="impacts per compiled call"
    )
    parser.add_argument(
        "--no-progress", action="store_true", help="no progress bar (it goes to stderr)"
    )
    add_overwrite_argument(parser)


def _axes(args: argparse.Namespace, names: tuple[str, ...]) -> dict[str, Any]:
    """The grid axes: a range flag wins over the scalar flag (giving both is an error)."""
    axes = {}
    for name in names:
        values = getattr(args, f"{name}_range")
        if values is None:
            continue
        if getattr(args, name, None) is not None:
            flag = name.replace("_", "-")
            raise UserError(f"give --{flag} or --{flag}-range, not both")
        axes[name] = values
    return axes


def checkpoint_folder(out: str) -> str:
    """Where a run writing `out` keeps its finished chunks until it is done: `out.partial/`."""
    return out + ".partial"


def _remove_checkpoint(command: str, folder: str) -> None:
    """Remove the run's checkpoint folder (only the files jaxdem wrote; a note if others are
    left there)."""
    from ..io import remove_checkpoint

    left = remove_checkpoint(folder)
    if left:
        sys.stderr.write(
            f"jaxdem {command}: note: {folder!r} kept: it holds files jaxdem did not write "
            f"({', '.join(left[:5])})\n"
        )


def _check_size(args: argparse.Namespace, axes: dict[str, Any], outputs: list[str]) -> None:
    """Refuse at once a grid whose results would not fit in memory or on disk, with the
    estimate (`jaxdem._sweep.sweep_size`), before any of it is made."""
    import math

    from ..studies import check_size, sweep_size

    lengths = [len(v) for v in axes.values()]
    n = math.prod(lengths)
    chunk = args.chunk_size or 4096
    memory, disk = sweep_size(n, outputs, axis_lengths=lengths, block=chunk)
    stream = [_extension_is(p, ".zarr") for p in outputs] == [True]
    advice = (
        "give its axes fewer values, or a smaller --chunk-size"
        if stream
        else "split it into smaller sweeps, or write --out F.zarr alone, which holds one "
        "block at a time"
    )
    try:
        check_size(f"a grid of {n} impacts", memory, disk, advice=advice)
    except ValueError as err:
        raise UserError(str(err)) from None


def _counts(status, valid, ratio) -> tuple[dict[str, int], float]:
    """The summary counts of impacts (`status`, `valid` arrays) and the largest h_max/R_eff
    (`ratio`, an array like them) of the invalid ones."""
    import numpy as np

    from ..studies import DETACHED, STUCK, UNDECIDED

    status, valid = np.asarray(status), np.asarray(valid).astype(bool)
    counts = {
        "n_impacts": int(status.size),
        "stuck": int(np.sum(status == STUCK)),
        "detached": int(np.sum(status == DETACHED)),
        "undecided": int(np.sum(status == UNDECIDED)),
        "invalid": int(np.sum(~valid)),
    }
    worst = float(np.max(np.asarray(ratio)[~valid])) if counts["invalid"] else 0.0
    return counts, worst


def _reasons(invalid) -> tuple[str, ...]:
    """The `jaxdem.Invalid` reasons set in any impact of a column of `invalid` fields."""
    import numpy as np

    from ..studies import invalid_reasons

    flags = np.asarray(invalid)
    flags = flags[np.isfinite(flags)].astype(np.int64)
    return invalid_reasons(np.bitwise_or.reduce(flags) if flags.size else 0)


def _tally(ds) -> tuple[dict[str, int], float]:
    """`_counts` of a sweep's Zarr store, read a slab of at most ~1e6 points at a time (never
    the whole store)."""
    dim = ds.status.dims[0]
    per = max(1, ds.status.size // ds.sizes[dim])
    step = max(1, 1_000_000 // per)
    total, worst = dict.fromkeys(("n_impacts", "stuck", "detached", "undecided", "invalid"), 0), 0.0
    for i in range(0, ds.sizes[dim], step):
        slab = ds.isel({dim: slice(i, i + step)})
        r_eff = slab["r_eff"] if "r_eff" in slab.variables else slab.attrs["r_eff"]
        ratio = (slab.max_overlap / r_eff).broadcast_like(slab.status)
        counts, top = _counts(slab.status, slab.valid, ratio)
        total = {k: total[k] + counts[k] for k in total}
        worst = max(worst, top)
    return total, worst


def _extension_is(path: str, suffixes) -> bool:
    """Whether `path` ends in one of `suffixes` (case and a trailing slash ignored)."""
    return path.lower().rstrip("/").endswith(suffixes)


#: The file formats of `jaxdem sweep --out` and `jaxdem vcs --out`.
SWEEP_FORMATS = (".csv", ".npz", ".json", ".nc", ".zarr")


def _check_chunk(args: argparse.Namespace) -> None:
    if args.chunk_size is not None and args.chunk_size < 1:
        raise UserError(f"--chunk-size must be >= 1, got {args.chunk_size}")


# ----------------------------------------------------------------------------------------------
# jaxdem sweep


def add_sweep(sub) -> None:
    """Register `jaxdem sweep`."""
    p = sub.add_parser(
        "sweep",
        help="batched impacts over a grid of parameters, as a table",
        description=(
            "Simulate every impact of the outer product of the given ranges (vmapped, chunked, "
            "sharded over the available devices) and write one row per impact with all its "
            "parameters and its outcome."
        ),
    )
    p.add_argument(
        "--v0", type=quantity("m/s"), default=None, metavar="V", help="one impact velocity (m/s)"
    )
    _add_range_arguments(p, ("v0", *PARAM_NAMES))
    add_model_arguments(p)
    _add_common(p)
    p.add_argument(
        "--out",
        action="append",
        default=[],
        metavar="FILE",
        help="table file, .csv, .npz or .json, or a labelled dataset, .nc (NetCDF) or .zarr "
        "(written chunk by chunk as the sweep runs, never held in memory whole; alone); repeat "
        "for several formats. Finished chunks are kept in FILE.partial/ until the run ends, so "
        "rerunning an interrupted command resumes it",
    )
    p.add_argument("--json", action="store_true", help="print a JSON summary, nothing else")
    p.set_defaults(run=_run_sweep)


def _run_sweep(args: argparse.Namespace) -> int:
    import contextlib

    import numpy as np

    _check_chunk(args)
    if not args.out:
        raise UserError("give at least one --out FILE (.csv, .npz, .json, .nc or .zarr)")
    for path in args.out:
        if not _extension_is(path, SWEEP_FORMATS):
            raise UserError(f"--out must end in .csv, .npz, .json, .nc or .zarr, got {path!r}")
    if len(set(map(_normalised, args.out))) < len(args.out):
        raise UserError(f"--out names one file twice: {args.out}")
    stream = [p for p in args.out if _extension_is(p, ".zarr")]
    if stream and len(args.out) > 1:
        raise UserError(
            "--out F.zarr is written chunk by chunk while the sweep runs and takes no other "
            "--out; convert it afterwards (xarray.open_zarr(F).to_netcdf(G), ...)"
        )
    axes = _axes(args, ("v0", *PARAM_NAMES))
    if "v0" not in axes:
        if args.v0 is None:
            raise UserError("give --v0 or --v0-range")
        axes = {"v0": np.array([args.v0]), **axes}
    outputs = [("--out", path) for path in args.out]
    with contextlib.ExitStack() as locks:
        claim_outputs(args.command, outputs, args.overwrite, locks, folder=bool(stream))
        _check_size(args, axes, args.out)
        return _sweep_and_write(args, axes, stream)


def _normalised(path: str) -> str:
    import os

    return os.path.normcase(os.path.abspath(path))


def _sweep_and_write(args: argparse.Namespace, axes: dict[str, Any], stream: list[str]) -> int:
    """`jaxdem sweep` once its outputs are checked and locked: run, write, summarise."""
    from ..io import grid
    from ..studies import sweep, sweep_to_zarr

    base = params_from_args(args)
    options = model_options(args)
    common = dict(
        adhesion_scaling=args.adhesion_scaling,
        chunk_size=args.chunk_size or 4096,
        progress=not args.no_progress,
        **options,
    )
    if stream:
        with writing("--out", stream[0]):
            ds = sweep_to_zarr(stream[0], axes, base, overwrite=args.overwrite, **common)
        counts, worst = _tally(ds)
        reasons = ()
    else:
        cols = grid(**axes)
        v0 = cols.pop("v0")
        checkpoint = checkpoint_folder(args.out[0])
        table = sweep(base._replace(**cols), v0, checkpoint=checkpoint, **common)
        for path in args.out:
            with writing("--out", path):
                table.write(path, overwrite=args.overwrite)
        _remove_checkpoint(args.command, checkpoint)
        ratio = table["max_overlap"] / table["r_eff"]
        counts, worst = _counts(table["status"], table["valid"], ratio)
        reasons = _reasons(table["invalid"])
    if counts["invalid"]:
        warn_invalid(args.command, counts["invalid"], counts["n_impacts"], worst, reasons)
    summary = {
        **counts,
        "files": list(args.out),
        "axes": {k: [json_number(x) for x in v] for k, v in axes.items()},
        "adhesion_scaling": args.adhesion_scaling,
        **options,
    }
    if args.json:
        print_json(summary)
    else:
        print(
            f"{summary['n_impacts']} impacts ({options['model']}): {summary['stuck']} stuck, "
            f"{summary['detached']} detached, {summary['undecided']} undecided; "
            f"{summary['invalid']} outside the law's range of validity"
        )
        for path in args.out:
            kind = "dataset" if _extension_is(path, (".nc", ".zarr")) else "table"
            print(f"  {kind:<7} {path}")
    return 0


# ----------------------------------------------------------------------------------------------
# jaxdem vcs


def add_vcs(sub) -> None:
    """Register `jaxdem vcs`."""
    p = sub.add_parser(
        "vcs",
        help="critical sticking velocity (paper Fig. 5)",
        description=(
            "The critical sticking velocity v_cs (stuck below, detached above) by a batched "
            "bisection in log v0, for each point of the given ranges."
        ),
    )
    _add_range_arguments(p, PARAM_NAMES)
    add_model_arguments(p)
    _add_common(p)
    p.add_argument(
        "--rtol", type=float, default=1e-3, metavar="X", help="relative tolerance on v_cs"
    )
    p.add_argument(
        "--n-scan",
        type=int,
        default=6,
        metavar="N",
        help="velocities of the monotonicity scan before bisection",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object, nothing else")
    p.add_argument(
        "--out",
        default=None,
        metavar="FILE",
        help="also write the result to FILE (.json: the --json object; .csv or .npz: one row "
        "per point; .nc or .zarr: a NetCDF or Zarr dataset on the grid); finished chunks are kept "
        "in FILE.partial/ until the run ends, so rerunning an interrupted command resumes it",
    )
    p.set_defaults(run=_run_vcs)


def _run_vcs(args: argparse.Namespace) -> int:
    import contextlib

    _check_chunk(args)
    if not 0 < args.rtol < 1:
        raise UserError(f"--rtol must be in (0, 1), got {args.rtol}")
    if args.n_scan < 2:
        raise UserError(f"--n-scan must be >= 2, got {args.n_scan}")
    if args.out is not None and not _extension_is(args.out, SWEEP_FORMATS):
        raise UserError(f"--out must end in .csv, .npz, .json, .nc or .zarr, got {args.out!r}")
    axes = _axes(args, PARAM_NAMES)
    with contextlib.ExitStack() as locks:
        if args.out is not None:
            folder = _extension_is(args.out, ".zarr")
            claim_outputs(args.command, [("--out", args.out)], args.overwrite, locks, folder)
        _check_vcs_size(axes, args.out)
        return _vcs_and_write(args, axes)


#: Bytes of memory per point of `jaxdem vcs`: its inputs as grid columns, the search's
#: results, and the command's result as lists of Python numbers (about 40 bytes a value).
VCS_BYTES_PER_POINT = 8 * 2 * (len(PARAM_NAMES) + 1) + 40 * 16


def _check_vcs_size(axes: dict[str, Any], out: str | None) -> None:
    import math

    from ..studies import check_size, sweep_size

    n = math.prod(len(v) for v in axes.values())
    _, disk = sweep_size(n, [out] if out is not None else [])
    try:
        check_size(
            f"a grid of {n} points",
            n * VCS_BYTES_PER_POINT,
            disk,
            advice="split it into smaller grids",
        )
    except ValueError as err:
        raise UserError(str(err)) from None


def _vcs_and_write(args: argparse.Namespace, axes: dict[str, Any]) -> int:
    """`jaxdem vcs` once its output is checked and locked: search, write, print."""
    import numpy as np

    from ..contact import SMALL_STRAIN_LIMIT
    from ..io import grid
    from ..studies import VCS_STEPS_PER_CONTACT, critical_sticking_velocity, vcs_status_name

    checkpoint = None if args.out is None else checkpoint_folder(args.out)
    cols = grid(**axes) if axes else {}
    base = params_from_args(args)
    params = base._replace(**cols)
    options = model_options(args, VCS_STEPS_PER_CONTACT)
    res = critical_sticking_velocity(
        params,
        rtol=args.rtol,
        adhesion_scaling=args.adhesion_scaling,
        n_scan=args.n_scan,
        chunk_size=args.chunk_size,
        progress=not args.no_progress,
        checkpoint=checkpoint,
        **options,
    )

    def column(x) -> list:
        return [json_number(v) for v in np.ravel(np.asarray(x, dtype=float))]

    n = int(np.size(res.v_cs))
    r_eff = np.broadcast_to(np.asarray(params.r_eff, dtype=float), np.shape(res.v_cs))
    alpha = np.broadcast_to(np.asarray(params.alpha_d, dtype=float), np.shape(res.v_cs))
    force = np.asarray(params.adhesion_force, dtype=float)
    if args.adhesion_scaling == "proportional":
        from .._params import R_REF

        force = force * r_eff / R_REF
    result = {
        "r_eff": column(r_eff),
        "alpha_d": column(alpha),
        "v_cs": column(res.v_cs),
        "v_cs_lower": column(res.lower),
        "v_cs_upper": column(res.upper),
        "estimate": column(res.estimate),
        "status": [vcs_status_name(s) for s in np.ravel(res.status)],
        "valid": [bool(x) for x in np.ravel(res.valid)],
        "adhesion_force": column(np.broadcast_to(force, np.shape(res.v_cs))),
        "axes": {k: [json_number(x) for x in v] for k, v in axes.items()},
        "rtol": args.rtol,
        "n_scan": args.n_scan,
        "adhesion_scaling": args.adhesion_scaling,
        **options,
        "params": {
            name: (column(getattr(params, name)) if name in cols else value)
            for name, value in params_dict(base).items()
        },
    }
    if args.out is not None:
        with writing("--out", args.out):
            _write_vcs(
                args.out, result, {k: np.asarray(v) for k, v in axes.items()}, args.overwrite
            )
        _remove_checkpoint(args.command, checkpoint)
    invalid = ~np.ravel(res.valid)
    if np.any(invalid):
        sys.stderr.write(
            f"jaxdem vcs: warning: at {int(np.sum(invalid))} of {n} points the impacts at v_cs "
            "leave the small-strain range of the contact law (h_max/R_eff > "
            f"{SMALL_STRAIN_LIMIT:g}); they are marked valid = false (docs/model.md §3)\n"
        )
    if args.json:
        print_json(result)
        return 0
    print(
        f"critical sticking velocity, {options['model']} model, rtol {args.rtol:g} "
        f"(F_h0 {args.adhesion_scaling})"
    )
    print(
        f"  {'R_eff (m)':>12} {'alpha_d':>8} {'v_cs (m/s)':>12} {'estimate':>12}  status"
        "  small strain"
    )
    for i in range(n):
        v = result["v_cs"][i]
        print(
            f"  {result['r_eff'][i]:12.4e} {result['alpha_d'][i]:8.3f} "
            f"{'-' if v is None else f'{v:12.5e}':>12} {result['estimate'][i]:12.5e}  "
            f"{result['status'][i]:<12}  {'yes' if result['valid'][i] else 'NO'}"
        )
    return 0


#: The per-point fields of the `jaxdem vcs` result, the columns of its CSV/NPZ file.
VCS_COLUMNS = (
    "r_eff",
    "alpha_d",
    "adhesion_force",
    "v_cs",
    "v_cs_lower",
    "v_cs_upper",
    "estimate",
    "status",
    "valid",
)


def _write_vcs(path: str, result: dict[str, Any], axes: dict[str, Any], overwrite: bool) -> None:
    """The `jaxdem vcs` result as JSON (the --json object), CSV or NPZ (one row per point), or
    NetCDF (a labelled dataset on the grid of the swept `axes`); an existing file is replaced
    only with `overwrite` (written beside it, then renamed over it)."""
    import json

    import numpy as np

    from ..io import atomic_output

    lower = path.lower().rstrip("/")
    if _extension_is(path, (".nc", ".zarr")):
        from ..io import grid_dataset, write_netcdf, write_zarr

        fields = {}
        for name in VCS_COLUMNS:
            values = result[name]
            if name == "status":  # variable-length strings (a Zarr v3 type, and NetCDF's)
                fields[name] = np.asarray(values, dtype=object)
            elif name == "valid":
                fields[name] = np.asarray(values, dtype=bool)
            elif name not in axes:  # a swept input is a coordinate, not a variable
                fields[name] = np.asarray([np.nan if x is None else x for x in values], float)
        attrs = {
            k: str(v) for k, v in result.items() if k not in VCS_COLUMNS and k not in ("axes",)
        }
        ds = grid_dataset(axes, fields, attrs)
        if lower.endswith(".zarr"):
            write_zarr(ds, path, overwrite=overwrite)
        else:
            with atomic_output(path, overwrite) as tmp:
                write_netcdf(ds, tmp)
        return
    if lower.endswith(".json"):
        with atomic_output(path, overwrite) as tmp, open(tmp, "w", encoding="utf-8") as f:
            json.dump(result, f, indent=2, allow_nan=False)
        return
    columns = {}
    for name in VCS_COLUMNS:
        values = result[name]
        if name in ("status",):
            columns[name] = np.asarray(values)
        elif name == "valid":
            columns[name] = np.asarray(values, dtype=bool)
        else:
            columns[name] = np.asarray([np.nan if x is None else x for x in values], float)
    with atomic_output(path, overwrite) as tmp:
        if lower.endswith(".npz"):
            np.savez(tmp, **columns)
        else:
            _write_vcs_csv(tmp, columns)


def _write_vcs_csv(path: str, columns: dict[str, Any]) -> None:
    with open(path, "w", encoding="utf-8") as f:
        f.write(",".join(VCS_COLUMNS) + "\n")
        for i in range(len(columns["v_cs"])):
            row = []
            for name in VCS_COLUMNS:
                x = columns[name][i]
                if name == "status":
                    row.append(str(x))
                elif name == "valid":
                    row.append("true" if x else "false")
                else:
                    row.append(repr(float(x)))
            f.write(",".join(row) + "\n")
