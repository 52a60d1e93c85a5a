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
slowest one ends) and forward-mode differentiable; jaxdem gets reverse mode from it by a
`custom_vjp` (`jaxdem._impact`).
"""

from __future__ import annotations

import dataclasses
import enum
import functools
from typing import Any, NamedTuple, Protocol

import jax
import jax.numpy as jnp
from jax import lax

Array = jax.Array

#: Gear's corrector coefficients for velocity-dependent forces (Allen & Tildesley 1987, Table E.1).
GEAR_CORRECTOR = (3.0 / 16.0, 251.0 / 360.0, 1.0, 11.0 / 18.0, 1.0 / 6.0, 1.0 / 60.0)
#: ... and for forces that depend on position only.
GEAR_CORRECTOR_POSITION_ONLY = (3.0 / 20.0, 251.0 / 360.0, 1.0, 11.0 / 18.0, 1.0 / 6.0, 1.0 / 60.0)


class SolveStatus(enum.IntEnum):
    """The integrator's own status codes; a system's `status` adds its positive ones."""

    RUNNING = 0  #: the solve goes on
    MAX_STEPS_REACHED = -1  #: `max_steps` ran out before the system said stop


RUNNING = SolveStatus.RUNNING
MAX_STEPS_REACHED = SolveStatus.MAX_STEPS_REACHED

# Three-point Gauss–Legendre rule on [0, 1] (exact for degree 5).
_GL_NODES = (0.5 - 0.5 * 0.6**0.5, 0.5, 0.5 + 0.5 * 0.6**0.5)
_GL_WEIGHTS = (5.0 / 18.0, 8.0 / 18.0, 5.0 / 18.0)

#: Bisection steps for a guard's minimum along a step, and safeguarded Newton steps for its
#: crossing.
_MINIMUM_BISECTIONS = 12
_CROSSING_NEWTON = 6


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

    # Optional attribute `antiderivatives`: None, or a function of (phase, tau, x, v, memory,
    # args) -> shape (n_integrands,) whose rate along every solution inside a phase is
    # `integrands`; `tau` is the time since Gear's last restart (it evaluates the function on
    # both sides of every restart, so only its rate matters, and float32 keeps short times).
    # Gear then takes the integrals as its differences between the ends of each phase (exact,
    # no quadrature).

    # Optional attribute `stop_guard`: None, or a function of (phase, x, v, memory, args) that
    # falls through zero where `status` becomes non-zero within a phase (no event). Gear then
    # ends the solve exactly there (`land_on_stop`).

    # Optional attribute `n_phases`: None, or the number of phases, coded exactly
    # 0 .. n_phases - 1, where `acceleration`, `guards`, `singular_time` and `status` also
    # accept the phase as a Python int. A lane solved alone then evaluates its cheap step and
    # its status in its own phase only (`lax.switch`, `gear_solve_batch`); the landing still
    # evaluates every phase.


@dataclasses.dataclass(frozen=True)
class GearOptions:
    """Settings of `gear_solve`, static but for two that may also be traced scalars (so that
    one compiled solve serves every step count, as `jaxdem.impact`'s does):

    - `max_steps`: bound on the number of steps (the loop's trip count); a Python int when
      recording (it sizes the trajectory buffers).
    - `locate_events`: land on guard crossings and restart (default) or not (classic).
    - `grading_width`: $w$, the width of the graded zone at a singular point, in base steps.
    - `grading_power`: $q$, the algebraic grading exponent ($t_k = w(k/K)^q$).
    - `ramp`: $\\kappa$, the step's fraction of the time since a restart.
    - `min_fraction`: $\\varepsilon$, the smallest step as a fraction of the base step.
    - `record`: keep the trajectory (t, x, v, observe) of every step.
    - `corrector`: the six corrector coefficients.
    """

    max_steps: int | Array = 100_000
    locate_events: bool = True
    grading_width: float | Array = 40.0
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


class Crossing(NamedTuple):
    """Where along a step guard `index` first crosses zero: `theta` in [0, 1] (1 if none)."""

    crossed: Array
    index: Array
    theta: Array


class _StepEnd(NamedTuple):
    """The state a step hands to the next one, and what it adds to the integrals."""

    r: Array
    dt: Array
    dt_base: Array
    t_phase: Array
    tau: Array
    phase: Array
    memory: Any
    dq: Array


# ----------------------------------------------------------------------------------------------
# The Nordsieck vector.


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


# ----------------------------------------------------------------------------------------------
# The named pieces of one step.


def _grading(frac: Array, p: float) -> Array:
    """`frac ** p` for frac > 0, by square roots for the usual exponents (`pow` costs several
    times a square root on CPUs, and this runs at every step)."""
    if p == 0.75:
        root = jnp.sqrt(frac)
        return root * jnp.sqrt(root)
    if p == 0.5:
        return jnp.sqrt(frac)
    return frac**p


def graded_step(system, k: _Carry, args, options: GearOptions) -> Array:
    """The step size: the phase's base step, graded towards the system's singular points and
    ramped after a restart (module docstring)."""
    phase, memory = k.phase, k.memory
    x, v = k.r[0], k.r[1] / k.dt
    eps = options.min_fraction
    tau_s = system.singular_time(phase, x, v, memory, args)
    width = options.grading_width * k.dt_base
    q = options.grading_power
    # The first step of the graded mesh, w (q w / dt_base)^{-q}: a constant times the width.
    first = width * (q * options.grading_width) ** (-q)
    # The mesh moves with the events, so it is differentiated too (smoothly: no NaN at 0).
    frac = jnp.minimum(tau_s, width) / width
    pos = frac > 0
    dt_s = k.dt_base * jnp.where(pos, _grading(jnp.where(pos, frac, 1.0), 1.0 - 1.0 / q), 0.0)
    dt_r = options.ramp * k.tau
    return jnp.clip(jnp.minimum(dt_s, dt_r), jnp.minimum(first, eps * k.dt_base), k.dt_base)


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


def first_crossing(system, k: _Carry, r: Array, dt: Array, g: Array, g_new: Array, args):
    """The earliest guard crossing of the step with Nordsieck vector `r` (`locate_crossing`
    for every guard of the phase)."""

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


def _exact(system) -> bool:
    """Whether the system gives its integrals exactly (`antiderivatives`)."""
    return getattr(system, "antiderivatives", None) is not None


def _jump_integrals(system, k: _Carry, crossed, left, entered, args) -> Array:
    r"""What a jump adds to the carried integrals: $\Phi$ of the phase left, at `left` =
    (time since the restart, x, v), minus $\Phi$ of the phase entered, at `entered` = (phase,
    time since the restart, x, v, memory) — the state the path goes on from."""
    tau, x, v = left
    phase, tau_new, x_new, v_new, memory = entered
    before = system.antiderivatives(k.phase, tau, x, v, k.memory, args)
    after = system.antiderivatives(phase, tau_new, x_new, v_new, memory, args)
    return jnp.where(crossed, before - after, 0.0)


def _step_quadrature(system, k: _Carry, r_new, dt, args) -> Array:
    """The integrals over an ordinary step: quadrature backward on its corrected polynomial."""
    nodes = [_taylor(r_new, s - 1.0, dt) for s in _GL_NODES]
    nodes = ([n[0] for n in nodes], [n[1] for n in nodes])
    return quadrature(system, k.phase, k.memory, nodes, dt, args)


def _integrals(system, k: _Carry, tau, x, v, args) -> Array:
    r"""The integrals at the end of a solve at (x, v), `tau` after the last restart: with
    `antiderivatives`, the carried sum plus the open phase's $\Phi$ there; otherwise the
    quadrature's sum."""
    if _exact(system):
        return k.q + system.antiderivatives(k.phase, tau, x, v, k.memory, args)
    return k.q


def quadrature(system, phase, memory, nodes, h_step, args) -> Array:
    """$\\int$ of the system's integrands over the step (3-point Gauss–Legendre at `nodes`)."""
    nodes_x, nodes_v = nodes
    integrand = sum(
        w * system.integrands(phase, xn, vn, memory, args)
        for w, xn, vn in zip(_GL_WEIGHTS, nodes_x, nodes_v, strict=True)
    )
    return h_step * integrand


def _record(system, buffers: tuple, n: Array, t, x, v, phase, memory, args) -> tuple:
    """Write entry `n` of the trajectory buffers."""
    obs = system.observe(phase, x, v, memory, args)
    ts, xs, vs, os_ = buffers
    return (ts.at[n].set(t), xs.at[n].set(x), vs.at[n].set(v), os_.at[n].set(obs))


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


# ----------------------------------------------------------------------------------------------
# The solve.


def _initial_carry(system, options, x0, v0, phase0, memory0, args, buffers) -> _Carry:
    """The loop state at the start of a solve: the first (graded) step of the starting phase,
    the restart polynomial, the status, no steps taken and no integrals yet."""
    dtype = x0.dtype
    dt_base0 = system.step_size(phase0, x0, v0, memory0, args).astype(dtype)
    dt0 = options.min_fraction * dt_base0
    t0 = jnp.zeros((), dtype)
    q0 = jnp.zeros((system.n_integrands,), dtype)
    if _exact(system):  # the carried sum holds minus the open phase's value at its start
        q0 = -system.antiderivatives(phase0, t0, x0, v0, memory0, args).astype(dtype)
    return _Carry(
        t_phase=t0,
        tau=t0,
        r=_restart(system, phase0, x0, v0, memory0, args, dt0),
        dt=dt0,
        dt_base=dt_base0,
        phase=phase0,
        memory=memory0,
        status=system.status(phase0, x0, v0, memory0, args).astype(jnp.int32),
        n=jnp.zeros((), jnp.int32),
        q=q0,
        buffers=buffers,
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


# ----------------------------------------------------------------------------------------------
# The batched solve: screen every lane cheaply, land only the few that need it.


def needs_landing(system, k: _Carry, r, dt, g, g_new, args) -> Array:
    """Whether a step may hold a guard crossing: a guard that starts $\\ge 0$ and ends $< 0$,
    or one that falls at the start of the step and rises at its end (an interior minimum, the
    only way it can dip below zero and return). Two slopes per guard along the step's
    polynomial; `locate_crossing` does the rest, for the lanes this flags."""

    def slope(theta, j):
        def guard(th):
            return system.guards(k.phase, *_taylor(r, th, dt), k.memory, args)[j]

        return jax.jvp(guard, (theta,), (jnp.ones_like(theta),))[1]

    one = jnp.ones_like(dt)
    flags = []
    for j in range(system.n_guards):
        dips = (slope(0.0 * one, j) < 0) & (slope(one, j) > 0)
        flags.append((g[j] >= 0) & ((g_new[j] < 0) | dips))
    return jnp.any(jnp.stack(flags))


def _ordinary_end(system, k: _Carry, r_new, dt, args) -> _StepEnd:
    """The end of a step that crossed nothing: the corrected step (and, without
    `antiderivatives`, its quadrature)."""
    dq = jnp.zeros_like(k.q) if _exact(system) else _step_quadrature(system, k, r_new, dt, args)
    return _StepEnd(
        r=r_new,
        dt=dt,
        dt_base=k.dt_base,
        t_phase=k.t_phase,
        tau=k.tau + dt,
        phase=k.phase,
        memory=k.memory,
        dq=dq,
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
    c = jnp.asarray(options.corrector, dtype).reshape((6,))
    # A lane alone runs unbatched, its cheap step and status in its own phase only (`_by_phase`).
    alone = n_lanes == 1
    lanes = _one_lane if alone else jax.vmap
    in_phase = functools.partial(_by_phase, system) if alone else (lambda method: method)

    def init(x0_, v0_, phase0_, memory0_, args_):
        return _initial_carry(system, options, x0_, v0_, phase0_, memory0_, args_, ())

    def take(tree, idx):
        return jax.tree.map(lambda a: jnp.take(a, idx, axis=0), tree)

    first = jnp.arange(n_lanes)
    inputs = (x0, v0, phase0, memory0, args)
    carry = lanes(init)(*take(inputs, first))
    lane_args = take(args, first)

    @in_phase
    def cheap_in(phase, k: _Carry, args_):
        """A lane's step up to the screen: step size, predict, evaluate, correct, guards."""
        k = k._replace(phase=phase)
        x, v = k.r[0], k.r[1] / k.dt
        g = system.guards(k.phase, x, v, k.memory, args_)
        dt = graded_step(system, k, args_, options)
        r = _rescale(k.r, dt / k.dt)
        p = _predict(r)
        a_new = system.acceleration(k.phase, p[0], p[1] / dt, k.memory, args_)
        r_new = p + c * (a_new * dt**2 / 2 - p[2])
        g_new = system.guards(k.phase, r_new[0], r_new[1] / dt, k.memory, args_)
        flag = needs_landing(system, k, r, dt, g, g_new, args_)
        return r, dt, r_new, g, g_new, flag

    def cheap(k: _Carry, args_):
        return cheap_in(k.phase, k, args_)

    status_in = in_phase(lambda *a: system.status(*a).astype(jnp.int32))

    def landed(k: _Carry, r, dt, r_new, g, g_new, args_) -> _StepEnd:
        crossing = first_crossing(system, k, r, dt, g, g_new, args_)
        return land(system, k, r, r_new, dt, crossing, args_, options)

    def finish(k: _Carry, end: _StepEnd, advance, args_) -> _Carry:
        q = k.q + end.dq
        x_out, v_out = end.r[0], end.r[1] / end.dt
        status = status_in(end.phase, x_out, v_out, end.memory, args_)
        new = _Carry(
            end.t_phase, end.tau, end.r, end.dt, end.dt_base, end.phase, end.memory,
            status, k.n + 1, q, (),
        )  # fmt: skip
        return jax.tree.map(lambda a, b: jnp.where(advance, a, b), new, k)

    def step(k: _Carry, args) -> _Carry:
        active = (k.status == RUNNING) & (k.n < options.max_steps)
        r, dt, r_new, g, g_new, flag = lanes(cheap)(k, args)
        flag = flag & active
        ends = lanes(lambda k_, r_, dt_, a_: _ordinary_end(system, k_, r_, dt_, a_))(
            k, r_new, dt, args
        )

        if capacity < n_lanes:
            # The flagged lanes landed this iteration (the rest wait for the next one): found
            # once, outside the cond (a cumulative sum over the lanes, which XLA does not share
            # between the cond's branch and the code after it).
            idx = jnp.nonzero(flag, size=capacity, fill_value=n_lanes)[0]

            def with_landing(ends):
                safe = jnp.minimum(idx, n_lanes - 1)
                sub = lanes(landed)(
                    take(k, safe), r[safe], dt[safe], r_new[safe], g[safe], g_new[safe],
                    take(args, safe),
                )  # fmt: skip
                return jax.tree.map(
                    lambda all_, part: all_.at[idx].set(part, mode="drop"), ends, sub
                )

            served = jnp.zeros((n_lanes,), bool).at[idx].set(True, mode="drop")
            advance = active & (~flag | served)
        else:
            # Room for every lane (one lane alone): land the flagged ones in place, no gather.

            def with_landing(ends):
                sub = lanes(landed)(k, r, dt, r_new, g, g_new, args)
                return jax.tree.map(lambda all_, part: _where_lanes(flag, part, all_), ends, sub)

            advance = active

        ends = lax.cond(jnp.any(flag), with_landing, lambda e: e, ends)
        return lanes(finish)(k, ends, advance, args)

    def end_of(k_: _Carry, args_):
        status = jnp.where(k_.status == RUNNING, MAX_STEPS_REACHED, k_.status)
        x_end, v_end = k_.r[0], k_.r[1] / k_.dt
        tau_end = k_.tau
        stop_guard = getattr(system, "stop_guard", None)
        if stop_guard is not None:
            inside = (status != MAX_STEPS_REACHED) & (k_.tau > 0)
            x_end, v_end, back, dq = land_on_stop(system, stop_guard, k_, args_, inside)
            tau_end, k_ = tau_end - back, k_._replace(q=k_.q - dq)
        t_end = k_.t_phase + tau_end
        q = _integrals(system, k_, tau_end, x_end, v_end, args_)
        empty = jnp.zeros((0,), dtype)
        return GearSolution(
            t_end, x_end, v_end, k_.phase, k_.memory, status, k_.n, q, empty, empty, empty, empty
        )

    def running(k: _Carry):
        return (k.status == RUNNING) & (k.n < options.max_steps)

    if not queue:
        k = lax.while_loop(lambda k: jnp.any(running(k)), lambda k: step(k, lane_args), carry)
        return lanes(end_of)(k, lane_args)

    # The work queue: `item` is the input each lane works on (-1: idle), `nxt` the next one.
    # Solves end far more rarely than steps need landing: a small hand-over buffer.
    handovers = max(1, n_lanes // 16)
    out = jax.eval_shape(lambda: lanes(end_of)(carry, lane_args))
    out = jax.tree.map(lambda a: jnp.zeros((n_items,) + a.shape[1:], a.dtype), out)

    def hand_over(state):
        k, lane_args, item, nxt, out = state
        done = ~running(k) & (item >= 0)
        idx = jnp.nonzero(done, size=handovers, fill_value=n_lanes)[0]
        safe = jnp.minimum(idx, n_lanes - 1)
        ends = lanes(end_of)(take(k, safe), take(lane_args, safe))
        slot = jnp.where(idx < n_lanes, item[safe], n_items)
        out = jax.tree.map(lambda o, e: o.at[slot].set(e, mode="drop"), out, ends)
        # Served lanes take the next inputs, in order; those past the end go idle. Only the
        # served lanes start a new solve (`init` costs a few force evaluations per lane).
        new_item = nxt + jnp.arange(handovers)
        refill = (idx < n_lanes) & (new_item < n_items)
        source = jnp.clip(new_item, 0, n_items - 1)
        fresh = lanes(init)(*take(inputs, source))
        dest = jnp.where(refill, idx, n_lanes)
        k = jax.tree.map(lambda o, f: o.at[dest].set(f, mode="drop"), k, fresh)
        lane_args = jax.tree.map(
            lambda o, f: o.at[dest].set(f, mode="drop"), lane_args, take(args, source)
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
            ended = jnp.sum(~running(k_) & (item >= 0))
            return jnp.any(running(k_)) & (ended < handovers)

        k = lax.while_loop(stepping, lambda k_: step(k_, lane_args), k)
        return hand_over((k, lane_args, item, nxt, out))

    state = (carry, lane_args, first, jnp.asarray(n_lanes), out)
    state = lax.while_loop(lambda s_: jnp.any(s_[2] >= 0), body, state)
    return state[4]
