r"""Gear's solve over a batch of independent lanes, screened so that the common step stays cheap.

Every iteration, every running lane takes its graded step, predicts and corrects, and evaluates
its guards at both ends (`_Lanes.cheap`); `needs_landing` flags the few lanes whose step may
hold a crossing, and only those are *landed* (`first_crossing`, `land`: the event locator, the
jump and the restart, the expensive part), gathered into a fixed-size buffer (`_Lanes.step`).
With fewer lanes than inputs a *work queue* (`_work_queue`) hands each ended solve's result
over and gives its lane the next input. The module is the loop underneath `jaxdem.impact`.
"""

from __future__ import annotations

import functools
from typing import Any

import jax
import jax.numpy as jnp
from jax import lax

from ._events import first_crossing, guards_along, land, land_on_stop, needs_landing
from ._scheme import (
    MAX_STEPS_REACHED,
    RUNNING,
    Array,
    GearOptions,
    GearSolution,
    HybridSystem,
    _Carry,
    _initial_carry,
    _integrals,
    _ordinary_end,
    _predict,
    _rescale,
    _StepEnd,
    graded_step,
)


def _one_lane(f):
    """`vmap(f)` for a batch of one: `f` on the lane itself, unbatched (so that a `lax.switch`
    in it runs one branch; under `vmap` it would run every branch and select)."""

    def one(*operands):
        out = f(*jax.tree.map(lambda a: a[0], operands))
        return jax.tree.map(lambda a: jnp.expand_dims(a, 0), out)

    return one


def _by_phase(system, method):
    """`method(phase, *operands)` as a `lax.switch` over the system's phases, each branch the
    method at a constant phase: XLA folds away the other phases' formulas (the models select
    among them with `jnp.select`/`where` on the phase), so an unbatched lane runs one phase's
    arithmetic, not all. Without `n_phases` the method itself."""
    n_phases = getattr(system, "n_phases", None)
    if not n_phases:
        return method

    def switched(phase, *operands):
        branches = [functools.partial(method, p) for p in range(n_phases)]
        return lax.switch(phase, branches, *operands)

    return switched


def _where_lanes(mask: Array, a: Array, b: Array) -> Array:
    """`where(mask, a, b)` with `mask` over the leading (lane) axis of `a` and `b`."""
    return jnp.where(mask.reshape(mask.shape + (1,) * (a.ndim - 1)), a, b)


def _take(tree, idx):
    return jax.tree.map(lambda a: jnp.take(a, idx, axis=0), tree)


class _Lanes:
    """The pieces of one iteration of the batched loop, for `n_lanes` lanes of which at most
    `capacity` are landed per iteration. A lane alone runs unbatched, its cheap step and its
    status a `lax.switch` on its phase (`_by_phase`)."""

    def __init__(
        self,
        system,
        options: GearOptions,
        dtype,
        n_lanes: int,
        capacity: int,
        x_ndim: int = 0,
        gather: bool = False,
    ):
        self.system, self.options = system, options
        self.n_lanes, self.capacity, self.gather = n_lanes, capacity, gather
        # A lane's Nordsieck vector is (6,) + its x's shape (a vector for the oblique system).
        self.c = jnp.asarray(options.corrector, dtype).reshape((6,) + (1,) * x_ndim)
        self.dtype = dtype
        alone = n_lanes == 1
        self.map = _one_lane if alone else jax.vmap
        in_phase = functools.partial(_by_phase, system) if alone else (lambda method: method)
        self.cheap_in = in_phase(self._cheap_in)
        self.status_in = in_phase(lambda *a: system.status(*a).astype(jnp.int32))

    def init(self, x0, v0, phase0, memory0, args):
        return _initial_carry(self.system, self.options, x0, v0, phase0, memory0, args, ())

    def _cheap_in(self, phase, k: _Carry, args):
        """A lane's step up to the screen: step size, predict, evaluate, correct, guards."""
        system = self.system
        k = k._replace(phase=phase)
        x, v = k.r[0], k.r[1] / k.dt
        at_once = getattr(system, "guards_at_once", False)
        if not at_once:
            g = system.guards(k.phase, x, v, k.memory, args)
        dt = graded_step(system, k, args, self.options)
        r = _rescale(k.r, dt / k.dt)
        slope0 = None
        if at_once:  # the guards at the start and their slopes from one tangent
            g, slope0 = guards_along(system, k, r, dt, args, jnp.zeros_like(dt))
        p = _predict(r)
        a_new = system.acceleration(k.phase, p[0], p[1] / dt, k.memory, args)
        r_new = p + self.c * (a_new * dt**2 / 2 - p[2])
        slope1 = None
        if at_once:  # the guards at the end and their slopes, on the corrected polynomial
            g_new, slope1 = guards_along(system, k, r_new, dt, args, jnp.zeros_like(dt))
        else:
            g_new = system.guards(k.phase, r_new[0], r_new[1] / dt, k.memory, args)
        flag = needs_landing(system, k, r, dt, g, g_new, args, slope0, slope1)
        return r, dt, r_new, g, g_new, flag

    def cheap(self, k: _Carry, args):
        return self.cheap_in(k.phase, k, args)

    def landed(self, k: _Carry, r, dt, r_new, g, g_new, args) -> _StepEnd:
        crossing = first_crossing(self.system, k, r, dt, g, g_new, args)
        return land(self.system, k, r, r_new, dt, crossing, args, self.options)

    def ordinary(self, k: _Carry, r_new, dt, args) -> _StepEnd:
        return _ordinary_end(self.system, k, r_new, dt, args)

    def commit(self, k: _Carry, end: _StepEnd, args) -> _Carry:
        """The carry after a step that ended at `end`: its status there, one step more."""
        x_out, v_out = end.r[0], end.r[1] / end.dt
        status = self.status_in(end.phase, x_out, v_out, end.memory, args)
        return _Carry(
            end.t_phase, end.tau, end.r, end.dt, end.dt_base, end.phase, end.memory,
            status, k.n + 1, k.q + end.dq, (),
        )  # fmt: skip

    def running(self, k: _Carry):
        return (k.status == RUNNING) & (k.n < self.options.max_steps)

    def ordinary_step(self, k: _Carry, args) -> tuple[_Carry, Array]:
        """A lane's iteration without landing, as one function (so that XLA fuses the step,
        the screen and the status): the step committed where it crossed nothing, the lane
        left as it was where it is flagged (or not running), the flag, and the step's pieces
        (`cheap`) for the landing. (Stepping a flagged lane again in the landing instead costs
        little forward but doubles the tangent loop's time: `jvp` 1.8x, `grad` of `Params`
        2.4x, bench_transforms.)"""
        active = self.running(k)
        r, dt, r_new, g, g_new, flag = self.cheap(k, args)
        flag = flag & active
        new = self.commit(k, self.ordinary(k, r_new, dt, args), args)
        advance = active & ~flag
        return (
            jax.tree.map(lambda a, b: jnp.where(advance, a, b), new, k),
            flag,
            (r, dt, r_new, g, g_new),
        )

    def landed_step(self, k: _Carry, step, args) -> _Carry:
        """A flagged lane's step (from its state before it), landed and committed."""
        r, dt, r_new, g, g_new = step
        return self.commit(k, self.landed(k, r, dt, r_new, g, g_new, args), args)

    def step(self, k: _Carry, args) -> _Carry:
        """One iteration: every lane's ordinary step, then, only where a lane is flagged
        (`lax.cond`), up to `capacity` flagged lanes gathered, landed and scattered back; the
        rest take the same step again next iteration."""
        k, flag, steps = self.map(self.ordinary_step)(k, args)
        n_lanes = self.n_lanes

        def with_landing(k):
            if self.capacity < n_lanes:
                idx = jnp.nonzero(flag, size=self.capacity, fill_value=n_lanes)[0]
                safe = jnp.minimum(idx, n_lanes - 1)
                sub = self.map(self.landed_step)(
                    _take(k, safe), _take(steps, safe), _take(args, safe)
                )
                return jax.tree.map(lambda all_, part: all_.at[idx].set(part, mode="drop"), k, sub)
            # Room for every lane (one lane alone): land the flagged ones in place, no gather.
            sub = self.map(self.landed_step)(k, steps, args)
            return jax.tree.map(lambda all_, part: _where_lanes(flag, part, all_), k, sub)

        return lax.cond(self.land_now(k, flag), with_landing, lambda k: k, k)

    def land_now(self, k: _Carry, flag: Array) -> Array:
        """Whether this iteration lands: where any lane is flagged, or (`gather`) once the
        flagged lanes fill the buffer in proportion to the running ones (at least one), so that
        a costly landing runs full; a flagged lane waits with its state (results unchanged)."""
        if not self.gather:
            return jnp.any(flag)
        running = jnp.sum(self.running(k))
        quota = jnp.maximum(1, (running * self.capacity) // self.n_lanes)
        return jnp.sum(flag) >= quota

    def end_of(self, k: _Carry, args) -> GearSolution:
        """A lane's solution: its status, its state where the stop guard crossed (if it did
        inside the last step), its integrals."""
        system = self.system
        status = jnp.where(k.status == RUNNING, MAX_STEPS_REACHED, k.status)
        x_end, v_end = k.r[0], k.r[1] / k.dt
        tau_end = k.tau
        stop_guard = getattr(system, "stop_guard", None)
        if stop_guard is not None:
            inside = (status != MAX_STEPS_REACHED) & (k.tau > 0)
            x_end, v_end, back, dq = land_on_stop(system, stop_guard, k, args, inside)
            tau_end, k = tau_end - back, k._replace(q=k.q - dq)
        t_end = k.t_phase + tau_end
        q = _integrals(system, k, tau_end, x_end, v_end, args)
        empty = jnp.zeros((0,), self.dtype)
        return GearSolution(
            t_end, x_end, v_end, k.phase, k.memory, status, k.n, q, empty, empty, empty, empty
        )


def gear_solve_batch(
    system: HybridSystem,
    x0: Array,
    v0: Array,
    phase0: Array,
    memory0: Any,
    args: Any,
    options: GearOptions = GearOptions(),
    landing_lanes: int | None = None,
    lanes: int | None = None,
    gather_landings: bool = False,
) -> GearSolution:
    r"""`gear_solve` over a batch of independent lanes (every input has a leading lane axis),
    written over the batch so that the common step stays cheap.

    Every iteration, every running lane takes its graded step, predicts and corrects, and
    evaluates its guards at both ends; `needs_landing` flags the few lanes whose step may hold
    a crossing. Only those are *landed* (`first_crossing`, `land`: the event locator, the jump
    and the restart, the expensive part): up to `landing_lanes` of them per iteration
    (default an eighth of the lanes) are gathered into a fixed-size buffer, landed, and
    scattered back; a flagged lane that finds the buffer full keeps its state and takes the same
    step again next iteration, so results do not depend on the buffer's size. When no lane is
    flagged the landing is skipped altogether (`lax.cond`), which makes one lane alone cheap
    too. A lane alone runs unbatched, its cheap step and its status a `lax.switch` on its
    phase (for a system with `n_phases`): it evaluates its own phase's force and stuck
    criterion only, where under `vmap` every phase's would be evaluated and selected.
    `locate_events=False` and recording are not supported here (use `gear_solve` under `vmap`
    or `lax.map`). Returns a `GearSolution` with a lane axis.

    **Gathered landings.** With `gather_landings`, an iteration lands only once the flagged
    lanes fill the buffer in proportion to the running lanes (`_Lanes.land_now`); until then
    they wait with their state. For a system whose landing costs many ordinary steps (the
    oblique impact's six guards) the landing then runs full every few iterations instead of
    nearly empty every iteration; each lane's steps, and so its result, are the same.

    **Work queue.** With `lanes` smaller than the number of inputs, only `lanes` solves run at a
    time: a lane whose solve ends hands its result over and takes the next input, so the cost
    follows the mean number of steps, not the maximum.
    """
    if not options.locate_events or options.record:
        raise ValueError("gear_solve_batch needs locate_events=True and record=False")
    n_items = jnp.shape(x0)[0]
    n_lanes = n_items if lanes is None else min(int(lanes), n_items)
    queue = n_lanes < n_items
    share = 32 if queue else 8  # a queue's lanes all run: a smaller share needs landing at once
    capacity = max(1, -(-n_lanes // share)) if landing_lanes is None else int(landing_lanes)
    capacity = min(capacity, n_lanes)
    dtype = jnp.result_type(x0, v0)
    x0 = jnp.asarray(x0, dtype)
    v0 = jnp.asarray(v0, dtype)
    phase0 = jnp.broadcast_to(jnp.asarray(phase0, jnp.int32), (n_items,))
    batch = _Lanes(system, options, dtype, n_lanes, capacity, x0.ndim - 1, gather_landings)
    inputs = (x0, v0, phase0, memory0, args)
    first = jnp.arange(n_lanes)
    carry = batch.map(batch.init)(*_take(inputs, first))
    lane_args = _take(args, first)
    if queue:
        return _work_queue(batch, inputs, n_items, carry, lane_args)
    k = lax.while_loop(
        lambda k: jnp.any(batch.running(k)), lambda k: batch.step(k, lane_args), carry
    )
    return batch.map(batch.end_of)(k, lane_args)


def _work_queue(
    batch: _Lanes, inputs: tuple, n_items: int, carry: _Carry, lane_args: Any
) -> GearSolution:
    """`n_items` solves on `batch.n_lanes` lanes: `item` is the input each lane works on (-1:
    idle), `nxt` the next one. Solves end far more rarely than steps need landing: a small
    hand-over buffer, filled before the hand-over runs (it stays out of the hot loop)."""
    n_lanes = batch.n_lanes
    args = inputs[-1]
    first = jnp.arange(n_lanes)
    handovers = max(1, n_lanes // 16)
    out = jax.eval_shape(lambda: batch.map(batch.end_of)(carry, lane_args))
    out = jax.tree.map(lambda a: jnp.zeros((n_items,) + a.shape[1:], a.dtype), out)

    def hand_over(state):
        k, lane_args, item, nxt, out = state
        done = ~batch.running(k) & (item >= 0)
        idx = jnp.nonzero(done, size=handovers, fill_value=n_lanes)[0]
        safe = jnp.minimum(idx, n_lanes - 1)
        ends = batch.map(batch.end_of)(_take(k, safe), _take(lane_args, safe))
        slot = jnp.where(idx < n_lanes, item[safe], n_items)
        out = jax.tree.map(lambda o, e: o.at[slot].set(e, mode="drop"), out, ends)
        # Served lanes take the next inputs, in order; those past the end go idle. Only the
        # served lanes start a new solve (`init` costs a few force evaluations per lane).
        new_item = nxt + jnp.arange(handovers)
        refill = (idx < n_lanes) & (new_item < n_items)
        source = jnp.clip(new_item, 0, n_items - 1)
        fresh = batch.map(batch.init)(*_take(inputs, source))
        dest = jnp.where(refill, idx, n_lanes)
        k = jax.tree.map(lambda o, f: o.at[dest].set(f, mode="drop"), k, fresh)
        lane_args = jax.tree.map(
            lambda o, f: o.at[dest].set(f, mode="drop"), lane_args, _take(args, source)
        )
        item = item.at[jnp.where(idx < n_lanes, idx, n_lanes)].set(
            jnp.where(refill, new_item, -1), mode="drop"
        )
        return k, lane_args, item, nxt + jnp.sum(idx < n_lanes), out

    def body(state):
        # Steps until enough lanes have ended to fill the hand-over buffer (or none runs):
        # the hand-over stays out of the hot loop, and an ended lane idles only briefly.
        k, lane_args, item, nxt, out = state

        def stepping(k_):
            ended = jnp.sum(~batch.running(k_) & (item >= 0))
            return jnp.any(batch.running(k_)) & (ended < handovers)

        k = lax.while_loop(stepping, lambda k_: batch.step(k_, lane_args), k)
        return hand_over((k, lane_args, item, nxt, out))

    state = (carry, lane_args, first, jnp.asarray(n_lanes), out)
    state = lax.while_loop(lambda s_: jnp.any(s_[2] >= 0), body, state)
    return state[4]
