r"""Events of a hybrid system on Gear's steps: where a guard crosses zero, and the jump there.

A step whose end has crossed a guard is replaced by a step to the crossing (`land`): the
crossing's fraction of the step by safeguarded Newton iterations on the guard along the step's
Taylor polynomial (`locate_crossing`; the last iterates carry the implicit derivative), the
jump, and the restart from the new phase. `needs_landing` is the cheap screen a batch runs on
every lane; `land_on_stop` ends a solve where its stop guard crossed inside the last step.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from jax import lax

from ._scheme import (
    _CROSSING_NEWTON,
    _GL_NODES,
    _MINIMUM_BISECTIONS,
    Crossing,
    _Carry,
    _exact,
    _jump_integrals,
    _restart,
    _step_quadrature,
    _StepEnd,
    _taylor,
    quadrature,
)

Array = jax.Array


def locate_crossing(along: Any, g_start: Array, g_end: Array) -> tuple[Array, Array]:
    r"""Where a guard first falls through zero along one step: `(crossed, theta)`.

    `along(theta) -> (g, dg/dtheta)` is the guard on the step's Taylor polynomial, $\theta$ the
    fraction of the step; `g_start`, `g_end` its values at both ends. It crosses if it starts
    $\ge 0$ and ends $< 0$, or if it *dips*: its minimum inside the step (12 bisection steps on
    the slope, when it falls at the start and rises at the end) is below zero though it ends
    above. Newton (6 steps, from the secant) is confined to the falling part before that
    minimum (started past it, it would run to the wrong side, or to the return crossing) and
    safeguarded by bisection inside the bracket it keeps, so the last iterates carry the
    implicit derivative of the crossing. `theta` is 1 where nothing crosses.
    """
    one = jnp.ones_like(g_start)
    _, slope0 = along(0.0 * one)
    _, slope1 = along(one)

    def bisect(_, bracket):
        lo, hi = bracket
        mid = 0.5 * (lo + hi)
        _, sm = along(mid)
        return jnp.where(sm < 0, mid, lo), jnp.where(sm < 0, hi, mid)

    lo, hi = lax.fori_loop(0, _MINIMUM_BISECTIONS, bisect, (0.0 * one, one))
    theta_min = 0.5 * (lo + hi)
    g_min, _ = along(theta_min)
    before_min = (slope0 < 0) & (slope1 > 0) & (g_min < 0)
    crossed = (g_start >= 0) & ((g_end < 0) | before_min)
    top = jnp.where(before_min, theta_min, one)
    g_top = jnp.where(before_min, g_min, g_end)
    denom = jnp.where(crossed, g_start - g_top, 1.0)

    def newton_step(theta):
        g, dg = along(theta)
        ok = crossed & (dg != 0)
        return g, theta - jnp.where(ok, g / jnp.where(ok, dg, 1.0), 0.0)

    def safeguarded(_, state):
        # Newton inside the bracket [lo, hi] (g(lo) >= 0 > g(hi)); a step that would leave it
        # bisects instead, so a poor start (a dip's secant) still converges.
        theta, lo, hi = state
        g, trial = newton_step(theta)
        lo, hi = jnp.where(g >= 0, theta, lo), jnp.where(g >= 0, hi, theta)
        inside = (trial >= lo) & (trial <= hi)
        return jnp.where(inside, trial, 0.5 * (lo + hi)), lo, hi

    # At the converged root the Newton map's derivative in theta vanishes, so the last iterates
    # carry the implicit derivative of the crossing, -(dg/dp)/(dg/dtheta), whatever the start's.
    start = jnp.where(crossed, top * g_start / denom, one)
    theta, _, _ = lax.fori_loop(
        0, _CROSSING_NEWTON, safeguarded, (lax.stop_gradient(start), 0.0 * one, top)
    )
    return crossed, jnp.where(crossed, jnp.clip(theta, 0.0, top), one)


def _guards_at_once(system) -> bool:
    """Whether the system locates its guards together (optional attribute `guards_at_once`)."""
    return bool(getattr(system, "guards_at_once", False))


def _along_all(system, k: _Carry, r: Array, dt: Array, args):
    """`along` for every guard at once: guard `j` and its slope at fraction `theta[j]` of the
    step, from one traced evaluation of the guards (`guards_along`) vmapped over the fractions."""

    def along(theta):
        g, dg = jax.vmap(lambda th: guards_along(system, k, r, dt, args, th))(theta)
        diagonal = jnp.arange(system.n_guards)
        return g[diagonal, diagonal], dg[diagonal, diagonal]

    return along


def first_crossing(system, k: _Carry, r: Array, dt: Array, g: Array, g_new: Array, args):
    """The earliest guard crossing of the step with Nordsieck vector `r` (`locate_crossing`
    for every guard of the phase; for a system with `guards_at_once`, one `locate_crossing`
    over the vector of guards, elementwise: the same iterations, the guards traced once)."""
    if _guards_at_once(system):
        hit, theta = locate_crossing(_along_all(system, k, r, dt, args), g, g_new)
        thetas = jnp.where(hit, theta, 2.0)
        crossed = jnp.any(hit)
        return Crossing(crossed, jnp.argmin(thetas), jnp.where(crossed, jnp.min(thetas), 1.0))

    def along(theta, j):
        def guard(th):
            return system.guards(k.phase, *_taylor(r, th, dt), k.memory, args)[j]

        return jax.jvp(guard, (theta,), (jnp.ones_like(theta),))

    thetas, hit = [], []
    for j in range(system.n_guards):
        crossed_j, theta_j = locate_crossing(lambda th, j=j: along(th, j), g[j], g_new[j])
        thetas.append(jnp.where(crossed_j, theta_j, 2.0))
        hit.append(crossed_j)
    crossed = jnp.any(jnp.stack(hit))
    thetas = jnp.stack(thetas)
    return Crossing(crossed, jnp.argmin(thetas), jnp.where(crossed, jnp.min(thetas), 1.0))


def land(system, k: _Carry, r, r_new, dt, crossing: Crossing, args, options) -> _StepEnd:
    r"""The step's end: on a crossing, the jump there and a restart of the Nordsieck vector from
    the new phase, and the integrals' change (with `antiderivatives`: $\Phi$ of the phase left
    minus $\Phi$ of the phase entered, at the crossing; otherwise the quadrature forward on the
    old polynomial up to the crossing); without one, the corrected step (and its quadrature
    backward on the corrected polynomial)."""
    crossed, theta = crossing.crossed, crossing.theta
    x_hit, v_hit = _taylor(r, theta, dt)
    new_phase, x_jump, v_jump, new_memory = system.jump(
        k.phase, crossing.index, x_hit, v_hit, k.memory, args
    )
    dtype = k.dt.dtype
    dt_base_new = system.step_size(new_phase, x_jump, v_jump, new_memory, args).astype(dtype)
    dt_restart = options.min_fraction * dt_base_new
    r_jump = _restart(system, new_phase, x_jump, v_jump, new_memory, args, dt_restart)
    h_step = theta * dt
    t_hit = k.t_phase + (k.tau + h_step)
    if _exact(system):  # the restart resets the time since it: the new phase starts at 0
        left = (k.tau + h_step, x_hit, v_hit)
        entered = (new_phase, jnp.zeros_like(k.tau), x_jump, v_jump, new_memory)
        dq = _jump_integrals(system, k, crossed, left, entered, args)
    else:
        nodes_x, nodes_v = [], []
        for s in _GL_NODES:
            xf, vf = _taylor(r, theta * s, dt)
            xb, vb = _taylor(r_new, s - 1.0, dt)
            nodes_x.append(jnp.where(crossed, xf, xb))
            nodes_v.append(jnp.where(crossed, vf, vb))
        dq = quadrature(system, k.phase, k.memory, (nodes_x, nodes_v), h_step, args)

    def select(p_, q_):
        return jnp.where(crossed, p_, q_)

    return _StepEnd(
        r=select(r_jump, r_new),
        dt=select(dt_restart, dt),
        dt_base=select(dt_base_new, k.dt_base),
        t_phase=select(t_hit, k.t_phase),
        tau=select(jnp.zeros_like(k.tau), k.tau + h_step),
        phase=jnp.where(crossed, new_phase, k.phase).astype(jnp.int32),
        memory=jax.tree.map(lambda p_, q_: jnp.where(crossed, p_, q_), new_memory, k.memory),
        dq=dq,
    )


def jump_at_step_end(system, k: _Carry, r_new, dt, g, g_new, args) -> _StepEnd:
    """The classic scheme (`locate_events=False`): the jump at the end of the step that
    crossed — the new phase and memory, and the jumped position and velocity in the Nordsieck
    vector (its higher derivatives kept, as a DEM code updates its state) — no landing, no
    restart."""
    crossing = (g_new < 0) & (g >= 0)
    crossed = jnp.any(crossing)
    x_new, v_new = r_new[0], r_new[1] / dt
    new_phase, x_jump, v_jump, new_memory = system.jump(
        k.phase, jnp.argmax(crossing), x_new, v_new, k.memory, args
    )
    if _exact(system):  # no restart: the path goes on from the jumped state, same clock
        tau = k.tau + dt
        entered = (new_phase, tau, x_jump, v_jump, new_memory)
        dq = _jump_integrals(system, k, crossed, (tau, x_new, v_new), entered, args)
    else:
        dq = _step_quadrature(system, k, r_new, dt, args)
    dt_base_new = system.step_size(new_phase, x_jump, v_jump, new_memory, args)
    r_jump = r_new.at[0].set(x_jump).at[1].set(v_jump * dt)
    return _StepEnd(
        r=jnp.where(crossed, r_jump, r_new),
        dt=dt,
        dt_base=jnp.where(crossed, dt_base_new.astype(k.dt.dtype), k.dt_base),
        t_phase=k.t_phase,
        tau=k.tau + dt,
        phase=jnp.where(crossed, new_phase, k.phase).astype(jnp.int32),
        memory=jax.tree.map(lambda p_, q_: jnp.where(crossed, p_, q_), new_memory, k.memory),
        dq=dq,
    )


def land_on_stop(system, stop_guard, k: _Carry, args, inside: Array):
    r"""Where on the last step the stop guard fell through zero: the fraction $\theta \in [-1, 0]$
    back from the step's end on its corrected Taylor polynomial, by 40 bisection steps on the
    sign (to $10^{-12}$ of the step; the first point where the guard is negative). A stop ends
    a classification (stuck), whose outcome has no derivative to carry, so $\theta$ is not
    differentiated. Returns the state there, the time $-\theta\,\Delta t$ and the integrals
    $\int_\theta^0$ to take back (3-point Gauss–Legendre; zero for a system with
    `antiderivatives`, whose integrals follow from the end state). Lanes with `inside` False
    keep the step's end."""
    phase, memory, r, dt = k.phase, k.memory, k.r, k.dt

    def g(theta):
        return stop_guard(phase, *_taylor(r, theta, dt), memory, args)

    def bisect(_, bracket):
        lo, hi = bracket
        mid = 0.5 * (lo + hi)
        above = g(mid) >= 0
        return jnp.where(above, mid, lo), jnp.where(above, hi, mid)

    one = jnp.ones_like(dt)
    lo, hi = lax.fori_loop(0, 40, bisect, (-one, 0.0 * one))
    theta = jnp.where(inside & (g(0.0 * one) < 0), lax.stop_gradient(hi), 0.0 * one)
    x, v = _taylor(r, theta, dt)
    span = -theta
    if _exact(system):  # the integrals follow from the end state itself (`_integrals`)
        return x, v, span * dt, jnp.zeros_like(k.q)
    nodes = [_taylor(r, theta + span * s, dt) for s in _GL_NODES]
    nodes = ([n[0] for n in nodes], [n[1] for n in nodes])
    return x, v, span * dt, quadrature(system, phase, memory, nodes, span * dt, args)


def guards_along(system, k: _Carry, r: Array, dt: Array, args, theta: Array):
    """The guard vector at fraction `theta` of the step with Nordsieck vector `r`, and its
    slope there (one tangent)."""

    def guards(th):
        return system.guards(k.phase, *_taylor(r, th, dt), k.memory, args)

    return jax.jvp(guards, (theta,), (jnp.ones_like(theta),))


def needs_landing(system, k: _Carry, r, dt, g, g_new, args, slope0=None, slope1=None) -> Array:
    """Whether a step may hold a guard crossing: a guard that starts $\\ge 0$ and ends $< 0$,
    or one that falls at the start of the step and rises at its end (an interior minimum, the
    only way it can dip below zero and return). Two slopes per guard along the step's
    polynomial, every guard's from one tangent of the guard vector (`guards_along`: guard
    `j`'s slope is that tangent's component `j`, the same arithmetic as its own, traced once
    rather than once per guard); `locate_crossing` does the rest, for the lanes this flags.
    `slope0`, `slope1`: the guards' slopes at the start and the end, if known
    (`guards_at_once`: each with the guards there from one tangent, the end's on the corrected
    polynomial; a dip that the predictor's end slope would show and the corrector's not lies
    within the corrector's change of the end, where the guard's end value has crossed
    already)."""
    one = jnp.ones_like(dt)
    if slope0 is None:
        slope0 = guards_along(system, k, r, dt, args, 0.0 * one)[1]
    if slope1 is None:
        slope1 = guards_along(system, k, r, dt, args, one)[1]
    dips = (slope0 < 0) & (slope1 > 0)
    return jnp.any((g >= 0) & ((g_new < 0) | dips))
