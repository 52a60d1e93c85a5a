r"""The solve of impacts as 1-D lanes, one impact a lane: the static settings (`ImpactConfig`),
each lane's start (`LaneInputs`), the integration of every lane (`_Integrate`: the batched
Gear loop, its work queue for large batches, or lane after lane), and the lanes whose inputs
are out of range (solved as a harmless reference impact, then marked and made NaN).
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from .._params import Params, inputs_in_range
from ..contact import ContactModel
from ..integrate import (
    GearOptions,
    GearSolution,
    ImpactArgs,
    ImpactSetup,
    ImpactSystem,
    gear_solve,
    gear_solve_batch,
    lane_function,
    reference_options,
    reference_solve,
    setup,
)
from ._outcome import UNDECIDED, Invalid, _outcome

Array = jax.Array

#: Width of Gear's graded zone at each singular end of a contact, as a fraction of t_c.
GRADING_FRACTION = 0.1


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
    solver: str = "gear"  # or "diffrax": the independent reference (jaxdem.integrate._reference)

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
    """Every lane's impact integrated, as the lane function of `jaxdem.integrate._lanes` (hashable: one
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
    """A `GearSolution` as (float leaves, the rest), for `jaxdem.integrate._lanes`."""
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
    """The composable integration of `config` (`jaxdem.integrate._lanes`): batched under every `vmap`,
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
