"""The `jaxdem vcs` subcommand (an edge: imports the core, never the reverse).

`jaxdem vcs --model elastic --alpha-d 0.3 --r-eff-range 0.1e-6:1e-6:32 --json` prints the
critical sticking velocity of each radius. Bad input: one line on stderr, exit status 2.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from .._params import PARAM_NAMES
from ._common import (
    UserError,
    add_model_arguments,
    claim_outputs,
    contact_model,
    json_number,
    model_options,
    params_dict,
    params_from_args,
    print_json,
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
    model = contact_model(args)  # built once: the search takes it as it is
    options = model_options(args, VCS_STEPS_PER_CONTACT, model=model)
    args.adhesion_scaling = adhesion_scaling(args, model, params)
    res = critical_sticking_velocity(
        params,
        model,
        rtol=args.rtol,
        adhesion_scaling=args.adhesion_scaling,
        n_scan=args.n_scan,
        chunk_size=args.chunk_size,
        progress=not args.no_progress,
        checkpoint=checkpoint,
        steps_per_contact=options["steps_per_contact"],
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
