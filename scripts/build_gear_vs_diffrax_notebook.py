"""Build notebooks/gear_vs_diffrax.ipynb (saved without outputs).

python scripts/build_gear_vs_diffrax_notebook.py
"""

from __future__ import annotations

CELLS = [
    (
        "markdown",
        """# Gear against diffrax: the same impact, two integrators

jaxdem integrates one normal impact, $m^{eff}\\ddot h = -F(h, \\dot h, \\text{history})$, as a
hybrid system: the phases of the contact law (attraction range, loading, yielding,
unloading/reloading, apart) meet at *events* where the force is not smooth.

- **Gear** (`solver="gear"`, the default, as in the paper): the 5th-order Gear
  predictor–corrector with a fixed step, `steps_per_contact` steps per Hertz contact time. With
  `locate_events=True` (default) a step that crosses a phase boundary is replaced by a step that
  lands on the crossing, and the Nordsieck vector restarts there; `locate_events=False` is the
  classic scheme, which applies the jump at the end of the crossing step.
- **diffrax** (`solver="diffrax"`, `jaxdem._reference`): the same system (same force law, guards,
  jumps and stuck criterion `ImpactSystem.escape_energy`) integrated phase by phase by an
  adaptive Dormand–Prince 8 solver at tolerance $10^{-13}$, events located by Newton's method on
  its dense interpolant.

Both are `jit`- and `vmap`-able (every solve below is one batched call). Set `JAXDEM_SMOKE=1`
for a quick run (a small grid, the elastic model, two step counts).""",
    ),
    (
        "code",
        """import importlib.util
import os
import pathlib
import tempfile

import jax
import matplotlib.pyplot as plt
import numpy as np

import jaxdem

jax.config.update("jax_enable_x64", True)
SMOKE = os.environ.get("JAXDEM_SMOKE") == "1"

# The comparison itself lives in scripts/gear_vs_diffrax.py (also a command-line script).
root = next(p for p in [pathlib.Path.cwd(), *pathlib.Path.cwd().parents]
            if (p / "scripts" / "gear_vs_diffrax.py").exists())
spec = importlib.util.spec_from_file_location("gear_vs_diffrax",
                                              root / "scripts" / "gear_vs_diffrax.py")
gvd = importlib.util.module_from_spec(spec)
spec.loader.exec_module(gvd)
figures = pathlib.Path(tempfile.gettempdir()) if SMOKE else root / "notebooks"
HIGH = gvd.HIGH_STEPS
print("smoke" if SMOKE else "full", "run; higher Gear step count:", HIGH)""",
    ),
    (
        "markdown",
        """## Agreement on the grid

Both models; $\\alpha_d \\in \\{0, 0.2, 0.5\\}$; $v_0$ from 1 mm/min to 10 m/s; $R^{eff}$ = 0.1,
0.3 and 1 µm; $F_{h0} = -2.64$ nN or 0 (the smoke run uses a corner of it). For each case:
the status (stuck/detached), the restitution $e$, the largest overlap $h_{max}$ and the
detachment overlap $h_A$ of Gear at its default step count (400 per contact time, target
$10^{-4}$ relative) and at the higher one (target $10^{-6}$), against diffrax.

**Conditioning.** For a detached impact $e^2 = 1 - 2W_{lost}/(m^{eff}v_0^2)$: a relative energy
error $\\epsilon$ (relative to $\\tfrac12 m^{eff}v_c^2$ at contact) becomes
$\\delta e/e = \\epsilon\\kappa_e/2$, $\\kappa_e = v_c^2/(e v_0)^2$, up to $10^6$ for slow adhesive
impacts far below the jump-in speed. The *well-conditioned* column is over the cases where the
reference's own accuracy $\\epsilon_{ref}\\kappa_e$ is below the target; the *condition-aware*
column is the largest ratio of the difference to $\\max(\\mathrm{tol}, \\epsilon_{ref}\\kappa_e)$
over all cases (below 1: agreement).""",
    ),
    (
        "code",
        """models = ("elastic",) if SMOKE else ("elastic", "elastic-plastic")
grid = gvd.table(smoke=SMOKE, high=HIGH, models=models)
eps_ref = grid["eps_ref"]
header = (f"{'model':16s} {'steps':>5s} {'same status':>12s} {'e (well-cond.)':>15s} "
          f"{'e / cond.-tol':>14s} {'h_max':>9s} {'h_A':>9s}")
print()
print(header)
print("-" * len(header))
for (model, label), c in grid["results"].items():
    tol = gvd.TOL_DEFAULT if label == "default" else gvd.TOL_HIGH
    steps = jaxdem.DEFAULT_STEPS_PER_CONTACT if label == "default" else HIGH
    well = c["decided"] & c["same_status"] & (c["kappa"] <= tol / eps_ref)
    ratio = np.max(c["e_rel"] / np.maximum(tol, c["e_floor"]))
    print(f"{model:16s} {steps:5d} {int(c['same_status'].sum()):>5d}/{c['decided'].size:<6d} "
          f"{c['e_rel'][well].max():15.1e} {ratio:14.2f} {c['h_rel'].max():9.1e} "
          f"{c['ha_rel'].max():9.1e}")""",
    ),
    (
        "markdown",
        """## Convergence of Gear, with and without event landing

Gear's error in $e$ as the step shrinks: against the exact Antypov–Elliott restitution for the
elastic impact without adhesion ($\\ln e = -\\pi\\alpha_d/\\sqrt{5-\\alpha_d^2}$, any $v_0$), and
against diffrax for the adhesive one ($v_0$ = 1 m/s, $\\alpha_d = 0.2$). With event landing the
error falls at a high order until round-off; the classic scheme, which steps over the phase
boundaries (the $h^{1/4}$ onset of the damping, the turning point, the range edge), loses its
order there. The fitted slopes are over the errors above $10^{-12}$.""",
    ),
    (
        "code",
        """steps = (100, 400) if SMOKE else (25, 50, 100, 200, 400, 800, 1600, 3200)
cases = {
    "elastic, $F_{h0} = 0$, against Antypov–Elliott": gvd.convergence(
        steps=steps, adhesion_force=0.0, exact=True),
    "elastic, $F_{h0} = -2.64$ nN, against diffrax": gvd.convergence(steps=steps),
}
fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
for ax, (title, (n, out)) in zip(axes, cases.items()):
    for locate, (err_e, _) in out.items():
        order = gvd.fitted_order(n, err_e)
        label = ("landing on events" if locate else "classic (no landing)") + f", order {order:.1f}"
        ax.loglog(n, np.maximum(err_e, 1e-17), "o-" if locate else "s--", label=label)
    ax.set_title(title, fontsize=10)
    ax.set_xlabel("Gear steps per contact time")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
axes[0].set_ylabel("|error in e|")
fig.tight_layout()
fig.savefig(figures / "gear_vs_diffrax_convergence.png", dpi=120)
plt.show()""",
    ),
    (
        "markdown",
        """## The derivative $\\partial e/\\partial\\alpha_d$

Forward mode under `jit` of the vmapped solve, both solvers on the same grid. They are computed
independently: Gear's loop is differentiated as it runs (the event landing included), while the
reference integrates the variational equations with the state, phase by phase, and corrects
for the shift of each event time (diffrax's own differentiation of its interpolated event
location is inaccurate, diffrax issue #729). The plot gives their relative difference on every
detached impact against the condition number $\\kappa_e$ of $e$.""",
    ),
    (
        "code",
        """d = gvd.derivatives(smoke=SMOKE, models=models)
fig, ax = plt.subplots(figsize=(5.5, 4))
for model, c in d.items():
    m = c["detached"]
    ax.loglog(c["kappa"][m], np.maximum(c["err"][m], 1e-17), "o", label=model, alpha=0.7)
ax.axhline(1e-6, color="k", lw=0.8, ls=":", label="$10^{-6}$")
ax.set_xlabel(r"condition number $\\kappa_e = v_c^2/(e v_0)^2$")
ax.set_ylabel(r"relative difference in $\\partial e/\\partial\\alpha_d$")
ax.grid(True, which="both", alpha=0.3)
ax.legend(fontsize=8)
fig.tight_layout()
fig.savefig(figures / "gear_vs_diffrax_derivative.png", dpi=120)
plt.show()""",
    ),
    (
        "markdown",
        """## What this shows

- Gear and diffrax agree on stuck/detached on every case of the grid, and on $e$, $h_{max}$ and
  $h_A$ within $10^{-4}$ relative at the default step count and $10^{-6}$ at the higher one
  (`gvd.HIGH_STEPS`), where the comparison is not limited by the conditioning of $e$.
- Landing on the phase boundaries is what keeps Gear's order: without it the error in $e$ falls
  at about first order and stays orders of magnitude above the landed scheme's.
- The derivatives $\\partial e/\\partial\\alpha_d$ of the two solvers agree on every detached
  impact (to about $10^{-8}$ where $e$ is well conditioned); `tests/test_reference.py` also
  checks both against the exact Antypov–Elliott derivative.""",
    ),
]


if __name__ == "__main__":
    from notebook_builder import write_notebook

    print(f"wrote {write_notebook(CELLS, 'gear_vs_diffrax.ipynb').name}")
