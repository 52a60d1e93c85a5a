"""`jaxdem fit DATA.csv` where DATA has the columns `angle, e_t` (an edge module, called by
`_fit`): the friction coefficient fitted to a measured tangential restitution curve.

`jaxdem fit DATA.csv --fit friction[,stiffness_ratio] --v0 SPEED [--friction MU0]
[--tangential-stiffness-ratio S0] [oblique and material flags, as `jaxdem impact --angle`]
[--json]`. DATA has a header with the columns `angle` (degrees from the normal, in (0, 90)) and
`e_t` (V'_t/V_t of the centre), and optionally `sigma` (the standard error of e_t); `--v0` is
the speed of the centre, `--friction` the starting value of mu (default: the rigid-body
gross-sliding estimate from the data, `jaxdem.friction_start`), `--tangential-stiffness-ratio`
the ratio s of k_t = s 8G*a, held (default 1) or, with `--fit friction,stiffness_ratio`, its
starting value. The fit is `jaxdem.fit_friction` (Levenberg-Marquardt, a forward-mode Jacobian
of the oblique solve, Gauss-Newton errors). Refused before any fitting (exit status 2, one
line): other columns, a parameter list other than friction[,stiffness_ratio], fewer points than
parameters + 1, an angle outside (0, 90), a missing --v0, --angle (the angles are the file's),
and what `jaxdem impact --angle` refuses (a plastic normal law, `--restitution` with adhesion).
The normal law is `--model elastic` (Hertz-Tsuji, default), `dmt` or `jkr` (`--surface-energy`,
Thornton's adhesive cap): every impact of the data must rebound.
"""

from __future__ import annotations

import argparse
import csv
import io
import math
import pathlib

from ._common import UserError

#: The columns of an oblique curve (`sigma` optional).
COLUMNS = ("angle", "e_t", "sigma")


def is_angle_curve(path: str) -> bool:
    """Whether the header of `path` names `angle` or `e_t` (an oblique curve); False where the
    file cannot be read (`_fit.read_curve` then says why)."""
    try:
        text = pathlib.Path(path).read_bytes().decode("utf-8-sig")
    except (OSError, UnicodeDecodeError):
        return False
    header = next(csv.reader(io.StringIO(text, newline="")), None) or []
    return any(c.strip() in ("angle", "e_t") for c in header)


def read_angle_curve(path: str) -> tuple[list[float], list[float], list[float] | None]:
    """`(angle, e_t, sigma)` from a CSV file with the header `angle,e_t[,sigma]`; `UserError`
    naming the line and column of anything wrong (an unknown or missing column, a row of the
    wrong length, a value that is not a number or out of range)."""
    text = pathlib.Path(path).read_bytes().decode("utf-8-sig")
    reader = csv.reader(io.StringIO(text, newline=""))
    columns = [c.strip() for c in next(reader, None) or []]
    unknown = [c for c in columns if c not in COLUMNS]
    if unknown:
        raise UserError(
            f"{path}: line 1: unknown column(s) {unknown}; an oblique curve has the columns "
            "angle (deg), e_t and optionally sigma"
        )
    for needed in ("angle", "e_t"):
        if needed not in columns:
            raise UserError(f"{path}: missing column {needed!r} (columns: {columns})")
    if len(set(columns)) != len(columns):
        raise UserError(f"{path}: line 1: a column appears twice ({', '.join(columns)})")
    rows = []
    for row in reader:
        if not row or not any(x.strip() for x in row):
            continue
        line = reader.line_num
        if len(row) != len(columns):
            raise UserError(
                f"{path}: line {line}: {len(row)} values for the {len(columns)} columns of the "
                f"header ({', '.join(columns)})"
            )
        rows.append(
            _row(f"{path}: line {line}, row {len(rows) + 1}", dict(zip(columns, row, strict=True)))
        )
    if not rows:
        raise UserError(f"{path}: no data rows (one row per impact: angle, e_t)")
    sigma = [r["sigma"] for r in rows] if "sigma" in columns else None
    return [r["angle"] for r in rows], [r["e_t"] for r in rows], sigma


def _row(at: str, texts: dict[str, str]) -> dict[str, float]:
    values = {}
    for column, raw in texts.items():
        try:
            values[column] = float(raw.strip())
        except ValueError:
            raise UserError(f"{at}, column {column!r}: {raw.strip()!r} is not a number") from None
        if not math.isfinite(values[column]):
            raise UserError(f"{at}, column {column!r}: not finite")
    if not 0 <= values["angle"] < 90:
        raise UserError(
            f"{at}, column 'angle': {values['angle']:g} deg is outside [0, 90) (from the normal)"
        )
    if values["angle"] == 0:
        raise UserError(
            f"{at}, column 'angle': 0 deg is a normal impact (V_t = 0): e_t is undefined there "
            "and cannot determine friction; drop the row"
        )
    if "sigma" in values and values["sigma"] <= 0:
        raise UserError(f"{at}, column 'sigma': {values['sigma']:g} must be > 0")
    return values


def run_oblique_fit(args: argparse.Namespace) -> int:
    """`jaxdem fit` of an `angle, e_t` curve: checks, `fit_friction`, the report (JSON with
    `--json`); exit status 1 where the fit did not converge."""
    import numpy as np

    from ._oblique import oblique_notes, oblique_setup

    names = tuple(n.strip() for n in (args.fit or "friction").split(",") if n.strip())
    if sorted(names) not in (["friction"], ["friction", "stiffness_ratio"]):
        raise UserError(
            f"--fit {args.fit}: an angle,e_t curve fits friction, or friction and the "
            "tangential stiffness ratio (--fit friction,stiffness_ratio)"
        )
    if args.angle is not None:
        raise UserError("--angle is not taken by an angle,e_t fit: the angles are the file's")
    if args.v0 is None:
        raise UserError("an angle,e_t fit needs --v0 SPEED (the speed of the centre, m/s)")
    start = args.friction
    if start is not None and not (math.isfinite(start) and start > 0):
        raise UserError(f"--friction (the starting mu) must be > 0, got {start:g}")
    args.friction = 0.0 if start is None else start  # (checked by oblique_setup; not solved)
    angle, e_t, sigma = read_angle_curve(args.data)
    if len(angle) <= len(names):
        raise UserError(
            f"{args.data}: {len(angle)} point(s) for {len(names)} parameter(s): a fit needs more"
        )
    params, kwargs, settings = oblique_setup(args)
    order = np.argsort(angle)
    a, e = np.asarray(angle)[order], np.asarray(e_t)[order]
    sig = None if sigma is None else np.asarray(sigma)[order]
    from ..studies import fit_friction

    oblique_notes(args.command, params, args)
    if kwargs.get("model", "elastic") != "elastic":  # an adhesive law may capture
        _check_rebounds(args, a, start, kwargs)
    fit = fit_friction(a, e, speed=args.v0, start=start, sigma=sig, fit=names, **kwargs)
    _report(args, fit, a, e, kwargs, settings, params)
    return 0 if fit.converged else 1


def _check_rebounds(args, angles, start, kwargs: dict) -> None:
    """Refuse data with an impact that the adhesive law captures: it has no rebound, so no e_t
    to fit (one batch solve, before the fit; the capture depends on the normal speed alone,
    docs/model.md §9.10, so not on the friction it is solved at)."""
    import numpy as np

    from ..studies import oblique_impact
    from ._common import UserError

    mu = 0.3 if start is None else start
    out = oblique_impact(args.v0, np.asarray(angles), mu, **kwargs)
    captured = np.asarray(angles)[np.asarray(out.stuck)]
    if captured.size:
        listed = ", ".join(f"{x:g}" for x in captured[:5]) + (", ..." if captured.size > 5 else "")
        raise UserError(
            f"{args.data}: the {kwargs['model']} law captures the impact at {listed} deg (at "
            f"--v0 {args.v0:g} m/s): no rebound, so no e_t to fit; give data of impacts that "
            "rebound"
        )


def _report(args, fit, a, e, kwargs: dict, settings: dict, params) -> None:
    import numpy as np

    from ._common import json_number, print_json
    from ._oblique import reported_params

    residuals = e - fit.tangential_restitution
    if args.json:
        print_json(
            {
                "fit": "oblique",
                "parameters": {
                    n: {"value": json_number(v), "std": json_number(sd)}
                    for n, v, sd in zip(fit.names, fit.values, fit.std, strict=True)
                },
                "v0": args.v0,
                "start": fit.start,
                "angle": [float(x) for x in a],
                "e_t": [float(x) for x in e],
                "fitted": [json_number(x) for x in fit.tangential_restitution],
                "residuals": [json_number(x) for x in residuals],
                "sliding": [bool(s) for s in fit.sliding],
                "residual_norm": json_number(fit.residual_norm),
                "converged": fit.converged,
                "iterations": fit.iterations,
                "loss": json_number(fit.loss),
                **settings,
                "tangential_stiffness_ratio": fit.stiffness_ratio,
                "alpha_d": kwargs["alpha_d"],
                "params": reported_params(params, settings["rigid_target"]),
            }
        )
        return
    print(
        f"fit of {len(a)} points ({args.data}), oblique impact at |V| = {args.v0:g} m/s "
        f"({settings['normal_law']}, {settings['tangential_model']})"
    )
    print(
        f"  {'friction':16s} {fit.friction: .6g} +- {fit.friction_std:.2g} (from {fit.start:.4g})"
    )
    if "stiffness_ratio" in fit.names:
        print(
            f"  {'stiffness_ratio':16s} {fit.stiffness_ratio: .6g} +- {fit.stiffness_ratio_std:.2g}"
        )
    rms = float(np.sqrt(np.mean(residuals**2)))
    print(f"  residuals        rms {rms:.3g}, largest {float(np.max(np.abs(residuals))):.3g}")
    print(f"  sliding          {int(np.sum(fit.sliding))} of {len(a)} impacts (gross sliding)")
    print(f"  converged        {'yes' if fit.converged else 'NO'} ({fit.iterations} iterations)")
