r"""Gear's 5th-order predictor–corrector for $\ddot x = f(x, \dot x)$ on a hybrid system.

The integrator knows nothing about contact physics. It integrates a second-order ODE whose
right-hand side changes at *events*: the system (`jaxdem.integrate.ImpactSystem` is the one
jaxdem uses) gives, for its current discrete *phase*, the acceleration, a few *guard* functions
whose crossing of zero (from above) ends the phase, and a *jump* that gives the next phase, its
memory and the state placed exactly on the crossing.

**The scheme** (Gear 1971; Allen & Tildesley 1987, §3.2). The Nordsieck vector
$r = (x,\ \Delta t\,\dot x,\ \Delta t^2\ddot x/2!,\ \dots,\ \Delta t^5 x^{(5)}/5!)$ is predicted by the
Pascal-triangle (Taylor) matrix, the acceleration is evaluated at the predicted $(x, \dot x)$, and
the difference $\Delta = \Delta t^2 f/2 - r_2^{pred}$ corrects every component,
$r \leftarrow r^{pred} + c\,\Delta$ with

$$c = (3/16,\ 251/360,\ 1,\ 11/18,\ 1/6,\ 1/60),$$

the coefficients for a force that depends on the velocity ($3/20$ in place of $3/16$ is for
position-only forces).

**Events** (`locate_crossing`, `land`). A fixed-step multistep scheme loses its order where the
right-hand side is not smooth (docs/model.md §4). With `locate_events=True` (the default), a
step whose end has crossed a guard is replaced by a step to the crossing: the crossing fraction
$\theta$ of the step is found by Newton iterations on the guard along the step's Taylor
polynomial (differentiable: the last iterates carry the implicit derivative), the system jumps
there, and the Nordsieck vector restarts from the new phase's acceleration and jerk. A guard can
also dip below zero and come back within one step (a nearly grazing exit): that is found from
the guard's minimum along the step. A status that changes inside a step without an event (a
`stop_guard`, e.g. the stuck criterion) ends the solve where it crossed (`land_on_stop`).

**Steps** (`graded_step`). Around the singular ends of a phase the step is graded
algebraically, $\Delta t_k \propto (\tau/w)^{1 - 1/q}$ with $\tau$ the time to the singular
point, $w$ the width of the graded zone and $q$ = `grading_power` (4: $t_k = w(k/K)^4$), and
ramped up after a restart ($\Delta t_k = \kappa\,\tau$, $\tau$ the time since the restart),
clipped to $[\varepsilon\Delta t, \Delta t]$; this resolves the $h^{1/4}$ onset of the damping at
the ends of a contact. Nordsieck vectors change step size by rescaling,
$r_i \leftarrow r_i\,(\Delta t'/\Delta t)^i$. With `locate_events=False` the jump is applied at
the end of the step that crossed, without landing or restart (the classic implementation).

**Integrals along the path.** A system with `antiderivatives` — functions $\Phi$ of the state
(and time) whose rate along any solution within a phase is the integrand, e.g. the potential
for the conservative work — gets its integrals exactly: $\Phi$ is evaluated where a phase
begins and where it ends, at the events and the ends of the solve, and nothing is done per
step. Otherwise (`quadrature`) the integrands are integrated by 3-point Gauss–Legendre on each
step's Taylor polynomial (exact for degree 5).

Everything is a `lax.while_loop`, so the solve is `jit`-able and `vmap`-able (lanes run until the
slowest one ends) and forward-mode differentiable; jaxdem's batched solve
(`gear_solve_batch`) gets every derivative mode from its batched tangents (`lane_function`).

The pieces: the scheme and its types (`_scheme.py`), the events (`_events.py`), the solve of one
system (here) and of a batch of them (`_batch.py`).
"""

from __future__ import annotations

from typing import Any

import jax.numpy as jnp
from jax import lax

from ._events import first_crossing, jump_at_step_end, land, land_on_stop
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
    _predict,
    _record,
    _rescale,
    graded_step,
)


def gear_solve(
    system: HybridSystem,
    x0: Array,
    v0: Array,
    phase0: Array,
    memory0: Any,
    args: Any,
    options: GearOptions = GearOptions(),
) -> GearSolution:
    r"""Integrate the hybrid system from $(x_0, \dot x_0)$ in `phase0` until `system.status` is
    non-zero or `options.max_steps` steps are taken (status `MAX_STEPS_REACHED`).

    Returns the final state and the integrals of `system.integrands` along the path (from
    `system.antiderivatives` where the system has them, else by 3-point Gauss–Legendre on each
    step's Taylor polynomial). Pure and jittable; `system` and `options` are static (but for
    `options.max_steps` and `options.grading_width`, which may be traced scalars).
    """
    dtype = jnp.result_type(x0, v0)
    x0 = jnp.asarray(x0, dtype)
    v0 = jnp.asarray(v0, dtype)
    c = jnp.asarray(options.corrector, dtype).reshape((6,) + (1,) * x0.ndim)
    phase0 = jnp.asarray(phase0, jnp.int32)

    t0 = jnp.zeros((), dtype)
    if options.record:
        n_buf = options.max_steps + 1
        obs0 = system.observe(phase0, x0, v0, memory0, args)
        buffers = (
            jnp.zeros((n_buf,), dtype).at[0].set(t0),
            jnp.zeros((n_buf,) + x0.shape, dtype).at[0].set(x0),
            jnp.zeros((n_buf,) + x0.shape, dtype).at[0].set(v0),
            jnp.zeros((n_buf,) + jnp.shape(obs0), dtype).at[0].set(obs0),
        )
    else:
        buffers = ()
    carry = _initial_carry(system, options, x0, v0, phase0, memory0, args, buffers)

    def cond(k: _Carry):
        return (k.status == RUNNING) & (k.n < options.max_steps)

    def body(k: _Carry) -> _Carry:
        x, v = k.r[0], k.r[1] / k.dt
        g = system.guards(k.phase, x, v, k.memory, args)
        dt = graded_step(system, k, args, options) if options.locate_events else k.dt_base
        r = _rescale(k.r, dt / k.dt)
        # Predict, evaluate, correct.
        p = _predict(r)
        a_new = system.acceleration(k.phase, p[0], p[1] / dt, k.memory, args)
        r_new = p + c * (a_new * dt**2 / 2 - p[2])
        g_new = system.guards(k.phase, r_new[0], r_new[1] / dt, k.memory, args)
        if options.locate_events:
            crossing = first_crossing(system, k, r, dt, g, g_new, args)
            end = land(system, k, r, r_new, dt, crossing, args, options)
        else:
            end = jump_at_step_end(system, k, r_new, dt, g, g_new, args)
        q = k.q + end.dq
        x_out, v_out = end.r[0], end.r[1] / end.dt
        status = system.status(end.phase, x_out, v_out, end.memory, args).astype(jnp.int32)
        n = k.n + 1
        buffers = k.buffers
        if options.record:
            t_out = end.t_phase + end.tau
            buffers = _record(system, buffers, n, t_out, x_out, v_out, end.phase, end.memory, args)
        return _Carry(
            t_phase=end.t_phase,
            tau=end.tau,
            r=end.r,
            dt=end.dt,
            dt_base=end.dt_base,
            phase=end.phase,
            memory=end.memory,
            status=status,
            n=n,
            q=q,
            buffers=buffers,
        )

    k = lax.while_loop(cond, body, carry)
    status = jnp.where(k.status == RUNNING, MAX_STEPS_REACHED, k.status)
    x_end, v_end = k.r[0], k.r[1] / k.dt
    tau_end = k.tau
    stop_guard = getattr(system, "stop_guard", None)
    if stop_guard is not None and options.locate_events:
        # The status changed inside the last step (not at an event, which restarts with tau = 0):
        # end the solve where the stop guard crossed zero on that step's polynomial.
        inside = (status != MAX_STEPS_REACHED) & (k.tau > 0)
        x_end, v_end, back, dq = land_on_stop(system, stop_guard, k, args, inside)
        tau_end = tau_end - back
        k = k._replace(q=k.q - dq)
        if options.record:
            t_stop = k.t_phase + tau_end
            buffers = _record(system, k.buffers, k.n, t_stop, x_end, v_end, k.phase, k.memory, args)
            k = k._replace(buffers=buffers)
    t_end = k.t_phase + tau_end
    integrals = _integrals(system, k, tau_end, x_end, v_end, args)
    if options.record:
        idx = jnp.arange(options.max_steps + 1)
        valid = idx <= k.n

        def pad(buf, last):
            mask = valid.reshape(valid.shape + (1,) * (buf.ndim - 1))
            return jnp.where(mask, buf, last)

        obs_end = system.observe(k.phase, x_end, v_end, k.memory, args)
        ts, xs, vs, os_ = k.buffers
        traj = (pad(ts, t_end), pad(xs, x_end), pad(vs, v_end), pad(os_, obs_end))
    else:
        empty = jnp.zeros((0,), dtype)
        traj = (empty, empty, empty, empty)
    return GearSolution(t_end, x_end, v_end, k.phase, k.memory, status, k.n, integrals, *traj)
