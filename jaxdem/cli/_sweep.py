"""The `jaxdem sweep` subcommand (an edge: imports the core, never the reverse).

`jaxdem sweep --v0-range 1e-3:10:64 --r-eff-range 0.1e-6:1e-6:32 --out table.csv` writes one
row per impact of the outer product of the ranges; with `--angle-range 0:85:18 --friction 0.3`
(or `--angle`), one row per oblique impact over the outer product of the angles, `--v0-range`,
`--friction-range` and `--omega0-range`, one vmapped solve (`_oblique` maps the flags). Bad input: one line on stderr, exit status 2.
"""

from __future__ import annotations

import argparse
import math
from typing import Any

from .._params import PARAM_NAMES
from ._common import (
    UserError,
    add_model_arguments,
    claim_outputs,
    contact_model,
    json_number,
    model_options,
    params_from_args,
    print_json,
    quantity,
    warn_invalid,
    writing,
)
from ._grids import (
    SWEEP_FORMATS,
    _add_common,
    _add_range_arguments,
    _axes,
    _check_chunk,
    _extension_is,
    _remove_checkpoint,
    adhesion_scaling,
    checkpoint_folder,
)
from ._oblique import (
    MAX_OBLIQUE_IMPACTS,
    add_oblique_arguments,
    check_angles,
    is_oblique,
    oblique_notes,
    oblique_setup,
    validity,
)
from ._oblique_pair import (
    SPHERE_FIELDS,
    add_pair_arguments,
    check_pair_flags,
    is_pair,
    solve_pair,
)
from ._restitution import restitution_damping


def _check_size(args: argparse.Namespace, axes: dict[str, Any], outputs: list[str]) -> None:
    """Refuse at once a grid whose results would not fit in memory or on disk, with the
    estimate (`jaxdem.studies._sweep.sweep_size`), before any of it is made."""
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
            "parameters and its outcome. With --angle-range (or --angle) and --friction: oblique "
            "impacts over the angles, --v0-range, --friction-range and --omega0-range, one "
            "vmapped solve, the flags mapped as "
            "`jaxdem impact --help` says, one row per impact with every ObliqueOutcome field "
            "(.csv, .json or .npz)."
        ),
    )
    p.add_argument(
        "--v0", type=quantity("m/s"), default=None, metavar="V", help="one impact velocity (m/s)"
    )
    _add_range_arguments(p, ("v0", *PARAM_NAMES))
    add_model_arguments(p, oblique=True)
    add_oblique_arguments(p, sweep=True)
    add_pair_arguments(p)
    p.add_argument(
        "--solver",
        choices=["diffrax", "gear"],
        default=None,
        help="integrator of an oblique sweep: diffrax (default) or Gear's scheme "
        "(--steps-per-contact)",
    )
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
    if is_oblique(args) or is_pair(args):
        return run_oblique_sweep(args)
    if args.solver is not None:
        raise UserError("--solver is for an oblique sweep; a sweep of normal impacts runs Gear")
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
    model = contact_model(args)  # built once: the sweep takes it as it is
    base = restitution_damping(args, model, base)  # alpha_d from --restitution, if given
    options = model_options(args, model=model)
    args.adhesion_scaling = adhesion_scaling(args, model, base)
    common = dict(
        adhesion_scaling=args.adhesion_scaling,
        chunk_size=args.chunk_size or 4096,
        progress=not args.no_progress,
        model=model,
        steps_per_contact=options["steps_per_contact"],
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
# jaxdem sweep --angle-range ...


def _oblique_axes(args: argparse.Namespace) -> dict[str, Any]:
    """The axes of an oblique sweep, `v0` and `angle` (a range or one value each), sized and
    checked before any is made; every other range flag is refused."""
    import numpy as np

    from .._params import PARAM_NAMES

    for name in PARAM_NAMES:
        if getattr(args, f"{name}_range", None) is not None:
            flag = name.replace("_", "-")
            raise UserError(
                f"--{flag}-range: the oblique sweep takes --v0-range, --angle-range, "
                f"--friction-range and --omega0-range so far (give --{flag} as one value)"
            )
    axes = {}
    for name, default in (("v0", None), ("angle", 0.0), ("friction", None), ("omega0", 0.0)):
        values, one = getattr(args, f"{name}_range"), getattr(args, name)
        if values is not None and one is not None:
            raise UserError(f"give --{name} or --{name}-range, not both")
        if values is None and one is None and default is None:
            raise UserError(f"give --{name} or --{name}-range")
        axes[name] = values if values is not None else np.array([default if one is None else one])
    n = math.prod(len(v) for v in axes.values())
    if n > MAX_OBLIQUE_IMPACTS:
        raise UserError(
            f"an oblique sweep of {n} impacts: at most {MAX_OBLIQUE_IMPACTS} run as one vmapped "
            "solve so far; split it into smaller sweeps"
        )
    axes = {k: np.asarray(v, dtype=float) for k, v in axes.items()}
    check_angles("--angle-range" if args.angle_range is not None else "--angle", axes["angle"])
    if not np.all(axes["v0"] > 0):
        raise UserError(f"--v0 must be > 0 m/s, got {float(axes['v0'].min()):g}")
    mu, w = axes["friction"], axes["omega0"]
    if not np.all(np.isfinite(mu) & (mu >= 0)):
        raise UserError(f"--friction-range must be finite and >= 0, got {float(mu.min()):g}")
    if not np.all(np.isfinite(w)):
        raise UserError("--omega0-range must be finite (rad/s)")
    # (one value of each for the checks of `oblique_setup`; the sweep's own are the axes)
    args.friction, args.omega0 = float(mu[0]), float(w[0])
    return axes


def run_oblique_sweep(args: argparse.Namespace) -> int:
    """`jaxdem sweep` with the oblique flags: the outer product of `v0` and `angle` as one
    vmapped `oblique_impact`, one row per impact (.csv, .json or .npz), outputs checked and
    locked as every sweep's."""
    import contextlib

    for path in args.out:
        if not path.lower().rstrip("/").endswith((".csv", ".json", ".npz")):
            raise UserError(
                f"--out: the oblique sweep writes .csv, .json or .npz so far, got {path!r}"
            )
    if is_pair(args):
        check_pair_flags(args)
    axes = _oblique_axes(args)
    params, kwargs, settings = oblique_setup(args)
    with contextlib.ExitStack() as locks:
        claim_outputs(args.command, [("--out", p) for p in args.out], args.overwrite, locks)
        table, counts, worst, reasons, settings = _oblique_table(
            args, axes, params, kwargs, settings
        )
        for path in args.out:
            with writing("--out", path):
                table.write(path, overwrite=args.overwrite)
    if counts["invalid"]:
        warn_invalid(args.command, counts["invalid"], counts["n_impacts"], worst, reasons)
    return _summarise(args, axes, counts, settings)


def _oblique_table(args, axes, params, kwargs, settings):
    """The sweep's `SweepTable` (inputs, `status`, `valid`, every `ObliqueOutcome` field; for
    two spheres, the relative motion's, and each sphere's velocities after the impact,
    `sphere_I_NAME`), its counts and its settings."""
    import numpy as np

    from .._params import PARAM_NAMES
    from ..io import SweepTable, grid
    from ..studies import DETACHED, STUCK, UNDECIDED, oblique_impact

    cols = grid(**axes)
    n = len(cols["v0"])
    spheres = {}
    if is_pair(args):  # two spheres: the relative motion's outcome, each sphere's velocities
        both, _, pair_settings = solve_pair(
            args, params, kwargs, cols["v0"], cols["angle"], cols["friction"], cols["omega0"]
        )
        radius = pair_settings["sphere_radius"]
        out = both.relative
        spheres = {
            f"sphere_{i}_{name}": np.broadcast_to(np.asarray(getattr(both, f"{name}_{i}")), (n,))
            for i in (1, 2)
            for name in SPHERE_FIELDS
        }
        settings = settings | pair_settings
    else:
        oblique_notes(args.command, params)
        radius = kwargs["radius"]
        kwargs = kwargs | {"omega0": cols["omega0"]}
        out = oblique_impact(cols["v0"], cols["angle"], cols["friction"], **kwargs)
    out = type(out)(*(np.asarray(x) for x in out))
    valid, reasons = validity(out, radius)
    columns = {name: np.full(n, float(getattr(params, name))) for name in PARAM_NAMES}
    columns["target_youngs_modulus"] = np.full(n, kwargs["target_youngs_modulus"])
    columns |= {name: cols[name] for name in ("v0", "angle", "friction", "omega0")}
    decided = np.where(out.stuck, int(STUCK), int(DETACHED))
    columns["status"] = np.where(out.converged, decided, int(UNDECIDED))
    columns["valid"] = valid
    columns |= {name: np.broadcast_to(x, (n,)) for name, x in zip(out._fields, out, strict=True)}
    columns |= spheres
    meta = {k: v for k, v in settings.items() if k not in ("sphere_radius", "sphere_mass")}
    if spheres:  # (R_eff and the mass factor are the pair's R* and m*, from the spheres)
        del columns["r_eff"], columns["mass_factor"]
        meta |= {k: settings[k] for k in ("sphere_radius", "sphere_mass")}
    counts = {
        "n_impacts": n,
        "sliding": int(np.sum(out.sliding)),
        "stuck": int(np.sum(out.stuck & out.converged)),
        "unconverged": int(np.sum(~out.converged)),
        "invalid": int(np.sum(~valid)),
    }
    ratio = out.max_overlap / radius
    worst = float(np.max(np.where(valid, 0.0, np.nan_to_num(ratio)))) if counts["invalid"] else 0.0
    names = tuple(k for k, flag in reasons.items() if np.any(flag))
    return SweepTable(columns, meta), counts, worst, names, settings


def _span(values) -> str:
    """One value, or the range of a swept one."""
    lo, hi = float(min(values)), float(max(values))
    return f"{lo:g}" if lo == hi else f"{lo:g} to {hi:g}"


def _summarise(args, axes, counts, settings) -> int:
    summary = {
        **counts,
        "files": list(args.out),
        "axes": {k: [json_number(x) for x in v] for k, v in axes.items()},
        "friction": args.friction if len(axes["friction"]) == 1 else None,
        **settings,
    }
    if args.json:
        print_json(summary)
    else:
        print(
            f"{counts['n_impacts']} oblique impacts ({settings['normal_law']}, "
            f"{settings['tangential_model']}, mu = {_span(axes['friction'])}): {counts['sliding']} "
            f"sliding; {counts['unconverged']} unconverged; {counts['invalid']} invalid"
        )
        for path in args.out:
            print(f"  table   {path}")
    return 0 if counts["unconverged"] == 0 else 1
