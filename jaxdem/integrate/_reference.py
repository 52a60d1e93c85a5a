r"""The independent reference: the same hybrid system integrated by an adaptive diffrax solver.

`diffrax_solve` is a second integrator of the protocol `gear_solve` integrates
(`jaxdem.integrate.HybridSystem`): the same `acceleration`, `guards`, `jump`, `status`,
`integrands` and `observe`, hence the same force law (`jaxdem.contact.phase_forces`), written
once. Only the time stepping differs:

- **Phase by phase.** In each phase the right-hand side is smooth (away from $s = 0$, where
  the adaptive step control resolves the $s^{1/4}$ onset of the damping), so the first-order
  system $y = (s, \dot s, q)$ with $\dot q$ = `system.integrands` (damping work, conservative
  work, contact time) is integrated by `diffrax.diffeqsolve` with an adaptive explicit
  Runge–Kutta method (Dormand–Prince 8(5,3) by default) under a `diffrax.PIDController`.
- **Events.** The solve of a phase ends where a guard crosses zero from above: one
  `diffrax.Event` whose real-valued condition is $\min_j g_j(s, \dot s)$ (so the *earliest*
  crossing wins; `direction=False`, a down-crossing, as Gear's `g >= 0 > g_new`), located on
  the dense interpolant by `optimistix.Newton`. A sign test at step ends cannot see a guard
  that dips below zero and comes back within one step (Gear looks for the guard's minimum
  along each step; this solver does not), so the guards are the system's `event_guards` where
  it has them: the same zeros, but negative after the crossing. The crossing guard is the
  argmin there; `system.jump` gives the next phase, history and state; the chain of phases is a
  `lax.while_loop`, so the history ($h_U$, $h_A$) is updated exactly at the turning points and
  the whole solve is `jit`-, `vmap`- and forward-mode differentiable. (`jaxdem.impact` runs a
  batch's lanes one after another, `lax.map`: vmapped, the adaptive solves run in lockstep and
  their derivative batches the custom_jvp rule below, both far slower.)
- **Derivatives.** Differentiating through diffrax's event location on its dense interpolant
  is inaccurate (diffrax issue #729: 3e-3 to 4e-2 relative here). So each phase solve has a
  `custom_jvp`: its tangent is the forward sensitivity of the flow — the variational equations
  $\dot{\delta y} = \partial_y f\,\delta y + \partial_p f\,\delta p$ integrated with the state by
  the same solver and controller, stopped by the same event on the state — plus the event-time
  correction $\delta t^* = -(\nabla g\cdot\delta y + \partial_p g\,\delta p)/(\nabla g\cdot f)$,
  $\delta y(t^*) \mathrel{+}= f\,\delta t^*$; jumps are differentiated as the functions they are.
  Measured (`tests/test_reference.py`, 66 detached impacts of both models): $de/d\alpha_d$
  matches the exact Antypov–Elliott derivative to 1e-8, and Gear's to 2e-8 (1.4e-7 on the slow
  adhesive impacts, whose $e$ is ill-conditioned). This needs a smooth right-hand side within
  each phase, overshooting stages included: in the range phase the force is eq. 10 continued
  past the range's ends (`jaxdem.contact.range_adhesion`), not cut off at the edge — with the
  cut-off, a Runge–Kutta step straddling the exit saw a step of $F_{h0}/4$ in its last stages,
  and on one impact the sensitivity was off by 2.5e-3 though the value was right. The
  continued attraction would pull a slow particle back across the edge within one step, which
  a guard $s + |a_{F0}|$ checked at step ends would miss; the reference's exit guard
  (`jaxdem.TomasModel.leaving_range`) stays negative after the crossing.
- **Stopping.** After every jump `system.status` decides, as in Gear. Gear also evaluates the
  status after every step, and the *stuck* criterion of the impact (docs/model.md §3),
  $E = \tfrac12 m\dot h^2 + U(h) < 0$ after the first turning point, can become true in the
  middle of a phase; so the reference adds $E$ as one more event guard in the phases where the
  criterion applies (unloading/reloading and the attraction range after the turn). $E$ only
  decreases there (damping), so its down-crossing is the moment the particle is stuck.
- **Budget.** At most `max_phases` solves (each of at most `max_steps_per_phase` steps);
  a solve that reaches its time span without an event is continued in the same phase. When the
  budget runs out the status is `MAX_STEPS_REACHED`, which jaxdem reports as undecided.

**Agreement with Gear** (`scripts/examples/gear_vs_diffrax.py`, issue 3's grid of 288 impacts): the
same status everywhere; $e$, $h_{max}$ and $h_A$ within $10^{-4}$ relative at Gear's default
400 steps per contact time (measured 7.4e-6, 2.8e-8, 1.5e-8) and within $10^{-6}$ at the
higher count of **1600 steps per contact time** (measured 8.0e-8, 2.8e-8, 1.1e-9), where the
conditioning of $e$ allows (see the script). The stuck criterion is
`ImpactSystem.escape_energy`, the function `ImpactSystem.status` tests.

The result is a `jaxdem.integrate.GearSolution`, so `jaxdem.studies._impact` builds the same `Outcome`
(`n_steps` is the number of accepted Runge–Kutta steps). With `record=True` the trajectory
holds every accepted step and every event (post-jump state), padded like Gear's (entries past
`n_steps` repeat the last state).

Tolerances default to $\mathrm{rtol} = \mathrm{atol} = 10^{-13}$ in float64 (internal units:
lengths in $|a_{F0}|$, $m^{eff} = K = 1$, so every state component is of order one) and
$10^{-6}$ in float32; events are located by Newton's method to the same tolerances (its
convergence is quadratic, so the located time is good to round-off).
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
from jax import lax

from ._scheme import MAX_STEPS_REACHED, RUNNING, GearSolution

Array = jax.Array

#: The Runge–Kutta methods `ReferenceOptions.method` may name.
METHODS = {
    "dopri8": diffrax.Dopri8,
    "dopri5": diffrax.Dopri5,
    "tsit5": diffrax.Tsit5,
}


@dataclasses.dataclass(frozen=True)
class ReferenceOptions:
    """Static settings of `diffrax_solve`.

    - `method`: `"dopri8"` (default), `"dopri5"` or `"tsit5"`.
    - `rtol`, `atol`: step-size controller tolerances (internal units); `None` derives them
      from the dtype ($10^{-13}$ in float64, $10^{-6}$ in float32).
    - `max_phases`: bound on the number of phase solves (the outer loop's trip count).
    - `max_steps_per_phase`: bound on the accepted + rejected steps of one solve.
    - `phase_span`: the time span of one solve (internal units); a phase longer than this is
      continued by the next solve, in the same phase.
    - `max_step_factor`: if set, no step is longer than this multiple of `system.step_size`
      (the Gear step of the phase), so that a guard cannot dip below zero and come back
      unseen within one step.
    - `record`: keep the trajectory (every accepted step and every event).
    - `record_length`: length of the trajectory buffers (entries beyond are dropped).
    """

    method: str = "dopri8"
    rtol: float | None = None
    atol: float | None = None
    max_phases: int = 64
    max_steps_per_phase: int = 8192
    phase_span: float = 1e6
    max_step_factor: float | None = None
    record: bool = False
    record_length: int = 4097

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {tuple(METHODS)}, got {self.method!r}")

    def tolerances(self, dtype) -> tuple[float, float]:
        default = 1e-13 if jnp.finfo(dtype).bits >= 64 else 1e-6
        rtol = default if self.rtol is None else self.rtol
        atol = default if self.atol is None else self.atol
        return rtol, atol


class _PhaseLoop(NamedTuple):
    """The carry of the chain of phase solves."""

    t: Array  # time at the start of the phase
    x: Array
    v: Array
    q: Array  # the integrals of `system.integrands` so far
    phase: Array
    memory: Any
    status: Array
    k: Array  # phases solved
    n_steps: Array  # accepted Runge-Kutta steps
    n_rec: Array  # index of the last recorded entry
    buffers: tuple


def _record_slot(buf: Array, index: Array, value: Array) -> Array:
    return buf.at[index].set(value, mode="drop")


class _PhaseEnd(NamedTuple):
    """Where one phase solve ended: time from its start, state (x, v, q), whether an event
    triggered and which, the accepted steps, and (recording) the accepted steps' (t, y)."""

    t: Array
    y: tuple
    hit: Array
    index: Array
    accepted: Array
    steps: Any = None


@dataclasses.dataclass(frozen=True)
class _PhaseSolver:
    """One phase of the hybrid system as a diffrax solve: the vector field, the event on the
    guards (and the stop guard), the step bound, the solve and its forward sensitivity."""

    system: Any
    options: ReferenceOptions
    stop_guard: Any
    dtype: Any

    @property
    def tolerances(self) -> tuple[float, float]:
        return self.options.tolerances(self.dtype)

    @property
    def solver(self):
        return METHODS[self.options.method]()

    @property
    def root_finder(self):
        rtol, atol = self.tolerances
        return optx.Newton(rtol=rtol, atol=atol)

    def vector_field(self, t, y, ctx):
        phase, memory, args = ctx
        x, v, _q = y
        a = self.system.acceleration(phase, x, v, memory, args)
        return (v, a, self.system.integrands(phase, x, v, memory, args))

    def guards_of(self, ctx, y):
        phase, memory, args = ctx
        # One-sided where the system offers them (a guard that dips below zero and comes back
        # within one step is invisible to sign tests at step ends).
        event_guards = getattr(self.system, "event_guards", self.system.guards)
        g = event_guards(phase, y[0], y[1], memory, args)
        if self.stop_guard is not None:
            g = jnp.concatenate([g, self.stop_guard(phase, y[0], y[1], memory, args)[None]])
        return g

    def event(self) -> diffrax.Event:
        """One `diffrax.Event` with a condition per guard (down-crossings, located by Newton)."""

        def cond_fn(j):
            def fn(t, y, args, **kwargs):  # diffrax passes the solve's args by keyword
                return self.guards_of(args, y)[j]

            return fn

        n_events = self.system.n_guards + (self.stop_guard is not None)
        conds = [cond_fn(j) for j in range(n_events)]
        return diffrax.Event(conds, root_finder=self.root_finder, direction=False)

    def max_step(self, phase, memory, y0, args):
        """The step bound of a phase's solve (`max_step_factor`), not differentiated."""
        if self.options.max_step_factor is None:
            return None
        base = self.system.step_size(phase, y0[0], y0[1], memory, args)
        return lax.stop_gradient(self.options.max_step_factor * jnp.asarray(base, self.dtype))

    def controller(self, phase, memory, y0, args) -> diffrax.PIDController:
        rtol, atol = self.tolerances
        return diffrax.PIDController(
            rtol=rtol, atol=atol, dtmax=self.max_step(phase, memory, y0, args)
        )

    def solve(self, phase, memory, y0, args) -> _PhaseEnd:
        r"""Integrate one phase to its first event (or the end of its span). Without recording it
        is called through `_phase_flow`, whose derivative is the flow's exact sensitivity."""
        options, dtype = self.options, self.dtype
        if options.record:
            saveat = diffrax.SaveAt(
                subs=[diffrax.SubSaveAt(t1=True), diffrax.SubSaveAt(steps=True)]
            )
        else:
            saveat = diffrax.SaveAt(t1=True)
        sol = diffrax.diffeqsolve(
            diffrax.ODETerm(self.vector_field),
            self.solver,
            t0=jnp.zeros((), dtype),
            t1=jnp.asarray(options.phase_span, dtype),
            dt0=None,
            y0=y0,
            args=(phase, memory, args),
            saveat=saveat,
            stepsize_controller=self.controller(phase, memory, y0, args),
            event=self.event(),
            adjoint=diffrax.ForwardMode(),
            max_steps=options.max_steps_per_phase,
            throw=False,
        )
        mask = jnp.stack(sol.event_mask)
        # An event is where a guard triggered (even if Newton's stopping test, on round-off,
        # did not pass: its last iterate is still the crossing).
        hit = jnp.any(mask)
        index = jnp.argmax(mask)
        ts_end, ys_end = (sol.ts[0], sol.ys[0]) if options.record else (sol.ts, sol.ys)
        y_end = jax.tree.map(lambda y: y[-1], ys_end)
        steps = (sol.ts[1], sol.ys[1]) if options.record else None
        accepted = jnp.asarray(sol.stats["num_accepted_steps"], jnp.int32)
        return _PhaseEnd(ts_end[-1], y_end, hit, index, accepted, steps)

    def sensitivity(self, primals, tangents):
        r"""Forward sensitivity of one phase: the variational equations
        $\dot{\delta y} = \partial_y f\,\delta y + \partial_p f\,\delta p$ integrated with the
        state (same solver, controller and event on the state), then the event-time correction
        $\delta t^* = -(\nabla g\cdot\delta y + \partial_p g\,\delta p)/(\nabla g\cdot f)$ and
        $\delta y(t^*) \mathrel{+}= f(y^*)\,\delta t^*$. This replaces differentiating
        diffrax's interpolant-based event location, which is inaccurate (diffrax issue #729)."""
        phase, memory, args_, y0 = primals
        _, d_memory, d_args, dy0 = tangents
        options, dtype = self.options, self.dtype

        def f(y, mem, a):
            return self.vector_field(None, y, (phase, mem, a))

        def augmented(t, yy, ctx):
            y, dy = yy
            fy, dfy = jax.jvp(f, (y, memory, args_), (dy, d_memory, d_args))
            return (fy, dfy)

        # The primal exactly as without derivatives; the tangent from the variational equations
        # integrated with the state by the same solver and controller, stopped by the same
        # event on the state (so the tangent is taken at that solve's own crossing).
        end = self.solve(phase, memory, y0, args_)

        # The tangent solve must follow the primal's path: it stops at the primal's event (the
        # same guard, located on its own state) or, without one, at the primal's end time.
        def aug_cond(t, y, args, **kwargs):  # diffrax passes `args` by keyword
            index_, hit_ = args
            g_ = self.guards_of((phase, memory, args_), y[0])[index_]
            return jnp.where(hit_, g_, jnp.ones_like(g_))

        span = jnp.asarray(options.phase_span, dtype)
        sol = diffrax.diffeqsolve(
            diffrax.ODETerm(augmented),
            self.solver,
            t0=jnp.zeros((), dtype),
            t1=jnp.where(end.hit, span, jnp.maximum(end.t, jnp.finfo(dtype).tiny)),
            dt0=None,
            y0=(y0, dy0),
            args=(end.index, end.hit),
            saveat=diffrax.SaveAt(t1=True),
            stepsize_controller=self.controller(phase, memory, y0, args_),
            event=diffrax.Event(aug_cond, root_finder=self.root_finder, direction=False),
            adjoint=diffrax.ForwardMode(),  # (never reverse-differentiated: it is a tangent)
            max_steps=options.max_steps_per_phase,
            throw=False,
        )
        y_aug, dy_end = jax.tree.map(lambda z: z[-1], sol.ys)
        f_aug = f(y_aug, memory, args_)

        def g(y, mem, a):
            return self.guards_of((phase, mem, a), y)[end.index]

        _, dg = jax.jvp(g, (y_aug, memory, args_), (dy_end, d_memory, d_args))
        _, g_f = jax.jvp(lambda y: g(y, memory, args_), (y_aug,), (f_aug,))
        ok = end.hit & (g_f != 0)
        dt = jnp.where(ok, -dg / jnp.where(ok, g_f, 1.0), 0.0)
        dy_total = jax.tree.map(lambda d, fe: d + fe * dt, dy_end, f_aug)
        zeros0 = np.zeros((), dtype=jax.dtypes.float0)
        primal = (end.t, end.y, end.hit, end.index, end.accepted)
        return primal, (dt, dy_total, zeros0, zeros0, zeros0)


def _phase_flow(phases: _PhaseSolver):
    """`_PhaseSolver.solve` without recording, as a function of (memory, args, y0) whose
    derivative is the exact sensitivity of the flow to its event (`_PhaseSolver.sensitivity`)."""

    @jax.custom_jvp
    def flow(phase, memory, args, y0):
        end = phases.solve(phase, memory, y0, args)
        return end.t, end.y, end.hit, end.index, end.accepted

    flow.defjvp(phases.sensitivity)
    return flow


def _record_phase(system, options, c: _PhaseLoop, end: _PhaseEnd, out: tuple, args) -> tuple:
    """Write a phase's accepted steps and its end state (after the jump) to the buffers."""
    out_t, out_x, out_v, out_phase, out_memory = out
    ts_buf, xs_buf, vs_buf, os_buf = c.buffers
    step_ts, (sx, sv, _) = end.steps
    valid = step_ts < lax.stop_gradient(end.t)  # the accepted steps before the event (rest inf)
    slot = jnp.where(valid, c.n_rec + 1 + jnp.cumsum(valid) - 1, -1)
    slot = jnp.where(valid, slot, options.record_length)  # out of range: dropped
    obs = jax.vmap(lambda x_, v_: system.observe(c.phase, x_, v_, c.memory, args))(
        jnp.where(valid, sx, c.x), jnp.where(valid, sv, c.v)
    )
    ts_buf = ts_buf.at[slot].set(c.t + step_ts, mode="drop")
    xs_buf = xs_buf.at[slot].set(sx, mode="drop")
    vs_buf = vs_buf.at[slot].set(sv, mode="drop")
    os_buf = os_buf.at[slot].set(obs, mode="drop")
    last = c.n_rec + jnp.sum(valid) + 1
    obs_end = system.observe(out_phase, out_x, out_v, out_memory, args)
    buffers = (
        _record_slot(ts_buf, last, out_t),
        _record_slot(xs_buf, last, out_x),
        _record_slot(vs_buf, last, out_v),
        _record_slot(os_buf, last, obs_end),
    )
    return buffers, jnp.minimum(last, options.record_length - 1).astype(jnp.int32)


def diffrax_solve(
    system: Any,
    x0: Array,
    v0: Array,
    phase0: Array,
    memory0: Any,
    args: Any,
    options: ReferenceOptions = ReferenceOptions(),
    stop_guard: Any = None,
    stop_status: int = 0,
) -> GearSolution:
    r"""Integrate the hybrid system (the `HybridSystem` protocol of `jaxdem.integrate`) phase by phase
    with diffrax, from $(x_0, \dot x_0)$ in `phase0`, until `system.status` is non-zero or the
    phase budget runs out (status `MAX_STEPS_REACHED`).

    `stop_guard(phase, x, v, memory, args)`, if given, is one more event guard: where it crosses
    zero from above the solve stops with status `stop_status` (no jump). It lets a status
    criterion that can switch inside a phase be located as precisely as a phase boundary.

    Returns a `GearSolution` (final time, state, phase, memory, status, accepted steps, the
    integrals of `system.integrands`, and the trajectory if `options.record`).
    """
    dtype = jnp.result_type(x0, v0)
    x0 = jnp.asarray(x0, dtype)
    v0 = jnp.asarray(v0, dtype)
    phase0 = jnp.asarray(phase0, jnp.int32)
    phases = _PhaseSolver(system, options, stop_guard, dtype)
    flow = _phase_flow(phases)

    q0 = jnp.zeros((system.n_integrands,), dtype)
    status0 = system.status(phase0, x0, v0, memory0, args).astype(jnp.int32)
    t0 = jnp.zeros((), dtype)
    if options.record:
        n_buf = options.record_length
        obs0 = system.observe(phase0, x0, v0, memory0, args)
        buffers = (
            jnp.zeros((n_buf,), dtype).at[0].set(t0),
            jnp.zeros((n_buf,), dtype).at[0].set(x0),
            jnp.zeros((n_buf,), dtype).at[0].set(v0),
            jnp.zeros((n_buf,) + jnp.shape(obs0), dtype).at[0].set(obs0),
        )
    else:
        buffers = ()
    zero_i = jnp.zeros((), jnp.int32)
    carry0 = _PhaseLoop(t0, x0, v0, q0, phase0, memory0, status0, zero_i, zero_i, zero_i, buffers)

    def cond(c: _PhaseLoop):
        return (c.status == RUNNING) & (c.k < options.max_phases)

    def body(c: _PhaseLoop) -> _PhaseLoop:
        y0 = (c.x, c.v, c.q)
        if options.record:
            end = phases.solve(c.phase, c.memory, y0, args)
        else:
            end = _PhaseEnd(*flow(c.phase, c.memory, args, y0))
        x_end, v_end, q_end = end.y
        new_phase, x_jump, v_jump, new_memory = system.jump(
            c.phase, jnp.minimum(end.index, system.n_guards - 1), x_end, v_end, c.memory, args
        )
        jumps = end.hit & (end.index < system.n_guards)
        stops = end.hit & (end.index >= system.n_guards)
        out_phase = jnp.where(jumps, new_phase, c.phase).astype(jnp.int32)
        out_x = jnp.where(jumps, x_jump, x_end)
        out_v = jnp.where(jumps, v_jump, v_end)
        out_memory = jax.tree.map(lambda p, q_: jnp.where(jumps, p, q_), new_memory, c.memory)
        out_status = system.status(out_phase, out_x, out_v, out_memory, args).astype(jnp.int32)
        out_status = jnp.where(stops, jnp.int32(stop_status), out_status)
        out_t = c.t + end.t
        buffers, n_rec = c.buffers, c.n_rec
        if options.record:
            out = (out_t, out_x, out_v, out_phase, out_memory)
            buffers, n_rec = _record_phase(system, options, c, end, out, args)
        return _PhaseLoop(
            t=out_t,
            x=out_x,
            v=out_v,
            q=q_end,
            phase=out_phase,
            memory=out_memory,
            status=out_status,
            k=c.k + 1,
            n_steps=c.n_steps + end.accepted,
            n_rec=n_rec,
            buffers=buffers,
        )

    end = lax.while_loop(cond, body, carry0)
    t, x, v, q, phase, memory = end.t, end.x, end.v, end.q, end.phase, end.memory
    n_steps, n_rec, bufs = end.n_steps, end.n_rec, end.buffers
    status = jnp.where(end.status == RUNNING, MAX_STEPS_REACHED, end.status)
    if options.record:
        idx = jnp.arange(options.record_length)
        valid = idx <= n_rec
        obs_end = system.observe(phase, x, v, memory, args)

        def pad(buf, last):
            mask = valid.reshape(valid.shape + (1,) * (buf.ndim - 1))
            return jnp.where(mask, buf, last)

        ts, xs, vs, os_ = bufs
        traj = (pad(ts, t), pad(xs, x), pad(vs, v), pad(os_, obs_end))
        n_steps = n_rec
    else:
        empty = jnp.zeros((0,), dtype)
        traj = (empty, empty, empty, empty)
    return GearSolution(t, x, v, phase, memory, status, n_steps, q, *traj)
