r"""One normal impact, end to end: parameters → contact model → integrator → outcome.

The particle starts at the edge of the attraction range, $h = a_{F0}$ for Tomas' law, approaching
with $\dot h = v_0 > 0$, and the relative motion $m^{eff}\ddot h = -F(h, \dot h, \text{history})$
is integrated (`jaxdem._system`, by Gear or the diffrax reference) until it is

- **detached**: it leaves the range moving apart; the restitution $e = -\dot h_{out}/v_0$ is
  measured there (force-free); or
- **stuck**: the model's escape energy is negative, so it can never leave (docs/model.md §3);
  $e = 0$.

If neither happens within `max_steps` the outcome is **undecided** (status
`Status.UNDECIDED`), with `restitution` NaN so that it cannot pass for a number: an honest
report of a numerical failure.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import math
import warnings
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .._params import Params, check_params, check_velocity, inputs_in_range
from .._runtime.threads import lane_bucket, run_parts, threads_for
from .._runtime.traces import persistent_jit
from ..contact import ContactModel, resolve_model
from ..integrate import (  # noqa: F401
    STATUS_NAMES,
    GearOptions,
    GearSolution,
    ImpactArgs,
    ImpactSetup,
    ImpactSystem,
    Status,
    gear_solve,
    gear_solve_batch,
    lane_function,
    reference_options,
    reference_solve,
    setup,
)

Array = jax.Array

DETACHED = Status.DETACHED  #: status: left the attraction range moving apart
STUCK = Status.STUCK  #: status: below the escape threshold, can never leave
UNDECIDED = Status.UNDECIDED  #: status: `max_steps` ran out before either happened

SOLVERS = ("gear", "diffrax")
#: `impact(autodiff=...)`: the derivative rule (one, for every mode).
AUTODIFF = ("sensitivities",)

#: Width of Gear's graded zone at each singular end of a contact, as a fraction of t_c.
GRADING_FRACTION = 0.1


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


#: Default Gear steps per Hertz contact time (and per crossing of the attraction range).
DEFAULT_STEPS_PER_CONTACT = 400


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
      turning point, the largest it can still reach (`jaxdem.contact.reachable_overlap`).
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


@dataclasses.dataclass(frozen=True)
class ImpactConfig:
    """The static settings of an impact solve (one compiled function per distinct value).

    The number of steps per contact time is not one of them: it is a traced input of the solve
    (`steps`), as $v_0$ is, so a convergence study compiles once. `max_steps` is 0 for the
    default bound `default_max_steps(steps)`; a trajectory needs it static (its buffers hold
    `max_steps + 1` entries), so `impact` sets it there from the step count."""

    model: ContactModel
    max_steps: int = 0  # 0: default_max_steps(steps), traced
    locate_events: bool = True
    trajectory: bool = False
    solver: str = "gear"  # or "diffrax": the independent reference (jaxdem._reference)

    @property
    def lanes_in_turn(self) -> bool:
        """Whether a batch's lanes run one after another (`lax.map`), not together: a
        trajectory (its buffers, written at a per-lane step index, would be copied whole at
        every step under vmap) and the diffrax reference (vmapped, its adaptive solves run in
        lockstep until the slowest ends, and its derivative batches the phase flow's
        custom_jvp rule, jaxpr by jaxpr). Such batches are not padded: a copy of a lane would
        cost a whole solve."""
        return self.trajectory or self.solver == "diffrax"

    def gear_options(self, steps: Array) -> GearOptions:
        """Gear's options at `steps` steps per contact time (traced: `max_steps`, unless set,
        and the grading width are computed from it inside the program)."""
        max_steps = self.max_steps or default_max_steps(steps)
        # The graded zones at the two singular ends of a contact span a fixed fraction of the
        # contact time (not a fixed number of steps), so the scheme keeps its order as dt -> 0.
        return GearOptions(
            max_steps=max_steps,
            locate_events=self.locate_events,
            record=self.trajectory,
            grading_width=GRADING_FRACTION * steps,
        )


def default_max_steps(steps):
    """The default bound on Gear steps: `60 * steps + 4000` (an int for an int, else int32)."""
    if isinstance(steps, int):
        return 60 * steps + 4000
    return (60 * jnp.asarray(steps) + 4000).astype(jnp.int32)


class LaneInputs(NamedTuple):
    """The start of each impact in the model's internal units, one lane per impact: position,
    velocity, phase and memory at the range edge, the law's coefficients and the base step
    (the contact time over the steps per contact time; a numerical setting, so it carries no
    derivative: the derivatives are those of the scheme at fixed steps)."""

    x: Array
    v: Array
    phase: Array
    memory: Any
    law: Any
    dt_contact: Array


def _lane_start(config: ImpactConfig, params: Params, v0: Array, steps: Array):
    """`LaneInputs` and the SI units of one impact (`setup`)."""
    one = setup(config.model, params, v0, steps)
    dt = jax.lax.stop_gradient(one.args.dt_contact)
    return LaneInputs(one.x, one.v, one.phase, one.memory, one.args.law, dt), one.scales


@dataclasses.dataclass(frozen=True)
class _Integrate:
    """Every lane's impact integrated, as the lane function of `jaxdem._lanes` (hashable: one
    compiled loop per configuration): the screened batched Gear loop (`gear_solve_batch`, a
    work queue for large batches), or lane after lane (`lax.map`) where lanes run in turn
    (`ImpactConfig.lanes_in_turn`), or Gear's classic scheme under `vmap`. Returns the
    `GearSolution` split into its float leaves and the rest (`_split_solution`)."""

    config: ImpactConfig

    def __call__(self, inputs: LaneInputs, steps: Array):
        config = self.config
        system = ImpactSystem(config.model)
        gear = config.gear_options(steps)
        lanes = (inputs.x, inputs.v, inputs.phase, inputs.memory)
        args = ImpactArgs(inputs.law, inputs.dt_contact, jnp.broadcast_to(steps, inputs.x.shape))
        if config.solver == "gear" and config.locate_events and not config.trajectory:
            queue = queue_lanes(inputs.x.shape[0])
            sol = gear_solve_batch(system, *lanes, args, gear, lanes=queue)
        elif config.lanes_in_turn:
            sol = jax.lax.map(lambda lane: self.one(system, gear, *lane), (lanes, args))
        else:
            sol = jax.vmap(lambda lane, a: gear_solve(system, *lane, a, gear))(lanes, args)
        return _split_solution(sol)

    def one(self, system, gear, lane: tuple, args: ImpactArgs):
        """One lane (`lax.map`): Gear with its trajectory, or the diffrax reference."""
        if self.config.solver == "gear":
            return gear_solve(system, *lane, args, gear)
        x, v, phase, memory = lane
        options = reference_options(gear.record, self.config.max_steps + 1)
        return reference_solve(ImpactSetup(system, args, None, phase, x, v, memory), options)


def _split_solution(sol: GearSolution) -> tuple[tuple, tuple]:
    """A `GearSolution` as (float leaves, the rest), for `jaxdem._lanes`."""
    leaves = jax.tree.leaves(sol)
    floats = tuple(x for x in leaves if jnp.issubdtype(x.dtype, jnp.inexact))
    return floats, tuple(x for x in leaves if not jnp.issubdtype(x.dtype, jnp.inexact))


def _join_solution(floats: tuple, others: tuple, memory: Any) -> GearSolution:
    """`_split_solution` undone, the memory's structure and dtypes taken from the start's."""
    mem_leaves, mem_tree = jax.tree.flatten(memory)
    is_float = [jnp.issubdtype(x.dtype, jnp.inexact) for x in mem_leaves]
    f, o = iter(floats), iter(others)
    t, x, v = next(f), next(f), next(f)
    phase = next(o)
    mem = jax.tree.unflatten(mem_tree, [next(f) if fl else next(o) for fl in is_float])
    status, n_steps = next(o), next(o)
    return GearSolution(t, x, v, phase, mem, status, n_steps, *f)


def _integrator(config: ImpactConfig):
    """The composable integration of `config` (`jaxdem._lanes`): batched under every `vmap`,
    differentiated by forward sensitivities of the perturbed inputs."""
    return lane_function(_Integrate(config))


def _solve_lanes(config: ImpactConfig, params: Params, v0: Array, steps: Array) -> dict[str, Array]:
    """Every impact of 1-D lanes (`params` fields and `v0` of one length) at `steps` steps per
    contact time: set up, integrated (`_integrator`), and the `Outcome` fields (float arrays)."""
    ok = inputs_in_range(params, v0)
    # A term NaN in the lanes out of range, whose derivative w.r.t. every input is NaN too
    # (a `where` alone would send them zero cotangents: reverse mode skips the branch not taken)
    # (the inner `where` keeps the NaN factor's transpose, NaN * 0, off the lanes in range).
    taint = jnp.where(ok, 0.0, jnp.nan * jnp.where(ok, 0.0, sum(params) + v0))
    params, v0 = _in_range_or_reference(ok, params, v0)
    start = functools.partial(_lane_start, config)
    inputs, scales = jax.vmap(start, in_axes=(0, 0, None))(params, v0, steps)
    floats, others = _integrator(config)(inputs, steps)
    sol = _join_solution(floats, others, inputs.memory)
    args = ImpactArgs(inputs.law, inputs.dt_contact, steps)
    outcome = functools.partial(_outcome, config)
    out = jax.vmap(outcome, in_axes=(0, ImpactArgs(0, 0, None), 0, 0, 0))(
        params, args, scales, inputs.v, sol
    )
    return _marked_out_of_range(ok, taint, out)


@functools.cache
def _reference_lane() -> dict[str, float]:
    """The impact a lane with an input out of range solves instead (`_in_range_or_reference`):
    the paper's limestone (`jaxdem.limestone`), whose outcome is then discarded."""
    from ..io import limestone

    with jax.ensure_compile_time_eval():
        return {k: float(x) for k, x in limestone()._asdict().items()}


def _in_range_or_reference(ok: Array, params: Params, v0: Array) -> tuple[Params, Array]:
    """Lanes whose inputs are out of range (`ok` False: NaN, negative damping, ... under `jit`)
    replaced by a harmless impact, so that they neither fail nor hold the batch."""
    reference = _reference_lane()
    fields = {
        k: jnp.where(ok, x, jnp.asarray(reference[k], x.dtype)) for k, x in params._asdict().items()
    }
    return Params(**fields), jnp.where(ok, v0, jnp.ones_like(v0))


#: Outcome fields that are not made NaN for an input out of range.
_NOT_POISONED = ("status", "yielded", "n_steps", "invalid")


def _marked_out_of_range(ok: Array, taint: Array, out: dict[str, Array]) -> dict[str, Array]:
    """The lanes with an input out of range: every float field NaN, and its derivative w.r.t.
    every input (`taint`), undecided, `Invalid.INPUT`."""

    def mark(name, x):
        if name in _NOT_POISONED:
            return x
        shape = taint.shape + (1,) * (x.ndim - 1)
        return jnp.where(ok.reshape(shape), x, jnp.nan) + taint.reshape(shape).astype(x.dtype)

    out = {k: mark(k, x) for k, x in out.items()}
    out["status"] = jnp.where(ok, out["status"], float(UNDECIDED)).astype(out["status"].dtype)
    bad = jnp.where(ok, 0, int(Invalid.INPUT)).astype(out["invalid"].dtype)
    out["invalid"] = jnp.where(ok, out["invalid"], bad)
    return out


def _solve(config: ImpactConfig, params: Params, v0: Array, steps: Array) -> dict[str, Array]:
    """One impact of scalar parameters: `_solve_lanes` on one lane (a `vmap` of it, or a
    derivative, reaches the batched loop all the same)."""
    lane = functools.partial(jnp.reshape, shape=(1,))
    out = _solve_lanes(config, Params(*map(lane, params)), lane(v0), steps)
    return {k: o[0] for k, o in out.items()}


#: A batch of more than twice this many impacts runs as a work queue through this many lanes
#: or more (`queue_lanes`; a lane that ends takes the next impact): the queue's cost follows
#: the mean number of steps, not the maximum.
QUEUE_LANES = 512


def queue_lanes(n: int) -> int | None:
    """The lanes of the work queue for a batch of `n` impacts (None: lockstep): `QUEUE_LANES`,
    doubled up to 4 times that while every lane still gets 8 impacts or more. More lanes
    spread the per-kernel cost of XLA:CPU over more impacts (8192 elastic impacts: 73-75 ns
    per lane-step through 512 lanes, 68-70 through 1024); fewer shorten the tail where the
    lanes that have no impact left wait for the last ones (3584 elastic-plastic impacts of
    widely spread step counts: 0.88 s through 512 lanes, 1.04 s through 1024)."""
    if n <= 2 * QUEUE_LANES:
        return None
    lanes = QUEUE_LANES
    while lanes < 4 * QUEUE_LANES and n >= 16 * lanes:
        lanes *= 2
    return lanes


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
    max_overlap = model.extent(sol.phase, sol.x, sol.v, memory, law, stuck) * scales.length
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
    reasons = [
        (max_overlap > model.strain_limit * params.r_eff, Invalid.STRAIN),
        (~model.in_range(law), Invalid.LAW_RANGE),
        ((jnp.abs(residual) > ENERGY_TOLERANCE) & (detached | (stuck & margin)), Invalid.ENERGY),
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


def _energy_residual(params: Params, kinetic_in: Array, out: dict[str, Array]) -> Array:
    """`Outcome.energy_residual`: kinetic energy in, less the final energy and the losses as
    physics admits them (damping work >= 0, none at alpha_d = 0; hysteresis loss >= 0),
    relative to the kinetic energy in."""
    w_d, w_p = out["energy_damping"], out["energy_plastic"]
    admitted = jnp.where(params.alpha_d > 0, jnp.maximum(w_d, 0.0), 0.0) + jnp.maximum(w_p, 0.0)
    return (kinetic_in - out["energy_final"] - admitted) / kinetic_in


@functools.partial(persistent_jit, static_argnums=(0,))
def _impact_lanes(
    config: ImpactConfig, params: Params, v0: Array, steps: Array
) -> dict[str, Array]:
    """The solve over 1-D lanes at `steps` steps per contact time (a 0-d array of `v0`'s
    dtype): the compiled program, one per configuration and lane count, for every step count
    (its traced program kept on disk, `jaxdem._runtime.traces`)."""
    return _solve_lanes(config, params, v0, steps)


@functools.partial(jax.jit, static_argnums=(0, 1))
def _to_parts(parts: int, lanes: int, params: Params, v0: Array) -> tuple:
    """Every input broadcast together and flattened, dealt into `parts` interleaved parts
    (lane `i` to part `i % parts`), each padded to `lanes` with copies of its own last lane
    (which end with it): a `(Params, v0)` pair per part."""
    leaves = list(params) + [v0]
    shape = jnp.broadcast_shapes(*(jnp.shape(x) for x in leaves))
    n = math.prod(shape)
    flat = [jnp.broadcast_to(x, shape).reshape(-1) for x in leaves]
    # Part i holds lanes i, i + parts, ...: len(range(i, n, parts)) of them, then its last.
    count = np.array([len(range(i, n, parts)) for i in range(parts)])
    index = np.arange(parts)[:, None] + parts * np.minimum(np.arange(lanes), count[:, None] - 1)
    dealt = [x[index] for x in flat]
    return tuple((Params(*[x[i] for x in dealt[:-1]]), dealt[-1][i]) for i in range(parts))


def _to_lanes(lanes: int, params: Params, v0: Array) -> tuple[Params, Array]:
    """Every input broadcast together, flattened, and padded to `lanes` with copies of the
    last lane: `_to_parts` in one part."""
    return _to_parts(1, lanes, params, v0)[0]


@functools.partial(jax.jit, static_argnums=(0,))
def _from_parts(shape: tuple, outs: tuple) -> Outcome:
    """The `Outcome` of the lanes `_to_parts` dealt out, back in their order and in the inputs'
    broadcast `shape` (in one compiled call: built op by op, an `Outcome` cost more than a
    small solve)."""
    n = math.prod(shape)
    parts, share = len(outs), -(-n // len(outs))

    def gather(*arrays):
        stacked = jnp.stack([a[:share] for a in arrays], axis=1)  # (share, parts, ...)
        return stacked.reshape((share * parts,) + stacked.shape[2:])[:n].reshape(
            shape + stacked.shape[2:]
        )

    return outcome_from_arrays({k: gather(*(o[k] for o in outs)) for k in outs[0]})


@functools.partial(persistent_jit, static_argnums=(0,), outputs=(Outcome, Trajectory))
def _impact_one(config: ImpactConfig, params: Params, v0: Array, steps: Array) -> Outcome:
    """One impact of 0-d inputs: the one-lane solve and its `Outcome` in one compiled call
    (as three calls, padding, solve and unpacking, a small impact cost more in dispatch than
    in solving), its traced program kept on disk (`jaxdem._runtime.traces`: a new process, e.g. each
    `jaxdem impact`, neither traces nor compiles it again)."""
    lane = functools.partial(jnp.reshape, shape=(1,))
    out = _impact_lanes(config, Params(*map(lane, params)), lane(v0), steps)
    return outcome_from_arrays({k: o[0] for k, o in out.items()})


@jax.jit
def _scalars(params: Params, v0: Array) -> tuple[Params, Array]:
    """The inputs of one impact as 0-d arrays (in one call: op by op, a dispatch each)."""
    return jax.tree.map(lambda x: jnp.reshape(x, ()), (params, v0))


@functools.partial(jax.jit, static_argnums=(0,))
def _reshaped(shape: tuple, one: Outcome) -> Outcome:
    """The `Outcome` of one impact in the inputs' `shape` (one element)."""
    return jax.tree.map(lambda o: jnp.reshape(o, shape + o.shape), one)


def _impact_batched(config: ImpactConfig, params: Params, v0: Array, steps: Array) -> Outcome:
    """The solve over the broadcast of all inputs, run as 1-D lanes padded to their
    `lane_bucket`, so that batches of similar sizes share one compiled program. Not padded:
    batches whose lanes run in turn (`ImpactConfig.lanes_in_turn`: one compiled program per
    batch size), and a call traced inside the caller's
    `jit` or `vmap` (compiled as part of the caller's program, for its shapes: padding would
    share nothing; the sweeps' and v_cs kernels get blocks already padded by `run_blocks`).
    A single impact runs in `_impact_one`."""
    leaves = list(params) + [v0]  # numpy or JAX arrays (`impact` converted them)
    if all(x.ndim == 0 for x in leaves):  # one impact: no broadcast (~15 µs of its ~0.3 ms)
        return _impact_one(config, params, v0, steps)
    shape = np.broadcast_shapes(*(x.shape for x in leaves))
    n = math.prod(shape)
    if n == 1:
        return _reshaped(shape, _impact_one(config, *_scalars(params, v0), steps))
    traced = any(isinstance(x, jax.core.Tracer) for x in leaves)
    # A large concrete batch on the CPU in interleaved parts, one compiled call each, run at
    # once from host threads (`jaxdem._chunks.run_parts`: XLA:CPU runs one call on one core);
    # otherwise one part, one call.
    parts = 1 if traced else threads_for(n)
    share = -(-n // parts)
    lanes = share if config.lanes_in_turn or traced else lane_bucket(share)
    pieces = _to_parts(parts, lanes, params, v0)
    outs = run_parts(lambda piece: _impact_lanes(config, *piece, steps), pieces)
    return _from_parts(shape, tuple(outs))


def _dtype_of(x: Any):
    dtype = getattr(x, "dtype", None)
    return np.asarray(x).dtype if dtype is None else dtype


def _common_dtype(params: Params, v0: Any):
    """The floating dtype of a solve: the inputs' floating dtypes together, at least float32
    (integers count as no wider), float64 only where JAX's x64 mode is on."""
    dtypes = tuple(map(_dtype_of, list(params) + [v0]))
    return _promoted(dtypes, bool(jax.config.jax_enable_x64))


@functools.lru_cache(maxsize=64)
def _promoted(dtypes: tuple, x64: bool):
    """`_common_dtype` of inputs of these dtypes (cached: numpy's promotion costs ~20 µs a call,
    a lone impact's whole call ~0.5 ms); `x64` keys the cache on JAX's mode."""
    floats = [d for d in dtypes if np.issubdtype(d, np.floating)]
    return jax.dtypes.canonicalize_dtype(np.result_type(np.float32, *floats))


def _as_dtype(x: Any, dtype) -> Any:
    """`x` in `dtype`: a JAX array (or a traced value) converted by JAX, anything else on the
    host (a numpy array; the compiled call takes it over with no dispatch of its own).

    A weakly typed JAX array (`jnp.asarray(0.1)`) is converted too: the compiled solve is keyed
    on weak types, so passing it through would compile one program per mix of weak and strong
    inputs."""
    if isinstance(x, jax.Array):
        return x if x.dtype == dtype and not x.aval.weak_type else x.astype(dtype)
    return np.asarray(x, dtype)


def impact(
    params: Params,
    v0: Any,
    model: str | ContactModel = "elastic-plastic",
    *,
    steps_per_contact: int = DEFAULT_STEPS_PER_CONTACT,
    trajectory: bool = False,
    locate_events: bool = True,
    max_steps: int = 0,
    solver: str = "gear",
    autodiff: str = "sensitivities",
    **model_options: Any,
) -> Outcome:
    r"""Simulate one normal impact at velocity `v0` (m/s) and return its `Outcome`.

    **Arguments:**

    - `params`: a `jaxdem.Params` (e.g. `jaxdem.limestone()`), SI units. Its fields and `v0` may
      be arrays: they broadcast together and every element is one impact (Gear's run together as
      one batch, the reference's one after another; the outcome has the broadcast shape). On the
      CPU a large concrete batch (256 impacts or more) runs in interleaved parts at once from
      host threads, one per core (`JAXDEM_THREADS` sets the number; 1: one), with the same
      outcome: XLA:CPU runs a compiled solve on one core.
    - `v0`: approach velocity at the edge of the attraction range, > 0 (m/s).
    - `model`: a registered model name (`jaxdem.model_names()`: `"elastic"`, Hertz without
      yield, and `"elastic-plastic"`, Tomas' model with eqs. 9–13) or a `jaxdem.ContactModel`.
    - `steps_per_contact`: Gear steps per contact time (docs/model.md §4), an integer >= 10.
      It is a traced input of the compiled solve, as `v0` is: another step count reuses the
      compiled program (and may be a traced scalar under the caller's `jit`). Not with
      `trajectory=True` and no `max_steps`: the trajectory's length, `max_steps + 1`, follows
      the count there, so each count compiles its own.
    - `trajectory`: also return the path (t, h, ḣ, F), e.g. for force–displacement loops.
    - `**model_options`: the named model's options, e.g. Tomas' `yield_law`,
      `damping_overlap` (`jaxdem.TomasModel`), JKR's `detachment` (`jaxdem.JKRModel`), DMT's
      `tail`, `cutoff` (`jaxdem.DMTModel`); None takes the model's default, an option the
      model does not have is refused.
    - `locate_events`: land Gear steps on phase boundaries and restart (default) or not.
    - `max_steps`: bound on Gear steps (default `60 * steps_per_contact + 4000`).
    - `solver`: `"gear"` (default) or `"diffrax"`, the independent adaptive reference that
      integrates the same law phase by phase (`jaxdem._reference`).

    - `autodiff`: `"sensitivities"`, the only rule: every JAX transformation works —
      `jax.jvp`, `jax.jacfwd`, `jax.grad`, `jax.jacrev`, `vmap` of any of them,
      `jax.hessian`, `grad` of `grad` — and a derivative costs one solve carrying one forward
      sensitivity per perturbed input (`jaxdem._lanes`): the Gear loop and its event landing
      differentiated along the inputs that carry a tangent (α_d alone: one), however the
      derivative is asked for. The former `"reverse"` and `"forward"` (each did one mode) are
      accepted with a `DeprecationWarning` and mean the same.

    Works under `jax.jit` and `jax.vmap`, nested too: the lanes of every mapped axis run as one
    batch of the screened Gear loop (`jaxdem._lanes`). Concrete inputs are validated (`ValueError` naming
    the parameter).
    """
    check_params(params)
    check_velocity(v0)
    check_steps(steps_per_contact)
    if solver not in SOLVERS:
        raise ValueError(f"solver must be one of {SOLVERS}, got {solver!r}")
    if autodiff in ("reverse", "forward"):  # each did one mode, before one rule did both
        warnings.warn(
            f'autodiff="{autodiff}" is now autodiff="sensitivities" (the default), which '
            "does forward and reverse mode alike",
            DeprecationWarning,
            stacklevel=2,
        )
        autodiff = "sensitivities"
    if autodiff not in AUTODIFF:
        raise ValueError(f"autodiff must be one of {AUTODIFF}, got {autodiff!r}")
    max_steps = int(max_steps)
    if trajectory and not max_steps:
        # The trajectory's buffers hold max_steps + 1 entries: a static length.
        if isinstance(steps_per_contact, jax.core.Tracer):
            raise ValueError(
                "trajectory=True with a traced steps_per_contact needs max_steps (the "
                "trajectory's length must be known when the solve is compiled)"
            )
        max_steps = default_max_steps(int(steps_per_contact))
    config = ImpactConfig(
        model=resolve_model(model, **model_options),
        max_steps=max_steps,
        locate_events=bool(locate_events),
        trajectory=bool(trajectory),
        solver=solver,
    )
    config.model.check_params(params)
    dtype = _common_dtype(params, v0)
    params = Params(*(_as_dtype(x, dtype) for x in params))
    steps = _as_dtype(steps_per_contact, dtype)
    return _impact_batched(config, params, _as_dtype(v0, dtype), steps)


def check_steps(steps_per_contact: Any) -> None:
    """Refuse a step count that is not an integer >= 10 (a Python or numpy integer, or a 0-d
    integer array; a traced scalar, of any dtype, is checked for its shape only)."""
    bad = ValueError(f"steps_per_contact must be an integer >= 10, got {steps_per_contact!r}")
    if isinstance(steps_per_contact, bool):
        raise bad
    if isinstance(steps_per_contact, (int, np.integer)):
        if steps_per_contact < 10:
            raise bad
        return
    if np.ndim(steps_per_contact) != 0:
        raise ValueError(
            "steps_per_contact must be a scalar (one step count for the whole batch), "
            f"got shape {np.shape(steps_per_contact)}"
        )
    if isinstance(steps_per_contact, jax.core.Tracer):
        return
    value = np.asarray(steps_per_contact)
    if not (np.issubdtype(value.dtype, np.integer) and value >= 10):
        raise bad


#: `impact`'s own keywords besides the model and its options.
IMPACT_KEYWORDS = ("trajectory", "locate_events", "max_steps", "solver", "autodiff")


def impact_options(model: str | ContactModel, steps_per_contact: int, **extra: Any) -> tuple:
    """`impact`'s keywords as a sorted tuple, the model resolved to an instance with its
    options (every keyword that is not one of `impact`'s own: e.g. `yield_law`,
    `damping_overlap` for Tomas' law), so that equal settings share one compiled function. The
    step count is in it, for the settings a table records; `traced_steps` splits it off before
    the rest becomes a static `jit` argument."""
    model_options = {k: extra.pop(k) for k in list(extra) if k not in IMPACT_KEYWORDS}
    options = {
        "model": resolve_model(model, **model_options),
        "steps_per_contact": steps_per_contact,
        **extra,
    }
    return tuple(sorted(options.items(), key=lambda item: item[0]))


def traced_steps(options: tuple) -> tuple[np.ndarray, tuple]:
    """An `impact_options` tuple split into its step count, as an array to pass to a compiled
    kernel as a traced argument (one program for every count, as in `impact`), and the other,
    static, settings."""
    rest = dict(options)
    steps = rest.pop("steps_per_contact")
    check_steps(steps)
    return np.asarray(steps), tuple(rest.items())


def options_meta(options: tuple) -> dict[str, Any]:
    """The settings of an `impact_options` tuple as plain values (tables, JSON, fingerprints):
    the model's name and its options in place of the model."""
    meta = dict(options)
    model = meta.pop("model")
    return {"model": model.name, **dict(sorted({**model.options(), **meta}.items()))}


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
