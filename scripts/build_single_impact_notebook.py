"""Build notebooks/single_impact.ipynb (saved without outputs).

python scripts/build_single_impact_notebook.py
"""

from __future__ import annotations

CELLS = [
    (
        "markdown",
        """# One impact, told step by step

Two limestone spheres of radius 1.2 µm ($R^{eff} = 0.3$ µm, the case of Jasevičius,
Kačianauskas & Tomas 2009) approach each other. At the edge of the van der Waals range,
$h = a_{F0}$, the mobile one moves at $v_0$; the attraction pulls it in (eq. 8), the
contact loads (Hertz, eq. 3, and beyond yield Tomas' elastic-plastic law, eq. 13), unloads
along a Hertz curve anchored at $h_A$ (eq. 9), and the particle either tears itself off through
the detachment range (eq. 10) or stays stuck. Tsuji damping (eq. 7) dissipates energy while
the surfaces touch.

We follow one impact that detaches, one that sticks, the energy balance of both, the
velocity that separates them, and the difference between the elastic and elastic-plastic
models. Parameters: the limestone preset (`jaxdem.limestone()`); $E$, $\\nu$, $\\rho$ and
$|a_{F0}|$ are *assumed* (docs/model.md §7).

Set `JAXDEM_SMOKE=1` for a quick run (coarser grids).""",
    ),
    (
        "code",
        """import os

import jax
import matplotlib.pyplot as plt
import numpy as np

import jaxdem
from jaxdem._plotting import plot_impact

jax.config.update("jax_enable_x64", True)

SMOKE = os.environ.get("JAXDEM_SMOKE") == "1"
MM_PER_MIN = 1e-3 / 60
V_SLOW, V_FAST = 2 * MM_PER_MIN, 2 / 60  # the paper's 2 mm/min and 2 m/min (m/s)
params = jaxdem.limestone(alpha_d=0.2)
print(params)""",
    ),
    (
        "markdown",
        """## Two impacts: 2 m/min and 2 mm/min

Both are simulated in one vectorised call (`v0` is an array). `trajectory=True` keeps the path
$(t, h, \\dot h, F)$ for the plots.""",
    ),
    (
        "code",
        """both = jaxdem.impact(params, np.array([V_FAST, V_SLOW]), trajectory=True)
for i, v0 in enumerate((V_FAST, V_SLOW)):
    print(
        f"v0 = {v0:.3g} m/s: {'stuck' if bool(both.stuck[i]) else 'detached'}, "
        f"e = {float(both.restitution[i]):.4f}, "
        f"h_max = {float(both.max_overlap[i]) * 1e9:.4f} nm, yielded: {bool(both.yielded[i])}"
    )


def one(outcome, i):
    # The i-th impact of a batched outcome, as an Outcome of scalars.
    return jax.tree.map(lambda x: x[i], outcome)""",
    ),
    (
        "markdown",
        """### It detaches (2 m/min)

The force–displacement loop: the jump-in (negative force, $h < 0$), loading up to $h_{max}$,
unloading below the loading curve (damping makes the force smaller on the way out), and the
detachment range where the adhesion pulls back until the particle leaves at $h = a_{F0}$ with
$e = -\\dot h_{out}/v_0$.""",
    ),
    (
        "code",
        """fast = one(both, 0)
fig = plot_impact(fast, title="v0 = 2 m/min, alpha_d = 0.2")
assert bool(fast.detached)""",
    ),
    (
        "markdown",
        """### It sticks (2 mm/min)

The slow particle arrives with little more than the energy the well gave it. After the first
turning point its mechanical energy $\\tfrac12 m\\dot h^2 + U(h)$ is already negative: it can
never climb out again (damping only removes energy), and `jaxdem.impact` stops there with
status *stuck* (docs/model.md §3). It would go on oscillating about the adhesive equilibrium
$K h_{eq}^{3/2} = |F_{h0}|$ (see `jaxdem reproduce`, Fig. 3).""",
    ),
    (
        "code",
        """slow = one(both, 1)
fig = plot_impact(slow, title="v0 = 2 mm/min, alpha_d = 0.2")
assert bool(slow.stuck)""",
    ),
    (
        "markdown",
        """## Where the energy goes

$\\tfrac12 m^{eff} v_0^2$ = final mechanical energy + work of Tsuji damping + the work lost
around the hysteresis loop (plasticity and history-dependent adhesion). The stuck impact ends
where the stuck criterion decides: damping has taken all of $\tfrac12 m^{eff} v_0^2$, so its
final energy is just below zero, the escape threshold. Far below the well speed these are tiny
differences of the well's energy, $\tfrac12 m^{eff} v_c^2$ at contact, which sets the
tolerance of the balance.""",
    ),
    (
        "code",
        """m = float(jaxdem.effective_mass(params))
names = ("final", "damping", "plastic")
fig, ax = plt.subplots(figsize=(6, 3.5), constrained_layout=True)
for i, (label, v0) in enumerate((("2 m/min", V_FAST), ("2 mm/min", V_SLOW))):
    o = one(both, i)
    parts = np.array([float(o.energy_final), float(o.energy_damping), float(o.energy_plastic)])
    kinetic = 0.5 * m * v0**2
    at_contact = 0.5 * m * float(jaxdem.contact_velocity(params, v0)) ** 2
    print(f"{label}: 1/2 m v0^2 = {kinetic:.4e} J, parts {parts} J, sum {parts.sum():.4e} J")
    assert abs(parts.sum() - kinetic) <= 1e-6 * (at_contact + abs(parts).sum())
    ax.bar(np.arange(3) + 0.4 * i, parts * 1e18, width=0.4, label=label)
ax.set_xticks(np.arange(3) + 0.2, names)
ax.axhline(0, color="0.5", lw=0.6)
ax.set_ylabel("energy (aJ)")
ax.set_title("energy balance of the two impacts")
ax.legend()""",
    ),
    (
        "markdown",
        """## Sticking against detaching

Between the two lies the critical sticking velocity $v_{cs}$: below it the particle sticks
($e = 0$), above it detaches, with a restitution that rises towards the adhesion-free value
$e(\\alpha_d)$ of Antypov & Elliott (dashed) as the well matters less and less.""",
    ),
    (
        "code",
        """v0s = np.geomspace(3e-3, 3.0, 12 if SMOKE else 60)
scan = jaxdem.impact(params, v0s)
e = np.asarray(scan.restitution)
stuck = np.asarray(scan.stuck)
first_detached = v0s[np.argmax(~stuck)]
print(f"v_cs between {v0s[np.argmax(~stuck) - 1]:.3g} and {first_detached:.3g} m/s")
fig, ax = plt.subplots(figsize=(6, 3.5), constrained_layout=True)
ax.semilogx(v0s, e, "o-", ms=3)
ax.axhline(float(jaxdem.restitution_from_damping(0.2)), ls="--", color="k", lw=0.8)
ax.axvspan(v0s[0], first_detached, color="C3", alpha=0.1, label="stuck")
ax.set_xlabel("impact velocity $v_0$ (m/s)")
ax.set_ylabel("restitution e")
ax.legend()""",
    ),
    (
        "markdown",
        """## Elastic against elastic-plastic

At 0.3 µm and these speeds the contact never reaches the yield overlap $h_Y$ (eq. 11), so
both models give the same impact. A smaller particle hit harder does yield: the
elastic-plastic contact loads along the flatter plastic line past $h_Y$, unloads along a Hertz
curve anchored at $h_A > 0$ and sticks harder (plastic work and the history-dependent
adhesion $F_A = F_{h0} - \\pi R p_f \\kappa_p h_A$, eq. 9).""",
    ),
    (
        "code",
        """small = jaxdem.limestone(r_eff=0.1e-6, alpha_d=0.2)
v_small = np.array([0.5, 1.0 if SMOKE else 2.0])
fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
for model, style in (("elastic", "--"), ("elastic-plastic", "-")):
    out = jaxdem.impact(small, v_small, model=model, trajectory=True)
    for i, v0 in enumerate(v_small):
        o = one(out, i)
        tr = o.trajectory.trimmed()
        outcome = "stuck" if bool(o.stuck) else f"e = {float(o.restitution):.3f}"
        label = f"{model}: {outcome}, h_A = {float(o.detachment_overlap) * 1e9:.3f} nm"
        axes[i].plot(tr.h * 1e9, tr.force * 1e9, style, label=label)
        print(
            f"{model:16s} v0 = {v0} m/s: yielded {bool(o.yielded)}, "
            f"plastic loss {float(o.energy_plastic):.3e} J"
        )
h_y = float(jaxdem.yield_overlap(small))
for ax, v0 in zip(axes, v_small, strict=True):
    ax.axvline(h_y * 1e9, ls=":", color="k", lw=0.8)
    ax.set_title(f"R_eff = 0.1 um, v0 = {v0} m/s (dotted: h_Y)")
    ax.set_xlabel("overlap h (nm)")
    ax.set_ylabel("normal force F (nN)")
    ax.legend(fontsize=8)""",
    ),
    (
        "markdown",
        """## What to take away

- One impact is a small hybrid dynamical system: phases (jump-in, loading, yielding,
  unloading, detachment) joined at events, integrated by Gear's 5th-order scheme.
- Whether particles stick is an energy question: the well $|F_{h0}||a_{F0}|/2$ against what
  damping and plasticity take. The velocity that separates the two is Fig. 5 of the paper
  (`notebooks/critical_sticking_velocity.ipynb`).
- The absolute numbers rest on the assumed $E$, $\\nu$, $\\rho$, $|a_{F0}|$ (docs/model.md §7).
  `jaxdem reproduce --out DIR` regenerates all of the paper's figures with a report.""",
    ),
]


if __name__ == "__main__":
    from notebook_builder import write_notebook

    print(f"wrote {write_notebook(CELLS, 'single_impact.ipynb').name}")
