r"""The paper's experiments: its values, the run sizes, every single impact of a report, the
paths continued past sticking, and the Fig. 5 data (an edge module).

Jasevičius, Kačianauskas & Tomas (2009), section "Numerical investigation of normal contact".
`jaxdem.paper._report` writes the figures and the prose from these, `jaxdem.paper._reproduce` runs it all.

**Ringing after sticking.** `jaxdem.impact` stops as soon as an impact is *definitively* stuck
(docs/model.md §3). The paper's Figs. 3 and 4 show the oscillations that follow. `ringing`
integrates the same `ImpactSystem` with the stuck test switched off (`decide_stuck=False`), for
a fixed number of steps, so that the particle rings down to the adhesive equilibrium
$K h_{eq}^{3/2} = |F_{h0}|$; it is used only for figures, never for a classification.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from .._params import Params, hertz_stiffness
from ..contact import make_model
from ..integrate import gear_solve, setup
from ..io import limestone
from ..studies import DEFAULT_STEPS_PER_CONTACT, ImpactConfig, impact

MM_PER_MIN = 1e-3 / 60.0
#: The paper's two impact velocities (m/s): 2 mm/min and 2 m/min.
V_SLOW, V_FAST = 2.0 * MM_PER_MIN, 2.0 / 60.0
#: The paper's effective radius for Figs. 2–4 (m).
R_PAPER = 0.3e-6
#: The paper's damping factors and the restitution coefficients it gives for them.
PAPER_ALPHAS = (0.2, 0.3, 0.4, 0.5)
PAPER_XI = (0.76, 0.65, 0.56, 0.48)
#: Where the two models differ (not a case of the paper): a small particle that yields.
R_SMALL, V_SMALL = 0.1e-6, 0.5

#: Gear steps per contact time of the ringing paths (figures only: 100 resolve them).
RING_STEPS_PER_CONTACT = 100


@dataclasses.dataclass(frozen=True)
class Settings:
    """The sizes of one run: the full reproduction, or the smoke run of CI (`SMOKE`)."""

    smoke: bool
    models: tuple[str, ...]
    fig5_radii: int
    fig5_alphas: tuple[float, ...]
    fig5_rtol: float
    ring_steps: int
    calibrate: bool
    agree_models: tuple[str, ...]
    agree_alphas: tuple[float, ...]
    agree_radii: tuple[float, ...]
    agree_v0: tuple[float, ...]


FULL = Settings(
    smoke=False,
    models=("elastic", "elastic-plastic"),
    fig5_radii=32,
    fig5_alphas=PAPER_ALPHAS,
    fig5_rtol=1e-3,
    ring_steps=12_000,
    calibrate=True,
    agree_models=("elastic", "elastic-plastic"),
    agree_alphas=(0.0, 0.3),
    agree_radii=(0.1e-6, 0.3e-6),
    agree_v0=(V_SLOW, V_FAST, 1.0),
)

#: CI's run: tiny grids, the elastic model for the single impacts (at 0.3 µm it coincides with
#: the elastic-plastic one), no calibration (its compile alone takes ~40 s on two CPU cores).
SMOKE = dataclasses.replace(
    FULL,
    smoke=True,
    models=("elastic",),
    fig5_radii=3,
    fig5_alphas=(0.2, 0.5),
    fig5_rtol=1e-2,
    ring_steps=6000,
    calibrate=False,
    agree_models=("elastic",),
    agree_alphas=(0.3,),
    agree_radii=(0.3e-6,),
    agree_v0=(V_FAST, 1.0),
)


def _np(x: Any) -> np.ndarray:
    return np.asarray(x, dtype=float)


def _velocity(v: float) -> str:
    """A velocity the way the paper writes it."""
    if math.isclose(v, V_SLOW):
        return "2 mm/min"
    if math.isclose(v, V_FAST):
        return "2 m/min"
    return f"{v:g} m/s"


def _fmt(x: float, digits: int = 4) -> str:
    return "–" if not np.isfinite(x) else f"{x:.{digits}g}"


# ----------------------------------------------------------------------------------------------
# Ringing: the impact continued after it is stuck (figures only).


@functools.partial(jax.jit, static_argnums=(0, 1, 2))
def _ringing(model: str, steps_per_contact: int, max_steps: int, params: Params, v0: jax.Array):
    config = ImpactConfig(model=make_model(model), max_steps=max_steps, trajectory=True)
    # The impact without the stuck test (`decide_stuck=False`): it stops only when the
    # particle leaves. One impact per call, not vmapped: under vmap the recorded buffers are
    # rewritten whole at every step (quadratic in max_steps); a scalar while-loop updates them
    # in place.
    one = setup(config.model, params, v0, steps_per_contact, decide_stuck=False)
    options = config.gear_options(steps_per_contact)  # (a static count: the buffers' length)
    sol = gear_solve(one.system, one.x, one.v, one.phase, one.memory, one.args, options)
    scales = one.scales
    return (
        sol.ts * scales.time,
        sol.observed[:, 0] * scales.length,
        sol.vs * scales.velocity,
        sol.observed[:, 1] * scales.force,
        sol.n_steps,
    )


def ringing(
    params: Params,
    v0: Any,
    model: str = "elastic-plastic",
    *,
    max_steps: int = 12_000,
    steps_per_contact: int = DEFAULT_STEPS_PER_CONTACT,
) -> list[dict[str, np.ndarray]]:
    r"""The path (t in s, h in m, ḣ in m/s, F in N) of impacts continued past sticking.

    Same law and integrator as `jaxdem.impact`, but the stuck test is off: a stuck particle
    keeps oscillating about the adhesive equilibrium for `max_steps` Gear steps; a detaching
    one stops when it leaves the range. `params` fields and `v0`: 1-D arrays of one length (or
    scalars). For figures only: the outcome of an impact is `jaxdem.impact`'s.
    """
    leaves = [np.asarray(x, float) for x in (*params, v0)]
    shape = np.broadcast_shapes(*(x.shape for x in leaves))
    flat = [np.broadcast_to(x, shape).reshape(-1) for x in leaves]
    out = []
    for i in range(flat[-1].shape[0]):
        p = Params(*(jnp.asarray(x[i]) for x in flat[:-1]))
        t, h, hdot, force, n = _ringing(
            model, steps_per_contact, int(max_steps), p, jnp.asarray(flat[-1][i])
        )
        k = int(n) + 1
        out.append(dict(t=_np(t[:k]), h=_np(h[:k]), hdot=_np(hdot[:k]), force=_np(force[:k])))
    return out


def adhesive_equilibrium(params: Params) -> np.ndarray:
    r"""$h_{eq}$ (m) where the particles rest when stuck without yield: $K h^{3/2} = |F_{h0}|$."""
    k = _np(hertz_stiffness(params))
    return (np.abs(_np(params.adhesion_force)) / k) ** (2.0 / 3.0)


# ----------------------------------------------------------------------------------------------
# The steps of a run. Each returns (markdown section, numbers).


def _trajectory(outcome, i: int) -> dict[str, np.ndarray]:
    traj = outcome.trajectory
    k = int(traj.n[i]) + 1
    return {f: _np(getattr(traj, f)[i, :k]) for f in ("t", "h", "hdot", "force")}


def _subset(params: Params, v0: np.ndarray, indices: list[int]) -> Params:
    """The parameters of some cases of a 1-D batch."""
    return Params(*(np.broadcast_to(_np(x), v0.shape)[indices] for x in params))


def _phases(tr: dict[str, np.ndarray], h_a: float) -> np.ndarray:
    """0 jump-in, 1 loading, 2 unloading, 3 detachment range (for colouring, Fig. 2 a–c)."""
    turn = np.argmax(tr["hdot"] <= 0) if np.any(tr["hdot"] <= 0) else len(tr["h"])
    idx = np.arange(len(tr["h"]))
    touching = tr["h"] > h_a
    return np.where(idx < turn, np.where(tr["h"] > 0, 1, 0), np.where(touching, 2, 3))


PHASE_LABELS = ("jump-in (eq. 8)", "loading", "unloading (eq. 9)", "detachment (eq. 10)")


def _until_second_turn(tr: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """A path cut at its second turning point (the second maximum of h), or kept whole."""
    turns = np.flatnonzero((tr["hdot"][:-1] > 0) & (tr["hdot"][1:] <= 0))
    end = turns[1] + 1 if len(turns) > 1 else len(tr["h"])
    return {k: v[:end] for k, v in tr.items()}


class Batch:
    """Every single impact of a run, simulated in one vmapped call per model (one compilation
    each): the cases of Figs. 2–4, of the restitution table and of the Gear-against-diffrax
    grid. A case is (group, R_eff in m, v0 in m/s, α_d, F_h0 in N)."""

    def __init__(self, settings: Settings):
        alphas = (0.0, *PAPER_ALPHAS)
        f0 = float(limestone().adhesion_force)
        cases = [("paper", R_PAPER, v, a, f0) for v in (V_SLOW, V_FAST) for a in alphas]
        if "elastic-plastic" in settings.models and "elastic" in settings.models:
            cases += [("small", R_SMALL, V_SMALL, a, f0) for a in PAPER_ALPHAS]
        cases += [("xi", R_PAPER, v, a, 0.0) for v in XI_V0 for a in PAPER_ALPHAS]
        cases += [
            ("agree", r, v, a, f0)
            for a in settings.agree_alphas
            for r in settings.agree_radii
            for v in settings.agree_v0
        ]
        self.cases = cases
        _, r, v0, a, f = (np.array(c) for c in zip(*cases, strict=True))
        self.params = limestone(r_eff=r, alpha_d=a, adhesion_force=f)
        self.v0 = v0
        # Under vmap the recorded path costs O(max_steps) per step: bound it near what the
        # slowest case needs (about 3000 steps); a case that ran out would say "undecided".
        self.outcomes = {
            m: impact(self.params, v0, model=m, trajectory=True, max_steps=BATCH_MAX_STEPS)
            for m in settings.models
        }

    def index(self, group: str, r: float, v0: float, alpha: float) -> int:
        return next(i for i, c in enumerate(self.cases) if c[:4] == (group, r, v0, alpha))

    def group(self, name: str) -> list[int]:
        return [i for i, c in enumerate(self.cases) if c[0] == name]


#: Gear step bound of the single impacts (the default, 28 000, would only slow the recording).
BATCH_MAX_STEPS = 8000

#: Impact velocities (m/s) at which the restitution table is simulated.
XI_V0 = (1e-3, 1.0)


def fig5_data(
    n_radii: int = 64,
    alphas: tuple[float, ...] = PAPER_ALPHAS,
    rtol: float = 1e-3,
    adhesion_scaling: str = "fixed",
    progress: bool = False,
) -> dict[str, np.ndarray]:
    """The data of paper Fig. 5: $v_{cs}$ (m/s) of both models on the ($\alpha_d$, $R^{eff}$)
    grid, `n_radii` radii log-spaced from 0.1 to 1 µm, limestone preset, bisected to `rtol`;
    with each lane's status and the energy estimate. The report, `scripts/examples/fig5.py` and the
    critical-sticking-velocity notebook all draw it (`plot_fig5`)."""
    from concurrent.futures import ThreadPoolExecutor

    from ..studies import critical_sticking_velocity

    radii = np.geomspace(0.1e-6, 1e-6, n_radii)
    a = np.asarray(alphas, dtype=float)
    params = limestone(r_eff=radii[None, :], alpha_d=a[:, None])
    data: dict[str, np.ndarray] = {"r_eff": radii, "alpha_d": a}
    models = ("elastic", "elastic-plastic")

    def solve(model: str):
        return critical_sticking_velocity(
            params, model=model, rtol=rtol, adhesion_scaling=adhesion_scaling, progress=progress
        )

    # The two models side by side (one's tracing overlaps the other's compiled solve), one
    # after the other with progress bars (which would interleave).
    if progress:
        results = [solve(m) for m in models]
    else:
        with ThreadPoolExecutor(len(models)) as pool:
            results = list(pool.map(solve, models))
    for model, res in zip(models, results, strict=True):
        key = model.replace("-", "_")
        data[f"v_cs_{key}"] = _np(res.v_cs)
        data[f"status_{key}"] = np.asarray(res.status)
        data["estimate"] = _np(res.estimate)
    return data
