"""The `jaxdem fit` subcommand: fit contact parameters to a measured restitution curve (an edge:
imports the core, never the reverse).

`jaxdem fit DATA.csv --fit alpha_d,adhesion_force [model and material flags] [--json]
[--plot fit.png]`. DATA has a header with the columns `v0` (m/s) and `e`, and optionally
`sigma` (the standard error of e). The fit (`jaxdem.fit_restitution_curve`, Levenberg-Marquardt with
Gauss-Newton errors) reports each parameter with its standard error, their correlations, the
residuals and whether it converged; `--plot` draws the data with error bars, the fitted curve
and its 1-sigma band. A bad file is refused naming the row and column (exit status 2).
"""

from __future__ import annotations

import argparse
import csv
import math
import pathlib


def add_fit(sub) -> None:
    """Register `jaxdem fit`."""
    from ._cli_common import add_model_arguments

    p = sub.add_parser(
        "fit",
        help="fit parameters to a measured restitution curve e(v0) from a CSV file",
        description=(
            "Fit contact parameters to measured restitution coefficients: DATA.csv with the "
            "columns v0 (m/s), e and optionally sigma; every point a detaching impact."
        ),
    )
    p.add_argument("data", metavar="DATA.csv", help="the measured curve: columns v0, e[, sigma]")
    p.add_argument(
        "--fit",
        default="alpha_d",
        metavar="A,B",
        help="parameters to fit, e.g. alpha_d,adhesion_force (default alpha_d)",
    )
    add_model_arguments(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", default=None, metavar="F.png", help="draw the fit here")
    p.set_defaults(run=_run_fit)


def read_curve(path: str) -> tuple[list[float], list[float], list[float] | None]:
    """`(v0, e, sigma)` from a CSV file with a header; `UserError` naming the row and column of
    anything wrong (rows count from 1 after the header)."""
    from ._cli_common import UserError

    file = pathlib.Path(path)
    if not file.is_file():
        raise UserError(f"{path}: no such file")
    with file.open(newline="", encoding="utf-8") as handle:
        reader = csv.DictReader(handle)
        columns = [c.strip() for c in (reader.fieldnames or [])]
        for needed in ("v0", "e"):
            if needed not in columns:
                raise UserError(f"{path}: missing column {needed!r} (columns: {columns})")
        has_sigma = "sigma" in columns
        v0, e, sigma = [], [], []
        for row_number, row in enumerate(reader, start=1):
            row = {k.strip(): v for k, v in row.items() if k is not None}
            values = {}
            for column in ("v0", "e", "sigma") if has_sigma else ("v0", "e"):
                text = (row.get(column) or "").strip()
                try:
                    values[column] = float(text)
                except ValueError:
                    raise UserError(
                        f"{path}: row {row_number}, column {column!r}: {text!r} is not a number"
                    ) from None
                if not math.isfinite(values[column]):
                    raise UserError(f"{path}: row {row_number}, column {column!r}: not finite")
            if values["v0"] <= 0:
                raise UserError(
                    f"{path}: row {row_number}, column 'v0': {values['v0']:g} m/s must be > 0"
                )
            if not 0 < values["e"] < 1:
                raise UserError(
                    f"{path}: row {row_number}, column 'e': {values['e']:g} is outside (0, 1) "
                    "(the restitution of a detaching impact)"
                )
            if has_sigma and values["sigma"] <= 0:
                raise UserError(
                    f"{path}: row {row_number}, column 'sigma': {values['sigma']:g} must be > 0"
                )
            v0.append(values["v0"])
            e.append(values["e"])
            if has_sigma:
                sigma.append(values["sigma"])
    return v0, e, sigma if has_sigma else None


def _run_fit(args: argparse.Namespace) -> int:
    import numpy as np

    from ._calibrate import CALIBRATION_STEPS, FITTABLE, fit_restitution_curve
    from ._cli_common import (
        UserError,
        check_plot,
        contact_model,
        json_number,
        model_options,
        params_from_args,
        print_json,
    )

    names = tuple(n.strip() for n in args.fit.split(",") if n.strip())
    bad = [n for n in names if n not in FITTABLE]
    if bad or not names:
        raise UserError(f"--fit: unknown parameter(s) {bad}; choose from {', '.join(FITTABLE)}")
    v0, e, sigma = read_curve(args.data)
    if len(v0) <= len(names):
        raise UserError(
            f"{args.data}: {len(v0)} points for {len(names)} parameters: a fit needs more "
            "points than parameters"
        )
    check_plot(args.plot)
    params = params_from_args(args)
    model = contact_model(args)
    steps = model_options(args, CALIBRATION_STEPS)["steps_per_contact"]
    order = np.argsort(v0)
    v = np.asarray(v0)[order]
    data = np.asarray(e)[order]
    sig = None if sigma is None else np.asarray(sigma)[order]
    fit = fit_restitution_curve(
        v, data, params, model, fit=names, sigma=sig, steps_per_contact=steps
    )
    residuals = data - fit.restitution
    if args.plot is not None:
        from ._plotting import plot_fit, save_figure

        save_figure(plot_fit(fit, v, data, sig, model, steps), args.plot)
    if args.json:
        print_json(
            {
                "model": model.name,
                "steps_per_contact": steps,
                "parameters": {
                    n: {"value": json_number(x), "std": json_number(s)}
                    for n, x, s in zip(fit.names, fit.values, fit.std, strict=True)
                },
                "correlation": [[json_number(c) for c in row] for row in fit.correlation],
                "v0": [float(x) for x in v],
                "e": [float(x) for x in data],
                "fitted": [json_number(x) for x in fit.restitution],
                "residuals": [json_number(x) for x in residuals],
                "converged": fit.converged,
                "iterations": fit.iterations,
                "loss": json_number(fit.loss),
            }
        )
        return 0 if fit.converged else 1
    print(f"fit of {len(v)} points ({args.data}), model {model.name}")
    for n, x, s in zip(fit.names, fit.values, fit.std, strict=True):
        print(f"  {n:16s} {x: .6g} +- {s:.2g}")
    if len(names) > 1:
        print("  correlation      " + "  ".join(f"{n[:10]:>10s}" for n in fit.names))
        for n, row in zip(fit.names, fit.correlation, strict=True):
            print(f"  {n[:16]:16s} " + "  ".join(f"{c:10.3f}" for c in row))
    rms = float(np.sqrt(np.mean(residuals**2)))
    print(f"  residuals        rms {rms:.3g}, largest {float(np.max(np.abs(residuals))):.3g}")
    print(f"  converged        {'yes' if fit.converged else 'NO'} ({fit.iterations} iterations)")
    if args.plot is not None:
        print(f"  plot             {args.plot}")
    return 0 if fit.converged else 1
