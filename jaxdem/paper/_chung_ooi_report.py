r"""`jaxdem reproduce --benchmark chung-ooi`: the Chung & Ooi (2011) suite as figures, a table
per test and `REPORT.md` (an edge module).

Y. C. Chung and J. Y. Ooi, "Benchmark tests for verifying discrete element modelling codes at
particle impact level", Granular Matter 13 (2011) 643–656. `chung_ooi_report(out_dir)` runs
its eight tests (`jaxdem.paper._chung_ooi_runs`, `_chung_ooi_oblique`, `_chung_ooi_pair`) and
writes, into `out_dir`:

- `chung_ooi_test{N}.png`: jaxdem's curve beside the Hertz or rigid-body closed form, both
  materials of the test;
- `chung_ooi_results.csv`: every table row (test, material, abscissa, quantity, jaxdem, closed
  form, difference, tolerance, verdict);
- `REPORT.md`: a table per test saying where jaxdem agrees with the closed form, within what
  tolerance, and where and why it differs; the run's wall time.

matplotlib is imported lazily (`jaxdem.plot`); run in float64
(`jax.config.update("jax_enable_x64", True)`, as the command line does).
"""

from __future__ import annotations

import csv
import os
import pathlib
import platform
import sys
import time
from typing import Any

import numpy as np

from ..studies import check_oblique_solver
from ._chung_ooi_oblique import OBLIQUE_TESTS
from ._chung_ooi_pair import TOL_FINITE_MASS, TOL_SAME
from ._chung_ooi_runs import (
    FULL,
    REASONS,
    SMOKE,
    TOL_MOMENTUM,
    TOL_NORMAL,
    TOL_SLIDING,
    BenchmarkRun,
    _hertz_test,
    _restitution_test,
)

REPORT_NAME = "REPORT.md"
CSV_NAME = "chung_ooi_results.csv"
#: The tests jaxdem builds, in order.
BUILT_TESTS = (
    lambda s: _hertz_test(1, s),
    lambda s: _hertz_test(2, s),
    _restitution_test,
    *OBLIQUE_TESTS,
)
#: The closed form each test is compared with.
CLOSED_FORMS = {
    1: "Hertz",
    2: "Hertz",
    3: "set e",
    4: "rigid body",
    5: "rigid body",
    6: "rigid body",
    7: "no slip",
    8: "rigid body; test 6",
}
TOLERANCES = {
    **dict.fromkeys(
        (1, 2, 3),
        f"agrees: relative difference ≤ {TOL_NORMAL:g} (the solve runs at rtol = atol = 1e-10 "
        "a step; the differences measured are far below)",
    ),
    **dict.fromkeys(
        (4, 5, 6),
        f"agrees: relative difference ≤ {TOL_SLIDING:g}, where the rigid-body limit holds "
        "(gross sliding): the tolerance holds the compliance effects, the brief stick at first "
        "contact and the elastic lag of the force behind the cap (docs/model.md §9.6); "
        f"L'/L within {TOL_MOMENTUM:g} in every regime (the angular momentum about the contact "
        "point is conserved: the tangential force acts there)",
    ),
    7: "agrees: exactly (tolerance 0; no tangential force ever acts)",
    8: "against the pair's rigid body (test 6's: j* = j whatever the masses), −V'_c/V_c and "
    "ω'₁/ω₀ differ as test 6's do: (a) below the gross-sliding threshold, (b) above it, by the "
    "tensile tail; beside test 6, run in the same lanes: −V'_c/V_c and t_c/t_c,6 agree within "
    f"{TOL_SAME:g} (the same dimensionless impact, its contact time scaled by Hertz's m*, R*, "
    f"E*), the spin lost 1 − ω'₁/ω₀ within {TOL_FINITE_MASS:g} (smaller by m₁/(m₁ + m₂) = "
    "8.0e-6: the big sphere's finite mass); sphere 1's angular momentum about the contact "
    f"point and the pair's linear momentum within {TOL_MOMENTUM:g}",
}


def figure_name(number: int) -> str:
    return f"chung_ooi_test{number}.png"


def _drawn(lines: list) -> list:
    """The panel's lines, a closed form the same for every material (the rigid body) drawn
    once, in black, as `(line, color_index or None, label)`."""
    materials = list(dict.fromkeys(ln.material for ln in lines if ln.material))
    out = []
    for ln in lines:
        same = [
            o
            for o in lines
            if o.kind == "closed" == ln.kind
            and o.material != ln.material
            and np.array_equal(o.x, ln.x)
            and np.array_equal(o.y, ln.y)
        ]
        if same and any(materials.index(o.material) < materials.index(ln.material) for o in same):
            continue  # drawn with the first material's
        shared = bool(same) or not ln.material
        label = ln.label.split(",")[0] + " (every material)" if shared else ln.label
        out.append((ln, None if shared else materials.index(ln.material), label))
    return out


def _figure(run: BenchmarkRun, out: pathlib.Path) -> str:
    from ..plot import pyplot, save_figure

    plt = pyplot()
    n = len(run.panels)
    fig, axes = plt.subplots(1, n, figsize=(max(4.6 * n, 7.0), 4.1), squeeze=False)
    for ax, panel in zip(axes[0], run.panels, strict=True):
        for ln, c, label in _drawn(panel.lines):
            color = "k" if c is None else f"C{c}"
            if ln.kind == "jaxdem":
                ax.plot(ln.x, ln.y, "o-", color=color, ms=3.0, lw=0.8, label=label, zorder=3)
            elif ln.kind == "beside":  # another jaxdem curve: crosses, on jaxdem's points
                ax.plot(ln.x, ln.y, "x", color=color, ms=5.0, label=label, zorder=4)
            else:  # the closed form: broad and pale, under jaxdem's points
                ax.plot(ln.x, ln.y, "-", color=color, lw=3.0, alpha=0.3, label=label, zorder=2)
        for v in panel.vlines:
            ax.axvline(v, color="0.5", ls=":", lw=1.0)
        ax.set_xscale("log" if panel.logx else "linear")
        ax.set_yscale("log" if panel.logy else "linear")
        ax.set_xlabel(run.xlabel)
        ax.set_ylabel(panel.ylabel)
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7)
    marked = f"\n(dotted: {run.panels[0].vlabel})" if run.panels[0].vlines else ""
    fig.suptitle(f"Chung & Ooi test {run.number}: {run.title}{marked}", fontsize=10)
    fig.tight_layout()
    name = figure_name(run.number)
    save_figure(fig, str(out / name))
    return name


def _number(x: float) -> str:
    return f"{x:.10g}"


def _difference(r) -> str:
    return f"{r.difference:.2e}" if r.relative else f"{r.difference:.2e} (abs.)"


def _section(run: BenchmarkRun, seconds: float) -> str:
    closed = CLOSED_FORMS[run.number]
    lines = [
        f"## Test {run.number}: {run.title}",
        "",
        f"Set-up: {run.setup}. {run.n_impacts} impacts, {seconds:.1f} s.",
        "",
        f"![Chung & Ooi test {run.number}]({figure_name(run.number)})",
        "",
        f"| material | {run.x_name} | quantity | jaxdem | closed form ({closed}) | "
        "difference | verdict |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in run.rows:
        lines.append(
            f"| {r.material} | {r.x:.6g} | {r.quantity} | {_number(r.jaxdem)} | "
            f"{_number(r.closed_form)} | {_difference(r)} | {r.verdict} |"
        )
    lines += ["", f"Tolerance — {TOLERANCES[run.number]}."]
    used = sorted({r.verdict[-2] for r in run.rows if r.verdict.startswith("differs (")})
    lines += [f"\n({k}) {REASONS[k]}" for k in used]
    return "\n".join(lines) + "\n"


def _summary(runs: list[BenchmarkRun], timings: dict[str, float]) -> str:
    lines = [
        "## Summary",
        "",
        "| test | closed form | impacts | rows | agree | differ, explained | unexplained | s |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for run in runs:
        v = [r.verdict for r in run.rows]
        agree = sum(x == "agrees" for x in v)
        explained = sum(x.startswith("differs (") for x in v)
        lines.append(
            f"| {run.number} | {CLOSED_FORMS[run.number]} | {run.n_impacts} | {len(v)} | "
            f"{agree} | {explained} | {len(v) - agree - explained} | "
            f"{timings[f'test {run.number}']:.1f} |"
        )
    return "\n".join(lines) + "\n"


def _header(smoke: bool, wall: float, load: tuple[float, float], solver: str) -> str:
    import jax
    import jax.numpy as jnp

    from .._version import __version__

    dtype = jnp.zeros(()).dtype
    return "\n".join(
        [
            "# jaxdem against the Chung & Ooi (2011) benchmark suite",
            "",
            '"Benchmark tests for verifying discrete element modelling codes at particle impact '
            'level", Granular Matter 13 (2011) 643–656. Every number and figure below was computed '
            "by this run" + (" (**smoke run: few points per test**)." if smoke else "."),
            "",
            f"- jaxdem {__version__}, jax {jax.__version__}, {dtype}"
            + (" (the tolerances assume float64)" if dtype != jnp.float64 else "")
            + f", {jax.default_backend()} ({os.cpu_count()} CPU cores visible), Python "
            f"{platform.python_version()}.",
            f"- Wall time {wall:.1f} s (compilation included). 1-minute load average {load[0]:.2f} "
            f"at the start, {load[1]:.2f} at the end (the machine may be shared).",
            "- The oblique solver (`jaxdem.studies.oblique_impact_components`): Hertz + Tsuji "
            "normal force (not clipped), the default tangential law `mindlin-rescaled` "
            "(k_t = 8G*a, incremental, rescaled by a/a_prev on unloading), no tangential damping, "
            "stick/slip as events (docs/model.md §9); integrated by "
            + (
                "diffrax (the adaptive chain of phase solves, rtol 1e-10)."
                if solver == "diffrax"
                else "Gear's scheme at 400 steps per contact time, with the same events "
                "(docs/model.md §9.11)."
            ),
            "- The set-ups are as the public implementations of the suite read them (Kratos "
            "DEMApplication, Yade, PySPH; docs/model.md §9.6): the paper's own text was not "
            "available to check them against.",
            "- **Published reference curves: none.** The paper's reference curves "
            "are not stored in this repository as data, so each figure shows jaxdem beside the "
            "closed forms only. (PySPH's examples carry curves digitised from the paper's "
            "figures; their accuracy and licence were not checked, and they are not used.)",
            "- **Test 8** (test 6's spinning sphere against a sphere 5 times larger and 1000 "
            "times denser) runs both spheres through `jaxdem.oblique_impact_pair` (docs/model.md "
            "§9.6, §9.7a), test 6's set-up in the same lanes.",
            f"- Every row, with more digits: `{CSV_NAME}`.",
            "",
        ]
    )


def _write_csv(path: pathlib.Path, runs: list[BenchmarkRun]) -> None:
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(
            [
                "test",
                "material",
                "abscissa",
                "x",
                "quantity",
                "jaxdem",
                "closed_form",
                "difference",
                "difference_kind",
                "tolerance",
                "verdict",
            ]
        )
        for run in runs:
            for r in run.rows:
                w.writerow(
                    [
                        run.number,
                        r.material,
                        run.x_name,
                        repr(r.x),
                        r.quantity,
                        repr(r.jaxdem),
                        repr(r.closed_form),
                        repr(r.difference),
                        "relative" if r.relative else "absolute",
                        repr(r.tolerance),
                        r.verdict,
                    ]
                )


def chung_ooi_report(
    out_dir: str | os.PathLike, smoke: bool = False, progress: bool = True, solver: str = "diffrax"
) -> dict[str, Any]:
    """Run the Chung & Ooi suite's tests 1–8 and write their figures, `chung_ooi_results.csv`
    and `REPORT.md` into `out_dir` (created).

    `smoke=True` runs a few points per test (CI, seconds). `progress` writes one line per
    test to stderr. `solver`: the oblique solve's, `"diffrax"` (default) or `"gear"` (Gear's
    scheme at 400 steps per contact time, the same events; `ValueError` for another).
    Returns `"report"` (the path), `"figures"` (names), `"tests"` (number →
    `BenchmarkRun`: its rows and figure lines), `"timings"` (s, per test and `"total"`) and
    `"load"` (the 1-minute load average at start and end)."""
    check_oblique_solver(solver)
    settings = (SMOKE if smoke else FULL)._replace(solver=solver)
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    load0 = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    t_start = time.perf_counter()
    runs, figures, timings = [], [], {}
    for build in BUILT_TESTS:
        t = time.perf_counter()
        run = build(settings)
        figures.append(_figure(run, out))
        seconds = time.perf_counter() - t
        timings[f"test {run.number}"] = seconds
        runs.append(run)
        if progress:
            bad = sum(
                not (r.verdict == "agrees" or r.verdict.startswith("differs (")) for r in run.rows
            )
            sys.stderr.write(
                f"chung-ooi: test {run.number}/8 ({run.title}): {run.n_impacts} impacts, "
                f"{len(run.rows)} rows, {bad} unexplained, {seconds:.1f} s\n"
            )
    wall = time.perf_counter() - t_start
    load1 = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    timings["total"] = wall
    _write_csv(out / CSV_NAME, runs)
    text = "\n".join(
        [
            _header(smoke, wall, (load0, load1), settings.solver),
            _summary(runs, timings),
            *(_section(run, timings[f"test {run.number}"]) for run in runs),
        ]
    )
    (out / REPORT_NAME).write_text(text, encoding="utf-8")
    return {
        "report": str(out / REPORT_NAME),
        "figures": figures,
        "tests": {run.number: run for run in runs},
        "timings": timings,
        "load": (load0, load1),
        "solver": settings.solver,
    }
