r"""What one impact returns, and how it is marked: `Outcome` (with its `Trajectory`), the
statuses, the reasons an outcome is marked invalid (`Invalid`, `ENERGY_TOLERANCE`,
`AMPLIFICATION_LIMIT`) and the energy balance's residual, computed from a solved lane
(`_outcome`) and assembled from the solve's arrays (`outcome_from_arrays`).
"""

from __future__ import annotations

import enum
from typing import TYPE_CHECKING, Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .._params import Params
from ..integrate import (  # noqa: F401 (STATUS_NAMES: re-exported)
    STATUS_NAMES,
    ImpactSystem,
    Status,
    turning_point,
)

if TYPE_CHECKING:
    from ._lane_solve import ImpactConfig

Array = jax.Array

DETACHED = Status.DETACHED  #: status: left the attraction range moving apart
STUCK = Status.STUCK  #: status: below the escape threshold, can never leave
UNDECIDED = Status.UNDECIDED  #: status: `max_steps` ran out before either happened


class Invalid(enum.IntFlag):
    """Why an outcome is marked `valid = False` (`Outcome.invalid`, a bit field; 0: valid)."""

    STRAIN = 1  #: $h_{max}$ beyond the law's small-strain limit times $R^{eff}$
    LAW_RANGE = 2  #: outside the law's own assumptions (`ContactModel.in_range`)
    ENERGY = 4  #: the energy balance does not close (`Outcome.energy_residual`)
    CONDITIONING = 8  #: detached, with the attraction amplifying the energy error too much
    UNDECIDED = 16  #: `max_steps` ran out
    INPUT = 32  #: an input outside its range (traced, where the Python checks could not run)


#: `Invalid.ENERGY`: the largest |`energy_residual`| (relative to the kinetic energy in) of a
#: detached impact; of a stuck one, where it exceeds the margin of the stuck decision too.
ENERGY_TOLERANCE = 1e-3

#: `Invalid.CONDITIONING`: the largest amplification $(v_c/v_0)^2$ of a detached impact
#: (`ContactModel.amplification`), by float width: Gear's energy error over an impact is
#: about 1e-9 (float64) and 1e-5 (float32) of the energy handled, so $e$ keeps 1e-3 below it.
AMPLIFICATION_LIMIT = {64: 1e6, 32: 1e2}


def invalid_reasons(invalid: Any) -> tuple[str, ...]:
    """The names of the reasons set in one outcome's `invalid` field (e.g. `("energy",)`)."""
    flags = Invalid(int(invalid))
    return tuple(f.name.lower() for f in Invalid if f in flags)


class Trajectory(NamedTuple):
    """The path of one impact, one entry per Gear step (SI): time t (s), overlap h (m),
    approach velocity hdot (m/s), total force F (N). Entries past `n` repeat the last state."""

    t: Array
    h: Array
    hdot: Array
    force: Array
    n: Array

    def trimmed(self) -> Trajectory:
        """The valid part as numpy arrays (needs concrete values)."""
        n = int(self.n) + 1
        return Trajectory(*(np.asarray(x)[:n] for x in self[:4]), n=np.asarray(self.n))


class Outcome(NamedTuple):
    r"""What one impact returns (SI units).

    - `status`: `DETACHED` (1), `STUCK` (2) or `UNDECIDED` (-1, `max_steps` ran out).
    - `stuck`: bool, `status == STUCK`.
    - `restitution` $e = -\dot h_{out}/v_0$ if detached, 0 if stuck, NaN if undecided.
    - `max_overlap` $h_{max}$ (m): the largest overlap; for an impact found stuck before its
      turning point, the turning point it goes on to (or the equilibrium a strongly damped
      contact creeps to), integrated on along the loading curve from the stuck state
      (`jaxdem.integrate.turning_point`, within the law's bound `ContactModel.extent`).
    - `detachment_overlap` $h_A$ (m); `yielded` (bool).
    - `contact_time` (s): total time with the surfaces touching ($h > h_A$).
    - `energy_damping` (J): $\int F_{diss}\dot h\,dt$, the work of Tsuji damping.
    - `energy_plastic` (J): the work lost around the hysteresis loop of the conservative force
      (plasticity and the history-dependent adhesion), $\int F_{cons}\dot h\,dt - U_{end}$.
    - `energy_final` (J): $\tfrac12 m\dot h^2 + U(h)$ at the end; the balance is
      $\tfrac12 m v_0^2 = $ `energy_final + energy_damping + energy_plastic`.
    - `escape_energy` (J): the energy with which the particle reaches the range exit,
      $\tfrac12 m^{eff}(e v_0)^2$, if detached; if stuck, the negative bound of the stuck
      criterion (`ContactModel.escape_energy`) at the moment it decided: negative, or zero to
      rounding where the stop landed on the criterion's root.
    - `energy_residual` (-): the energy balance's residual, relative to the kinetic energy in,
      $(\tfrac12 m v_0^2 - E_{final} - W_d^* - W_p^*)/(\tfrac12 m v_0^2)$, with the losses
      as physics admits them: $W_d^* = \max(W_d, 0)$, none without damping; $W_p^* =
      \max(W_p, 0)$. Gear takes its integrals exactly from the path (so the balance with the
      integrals as computed closes by construction and the scheme's energy error sits in
      $W_d$): the residual is that error where it shows, the whole damping work of an
      undamped impact and any negative loss — a lower bound of the scheme's error.
    - `valid` (bool): nothing marks the result untrustworthy, `invalid == 0`. The result is
      returned either way; outside, it is marked.
    - `invalid` (int): why not (`Invalid`, a bit field; `invalid_reasons` names them): the
      impact left the small-strain assumptions of the laws, $h_{max} >$ `SMALL_STRAIN_LIMIT`
      $R^{eff}$ (docs/model.md §3), or the law's own range (`ContactModel.in_range`: for
      Thornton–Ning, yield past first contact); |`energy_residual`| above `ENERGY_TOLERANCE`
      (for a stuck impact, above the margin of its decision too); a detached impact whose
      attraction amplifies the energy error beyond `AMPLIFICATION_LIMIT` (the ill-conditioning
      of very slow adhesive impacts, docs/model.md §4); undecided; an input out of range
      under `jax.jit` (then every float field is NaN, and so is every derivative).
    - `n_steps`: Gear steps taken. `trajectory`: a `Trajectory` if asked for, else None.
    """

    status: Array
    stuck: Array
    restitution: Array
    max_overlap: Array
    detachment_overlap: Array
    yielded: Array
    contact_time: Array
    energy_damping: Array
    energy_plastic: Array
    energy_final: Array
    n_steps: Array
    escape_energy: Array
    valid: Array
    energy_residual: Array
    invalid: Array
    trajectory: Trajectory | None = None

    @property
    def detached(self) -> Array:
        return self.status == DETACHED

    @property
    def undecided(self) -> Array:
        return self.status == UNDECIDED


OUTCOME_FIELDS = (
    "stuck",
    "restitution",
    "max_overlap",
    "detachment_overlap",
    "yielded",
    "contact_time",
    "energy_damping",
    "energy_plastic",
    "escape_energy",
    "energy_residual",
    "valid",
    "invalid",
)


def _outcome(config: ImpactConfig, params: Params, args, scales, v, sol) -> dict[str, Array]:
    """The `Outcome` fields (float arrays, SI) of one solved impact."""
    model = config.model
    law = args.law
    system = ImpactSystem(model)
    memory = sol.memory
    # Leaving the range means moving apart (hdot < 0); an exit landed otherwise would be a
    # numerical failure, reported as undecided rather than as a negative restitution.
    status = jnp.where((sol.status == DETACHED) & ~(sol.v < 0), UNDECIDED, sol.status)
    detached = status == DETACHED
    stuck = status == STUCK
    nan = jnp.full_like(v, jnp.nan)
    e = jnp.where(detached, -sol.v / v, jnp.where(stuck, jnp.zeros_like(v), nan))
    mass = model.mass(law)
    u_end = model.curve_potential(sol.phase, sol.x, memory, law)
    escape = system.escape_energy(sol.phase, sol.x, sol.v, memory, args)
    escape = jnp.where(detached, 0.5 * mass * sol.v**2, escape)
    max_overlap = _max_overlap(model, sol, law, stuck) * scales.length
    out = dict(
        status=status.astype(v.dtype),
        restitution=e,
        max_overlap=max_overlap,
        detachment_overlap=model.detachment_overlap(memory) * scales.length,
        yielded=model.yielded(memory).astype(v.dtype),
        contact_time=sol.integrals[2] * scales.time,
        energy_damping=sol.integrals[0] * scales.energy,
        energy_plastic=(sol.integrals[1] - u_end) * scales.energy,
        energy_final=(0.5 * mass * sol.v**2 + u_end) * scales.energy,
        n_steps=sol.n_steps.astype(v.dtype),
        escape_energy=escape * scales.energy,
    )
    residual = _energy_residual(params, 0.5 * mass * v**2 * scales.energy, out)
    out["energy_residual"] = residual
    kappa = AMPLIFICATION_LIMIT[8 * jnp.dtype(v.dtype).itemsize]
    margin = jnp.abs(residual) * 0.5 * mass * v**2 > -escape  # (escape < 0 when stuck)
    decided = detached | stuck
    # (a decided outcome with a NaN is marked: a comparison with NaN is False)
    reasons = [
        (
            (max_overlap > model.strain_limit * params.r_eff) | (decided & jnp.isnan(max_overlap)),
            Invalid.STRAIN,
        ),
        (~model.in_range(law), Invalid.LAW_RANGE),
        (
            ((jnp.abs(residual) > ENERGY_TOLERANCE) & (detached | (stuck & margin)))
            | (decided & ~jnp.isfinite(residual)),
            Invalid.ENERGY,
        ),
        (detached & (model.amplification(law, v) > kappa), Invalid.CONDITIONING),
        (status == UNDECIDED, Invalid.UNDECIDED),
    ]
    out["invalid"] = sum(jnp.where(bad, int(flag), 0) for bad, flag in reasons).astype(v.dtype)
    if config.trajectory:
        out["t"] = sol.ts * scales.time
        out["h"] = sol.observed[:, 0] * scales.length
        out["hdot"] = sol.vs * scales.velocity
        out["force"] = sol.observed[:, 1] * scales.force
    return out


def _max_overlap(model, sol, law, stuck: Array) -> Array:
    """The largest overlap (internal units): for an impact found stuck while loading, the
    turning point ahead (`turning_point`, within the law's bound `ContactModel.extent`)."""
    memory = sol.memory
    bound = model.extent(sol.phase, sol.x, sol.v, memory, law, stuck)
    loading = stuck & model.loading(sol.phase, memory)
    # (the bound and the overlap are one shift of the state apart: x_end is the bound's state)
    room = jnp.where(loading, bound - model.overlap(sol.x, memory), 0.0)
    v = jnp.where(loading, sol.v, 0.0)
    turn = turning_point(model, sol.phase, sol.x, v, memory, law, sol.x + room)
    return jnp.where(loading, model.overlap(turn, memory), bound)


def _energy_residual(params: Params, kinetic_in: Array, out: dict[str, Array]) -> Array:
    """`Outcome.energy_residual`: kinetic energy in, less the final energy and the losses as
    physics admits them (damping work >= 0, none at alpha_d = 0; hysteresis loss >= 0),
    relative to the kinetic energy in."""
    w_d, w_p = out["energy_damping"], out["energy_plastic"]
    admitted = jnp.where(params.alpha_d > 0, jnp.maximum(w_d, 0.0), 0.0) + jnp.maximum(w_p, 0.0)
    return (kinetic_in - out["energy_final"] - admitted) / kinetic_in


def outcome_from_arrays(out: dict[str, Array]) -> Outcome:
    """Build an `Outcome` from the float arrays of a solve (shared with the diffrax reference)."""
    status = jax.lax.stop_gradient(out["status"]).astype(jnp.int32)
    traj = None
    if "t" in out:
        n = jax.lax.stop_gradient(out["n_steps"]).astype(jnp.int32)
        traj = Trajectory(out["t"], out["h"], out["hdot"], out["force"], n)
    return Outcome(
        status=status,
        stuck=status == STUCK,
        restitution=out["restitution"],
        max_overlap=out["max_overlap"],
        detachment_overlap=out["detachment_overlap"],
        yielded=jax.lax.stop_gradient(out["yielded"]) > 0.5,
        contact_time=out["contact_time"],
        energy_damping=out["energy_damping"],
        energy_plastic=out["energy_plastic"],
        energy_final=out["energy_final"],
        n_steps=jax.lax.stop_gradient(out["n_steps"]).astype(jnp.int32),
        escape_energy=out["escape_energy"],
        valid=jax.lax.stop_gradient(out["invalid"]) == 0,
        energy_residual=out["energy_residual"],
        invalid=jax.lax.stop_gradient(out["invalid"]).astype(jnp.int32),
        trajectory=traj,
    )
