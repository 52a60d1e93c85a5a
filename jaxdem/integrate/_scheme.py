r"""Gear's scheme: the Nordsieck vector, the step size, the integrals, and the types of a solve.

The predictor is the Pascal-triangle (Taylor) matrix, the corrector Gear's coefficients
(Allen & Tildesley 1987, §3.2 and Table E.1); `graded_step` grades the step towards a system's
singular points and ramps it after a restart (`jaxdem.integrate._gear` has the whole scheme).
"""

from __future__ import annotations

import dataclasses
import enum
from typing import Any, NamedTuple, Protocol

import jax
import jax.numpy as jnp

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

    # Optional attribute `guards_at_once`: True to screen and locate the guards as one vector,
    # for a system with many costly guards: the batched screen takes the guards and their slopes
    # at each end of a step from one tangent of the guard vector (`guards_along`, the end's on
    # the corrected polynomial), and the landing runs one elementwise `locate_crossing`, the
    # guards vmapped over their fractions of the step, so that they are traced once per site,
    # not once per guard. The same iterations.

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
