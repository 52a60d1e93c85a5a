"""Build notebooks/critical_sticking_velocity.ipynb (saved without outputs).

python scripts/build_vcs_notebook.py
"""

from __future__ import annotations

CELLS = [
    (
        "markdown",
        """# The critical sticking velocity (paper Fig. 5)

Jasevičius, Kačianauskas & Tomas (2009), Fig. 5: the critical sticking velocity $v_{cs}$, the
impact velocity that separates sticking (below) from detachment (above), against the effective
radius $R^{eff}$ from 0.1 to 1 µm, log–log, for the elastic model (straight lines) and the
elastic-plastic model (curves) with $\\alpha_d = 0.2, 0.3, 0.4, 0.5$ (limestone preset).

`jaxdem.critical_sticking_velocity` classifies each impact as stuck or detached at a few
log-spaced velocities (a scan that also checks that the classification is monotone), then bisects
in $\\ln v_0$ with all parameter sets in lockstep, to a relative tolerance of $10^{-3}$.

Set `JAXDEM_SMOKE=1` for a quick run (6 radii).""",
    ),
    (
        "code",
        """import os
import time

import jax
import matplotlib.pyplot as plt
import numpy as np

import jaxdem

jax.config.update("jax_enable_x64", True)
try:
    from jaxdem import critical_sticking_velocity
except ImportError:  # not yet exported by the package
    from jaxdem._sweep import critical_sticking_velocity

SMOKE = os.environ.get("JAXDEM_SMOKE") == "1"
N_RADII = 6 if SMOKE else 64
ALPHAS = np.array([0.2, 0.3, 0.4, 0.5])
RADII = np.geomspace(0.1e-6, 1e-6, N_RADII)
params = jaxdem.limestone(r_eff=RADII[None, :], alpha_d=ALPHAS[:, None])""",
    ),
    ("markdown", "## Both models on the (α_d, R_eff) grid"),
    (
        "code",
        """t0 = time.perf_counter()
vcs = {
    model: critical_sticking_velocity(params, model=model, rtol=1e-3)
    for model in ("elastic", "elastic-plastic")
}
print(f"{2 * ALPHAS.size * N_RADII} critical velocities in {time.perf_counter() - t0:.1f} s")
for model, res in vcs.items():
    assert np.all(res.ok), (model, res.status)""",
    ),
    (
        "code",
        """fig, ax = plt.subplots(figsize=(6, 4.5), constrained_layout=True)
for i, a in enumerate(ALPHAS):
    ax.loglog(RADII * 1e6, vcs["elastic"].v_cs[i], "-", color=f"C{i}", label=f"elastic, α_d = {a}")
    ax.loglog(
        RADII * 1e6,
        vcs["elastic-plastic"].v_cs[i],
        "--",
        color=f"C{i}",
        label=f"elastic-plastic, α_d = {a}",
    )
    ax.loglog(RADII * 1e6, vcs["elastic"].estimate[i], ":", color=f"C{i}", lw=0.8)
ax.set_xlabel("effective radius $R^{eff}$ (µm)")
ax.set_ylabel("critical sticking velocity $v_{cs}$ (m/s)")
ax.set_title("Fig. 5 (dotted: energy estimate, docs/model.md §5)")
ax.grid(True, which="both", alpha=0.3)
ax.legend(fontsize=7, ncol=2)
fig.savefig("critical_sticking_velocity.png", dpi=150)""",
    ),
    (
        "markdown",
        """## What the figure shows

- Elastic: $v_{cs} \\propto (R^{eff})^{-3/2}$ with $F_{h0}$ fixed (the well depth
  $W = |F_{h0}||a_{F0}|/2$ is fixed while $m^{eff} \\propto R^3$), a little above the energy
  estimate $\\sqrt{(2W/m)(1-e^2)/e^2}$, which ignores $F_{h0}$ acting during contact.
- Elastic-plastic $\\ge$ elastic, the gap widening as the particles get smaller (they yield).
- More damping, higher $v_{cs}$.""",
    ),
    (
        "code",
        """logr = np.log(RADII)
for i, a in enumerate(ALPHAS):
    ve, vp = vcs["elastic"].v_cs[i], vcs["elastic-plastic"].v_cs[i]
    exponent = np.polyfit(logr, np.log(ve), 1)[0]
    above = ve / vcs["elastic"].estimate[i] - 1
    print(
        f"alpha_d {a}: exponent {exponent:+.3f}, above estimate {100 * above.min():.0f}-"
        f"{100 * above.max():.0f} %, plastic/elastic {vp[0] / ve[0]:.2f} (0.1 um) to "
        f"{vp[-1] / ve[-1]:.2f} (1 um)"
    )""",
    ),
    (
        "markdown",
        """## Adhesion proportional to the radius

The paper holds one $F_{h0}$ for every size. With the van der Waals sphere–sphere force,
$F_{h0} \\propto R^{eff}$ (`adhesion_scaling="proportional"`, $F_{h0} = F_{h0}^{ref}R^{eff}/R_{ref}$,
$R_{ref} = 0.3$ µm), the elastic $v_{cs}$ falls as $(R^{eff})^{-1}$ instead.""",
    ),
    (
        "code",
        """prop = critical_sticking_velocity(
    params, model="elastic", rtol=1e-3, adhesion_scaling="proportional"
)
print([f"{np.polyfit(logr, np.log(v), 1)[0]:+.3f}" for v in prop.v_cs])""",
    ),
]


if __name__ == "__main__":
    from notebook_builder import write_notebook

    print(f"wrote {write_notebook(CELLS, 'critical_sticking_velocity.ipynb').name}")
