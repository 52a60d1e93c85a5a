r"""`jaxdem reproduce`: every result of the paper, as figures and a report (an edge module).

Jasevičius, Kačianauskas & Tomas (2009), section "Numerical investigation of normal contact":

- Figs. 2–3: one impact at $R^{eff} = 0.3$ µm — loading, unloading, detachment (2 m/min) and
  sticking with damped oscillations (2 mm/min), $\alpha_d = 0.2$;
- Fig. 4: force–displacement loops at $v_0 = 2$ mm/min and 2 m/min for
  $\alpha_d = 0.2, 0.3, 0.4, 0.5$, and (not in the paper) the two models where they differ;
- Fig. 5: the critical sticking velocity $v_{cs}$ against $R^{eff}$ (0.1–1 µm), both models,
  four $\alpha_d$, log–log;
- the restitution table $\alpha_d \leftrightarrow \xi$ (simulated without adhesion, the exact
  Antypov–Elliott value, and its inverse by `calibrate_damping`);
- the Gear-against-diffrax agreement on a small grid.

`reproduce(out_dir)` writes PNG files and `REPORT.md` (every number in it computed in the run)
and returns the numbers. It imports matplotlib and tqdm lazily; the core never imports this
module. Run it in float64 (`jax.config.update("jax_enable_x64", True)`, as the CLI does).

The experiments live in `jaxdem.paper._experiments` (the paper's values, every single impact of the report,
the paths continued past sticking, the Fig. 5 data), the figures and prose in `jaxdem.paper._report`
and `_report_impacts` (Figs. 2–4); this module runs them in order and writes `REPORT.md`.
"""

from __future__ import annotations

import os
import pathlib
import platform
import time
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp

from ._experiments import FULL, SMOKE, Batch
from ._report import _agreement_section, _fig5_section, _parameters_section, _xi_section
from ._report_impacts import _impacts_section

REPORT_NAME = "REPORT.md"


def _progress_bar(total: int, enabled: bool):
    if not enabled:
        return None
    try:
        from tqdm.auto import tqdm
    except ImportError:  # pragma: no cover - tqdm is a dependency
        return None
    return tqdm(total=total, desc="reproduce", unit="step")


def reproduce(out_dir: str | os.PathLike, smoke: bool = False, progress: bool = True) -> dict:
    """Regenerate the paper's results into `out_dir`: PNG figures and `REPORT.md`.

    `smoke=True` runs tiny grids (CI). `progress` shows a tqdm bar on stderr. Returns the
    numbers behind the report (`"timings"` in s, `"load"` the 1-minute load average at start
    and end, and one entry per section).
    """
    settings = SMOKE if smoke else FULL
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    load0 = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    t_start = time.perf_counter()
    results: dict[str, Any] = {"timings": {}}
    params_text, derived = _parameters_section(settings)
    batch: list[Batch] = []

    def single_impacts() -> tuple[str, Any]:
        batch.append(Batch(settings))
        return "", {"n_cases": len(batch[0].cases)}

    steps: list[tuple[str, Callable[[], tuple[str, Any]]]] = [
        ("single impacts", single_impacts),
        ("Figs. 2-4", lambda: _impacts_section(settings, out, derived, batch[0])),
        ("Fig. 5", lambda: _fig5_section(settings, out)),
        ("xi table", lambda: _xi_section(settings, out, batch[0])),
        ("Gear vs diffrax", lambda: _agreement_section(settings, out, batch[0])),
    ]
    sections = []
    bar = _progress_bar(len(steps), progress)
    for name, run in steps:
        if bar is not None:
            bar.set_postfix_str(name)
        t = time.perf_counter()
        text, nums = run()
        results["timings"][name] = time.perf_counter() - t
        results[name] = nums
        if text:
            sections.append(text)
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    wall = time.perf_counter() - t_start
    load1 = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    results["timings"]["total"] = wall
    results["load"] = (load0, load1)
    from .._version import __version__

    dtype = jnp.zeros(()).dtype
    timing = ", ".join(f"{k} {v:.1f} s" for k, v in results["timings"].items() if k != "total")
    header = [
        "# jaxdem reproduces Jasevičius, Kačianauskas & Tomas (2009)",
        "",
        '"Simulation of sticking of adhesive particles under normal impact". Every number '
        "and figure below was computed by this run"
        + (
            " (**smoke run: tiny grids, no calibration — not the reproduction**)." if smoke else "."
        ),
        "",
        f"- jaxdem {__version__}, jax {jax.__version__}, {dtype}, {jax.default_backend()} "
        f"({os.cpu_count()} CPU cores visible), Python {platform.python_version()}.",
        f"- Wall time {wall:.1f} s ({timing}; compilation included). 1-minute load average "
        f"{load0:.2f} at the start, {load1:.2f} at the end (the machine may be shared).",
        "- Physics decisions: docs/model.md (continuous yield law and damping on the elastic "
        "overlap by default, §2; assumed parameters, §7).",
        "",
    ]
    report = "\n".join([*header, params_text, *sections])
    (out / REPORT_NAME).write_text(report, encoding="utf-8")
    results["report"] = str(out / REPORT_NAME)
    return results
