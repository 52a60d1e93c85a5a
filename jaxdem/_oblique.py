r"""The oblique impact of a sphere on a flat target: Hertz–Tsuji normal force, a tangential law
(`jaxdem._tangential`), rotation, and stick/slip as events of a hybrid system (docs/oblique.md).

**Set-up and signs.** A sphere (radius $R$, mass $m$, moment of inertia $I = jmR^2$, $j = 0.4$
for a solid sphere) meets a flat target with normal approach speed $V_n > 0$, tangential
velocity $V_t$ of its centre along the axis $x$ and spin $\omega_0$; $\omega > 0$ is forward
rolling (top spin) for $V_t > 0$, so the contact point slips with $V_c = V_t - R\omega$. The
tangential force $F_t$ on the sphere acts along $x$ at the contact point:
$m\dot V_t = F_t$, $I\dot\omega = -RF_t$, hence $\dot V_c = (1 + 1/j)F_t/m = 3.5F_t/m$.

**Normal.** $m\ddot\delta = -F_n$, $F_n = K\delta^{3/2} + \alpha_d\sqrt{mK}\,\delta^{1/4}\dot\delta$
(Hertz, `jaxdem._contact.hertz_force`; Tsuji, `tsuji_damping`), $K = \tfrac43E^*R^{1/2}$, with
$\alpha_d$ from a restitution by `damping_from_restitution` (Antypov & Elliott 2011). The
normal force is not clipped (jaxdem's head-on law), so with damping it turns tensile shortly
before $\delta = 0$; the tangential contact ends there (the cap $\mu F_n$ reaches 0).

**Modes** (the hybrid system's phases), with the stored tangential force $F_s$:

- *stick*: $\dot F_s = -k_tV_c + F_s c\,\dot a/a$ (`tangential_force_rate`), total force
  $F_t = F_s - \eta_tV_c$; it slips when $|F_t|$ reaches $\mu F_n$.
- *slip*: $F_t = -\sigma\mu F_n$ ($\sigma = \pm1$ the slip direction); it sticks again when the
  rate at which the stick law would change $|F_t|$ falls below the rate of the cap
  $\tfrac{d}{dt}\mu F_n$ — the continuous limit of the incremental capped update every DEM code
  uses (on loading this is Mindlin's micro-slip, re-sticking before $V_c = 0$).
- *free*: after $F_n$ reaches 0 (damped only), no tangential force until $\delta = 0$.

Each phase is one `diffrax.diffeqsolve` (Tsit5, PID control at `rtol = atol = 1e-10` in
float64, in units where $\delta_{max}$, $V_n$ and $m$ are 1) ended by a `diffrax.Event` on the
minimum of the phase's guards (so the earliest crossing wins), located by bisection of the last
step's dense output (`_locate`); the chain of phases is a `lax.while_loop`. The step-size
control never decides a transition, so the result does not depend on it beyond the tolerance.
Derivatives (forward mode: `jax.jvp`, `jax.jacfwd`) are those of the flow: each phase's
tangent is the solve's tangent to the located event time plus the implicit-function correction
of the event time, $\delta t^* = -(\nabla g\cdot\delta y + \partial_pg\,\delta p)/(\nabla g\cdot f)$,
as in `jaxdem._reference` (differentiating diffrax's event location directly is inaccurate).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from ._params import _check_value, damping_from_restitution
from ._tangential import (
    TangentialLaw,
    effective_shear_modulus,
    normal_effective_modulus,
    radius_rate,
    tangential_force_rate,
    tangential_law,
)

Array = jax.Array

STICK, SLIP, FREE = 0, 1, 2
MODE_NAMES = ("stick", "slip", "free")
#: Bound on the phases of one impact (stick/slip transitions, the turn, the end).
MAX_PHASES = 32
#: Bound on the steps of one phase's solve.
MAX_STEPS = 4096
#: Halvings of the event's step (`_locate`).
BISECTIONS = 64
#: Overlap (in units of $\delta_{max}$) below which a contact entering the free mode has ended.
END_OVERLAP = 1e-9
#: How far below zero a guard may be at a located event (rounding of the root find).
LOCATED = 1e-6
#: The value at which a transition guard that started a mode at zero is armed (`_guards`).
ARM = 1e-9


class _Scaled(NamedTuple):
    r"""The dimensionless problem: lengths in $\delta^* = (5mV_n^2/4K)^{2/5}$ (the undamped
    maximum overlap), velocities in $V_n$, mass $m$; then $K = 5/4$ and
    $k_t = \kappa\delta^{1/2}$ with $\kappa = 7.5\,G^*/E^*$."""

    kappa: Array  # 7.5 G*/E*
    eta: Array  # alpha_d sqrt(5/4): Tsuji coefficient
    mu: Array
    j: Array  # I / (m R^2)
    xt: Array  # tangential damping scale
    mindlin: Array  # 1: k_t follows a; 0: constant at dref
    rl: Array  # rescale on loading
    ru: Array  # rescale on unloading
    dref: Array  # reference overlap of the linear law (units of delta*)
    u0: Array  # V_t / V_n
    w0: Array  # R omega0 / V_n


# ----------------------------------------------------------------------------------------------
# The vector field, the guards and the jumps (dimensionless). State y = (delta, v, u, w, F_s,
# W_damping, W_slip, W_stick): v = d delta/dt, u = V_t, w = R omega; W_slip, W_stick the
# tangential work while slipping and while sticking.


def _pos(x: Array, p: float) -> Array:
    pos = x > 0
    return jnp.where(pos, jnp.where(pos, x, 1.0) ** p, 0.0)


def _normal(y: Array, p: _Scaled) -> tuple[Array, Array]:
    """Total normal force and the Tsuji coefficient $\\eta_n$."""
    d, v = y[0], y[1]
    eta_n = p.eta * _pos(d, 0.25)
    return 1.25 * _pos(d, 1.5) + eta_n * v, eta_n


def _stiffness(y: Array, p: _Scaled) -> Array:
    return p.kappa * jnp.where(p.mindlin > 0, _pos(y[0], 0.5), jnp.sqrt(p.dref))


def _tangential(y: Array, mode: Array, sigma: Array, p: _Scaled) -> Array:
    fn, eta_n = _normal(y, p)
    vc = y[2] - y[3]
    stick = y[4] - p.xt * eta_n * vc
    slip = -sigma * p.mu * fn
    return jnp.where(mode == STICK, stick, jnp.where(mode == SLIP, slip, jnp.zeros_like(fn)))


def _stick_rate(y: Array, fs: Array, p: _Scaled) -> Array:
    vc = y[2] - y[3]
    return tangential_force_rate(fs, _stiffness(y, p), vc, radius_rate(y[0], y[1]), p.rl, p.ru)


def _rhs(y: Array, ctx: Array, p: _Scaled) -> Array:
    mode, sigma = ctx[0], ctx[1]
    fn, eta_n = _normal(y, p)
    ft = _tangential(y, mode, sigma, p)
    vc = y[2] - y[3]
    zero = jnp.zeros_like(ft)
    power = -ft * vc
    return jnp.stack(
        [
            y[1],
            -fn,
            ft,
            -ft / p.j,
            jnp.where(mode == STICK, _stick_rate(y, y[4], p), zero),
            eta_n * y[1] ** 2,
            jnp.where(mode == SLIP, power, zero),
            jnp.where(mode == STICK, power, zero),
        ]
    )


def _slip_guard(y: Array, sigma: Array, p: _Scaled) -> Array:
    r"""$\ge 0$ while slipping: the stick law's rate of $|F_t|$ minus the cap's rate, both along
    the slip flow, with the stored force $F_s = -\sigma\mu F_n + \eta_tV_c$ (continuous $F_t$)."""
    zero = jnp.zeros_like(sigma)
    ctx = jnp.stack([jnp.asarray(SLIP, y.dtype), sigma, zero, zero])
    f = _rhs(y, ctx, p)

    def cap(y_):
        return p.mu * _normal(y_, p)[0]

    def damp(y_):
        return p.xt * _normal(y_, p)[1] * (y_[2] - y_[3])

    (cap_v, cap_rate), (damp_v, damp_rate) = jax.jvp(cap, (y,), (f,)), jax.jvp(damp, (y,), (f,))
    fs = -sigma * cap_v + damp_v
    trial = _stick_rate(y, fs, p) - damp_rate
    return -sigma * trial - cap_rate


def _transition_guard(y: Array, ctx: Array, p: _Scaled) -> Array:
    """The guard of the mode's transition: stick -> slip or slip -> stick."""
    mode, sigma = ctx[0], ctx[1]
    one = jnp.ones_like(y[0])
    fn, _ = _normal(y, p)
    cap, ft = p.mu * fn, jnp.abs(_tangential(y, jnp.asarray(STICK, y.dtype), sigma, p))
    # No force against no cap (first contact; mu = 0 without slip) cannot start a slip.
    g_cap = jnp.where((ft == 0) & (cap <= 0), one, cap - ft)
    g = jnp.where(mode == STICK, g_cap, jnp.where(mode == SLIP, _slip_guard(y, sigma, p), one))
    # At first contact the mode is the leading order's (`_initial_mode`): armed, whatever the
    # rates' limits at delta = 0 (the slip guard's damping terms diverge as delta^(-3/4)).
    return jnp.where(y[0] > 0, g, one)


def _guards(y: Array, ctx: Array, p: _Scaled) -> Array:
    r"""(transition, tensile end, turn, contact end, re-arm): each falls through zero where it
    fires. A transition guard starts a mode at zero (up to rounding); until it has risen to
    `ARM` it is *unarmed* (`ctx[3] = 0`): then it fires at $-$`ARM` (a mode that has to be left
    at once, which also catches a guard that starts slightly negative) and the re-arm guard
    fires at $+$`ARM`, so a guard never masks the others in the minimum."""
    mode, turned, armed = ctx[0], ctx[2], ctx[3]
    one = jnp.ones_like(y[0])
    g = _transition_guard(y, ctx, p)
    g0 = jnp.where(armed > 0, g, g + ARM)
    rearm = jnp.where(armed > 0, one, ARM - g)
    # F_n / delta^(1/4): the same zero as F_n, crossed transversally (damped impacts only).
    tensile = 1.25 * _pos(y[0], 1.25) + p.eta * y[1]
    g1 = jnp.where((mode == FREE) | (p.eta <= 0), one, tensile)
    g2 = jnp.where(turned > 0, one, y[1])
    g3 = jnp.where(y[1] < 0, y[0], one)  # the contact's end (receding; 0 at first contact)
    return jnp.stack([g0, g1, g2, g3, rearm])


# ----------------------------------------------------------------------------------------------
# One phase: diffrax to the first event, with the flow's derivative.


def _tolerance(dtype) -> float:
    return 1e-10 if jnp.finfo(dtype).bits >= 64 else 1e-6


def _diffeqsolve(y0, ctx, p, t1, event: bool):
    tol = _tolerance(y0.dtype)
    ev = None
    if event:

        def cond(t, y, args, **kwargs):
            return jnp.min(_guards(y, *args))

        # The solve stops at the end of the step in which the minimum fell through zero;
        # `_locate` bisects that step's dense output.
        ev = diffrax.Event(cond, direction=False)
    return diffrax.diffeqsolve(
        diffrax.ODETerm(lambda t, y, args: _rhs(y, *args)),
        diffrax.Tsit5(),
        t0=jnp.zeros((), y0.dtype),
        t1=t1,
        dt0=None,
        y0=y0,
        args=(ctx, p),
        saveat=diffrax.SaveAt(t1=True, dense=event),
        stepsize_controller=diffrax.PIDController(rtol=tol, atol=tol),
        event=ev,
        adjoint=diffrax.ForwardMode(),
        max_steps=MAX_STEPS,
        throw=False,
    )


def _locate(sol, ctx: Array, p: _Scaled) -> tuple[Array, Array]:
    """The first zero of the guards' minimum in the last step, by bisection of the dense
    output: the minimum is continuous, positive at the step's start and not at its end, but it
    has a kink where two guards cross within the step (a slip ending at the turn), on which
    Newton's method can land off the root. Returns the time and state at the bracket's upper
    end (the guard has fired there, by less than the resolution of the time)."""
    ts, n = sol.interpolation.ts, sol.interpolation.ts_size
    lo, hi = ts[jnp.maximum(n - 2, 0)], ts[n - 1]

    def bisect(_, bracket):
        lo, hi = bracket
        mid = 0.5 * (lo + hi)
        above = jnp.min(_guards(sol.evaluate(mid), ctx, p)) > 0
        return jnp.where(above, mid, lo), jnp.where(above, hi, mid)

    _, hi = lax.fori_loop(0, BISECTIONS, bisect, (lo, hi))
    return hi, sol.evaluate(hi)


@jax.custom_jvp
def _phase(y0: Array, ctx: Array, p: _Scaled):
    """Integrate one phase to its first event: (duration, end state, guard index, hit)."""
    span = jnp.asarray(1e3, y0.dtype)  # contact lasts ~3 units
    sol = _diffeqsolve(y0, ctx, p, span, event=True)
    event = jnp.asarray(sol.event_mask)
    t_hit, y_hit = _locate(sol, ctx, p)
    t = jnp.where(event, t_hit, sol.ts[-1])
    y = jnp.where(event, y_hit, sol.ys[-1])
    g = _guards(y, ctx, p)
    # An event is where one guard reached zero and none is below it (else: not converged).
    hit = event & (jnp.min(g) > -LOCATED)
    # Ties go to the ends (receding): where the cap vanishes with F_n (no tangential force:
    # mu F_n and |F_t| both 0) the contact's tangential part ends, not a slip.
    receding = y[1] < 0
    index = jnp.where(g[1] <= END_OVERLAP, 1, jnp.argmin(g))
    index = jnp.where(receding & (g[3] <= END_OVERLAP), 3, index)
    index = index.astype(jnp.int32)
    return t, y, index, hit


@_phase.defjvp
def _phase_jvp(primals, tangents):
    y0, ctx, p = primals
    t, y, index, hit = _phase(y0, ctx, p)

    def fixed(y0_, ctx_, p_):
        return _diffeqsolve(y0_, ctx_, p_, t, event=False).ys[-1]

    ys, dys = jax.jvp(fixed, primals, tangents)

    def guard(y_, ctx_, p_):
        return _guards(y_, ctx_, p_)[index]

    _, dg = jax.jvp(guard, (ys, ctx, p), (dys, tangents[1], tangents[2]))
    f = _rhs(ys, ctx, p)
    _, gf = jax.jvp(lambda y_: guard(y_, ctx, p), (ys,), (f,))
    ok = hit & (gf != 0)
    dt = jnp.where(ok, -dg / jnp.where(ok, gf, 1.0), 0.0)
    zero = np.zeros((), dtype=jax.dtypes.float0)
    return (t, y, index, hit), (dt, dys + f * dt, zero, zero)


# ----------------------------------------------------------------------------------------------
# The chain of phases.


class _Loop(NamedTuple):
    t: Array
    y: Array
    ctx: Array  # (mode, sigma, turned, armed)
    done: Array
    ok: Array  # every phase ended on an event
    k: Array
    turn_mode: Array
    restuck: Array  # stuck again after the turn
    d_max: Array


def _initial_mode(p: _Scaled) -> tuple[Array, Array]:
    r"""The mode at first contact, from the leading order as $\delta \to 0$: with damping the cap
    $\mu\eta_n\delta^{1/4}$ outgrows the spring, so it sticks unless the tangential damping
    alone exceeds it ($x_t|V_c| > \mu V_n$); undamped, the Mindlin force grows as
    $c\kappa|V_c|\delta^{3/2}$ ($c = 2/3$ incremental, 1 total) against $\tfrac54\mu\delta^{3/2}$,
    and a constant stiffness always outgrows the cap when $V_c \ne 0$."""
    vc = p.u0 - p.w0
    moving = vc != 0
    c = jnp.where(p.rl > 0, 1.0, 2.0 / 3.0)
    undamped = jnp.where(p.mindlin > 0, c * p.kappa * jnp.abs(vc) > 1.25 * p.mu, moving)
    damped = p.xt * jnp.abs(vc) > p.mu
    slip = jnp.where(p.eta > 0, damped, undamped) | ((p.mu == 0) & moving)
    sigma = jnp.where(vc < 0, -1.0, 1.0)
    return jnp.where(slip, SLIP, STICK).astype(vc.dtype), sigma


def _armed(y: Array, ctx: Array, p: _Scaled) -> Array:
    """1.0 where the mode's transition guard starts at or above `ARM`."""
    return (_transition_guard(y, ctx, p) >= ARM).astype(y.dtype)


def _jump(c: _Loop, t: Array, y: Array, index: Array, p: _Scaled) -> _Loop:
    mode, sigma, turned, armed = c.ctx[0], c.ctx[1], c.ctx[2], c.ctx[3]
    ft_stick = _tangential(y, jnp.asarray(STICK, y.dtype), sigma, p)
    _, eta_n = _normal(y, p)
    vc = y[2] - y[3]
    transition = index == 0
    to_slip = transition & (mode == STICK)
    to_stick = transition & (mode == SLIP)
    new_sigma = jnp.where(to_slip, jnp.where(ft_stick > 0, -1.0, 1.0), sigma)
    fs = jnp.where(to_stick, -sigma * p.mu * _normal(y, p)[0] + p.xt * eta_n * vc, y[4])
    y = y.at[4].set(fs)
    new_mode = jnp.where(to_slip, SLIP, jnp.where(to_stick, STICK, mode))
    new_mode = jnp.where(index == 1, FREE, new_mode)
    turn = index == 2
    done = (index == 3) | ((index == 1) & (y[0] <= END_OVERLAP))
    ctx = jnp.stack([new_mode.astype(y.dtype), new_sigma, jnp.where(turn, 1.0, turned), armed])
    armed = jnp.where(transition, _armed(y, ctx, p), jnp.where(index == 4, 1.0, armed))
    return c._replace(
        t=t,
        y=y,
        ctx=ctx.at[3].set(armed),
        done=done,
        turn_mode=jnp.where(turn, mode, c.turn_mode),
        restuck=c.restuck | (to_stick & (turned > 0)),
        d_max=jnp.where(turn, y[0], c.d_max),
    )


def _solve_scaled(p: _Scaled) -> _Loop:
    """The whole impact, dimensionless: the chain of phase solves."""
    dtype = p.u0.dtype
    mode0, sigma0 = _initial_mode(p)
    y0 = jnp.zeros((8,), dtype).at[1].set(1.0).at[2].set(p.u0).at[3].set(p.w0)
    zero = jnp.zeros((), dtype)
    ctx0 = jnp.stack([mode0, sigma0, zero, zero])
    c0 = _Loop(
        t=zero,
        y=y0,
        ctx=ctx0.at[3].set(_armed(y0, ctx0, p)),
        done=jnp.asarray(False),
        ok=jnp.asarray(True),
        k=jnp.zeros((), jnp.int32),
        turn_mode=mode0,
        restuck=jnp.asarray(False),
        d_max=zero,
    )

    def cond(c: _Loop):
        return ~c.done & c.ok & (c.k < MAX_PHASES)

    def body(c: _Loop) -> _Loop:
        dt, y, index, hit = _phase(c.y, c.ctx, p)
        nxt = _jump(c, c.t + dt, y, index, p)
        return nxt._replace(ok=hit, k=c.k + 1)

    return lax.while_loop(cond, body, c0)


_solve_scaled_jit = jax.jit(_solve_scaled)
_solve_batch_jit = jax.jit(jax.vmap(_solve_scaled))


def _solve(p: _Scaled) -> _Loop:
    """One impact (scalar fields), or a batch over the broadcast shape of the fields (one
    vmapped program: its lanes run together)."""
    shape = jnp.broadcast_shapes(*(jnp.shape(x) for x in p))
    if shape == ():
        return _solve_scaled_jit(p)
    flat = _Scaled(*(jnp.broadcast_to(x, shape).reshape(-1) for x in p))
    end = _solve_batch_jit(flat)
    return jax.tree.map(lambda a: a.reshape(shape + a.shape[1:]), end)


# ----------------------------------------------------------------------------------------------
# The public solve.


class ObliqueOutcome(NamedTuple):
    r"""What one oblique impact returns (SI; angles in degrees; velocities after the impact).

    - `normal_restitution` $e = V'_n/V_n$; `tangential_restitution` $e_t = V'_t/V_t$ of the
      centre (NaN where $V_t = 0$: undefined).
    - `angular_velocity` $\omega'$ (rad/s, $> 0$ forward rolling for $V_t > 0$).
    - `contact_point_velocity_ratio` $V'_c/V_c$, $V_c = V_t - R\omega$ (NaN where $V_c = 0$).
    - `rebound_angle` $\arctan(V'_t/V'_n)$ of the centre; `contact_rebound_angle`
      $\arctan(V'_c/V'_n)$ of the contact point (deg).
    - `sliding`: the contact slid from the maximum compression to the end without sticking
      again (gross sliding in the restitution; a Mindlin contact always slips in its last
      instants, where the cap vanishes, so that alone does not count).
    - `normal_velocity` $V'_n$, `tangential_velocity` $V'_t$ (m/s); `contact_time` (s);
      `max_overlap` $\delta_{max}$ (m); `max_elastic_force` $K\delta_{max}^{3/2}$ (N, the peak
      force when undamped).
    - energies (J): `energy_initial`, `energy_final` (kinetic, translation + rotation),
      `energy_damping` $W_d = \int\eta_n\dot\delta^2dt$ (Tsuji, normal), `energy_friction`
      $W_f = \int -F_tV_c\,dt$ over the contact: all the tangential work, lost, since the
      tangential spring is unloaded when the contact ends (Coulomb sliding, the history
      rules' non-conservation, tangential damping); `energy_slip`, the part done while
      slipping (either part alone may be negative: energy stored while sticking is returned
      while the shrinking cap pins the force); `energy_residual`
      $(E_{in} - E_{out} - W_d - W_f)/E_{in}$, the integration error.
    - `converged`: every phase ended on its event within the budgets; `n_phases`.
    """

    normal_restitution: Array
    tangential_restitution: Array
    angular_velocity: Array
    contact_point_velocity_ratio: Array
    rebound_angle: Array
    contact_rebound_angle: Array
    sliding: Array
    normal_velocity: Array
    tangential_velocity: Array
    contact_time: Array
    max_overlap: Array
    max_elastic_force: Array
    energy_initial: Array
    energy_final: Array
    energy_damping: Array
    energy_friction: Array
    energy_slip: Array
    energy_residual: Array
    converged: Array
    n_phases: Array


def _check(name: str, x: Any, test: Any, allowed: str) -> None:
    _check_value(name, x, test, allowed)


def _damping(restitution: Any, alpha_d: Any) -> Array:
    if restitution is not None and alpha_d is not None:
        raise ValueError("give restitution or alpha_d, not both")
    if restitution is not None:
        _check("restitution", restitution, lambda e: (e > 0) & (e <= 1), "in (0, 1]")
        return damping_from_restitution(restitution)
    if alpha_d is None:
        return jnp.zeros(())
    _check("alpha_d", alpha_d, lambda a: (a >= 0) & (a < math.sqrt(5.0)), "in [0, sqrt(5))")
    return jnp.asarray(alpha_d, dtype=float)


def _check_material(radius, density, youngs_modulus, poisson_ratio, target_e, target_nu, j):
    _check("radius", radius, lambda r: r > 0, "> 0 m")
    _check("density", density, lambda r: r > 0, "> 0 kg/m^3")
    _check("youngs_modulus", youngs_modulus, lambda e: e > 0, "> 0 Pa")
    _check("poisson_ratio", poisson_ratio, lambda n: (n >= 0) & (n < 0.5), "in [0, 0.5)")
    v = np.asarray(target_e, dtype=float) if not isinstance(target_e, jax.core.Tracer) else None
    if v is not None and not np.all(v > 0):  # inf (rigid) allowed
        raise ValueError(f"target_youngs_modulus must be > 0 Pa (inf: rigid), got {v}")
    _check("target_poisson_ratio", target_nu, lambda n: (n >= 0) & (n < 0.5), "in [0, 0.5)")
    _check("inertia_factor", j, lambda x: x > 0, "> 0 (0.4: solid sphere)")


def oblique_impact_components(
    normal_velocity: Any,
    tangential_velocity: Any,
    friction: Any,
    *,
    radius: Any,
    density: Any,
    youngs_modulus: Any,
    poisson_ratio: Any,
    target_youngs_modulus: Any = math.inf,
    target_poisson_ratio: Any = None,
    restitution: Any = None,
    alpha_d: Any = None,
    omega0: Any = 0.0,
    inertia_factor: Any = 0.4,
    tangential: str | TangentialLaw | None = None,
) -> ObliqueOutcome:
    r"""Oblique impact of a sphere on a flat target from the velocity components: normal
    approach $V_n > 0$ and tangential $V_t$ of the centre (m/s), spin `omega0` (rad/s),
    friction $\mu \ge 0$. Material: `radius` (m), `density` (kg/m³), `youngs_modulus` (Pa),
    `poisson_ratio`; the target's `target_youngs_modulus` (Pa, `inf`: rigid, the default) and
    `target_poisson_ratio` (default the particle's). Normal damping from `restitution`
    ($0 < e \le 1$, exact for Hertz–Tsuji) or `alpha_d`; neither: elastic. `inertia_factor`
    $j = I/(mR^2)$; `tangential`: a law name or `TangentialLaw` (`jaxdem._tangential`).

    jit-, vmap- and forward-mode differentiable in every numerical input; concrete inputs are
    validated (`ValueError` naming the parameter)."""
    law = tangential_law(tangential)
    nu2 = poisson_ratio if target_poisson_ratio is None else target_poisson_ratio
    _check("normal_velocity", normal_velocity, lambda v: v > 0, "> 0 m/s")
    _check("tangential_velocity", tangential_velocity, lambda v: np.isfinite(v), "finite (m/s)")
    _check("friction", friction, lambda m: m >= 0, ">= 0")
    _check("omega0", omega0, lambda w: np.isfinite(w), "finite (rad/s)")
    _check_material(radius, density, youngs_modulus, poisson_ratio, target_youngs_modulus, nu2,
                    inertia_factor)  # fmt: skip
    alpha = _damping(restitution, alpha_d)
    vn = jnp.asarray(normal_velocity, dtype=float)
    r = jnp.asarray(radius, dtype=float)
    mass = (4.0 / 3.0) * math.pi * jnp.asarray(density) * r**3
    e_star = normal_effective_modulus(youngs_modulus, poisson_ratio, target_youngs_modulus, nu2)
    g_star = effective_shear_modulus(youngs_modulus, poisson_ratio, target_youngs_modulus, nu2)
    k = (4.0 / 3.0) * e_star * jnp.sqrt(r)
    d_star = (1.25 * mass * vn**2 / k) ** 0.4
    mindlin, rl, ru = law.coefficients()
    a_ref = law.reference_radius
    dref = jnp.ones_like(d_star) if a_ref is None else a_ref**2 / (r * d_star)
    dtype = jnp.result_type(vn, d_star)
    p = _Scaled(
        *(
            jnp.asarray(x, dtype)
            for x in (
                7.5 * g_star / e_star,
                alpha * math.sqrt(1.25),
                friction,
                inertia_factor,
                law.damping,
                mindlin,
                rl,
                ru,
                dref,
                jnp.asarray(tangential_velocity) / vn,
                r * jnp.asarray(omega0) / vn,
            )
        )
    )
    end = _solve(p)
    return _outcome(end, p, vn, tangential_velocity, omega0, r, mass, d_star, k)


def _outcome(end: _Loop, p: _Scaled, vn, vt, omega0, r, mass, d_star, k) -> ObliqueOutcome:
    y = end.y
    # The changes, added to the inputs (a contact that never slips returns them exactly).
    u0, w0 = jnp.asarray(vt, y.dtype), r * jnp.asarray(omega0, y.dtype)
    v_n = -y[..., 1] * vn
    u, w = u0 + (y[..., 2] - p.u0) * vn, w0 + (y[..., 3] - p.w0) * vn
    vc0, vc = u0 - w0, u - w
    nan = jnp.full_like(u, jnp.nan)
    e_in = 0.5 * (1.0 + p.u0**2 + p.j * p.w0**2)
    e_out = 0.5 * (y[..., 1] ** 2 + y[..., 2] ** 2 + p.j * y[..., 3] ** 2)
    unit = mass * vn**2
    residual = (e_in - e_out - y[..., 5] - y[..., 6] - y[..., 7]) / e_in
    sliding = (end.turn_mode == SLIP) & ~end.restuck
    return ObliqueOutcome(
        normal_restitution=-y[..., 1],
        tangential_restitution=jnp.where(u0 != 0, u / jnp.where(u0 != 0, u0, 1.0), nan),
        angular_velocity=jnp.asarray(omega0, y.dtype) + (y[..., 3] - p.w0) * vn / r,
        contact_point_velocity_ratio=jnp.where(vc0 != 0, vc / jnp.where(vc0 != 0, vc0, 1.0), nan),
        rebound_angle=jnp.degrees(jnp.arctan2(u, v_n)),
        contact_rebound_angle=jnp.degrees(jnp.arctan2(vc, v_n)),
        sliding=sliding,
        normal_velocity=v_n,
        tangential_velocity=u,
        contact_time=end.t * d_star / vn,
        max_overlap=end.d_max * d_star,
        max_elastic_force=k * (end.d_max * d_star) ** 1.5,
        energy_initial=e_in * unit,
        energy_final=e_out * unit,
        energy_damping=y[..., 5] * unit,
        energy_friction=(y[..., 6] + y[..., 7]) * unit,
        energy_slip=y[..., 6] * unit,
        energy_residual=residual,
        converged=end.done & end.ok,
        n_phases=end.k,
    )


def oblique_impact(
    speed: Any,
    angle: Any,
    friction: Any,
    **kwargs: Any,
) -> ObliqueOutcome:
    r"""Oblique impact at `speed` $|V|$ (m/s) of the centre and incidence `angle` $\theta$ from the
    normal (degrees, $0 \le \theta < 90$): $V_n = |V|\cos\theta$, $V_t = |V|\sin\theta$.
    The other arguments as `oblique_impact_components`."""
    _check("speed", speed, lambda v: v > 0, "> 0 m/s")
    _check("angle", angle, lambda a: (a >= 0) & (a < 90), "in [0, 90) degrees from the normal")
    theta = jnp.radians(jnp.asarray(angle, dtype=float))
    s = jnp.asarray(speed, dtype=float)
    return oblique_impact_components(s * jnp.cos(theta), s * jnp.sin(theta), friction, **kwargs)
