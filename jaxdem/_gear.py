r"""Gear's 5th-order predictor–corrector for $\ddot x = f(x, \dot x)$ on a hybrid system.

The integrator knows nothing about contact physics. It integrates a second-order ODE whose
right-hand side changes at *events*: the system (see `jaxdem.ImpactSystem` for the one jaxdem
uses) gives, for its current discrete *phase*, the acceleration, a few *guard* functions whose
crossing of zero (from above) ends the phase, and a *jump* that gives the next phase, its memory
and the state placed exactly on the crossing.

**The scheme** (Gear 1971; Allen & Tildesley 1987, §3.2). The Nordsieck vector
$r = (x,\ \Delta t\,\dot x,\ \Delta t^2\ddot x/2!,\ \dots,\ \Delta t^5 x^{(5)}/5!)$ is predicted by the
Pascal-triangle (Taylor) matrix, the acceleration is evaluated at the predicted $(x, \dot x)$, and
the difference $\Delta = \Delta t^2 f/2 - r_2^{pred}$ corrects every component,
$r \leftarrow r^{pred} + c\,\Delta$ with

$$c = (3/16,\ 251/360,\ 1,\ 11/18,\ 1/6,\ 1/60),$$

the coefficients for a force that depends on the velocity ($3/20$ in place of $3/16$ is for
position-only forces).

**Events.** A fixed-step multistep scheme loses its order where the right-hand side is not smooth
(docs/model.md §4). With `locate_events=True` (the default), a step whose end has crossed a guard is
replaced by a step to the crossing: the crossing fraction $\theta$ of the step is found by Newton
iterations on the guard along the step's Taylor polynomial (differentiable: the last iterates carry
the implicit derivative), the system jumps there, and the Nordsieck vector restarts from the new
phase's acceleration and jerk. Around events the step is graded: it grows geometrically from
$\varepsilon\,\Delta t$ after a restart and shrinks geometrically towards a predicted crossing
($\Delta t_k = \kappa\,\tau$, $\tau$ the time since the restart or the estimated time to the
next crossing, clipped to $[\varepsilon\Delta t, \Delta t]$), which resolves the $h^{1/4}$ onset
of the damping at the ends of a contact. Nordsieck vectors change step size by rescaling,
$r_i \leftarrow r_i\,(\Delta t'/\Delta t)^i$. With `locate_events=False` the jump is applied at
the end of the step that crossed, without landing or restart (the classic implementation).

Everything is a `lax.while_loop`, so the solve is `jit`-able and `vmap`-able (lanes run until the
slowest one ends) and forward-mode differentiable; jaxdem gets reverse mode from it by a
`custom_vjp` (`jaxdem._impact`).
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple, Protocol

import jax
import jax.numpy as jnp
from jax import lax

Array = jax.Array

#: Gear's corrector coefficients for velocity-dependent forces (Allen & Tildesley 1987, Table E.1).
GEAR_CORRECTOR = (3.0 / 16.0, 251.0 / 360.0, 1.0, 11.0 / 18.0, 1.0 / 6.0, 1.0 / 60.0)
#: ... and for forces that depend on position only.
GEAR_CORRECTOR_POSITION_ONLY = (3.0 / 20.0, 251.0 / 360.0, 1.0, 11.0 / 18.0, 1.0 / 6.0, 1.0 / 60.0)

RUNNING = 0  #: status code while the solve goes on
MAX_STEPS_REACHED = -1  #: status code when `max_steps` ran out before the system said stop

# Three-point Gauss–Legendre rule on [0, 1] (exact for degree 5).
_GL_NODES = (0.5 - 0.5 * 0.6**0.5, 0.5, 0.5 + 0.5 * 0.6**0.5)
_GL_WEIGHTS = (5.0 / 18.0, 8.0 / 18.0, 5.0 / 18.0)


class HybridSystem(Protocol):
    """What `gear_solve` needs of a system. Every method gets `(phase, x, v, memory, args)`."""

    n_guards: int
    n_integrands: int

    def acceleration(self, phase, x, v, memory, args) -> Array: ...
    def guards(self, phase, x, v, memory, args) -> Array: ...  # shape (n_guards,)
    def jump(self, phase, index, x, v, memory, args) -> tuple[Array, Array, Array, Any]: ...
    def status(self, phase, x, v, memory, args) -> Array: ...  # int32, 0 = keep going
    def step_size(self, phase, x, v, memory, args) -> Array: ...
    def singular_time(self, phase, x, v, memory, args) -> Array: ...  # inf if smooth
    def integrands(self, phase, x, v, memory, args) -> Array: ...  # shape (n_integrands,)
    def observe(self, phase, x, v, memory, args) -> Array: ...

    # Optional: a function that falls through zero where `status` becomes non-zero within a
    # phase (no event). Gear then ends the solve exactly there (`_land_on_stop`).
    # def stop_guard(self, phase, x, v, memory, args) -> Array: ...


@dataclasses.dataclass(frozen=True)
class GearOptions:
    """Static settings of `gear_solve`.

    - `max_steps`: bound on the number of steps (the loop's trip count).
    - `locate_events`: land on guard crossings and restart (default) or not (classic).
    - `grading`: $\\kappa$, the step's fraction of the time to/since an event.
    - `min_fraction`: $\\varepsilon$, the smallest step as a fraction of the base step.
    - `record`: keep the trajectory (t, x, v, observe) of every step.
    - `corrector`: the six corrector coefficients.
    """

    max_steps: int = 100_000
    locate_events: bool = True
    grading_width: float = 40.0
    grading_power: float = 4.0
    ramp: float = 0.25
    min_fraction: float = 1e-3
    record: bool = False
    corrector: tuple[float, ...] = GEAR_CORRECTOR


class GearSolution(NamedTuple):
    """The end of a `gear_solve`: time, state, phase, memory, status, step count, integrals.

    `ts, xs, vs, observed` hold the trajectory when `record=True` (first `n_steps + 1` entries;
    the rest repeat the last state); otherwise they are empty.
    """

    t: Array
    x: Array
    v: Array
    phase: Array
    memory: Any
    status: Array
    n_steps: Array
    integrals: Array
    ts: Array
    xs: Array
    vs: Array
    observed: Array


class _Carry(NamedTuple):
    t_phase: Array  # time of the last restart
    tau: Array  # time since it (kept apart so that float32 resolves tiny steps)
    r: Array  # Nordsieck vector for step dt, shape (6,) + x.shape
    dt: Array
    dt_base: Array
    phase: Array
    memory: Any
    status: Array
    n: Array
    q: Array
    buffers: tuple


def _predict(r: Array) -> Array:
    r0, r1, r2, r3, r4, r5 = r
    return jnp.stack(
        [
            r0 + r1 + r2 + r3 + r4 + r5,
            r1 + 2 * r2 + 3 * r3 + 4 * r4 + 5 * r5,
            r2 + 3 * r3 + 6 * r4 + 10 * r5,
            r3 + 4 * r4 + 10 * r5,
            r4 + 5 * r5,
            r5,
        ]
    )


def _rescale(r: Array, ratio: Array) -> Array:
    powers = [jnp.ones_like(ratio)]
    for _ in range(5):
        powers.append(powers[-1] * ratio)
    powers = jnp.stack(powers)
    return r * powers.reshape(powers.shape + (1,) * (r.ndim - 1))


def _taylor(r: Array, theta: Array, dt: Array) -> tuple[Array, Array]:
    """Position and velocity at fraction `theta` of the step from the Nordsieck vector `r`
    (Horner's rule: no powers, so finite derivatives at theta = 0 too)."""
    x = r[5]
    for i in range(4, -1, -1):
        x = r[i] + theta * x
    v = 5 * r[5]
    for i in range(4, 0, -1):
        v = i * r[i] + theta * v
    return x, v / dt


def _restart(system, phase, x, v, memory, args, dt) -> Array:
    """Nordsieck vector from the exact acceleration and jerk of `phase` at (x, v)."""

    def accel(x_, v_):
        return system.acceleration(phase, x_, v_, memory, args)

    a, jerk = jax.jvp(accel, (x, v), (v, accel(x, v)))
    zero = jnp.zeros_like(x)
    return jnp.stack([x, v * dt, a * dt**2 / 2, jerk * dt**3 / 6, zero, zero])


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

    Returns the final state and the integrals of `system.integrands` along the path (3-point
    Gauss–Legendre on each step's Taylor polynomial). Pure and jittable; `system` and `options`
    are static.
    """
    dtype = jnp.result_type(x0, v0)
    x0 = jnp.asarray(x0, dtype)
    v0 = jnp.asarray(v0, dtype)
    c = jnp.asarray(options.corrector, dtype).reshape((6,) + (1,) * x0.ndim)
    kappa, eps = options.ramp, options.min_fraction
    phase0 = jnp.asarray(phase0, jnp.int32)

    def first_status():
        return system.status(phase0, x0, v0, memory0, args)

    dt_base0 = system.step_size(phase0, x0, v0, memory0, args).astype(dtype)
    dt0 = eps * dt_base0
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
    carry = _Carry(
        t_phase=t0,
        tau=t0,
        r=_restart(system, phase0, x0, v0, memory0, args, dt0),
        dt=dt0,
        dt_base=dt_base0,
        phase=phase0,
        memory=memory0,
        status=first_status().astype(jnp.int32),
        n=jnp.zeros((), jnp.int32),
        q=jnp.zeros((system.n_integrands,), dtype),
        buffers=buffers,
    )

    def cond(k: _Carry):
        return (k.status == RUNNING) & (k.n < options.max_steps)

    def body(k: _Carry) -> _Carry:
        phase, memory = k.phase, k.memory
        x = k.r[0]
        v = k.r[1] / k.dt

        def guards(x_, v_):
            return system.guards(phase, x_, v_, memory, args)

        # Step size: graded near singular points of the vector field, ramped after a restart.
        g = guards(x, v)
        dt = k.dt_base
        if options.locate_events:
            tau_s = system.singular_time(phase, x, v, memory, args)
            width = options.grading_width * k.dt_base
            q = options.grading_power
            first = width * (q * width / k.dt_base) ** (-q)  # first step of the graded mesh
            # The mesh moves with the events, so it is differentiated too (smoothly: no NaN at 0).
            frac = jnp.minimum(tau_s, width) / width
            pos = frac > 0
            dt_s = k.dt_base * jnp.where(pos, jnp.where(pos, frac, 1.0) ** (1.0 - 1.0 / q), 0.0)
            dt_r = kappa * k.tau
            dt = jnp.clip(jnp.minimum(dt_s, dt_r), jnp.minimum(first, eps * k.dt_base), dt)
        r = _rescale(k.r, dt / k.dt)

        # Predict, evaluate, correct.
        p = _predict(r)
        a_new = system.acceleration(phase, p[0], p[1] / dt, memory, args)
        r_new = p + c * (a_new * dt**2 / 2 - p[2])
        x_new, v_new = r_new[0], r_new[1] / dt
        g_new = guards(x_new, v_new)
        crossing = (g_new < 0) & (g >= 0)

        if options.locate_events:
            # Crossing fraction of each guard along the step's Taylor polynomial. A guard can
            # also dip below zero and come back within one step (a nearly grazing exit): that
            # is found from the minimum of the guard along the step, where its slope vanishes.
            def along(theta):
                return guards(*_taylor(r, theta, dt))

            def along_j(theta, j):
                return jax.jvp(lambda th: along(th)[j], (theta,), (jnp.ones_like(theta),))

            thetas = []
            hit = []
            for j in range(system.n_guards):
                one = jnp.ones_like(g[j])
                _, slope0 = along_j(0.0 * one, j)
                _, slope1 = along_j(one, j)

                def bisect(_, bracket, j=j):
                    lo, hi = bracket
                    mid = 0.5 * (lo + hi)
                    _, sm = along_j(mid, j)
                    return jnp.where(sm < 0, mid, lo), jnp.where(sm < 0, hi, mid)

                lo, hi = lax.fori_loop(0, 12, bisect, (0.0 * one, one))
                theta_min = 0.5 * (lo + hi)
                g_min = along(theta_min)[j]
                # A guard with a minimum below zero inside the step crossed before it, where it
                # falls monotonically, whether it ends the step below zero or came back (a dip):
                # Newton is confined there (started past the minimum it would run to the wrong
                # side, or to the return crossing).
                before_min = (slope0 < 0) & (slope1 > 0) & (g_min < 0)
                cross_j = (g[j] >= 0) & ((g_new[j] < 0) | before_min)
                top = jnp.where(before_min, theta_min, one)
                g_top = jnp.where(before_min, g_min, g_new[j])
                denom = jnp.where(cross_j, g[j] - g_top, 1.0)

                def newton(_, theta, j=j, cross_j=cross_j, top=top):
                    gj, dgj = along_j(theta, j)
                    ok = cross_j & (dgj != 0)
                    step = jnp.where(ok, gj / jnp.where(ok, dgj, 1.0), 0.0)
                    return jnp.clip(theta - step, 0.0, top)

                theta = jnp.where(cross_j, top * g[j] / denom, one)
                theta = lax.fori_loop(0, 4, newton, theta)
                thetas.append(jnp.where(cross_j, theta, 2.0))
                hit.append(cross_j)
            crossed = jnp.any(jnp.stack(hit))
            thetas = jnp.stack(thetas)
            index = jnp.argmin(thetas)
            theta = jnp.where(crossed, jnp.min(thetas), 1.0)
            x_hit, v_hit = _taylor(r, theta, dt)
            new_phase, x_jump, v_jump, new_memory = system.jump(
                phase, index, x_hit, v_hit, memory, args
            )
            dt_base_new = system.step_size(new_phase, x_jump, v_jump, new_memory, args).astype(
                dtype
            )
            dt_restart = eps * dt_base_new
            r_jump = _restart(system, new_phase, x_jump, v_jump, new_memory, args, dt_restart)
            h_step = theta * dt
            # Quadrature nodes: forward on the old polynomial up to the crossing, or backward on
            # the corrected one for an ordinary step.
            nodes_x, nodes_v = [], []
            for s in _GL_NODES:
                xf, vf = _taylor(r, theta * s, dt)
                xb, vb = _taylor(r_new, s - 1.0, dt)
                nodes_x.append(jnp.where(crossed, xf, xb))
                nodes_v.append(jnp.where(crossed, vf, vb))

            select = lambda p_, q_: jnp.where(crossed, p_, q_)  # noqa: E731
            out_r = select(r_jump, r_new)
            out_dt = select(dt_restart, dt)
            out_dt_base = select(dt_base_new, k.dt_base)
            out_t_phase = select(k.t_phase + (k.tau + h_step), k.t_phase)
            out_tau = select(jnp.zeros_like(k.tau), k.tau + h_step)
        else:
            crossed = jnp.any(crossing)
            index = jnp.argmax(crossing)
            new_phase, x_jump, v_jump, new_memory = system.jump(
                phase, index, x_new, v_new, memory, args
            )
            h_step = dt
            nodes_x, nodes_v = [], []
            for s in _GL_NODES:
                xb, vb = _taylor(r_new, s - 1.0, dt)
                nodes_x.append(xb)
                nodes_v.append(vb)
            dt_base_new = system.step_size(new_phase, x_jump, v_jump, new_memory, args).astype(
                dtype
            )
            out_r, out_dt = r_new, dt
            out_dt_base = jnp.where(crossed, dt_base_new, k.dt_base)
            out_t_phase = k.t_phase
            out_tau = k.tau + dt

        out_phase = jnp.where(crossed, new_phase, phase).astype(jnp.int32)
        out_memory = jax.tree.map(lambda p_, q_: jnp.where(crossed, p_, q_), new_memory, memory)

        integrand = sum(
            w * system.integrands(phase, xn, vn, memory, args)
            for w, xn, vn in zip(_GL_WEIGHTS, nodes_x, nodes_v, strict=True)
        )
        q = k.q + h_step * integrand

        x_out, v_out = out_r[0], out_r[1] / out_dt
        status = system.status(out_phase, x_out, v_out, out_memory, args).astype(jnp.int32)
        n = k.n + 1
        buffers = k.buffers
        if options.record:
            obs = system.observe(out_phase, x_out, v_out, out_memory, args)
            ts, xs, vs, os_ = buffers
            t_out = out_t_phase + out_tau
            buffers = (
                ts.at[n].set(t_out),
                xs.at[n].set(x_out),
                vs.at[n].set(v_out),
                os_.at[n].set(obs),
            )
        return _Carry(
            t_phase=out_t_phase,
            tau=out_tau,
            r=out_r,
            dt=out_dt,
            dt_base=out_dt_base,
            phase=out_phase,
            memory=out_memory,
            status=status,
            n=n,
            q=q,
            buffers=buffers,
        )

    k = lax.while_loop(cond, body, carry)
    status = jnp.where(k.status == RUNNING, MAX_STEPS_REACHED, k.status)
    x_end, v_end = k.r[0], k.r[1] / k.dt
    t_end = k.t_phase + k.tau
    stop_guard = getattr(system, "stop_guard", None)
    if stop_guard is not None and options.locate_events:
        # The status changed inside the last step (not at an event, which restarts with tau = 0):
        # end the solve where the stop guard crossed zero on that step's polynomial.
        inside = (status != MAX_STEPS_REACHED) & (k.tau > 0)
        x_end, v_end, back, dq = _land_on_stop(system, stop_guard, k, args, inside)
        t_end = t_end - back
        k = k._replace(q=k.q - dq)
        if options.record:
            obs = system.observe(k.phase, x_end, v_end, k.memory, args)
            ts, xs, vs, os_ = k.buffers
            k = k._replace(
                buffers=(
                    ts.at[k.n].set(t_end),
                    xs.at[k.n].set(x_end),
                    vs.at[k.n].set(v_end),
                    os_.at[k.n].set(obs),
                )
            )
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
    return GearSolution(t_end, x_end, v_end, k.phase, k.memory, status, k.n, k.q, *traj)


def _land_on_stop(system, stop_guard, k: _Carry, args, inside: Array):
    r"""Where on the last step the stop guard fell through zero: the fraction $\theta \in [-1, 0]$
    back from the step's end on its corrected Taylor polynomial, by 40 bisection steps on the
    sign (to $10^{-12}$ of the step; the first point where the guard is negative). A stop ends
    a classification (stuck), whose outcome has no derivative to carry, so $\theta$ is not
    differentiated. Returns the state there, the time $-\theta\,\Delta t$ and the integrals
    $\int_\theta^0$ to take back (3-point Gauss–Legendre). Lanes with `inside` False keep the
    step's end."""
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
    integral = sum(
        w * system.integrands(phase, *_taylor(r, theta + span * s, dt), memory, args)
        for w, s in zip(_GL_WEIGHTS, _GL_NODES, strict=True)
    )
    return x, v, span * dt, span * dt * integral
