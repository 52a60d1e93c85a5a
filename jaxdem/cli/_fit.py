"""The `jaxdem fit` subcommand: fit contact parameters to a measured restitution curve (an edge:
imports the core, never the reverse).

`jaxdem fit DATA.csv --fit alpha_d,adhesion_force [model and material flags] [--json]
[--plot fit.png]`. DATA has a header with the columns `v0` (m/s) and `e`, and optionally
`sigma` (the standard error of e). The fit (`jaxdem.fit_restitution_curve`, Levenberg-Marquardt with
Gauss-Newton errors) reports each parameter with its standard error, their correlations, the
residuals and whether it converged; `--plot` draws the data with error bars, the fitted curve
and its 1-sigma band. A bad file is refused naming the line and column (exit status 2); so is,
before any fitting, a parameter the law does not use, one named twice, and data that cannot
determine it (`fit_names`, `check_determined`).

A file with the columns `angle, e_t` (an oblique curve, e_t(theta) at one speed --v0) is fitted
for the friction coefficient instead: `jaxdem fit DATA.csv --fit friction --v0 SPEED [oblique
flags]` (`_oblique_fit`).
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import io
import math
import pathlib
import sys


def add_fit(sub) -> None:
    """Register `jaxdem fit`."""
    from ._common import add_model_arguments, add_overwrite_argument, quantity
    from ._oblique import add_oblique_arguments

    p = sub.add_parser(
        "fit",
        help="fit parameters to a measured restitution curve e(v0) from a CSV file",
        description=(
            "Fit contact parameters to measured restitution coefficients: DATA.csv with the "
            "columns v0 (m/s), e and optionally sigma; every point a detaching impact. Or the "
            "friction coefficient to a tangential restitution curve: columns angle (deg), e_t "
            "and optionally sigma, at the speed --v0 (an oblique impact, as jaxdem impact "
            "--angle), with --friction the starting mu (default: estimated from the data)."
        ),
    )
    p.add_argument(
        "data", metavar="DATA.csv", help="the measured curve: columns v0, e[, sigma] or angle, e_t"
    )
    p.add_argument(
        "--fit",
        default=None,
        metavar="A,B",
        help="parameters to fit, e.g. alpha_d,adhesion_force (default alpha_d; friction for an "
        "angle,e_t curve, its only parameter)",
    )
    p.add_argument(
        "--v0",
        type=quantity("m/s"),
        default=None,
        metavar="V",
        help="an angle,e_t curve: the speed of the centre (m/s) of every impact",
    )
    add_model_arguments(p, oblique=True)
    add_oblique_arguments(p)
    p.add_argument(
        "--solver",
        choices=["diffrax", "gear"],
        default=None,
        help="an angle,e_t curve: the integrator of its oblique impacts, diffrax (default) or "
        "Gear's scheme (--steps-per-contact); a v0,e curve is fitted by Gear's",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", default=None, metavar="F.png", help="draw the fit here")
    p.add_argument(
        "--no-progress",
        action="store_true",
        help=f"no progress line on stderr (shown for files of {PROGRESS_POINTS} points or more)",
    )
    add_overwrite_argument(p)
    p.set_defaults(run=_run_fit)


def read_curve(path: str) -> tuple[list[float], list[float], list[float] | None]:
    """`(v0, e, sigma)` from a CSV file with a header (UTF-8, with or without the byte-order
    mark of Excel's "CSV UTF-8"); `UserError` naming the line (of the file, the header is line
    1) and the column of anything wrong: a duplicate or empty column name, a row with more or
    fewer values than the header, a value that is not a number or out of range."""
    from ._common import UserError

    file = pathlib.Path(path)
    if not file.is_file():
        raise UserError(f"{path}: {'is a folder' if file.is_dir() else 'no such file'}")
    try:
        text = file.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise UserError(f"{path}: not UTF-8 text (byte {err.start}); save it as UTF-8") from None
    except OSError as err:
        raise UserError(f"{path}: cannot read it: {err.strerror}") from None
    reader = csv.reader(io.StringIO(text, newline=""))
    header = next(reader, None)
    columns = [c.strip() for c in header or []]
    _check_header(path, columns)
    wanted = ("v0", "e", "sigma") if "sigma" in columns else ("v0", "e")
    where = {name: columns.index(name) for name in wanted}
    rows: list[dict[str, float]] = []
    for row in reader:
        line = reader.line_num
        if not row or not any(x.strip() for x in row):
            continue  # a blank line (e.g. the last one)
        if len(row) != len(columns):
            raise UserError(
                f"{path}: line {line}: {len(row)} values for the {len(columns)} columns of the "
                f"header ({', '.join(columns)})"
            )
        rows.append(_curve_row(path, line, len(rows) + 1, {n: row[i] for n, i in where.items()}))
    v0 = [r["v0"] for r in rows]
    e = [r["e"] for r in rows]
    return v0, e, [r["sigma"] for r in rows] if "sigma" in where else None


def _check_header(path: str, columns: list[str]) -> None:
    from ._common import UserError

    if not columns:
        raise UserError(f"{path}: empty file (a header v0,e[,sigma] and one row per impact)")
    for i, name in enumerate(columns):
        if not name:
            raise UserError(f"{path}: line 1: column {i + 1} of the header has no name")
        if name in columns[:i]:
            raise UserError(
                f"{path}: line 1: the column {name!r} appears twice in the header "
                f"({', '.join(columns)}); which one is meant is not clear"
            )
    for needed in ("v0", "e"):
        if needed not in columns:
            raise UserError(
                f"{path}: missing column {needed!r} (columns: {columns}; a restitution curve "
                "has v0,e[,sigma], a tangential one angle,e_t[,sigma])"
            )


def _curve_row(path: str, line: int, number: int, texts: dict[str, str]) -> dict[str, float]:
    """One data row's values, checked: v0 > 0 m/s, e in (0, 1), sigma > 0 (`UserError` naming
    the line, the row (counted from 1 after the header) and the column)."""
    from ._common import UserError

    at = f"{path}: line {line}, row {number}"
    values = {}
    for column, raw in texts.items():
        text = raw.strip()
        try:
            values[column] = float(text)
        except ValueError:
            raise UserError(f"{at}, column {column!r}: {text!r} is not a number") from None
        if not math.isfinite(values[column]):
            raise UserError(f"{at}, column {column!r}: not finite")
    if values["v0"] <= 0:
        raise UserError(f"{at}, column 'v0': {values['v0']:g} m/s must be > 0")
    if not 0 < values["e"] < 1:
        raise UserError(
            f"{at}, column 'e': {values['e']:g} is outside (0, 1) (the restitution of a "
            "detaching impact)"
        )
    if "sigma" in values and values["sigma"] <= 0:
        raise UserError(f"{at}, column 'sigma': {values['sigma']:g} must be > 0")
    return values


def _run_fit(args: argparse.Namespace) -> int:
    import numpy as np

    from ..studies import CALIBRATION_STEPS, fit_restitution_curve
    from ._common import UserError, check_plot, contact_model, model_options, params_from_args
    from ._oblique import is_oblique
    from ._oblique_fit import is_angle_curve, run_oblique_fit

    if is_angle_curve(args.data):
        return run_oblique_fit(args)
    oblique = [f for f in ("v0", "restitution", "solver") if getattr(args, f) is not None]
    if is_oblique(args) or oblique:
        raise UserError(
            "--v0, --angle, --friction, --omega0, --restitution, --tangential-model and "
            f"--solver are taken by a fit of an angle,e_t curve only; {args.data} is a v0,e "
            "curve (fitted by Gear's scheme, --steps-per-contact)"
        )
    params = params_from_args(args)
    model = contact_model(args)
    names = fit_names(args.fit or "alpha_d", model, params)
    v0, e, sigma = read_curve(args.data)
    if len(v0) <= len(names):
        raise UserError(
            f"{args.data}: {len(v0)} points for {len(names)} parameters: a fit needs more "
            "points than parameters"
        )
    check_plot(args.plot, args.overwrite)
    options = model_options(args, CALIBRATION_STEPS, model=model)
    order = np.argsort(v0)
    v = np.asarray(v0)[order]
    data = np.asarray(e)[order]
    sig = None if sigma is None else np.asarray(sigma)[order]
    check_determined(args.data, names, params, v, options, model)
    steps = options["steps_per_contact"]
    with _elapsed(
        f"jaxdem fit: {len(v)} points", len(v) >= PROGRESS_POINTS and not args.no_progress
    ):
        fit = fit_restitution_curve(
            v, data, params, model, fit=names, sigma=sig, steps_per_contact=steps
        )
    _report(args, fit, model, options, v, data, params)
    if args.plot is not None:
        from ..plot import plot_fit
        from ._common import save_plot

        save_plot(plot_fit(fit, v, data, sig, model, steps), args.plot, args.overwrite)
    return 0 if fit.converged else 1


def _report(args: argparse.Namespace, fit, model, options: dict, v, data, params) -> None:
    """Print the fit (a JSON object with `--json`: with the model's options and the `params`
    the fit started from, the parameters it did not fit held at theirs)."""
    import numpy as np

    from ._common import json_number, params_dict, print_json

    residuals = data - fit.restitution
    if args.json:
        print_json(
            {
                **options,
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
                "params": params_dict(params),
            }
        )
        return
    print(f"fit of {len(v)} points ({args.data}), model {model.name}")
    for n, x, s in zip(fit.names, fit.values, fit.std, strict=True):
        print(f"  {n:16s} {x: .6g} +- {s:.2g}")
    if len(fit.names) > 1:
        print("  correlation      " + "  ".join(f"{n[:10]:>10s}" for n in fit.names))
        for n, row in zip(fit.names, fit.correlation, strict=True):
            print(f"  {n[:16]:16s} " + "  ".join(f"{c:10.3f}" for c in row))
    rms = float(np.sqrt(np.mean(residuals**2)))
    print(f"  residuals        rms {rms:.3g}, largest {float(np.max(np.abs(residuals))):.3g}")
    print(f"  converged        {'yes' if fit.converged else 'NO'} ({fit.iterations} iterations)")
    if args.plot is not None:
        print(f"  plot             {args.plot}")


# ----------------------------------------------------------------------------------------------
# Checks before the fit: what it fits, and whether the data can determine it.


def fit_names(text: str, model, params) -> tuple[str, ...]:
    """The parameters of `--fit A,B`, checked before any work (`UserError`): known, each once,
    read by the law (`law_parameters`), with a non-zero starting value (fitted in log form)."""
    from ..studies import FITTABLE
    from ._common import UserError

    names = tuple(n.strip() for n in text.split(",") if n.strip())
    bad = [n for n in names if n not in FITTABLE]
    if bad or not names:
        raise UserError(f"--fit: unknown parameter(s) {bad}; choose from {', '.join(FITTABLE)}")
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise UserError(f"--fit names {', '.join(twice)} twice ({text!r}); give each once")
    from ..studies import law_parameters

    used = law_parameters(model, params)
    unused = [n for n in names if n not in used]
    if unused:
        raise UserError(
            f"--fit {', '.join(unused)}: the {model.name} law does not read "
            f"{'it' if len(unused) == 1 else 'them'}, so its restitution cannot determine "
            f"{'it' if len(unused) == 1 else 'them'}; of the fittable parameters it reads "
            f"{', '.join(used)}"
        )
    zero = [n for n in names if float(getattr(params, n)) == 0]
    if zero:
        flags = ", ".join("--" + n.replace("_", "-") for n in zero)
        raise UserError(
            f"--fit {', '.join(zero)}: the starting value is 0 (fitted in log form, it cannot "
            f"move); give a non-zero one ({flags})"
        )
    return names


#: The most data velocities `check_determined` solves (evenly spread over the sorted data).
CHECK_POINTS = 32
#: The relative change of each fitted parameter `check_determined` tries.
CHECK_STEP = 0.1
#: Files of at least this many points show the fit's progress (elapsed time) on stderr.
PROGRESS_POINTS = 1000


def check_determined(data: str, names, params, v0, options: dict, model) -> None:
    """Refuse (`UserError`) a fit the data cannot determine, before it runs: every impact of
    the data's velocities sticks with the starting values (the restitution, and its
    derivative, is then zero everywhere: no step of the fit can move), or the restitution at
    them does not change when one fitted parameter changes by `CHECK_STEP` (10 %). One batched
    solve of at most `CHECK_POINTS` velocities at the starting values and at each changed
    one (`jaxdem.impact`, the fit's law `model` and steps)."""
    import numpy as np

    from .._params import PARAM_NAMES, Params
    from ..studies import DETACHED, STUCK, impact
    from ._common import UserError

    v = np.asarray(v0, dtype=float)
    v = v[np.unique(np.linspace(0, v.size - 1, min(v.size, CHECK_POINTS)).round().astype(int))]
    columns = {n: np.full((len(names) + 1, 1), float(getattr(params, n))) for n in PARAM_NAMES}
    for i, name in enumerate(names):
        columns[name][i + 1] *= 1 + CHECK_STEP
    out = impact(
        Params(**columns), v[None, :], model, steps_per_contact=options["steps_per_contact"]
    )
    status = np.asarray(out.status)
    e = np.nan_to_num(np.asarray(out.restitution, dtype=float))
    start = status[0]
    if not np.any(start == DETACHED):
        stuck = int(np.sum(start == STUCK))
        raise UserError(
            f"{data}: with the starting values no impact at the data's velocities "
            f"({v.min():g} to {v.max():g} m/s) detaches under the {options['model']} law "
            f"({stuck} of {v.size} stick{', the rest undecided' if stuck < v.size else ''}): "
            "e and its derivatives are 0 "
            f"there, so the data cannot determine {', '.join(names)}; start from values for "
            "which they detach (e.g. a smaller --alpha-d, or a weaker adhesion)"
        )
    for i, name in enumerate(names):
        if np.max(np.abs(e[i + 1] - e[0])) <= 1e-12:
            raise UserError(
                f"{data}: the restitution at the data's velocities does not change with "
                f"{name} under the {options['model']} law (a {CHECK_STEP:.0%} change moves "
                f"no e): these data cannot determine it; fit the others"
            )


@contextlib.contextmanager
def _elapsed(what: str, enabled: bool):
    """A progress line on stderr (tqdm) showing how long the block has run, refreshed each
    second: the fit is one compiled call, whose iterations cannot be counted from outside."""
    if not enabled:
        yield
        return
    import threading

    from tqdm.auto import tqdm

    bar = tqdm(desc=what, bar_format="{desc}: fitting, {elapsed} elapsed", file=sys.stderr)
    stop = threading.Event()

    def tick() -> None:
        while not stop.wait(1.0):
            bar.refresh()

    thread = threading.Thread(target=tick, daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()
        bar.close()
