r"""The oblique impact's hybrid system, shared by its two solves: the dimensionless coefficients,
the vector field $dy/ds$ of the state $y = (x, v, u, w, F_s, W_{damping}, W_{slip}, W_{stick}, t)$,
the six guards with their arming, the start and the jumps (`ObliqueEnd`).

The physics, the units and the sign conventions are in `jaxdem.integrate._oblique`'s docstring
and docs/model.md §9; the diffrax chain of phases is `jaxdem.integrate._oblique`, the Gear solve
`jaxdem.integrate._oblique_gear`.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from .._runtime.threads import lane_bucket
from ..contact import tangential_force_rate
from ._oblique_normal import (
    HERTZ,
    JKR,
    cap,
    clock,
    coordinate_rate,
    escape_energy,
    exit_distance,
    normal,
    overlap,
    radius,
    scaled_radius_rate,
    start_coordinate,
)
from ._oblique_normal import elastic as elastic_force

Array = jax.Array

STICK, SLIP, FREE = 0, 1, 2
MODE_NAMES = ("stick", "slip", "free")
#: Overlap (in units of $\delta_{max}$) below which a contact entering the free mode has ended.
END_OVERLAP = 1e-9
#: How far below zero a guard may be at a located event (rounding of the root find), float64;
#: in float32 `LOCATED_32` (the guards' terms are of order one, their rounding ~1e-6 and, near
#: first contact where the Tsuji terms grow as delta^(-3/4), more).
LOCATED, LOCATED_32 = 1e-6, 1e-4
#: The value at which a transition guard that started a mode at zero is armed (`_guards`),
#: float64; in float32 `ARM_32`, above the guards' rounding (~1e-6: at 1e-9 a re-stick's stick
#: guard rounds below -ARM at once, and the solve chatters between the modes at one instant).
ARM, ARM_32 = 1e-9, 1e-5


def _arm(dtype) -> float:
    """`ARM` for `dtype`."""
    return ARM if jnp.finfo(dtype).bits >= 64 else ARM_32


class ObliqueCoefficients(NamedTuple):
    r"""The dimensionless problem: lengths in $\delta^* = (5mV_n^2/4K)^{2/5}$ (the undamped
    maximum overlap), velocities in $V_n$, mass $m$; then $K = 5/4$ and
    $k_t = \kappa\tilde a$ with $\kappa = 7.5\,G^*/E^*$, $\tilde a = a/(R\delta^*)^{1/2}$
    ($\delta^{1/2}$ for Hertz and DMT). `law`, `adhesion`, `lam`, `u_end`, `tail`: the normal
    law (`jaxdem.integrate._oblique_normal`)."""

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
    law: Array  # the normal law: HERTZ, DMT, JKR (`_oblique_normal`)
    adhesion: Array  # DMT: f_a = 2 pi w R delta*/(m V_n^2); JKR: phi = 4 pi w R delta*/(m V_n^2)
    lam: Array  # JKR: D / delta* (1 otherwise)
    u_end: Array  # JKR: u where the contact breaks (`jaxdem.contact._jkr.U_END` of its criterion)
    tail: Array  # DMT: the van der Waals tail's depth W/(mV_n^2), V_n at contact (0: no tail)


# ----------------------------------------------------------------------------------------------
# The vector field, the guards and the jumps (dimensionless). State y = (x, v, u, w, F_s,
# W_damping, W_slip, W_stick, t): x = delta (JKR: u, `_oblique_normal`), v = d delta/dt,
# u = V_t, w = R omega; W_slip, W_stick the tangential work while slipping and while sticking;
# t the time. The field is d y/ds on the law's clock s (dt/ds = q, 1 but for JKR).

#: The number of state components.
STATE_SIZE = 9


def _normal(y: Array, p: ObliqueCoefficients) -> tuple[Array, Array]:
    """Total normal force and the Tsuji coefficient $\\eta_n$ (`_oblique_normal.normal`)."""
    return normal(y, p)


def _stiffness(y: Array, p: ObliqueCoefficients) -> Array:
    return p.kappa * jnp.where(p.mindlin > 0, radius(y[0], p), jnp.sqrt(p.dref))


def _tangential(y: Array, mode: Array, sigma: Array, p: ObliqueCoefficients) -> Array:
    fn, eta_n = _normal(y, p)
    vc = y[2] - y[3]
    stick = y[4] - p.xt * eta_n * vc
    slip = -sigma * cap(y, p)
    return jnp.where(mode == STICK, stick, jnp.where(mode == SLIP, slip, jnp.zeros_like(fn)))


def _stick_rate(y: Array, fs: Array, p: ObliqueCoefficients) -> Array:
    """$q\\dot F_s$ (`tangential_force_rate` is linear in $k_t$ and $\\dot a/a$; $q > 0$)."""
    vc = y[2] - y[3]
    q = clock(y[0], p)
    return tangential_force_rate(fs, q * _stiffness(y, p), vc, scaled_radius_rate(y, p), p.rl, p.ru)


def _rhs(y: Array, ctx: Array, p: ObliqueCoefficients) -> Array:
    mode, sigma = ctx[0], ctx[1]
    fn, eta_n = _normal(y, p)
    ft = _tangential(y, mode, sigma, p)
    vc = y[2] - y[3]
    zero = jnp.zeros_like(ft)
    power = -ft * vc
    q = clock(y[0], p)
    return jnp.stack(
        [
            coordinate_rate(y, p),
            -q * fn,
            q * ft,
            -q * ft / p.j,
            jnp.where(mode == STICK, _stick_rate(y, y[4], p), zero),
            q * eta_n * y[1] ** 2,
            jnp.where(mode == SLIP, q * power, zero),
            jnp.where(mode == STICK, q * power, zero),
            q,
        ]
    )


def _slip_guard(y: Array, sigma: Array, p: ObliqueCoefficients) -> Array:
    r"""$\ge 0$ while slipping: the stick law's rate of $|F_t|$ minus the cap's rate, both along
    the slip flow, with the stored force $F_s = -\sigma\mu F_n + \eta_tV_c$ (continuous $F_t$)."""
    zero = jnp.zeros_like(sigma)
    ctx = jnp.stack([jnp.asarray(SLIP, y.dtype), sigma, zero, zero])
    f = _rhs(y, ctx, p)

    def cap_(y_):
        return cap(y_, p)

    def damp(y_):
        return p.xt * _normal(y_, p)[1] * (y_[2] - y_[3])

    (cap_v, cap_rate), (damp_v, damp_rate) = jax.jvp(cap_, (y,), (f,)), jax.jvp(damp, (y,), (f,))
    fs = -sigma * cap_v + damp_v
    trial = _stick_rate(y, fs, p) - damp_rate
    return -sigma * trial - cap_rate


def _transition_guard(y: Array, ctx: Array, p: ObliqueCoefficients) -> Array:
    """The guard of the mode's transition: stick -> slip or slip -> stick."""
    mode, sigma = ctx[0], ctx[1]
    one = jnp.ones_like(y[0])
    limit, ft = cap(y, p), jnp.abs(_tangential(y, jnp.asarray(STICK, y.dtype), sigma, p))
    # No force against no cap (first contact; mu = 0 without slip) cannot start a slip.
    g_cap = jnp.where((ft == 0) & (limit <= 0), one, limit - ft)
    g = jnp.where(mode == STICK, g_cap, jnp.where(mode == SLIP, _slip_guard(y, sigma, p), one))
    # At first contact the mode is the leading order's (`_initial_mode`): armed, whatever the
    # rates' limits at delta = 0 (the slip guard's damping terms diverge as delta^(-3/4); JKR's
    # contact starts at a finite radius, u = 1).
    return jnp.where((y[0] > 0) | (p.law == JKR), g, one)


def _guards(y: Array, ctx: Array, p: ObliqueCoefficients) -> Array:
    r"""(transition, tensile end, turn, contact end, re-arm, stuck): each falls through zero
    where it fires. A transition guard starts a mode at zero (up to rounding); until it has risen
    to `ARM` (`ARM_32` in float32) it is *unarmed* (`ctx[3] = 0`): then it fires at $-$`ARM` (a
    mode that has to be left at once, which also catches a guard that starts slightly negative)
    and the re-arm guard fires at $+$`ARM`, so a guard never masks the others in the minimum."""
    mode, turned, armed = ctx[0], ctx[2], ctx[3]
    one = jnp.ones_like(y[0])
    g = _transition_guard(y, ctx, p)
    arm = _arm(y.dtype)
    g0 = jnp.where(armed > 0, g, g + arm)
    # Out of contact the transition guard is off (1): nothing to re-arm (else the re-arm guard
    # would read arm - 1 at a contact's end and fire there, unlocated).
    live = (y[0] > 0) | (p.law == JKR)
    rearm = jnp.where((armed > 0) | ~live, one, arm - g)
    # F_n / delta^(1/4): the same zero as F_n, crossed transversally (damped Hertz-Tsuji only:
    # an adhesive contact holds under tension and breaks at its own exit).
    d = jnp.where(y[0] > 0, y[0], 0.0)
    tensile = 1.25 * d**1.25 + p.eta * y[1]
    g1 = jnp.where((mode == FREE) | (p.eta <= 0) | (p.law != HERTZ), one, tensile)
    g2 = jnp.where(turned > 0, one, y[1])
    g3 = jnp.where(y[1] < 0, y[0], one)  # the contact's end (receding; 0 at first contact)
    # Adhesive: one-sided after the turn (a particle moving in again after the turn has crossed
    # the exit and been pulled back by the continued law within a step; stuck ones end first).
    inward = jnp.maximum(y[1], 0.0)
    g3_adhesive = jnp.where(turned > 0, exit_distance(y[0], p) - inward / (inward + 1.0), one)
    g3 = jnp.where(p.law == HERTZ, g3, g3_adhesive)
    # Captured: the energy has fallen below the escape energy (after the turn; `_jump` decides
    # an impact captured from the start at the turn).
    g5 = jnp.where((turned > 0) & (p.law != HERTZ), escape_energy(y, p), one)
    return jnp.stack([g0, g1, g2, g3, rearm, g5])


def _tie(g: Array, y: Array, index: Array) -> Array:
    r"""The event of guard `index`, with the ties to the ends (receding): where the cap vanishes
    with $F_n$ (no tangential force: $\mu F_n$ and $|F_t|$ both 0) the contact's tangential part
    ends, not a slip. `g`: the guards at the event's state `y`."""
    receding = y[1] < 0
    index = jnp.where(g[1] <= END_OVERLAP, 1, index)
    index = jnp.where(receding & (g[3] <= END_OVERLAP), 3, index)
    return index.astype(jnp.int32)


# ----------------------------------------------------------------------------------------------
# The start and the jumps.


class ObliqueEnd(NamedTuple):
    t: Array
    y: Array
    ctx: Array  # (mode, sigma, turned, armed)
    done: Array
    ok: Array  # every phase ended on an event
    k: Array
    turn_mode: Array
    restuck: Array  # stuck again after the turn
    d_max: Array
    f_max: Array  # the elastic normal force at the turn
    potential: Array  # U at the end (the JKR snap-off work; a captured particle's U)
    stuck: Array  # captured (adhesive laws): the energy fell below the escape energy


#: `ObliqueEnd`'s float fields (differentiated) and the others (integers and flags): the split
#: of the solves' `transposable` outputs (`jaxdem.integrate._columns`).
END_FLOATS = ("t", "y", "ctx", "turn_mode", "d_max", "f_max", "potential")
END_OTHERS = ("done", "ok", "k", "restuck", "stuck")


def split_end(end: ObliqueEnd) -> tuple[tuple, tuple]:
    """`end` as (its `END_FLOATS`, its `END_OTHERS`), for `transposable`."""
    return tuple(getattr(end, f) for f in END_FLOATS), tuple(getattr(end, f) for f in END_OTHERS)


def join_end(floats: tuple, others: tuple) -> ObliqueEnd:
    """`split_end` undone."""
    return ObliqueEnd(**dict(zip(END_FLOATS + END_OTHERS, floats + others, strict=True)))


def _initial_mode(p: ObliqueCoefficients) -> tuple[Array, Array]:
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
    hertz = jnp.where(p.eta > 0, damped, undamped)
    # Adhesive: the cap mu|F_ne + 2 F_po| starts at mu F_po > 0 against no force (stick); DMT
    # without adhesion has the elastic cap 5/4 mu delta^(3/2): the undamped rule, or slip where
    # the tangential damping's delta^(1/4) outgrows it.
    dmt0 = jnp.where((p.eta > 0) & (p.xt > 0), moving, undamped)
    adhesive = (p.law != HERTZ) & (p.law != JKR) & (p.adhesion <= 0) & dmt0
    slip = jnp.where(p.law == HERTZ, hertz, adhesive) | ((p.mu == 0) & moving)
    sigma = jnp.where(vc < 0, -1.0, 1.0)
    return jnp.where(slip, SLIP, STICK).astype(vc.dtype), sigma


def _armed(y: Array, ctx: Array, p: ObliqueCoefficients) -> Array:
    """1.0 where the mode's transition guard starts at or above `ARM` (`ARM_32`)."""
    return (_transition_guard(y, ctx, p) >= _arm(y.dtype)).astype(y.dtype)


def _jump(c: ObliqueEnd, t: Array, y: Array, index: Array, p: ObliqueCoefficients) -> ObliqueEnd:
    mode, sigma, turned, armed = c.ctx[0], c.ctx[1], c.ctx[2], c.ctx[3]
    ft_stick = _tangential(y, jnp.asarray(STICK, y.dtype), sigma, p)
    _, eta_n = _normal(y, p)
    vc = y[2] - y[3]
    transition = index == 0
    to_slip = transition & (mode == STICK)
    to_stick = transition & (mode == SLIP)
    new_sigma = jnp.where(to_slip, jnp.where(ft_stick > 0, -1.0, 1.0), sigma)
    fs = jnp.where(to_stick, -sigma * cap(y, p) + p.xt * eta_n * vc, y[4])
    y = y.at[4].set(fs)
    new_mode = jnp.where(to_slip, SLIP, jnp.where(to_stick, STICK, mode))
    new_mode = jnp.where(index == 1, FREE, new_mode)
    turn = index == 2
    captured = (index == 5) | (turn & (p.law != HERTZ) & (escape_energy(y, p) < 0))
    done = (index == 3) | ((index == 1) & (y[0] <= END_OVERLAP)) | captured
    ctx = jnp.stack([new_mode.astype(y.dtype), new_sigma, jnp.where(turn, 1.0, turned), armed])
    armed = jnp.where(transition, _armed(y, ctx, p), jnp.where(index == 4, 1.0, armed))
    return c._replace(
        t=t,
        y=y,
        ctx=ctx.at[3].set(armed),
        done=done,
        turn_mode=jnp.where(turn, mode, c.turn_mode),
        # A JKR contact re-sticks in its last instants, past the force minimum (u^3 < 3/4, where
        # the displacement criterion lets it go on),
        # where the cap mu|F_ne + 2 F_po| rises at a rate that diverges at the break: that
        # alone is not a re-stick of the restitution (as the final slip of a Mindlin contact).
        restuck=c.restuck | (to_stick & (turned > 0) & ~((p.law == JKR) & (y[0] ** 3 < 0.75))),
        d_max=jnp.where(turn, overlap(y[0], p), c.d_max),
        f_max=jnp.where(turn, elastic_force(y[0], p), c.f_max),
        stuck=c.stuck | captured,
    )


def _start(p: ObliqueCoefficients) -> ObliqueEnd:
    r"""The impact at first contact: $\delta = 0$ ($u = 1$ for JKR), $\dot\delta = 1$, $V_t$ and
    $R\omega_0$ (units of $V_n$), the mode of `_initial_mode`, its guard armed or not (`_armed`)."""
    dtype = p.u0.dtype
    mode0, sigma0 = _initial_mode(p)
    y0 = jnp.zeros((STATE_SIZE,), dtype).at[0].set(start_coordinate(p)).at[1].set(1.0)
    y0 = y0.at[2].set(p.u0).at[3].set(p.w0)
    zero = jnp.zeros((), dtype)
    ctx0 = jnp.stack([mode0, sigma0, zero, zero])
    c0 = ObliqueEnd(
        t=zero,
        y=y0,
        ctx=ctx0.at[3].set(_armed(y0, ctx0, p)),
        done=jnp.asarray(False),
        ok=jnp.asarray(True),
        k=jnp.zeros((), jnp.int32),
        turn_mode=mode0,
        restuck=jnp.asarray(False),
        d_max=zero,
        f_max=zero,
        potential=zero,
        stuck=jnp.asarray(False),
    )
    return c0


def in_lane_bucket(solve, flat: ObliqueCoefficients, *rest):
    """`solve(flat, *rest)` on a batch of `n` lanes (1-D fields) padded to `lane_bucket(n)` lanes
    with copies of its last lane, discarded afterwards, so that batches of similar sizes share
    one compiled program, as `jaxdem.impact`'s do (a copy ends with its lane). A batch traced
    by the caller's `jit`, `vmap` or derivative runs as it is (compiled as part of the caller's
    program, for its shapes: padding would share nothing)."""
    n = jnp.shape(flat[0])[0]
    lanes = lane_bucket(n)
    if lanes == n or any(isinstance(x, jax.core.Tracer) for x in (*flat, *rest)):
        return solve(flat, *rest)
    padded = ObliqueCoefficients(
        *(jnp.concatenate([x, jnp.broadcast_to(x[-1], (lanes - n,) + x.shape[1:])]) for x in flat)
    )
    return jax.tree.map(lambda a: a[:n], solve(padded, *rest))
