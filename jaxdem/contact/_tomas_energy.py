r"""The energies of Tomas' law (Jasevičius, Kačianauskas & Tomas 2009, eqs. 8–13 integrated).

The potential of the attraction range and of the current elastic branch, the potential along
the first-loading curve, and the stuck criterion before the turning point built on them: the
inward well, the energy $G$ at a turning point, the bound on the escape energy of every future
turning point and the largest overlap a loading particle can reach (docs/model.md §3). Sign
convention, units and options as for the equations in `_tomas_law`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ._tomas_law import (
    ContactHistory,
    ContactLaw,
    TomasOptions,
    _cond,
    _positive_power,
    _safe_nonzero,
    adhesion_limit,
    detachment_overlap,
    hertz_force,
    loading_spring,
)

Array = jax.Array

# ----------------------------------------------------------------------------------------------
# The potential of the range phase and of the current elastic branch.


def range_potential(h: Array, history: ContactHistory, law: ContactLaw) -> Array:
    r"""The potential of the range phase, $U$ of eq. 10 from the range edge (J), continued
    analytically past the range's ends like `range_adhesion` (whose negative derivative it is):

    $U = F_{h0}(|a|^2/u - |a|/2) + P(|a|/8 - |a|^3/(2u^2))$, $u = |a_{F0}| - s$, $s = h - h_A$,
    $P = \pi R p_f\kappa_p h_A$; $U = 0$ at the edge $s = a_{F0}$ and $U > 0$ beyond it (the
    continued attraction would pull the particle back).
    """
    return _range_potential(h - history.h_a, history.h_a, law)


def _range_potential(s: Array, h_a: Array, law: ContactLaw) -> Array:
    """`range_potential` of the elastic overlap $s = h - h_A$."""
    sep = law.separation
    p = law.limit_slope * h_a
    u = sep - jnp.minimum(s, 0.5 * sep)  # >= sep/2 > 0, as in `range_adhesion`
    return law.adhesion_force * (sep**2 / u - sep / 2) + p * (sep / 8 - sep**3 / (2 * u**2))


def potential_energy(h: Array, history: ContactHistory, law: ContactLaw) -> Array:
    r"""Potential $U(h)$ (J) along the current elastic branch, from the range edge ($U = 0$ there).

    Detachment range, $u = |a_{F0}| - s$ with $s = h - h_A$ and $P = \pi R p_f\kappa_p h_A$:
    $U = F_{h0}(|a|^2/u - |a|/2) + P(|a|/8 - |a|^3/(2u^2))$ (the integral of eq. 10).
    Unloading branch: $U = U(h_A) + F_A(h-h_A) + \tfrac25 K(h-h_A)^{5/2}$.
    $-U$ is the work needed to climb out of the well; damping only removes energy, so once
    $\tfrac12 m\dot h^2 + U < 0$ the particle is stuck for good (docs/model.md §3).
    """
    sep = law.separation
    s = h - history.h_a
    p = law.limit_slope * history.h_a
    u_range = _range_potential(jnp.clip(s, -sep, 0.0), history.h_a, law)
    u_contact = law.adhesion_force * sep / 2 - 3.0 * p * sep / 8
    f_a = adhesion_limit(history.h_a, law.adhesion_force, law.limit_slope)
    u_branch = u_contact + f_a * s + 0.4 * law.stiffness * _positive_power(s, 2.5)
    return jnp.where(s < -sep, jnp.zeros_like(h), jnp.where(s <= 0, u_range, u_branch))


# ----------------------------------------------------------------------------------------------
# The stuck criterion before the turning point: a bound on the escape energy of every future
# turning point (docs/model.md §3).


def loading_potential(h: Array, law: ContactLaw, options: TomasOptions) -> Array:
    r"""Potential $U_{load}(h)$ (J) along the first-loading curve, $h \ge 0$, from the range
    edge: the jump-in well $F_{h0}|a_{F0}|/2$ (the integral of eq. 8) plus
    $\int_0^h F_{load} = F_{h0}h + \int_0^h F_{spring}$, with eq. 12's spring
    ($\tfrac25Kh^{5/2}$ up to $h_Y$; beyond it $\tfrac25Kh_Y^{5/2} + Kh_Y^{3/2}(h-h_Y) +
    \tfrac12k_{pl}(h-h_Y)^2$ for the continuous law, $\tfrac25Kh_Y^{5/2} +
    \tfrac12k_{pl}(h^2-h_Y^2)$ as printed)."""
    h = jnp.maximum(h, 0.0)
    hertz = 0.4 * law.stiffness * _positive_power(h, 2.5)
    well = law.adhesion_force * (0.5 * law.separation + h)
    if not options.plastic:
        return well + hertz
    h_y = law.yield_overlap
    d = jnp.maximum(h - h_y, 0.0)
    at_yield = 0.4 * law.stiffness * _positive_power(h_y, 2.5)
    if options.yield_law == "continuous":
        beyond = at_yield + hertz_force(h_y, law.stiffness) * d + 0.5 * law.plastic_stiffness * d**2
    else:
        beyond = at_yield + 0.5 * law.plastic_stiffness * d * (h + h_y)
    return well + jnp.where(h > h_y, beyond, hertz)


def _hertz_zero(law: ContactLaw) -> Array:
    """$(|F_{h0}|/K)^{2/3}$: where Hertz repulsion balances the jump-in adhesion."""
    return jnp.cbrt((jnp.abs(law.adhesion_force) / law.stiffness) ** 2)


def inward_well(h: Array, law: ContactLaw, options: TomasOptions) -> Array:
    r"""$W_{in}(h) = \int_h^\infty \max(0, -F_{load})\,dh'$ (J): the work the net attraction can
    still do on a particle moving inward from $h$ along the first-loading curve.

    $F_{load} = F_{h0} + F_{spring}$ increases on each piece of eq. 12 (below and beyond $h_Y$;
    the printed law drops at $h_Y$), so it is negative up to one zero per piece and
    $W_{in} = \sum_{pieces} U_{load}(\min(\max(h, lo), h^*)) - U_{load}(h^*)$ with
    `loading_potential`; 0 without adhesion.
    """
    zero_1 = _hertz_zero(law)
    if not options.plastic:
        return loading_potential(jnp.minimum(h, zero_1), law, options) - loading_potential(
            zero_1, law, options
        )
    h_y = law.yield_overlap
    rest = jnp.abs(law.adhesion_force)
    if options.yield_law == "continuous":
        rest = rest - hertz_force(h_y, law.stiffness)
        zero_2 = h_y + jnp.maximum(rest, 0.0) / law.plastic_stiffness
    else:
        zero_2 = jnp.maximum(rest / law.plastic_stiffness, h_y)
    zero_1 = jnp.minimum(zero_1, h_y)
    u = lambda x: loading_potential(x, law, options)  # noqa: E731
    below = u(jnp.minimum(h, zero_1)) - u(zero_1)
    beyond = u(jnp.minimum(jnp.maximum(h, h_y), zero_2)) - u(zero_2)
    return below + beyond


def turning_energy(
    h_u: Array, law: ContactLaw, options: TomasOptions, h_a: Array | None = None
) -> Array:
    r"""$G(h_U)$ (J): the mechanical energy of a particle at rest at a turning point $h_U$, on the
    unloading branch that the turn creates ($h_A$ from eq. 9, `detachment_overlap`, unless
    given), measured from that branch's range edge (`potential_energy`). The particle can leave
    only if $G(h_U) > 0$: from then on damping only removes energy."""
    h_a = detachment_overlap(h_u, law, options) if h_a is None else h_a
    history = ContactHistory(h_u, h_a, jnp.zeros(jnp.shape(h_u), dtype=bool))
    return potential_energy(h_u, history, law)


def loading_escape_bound(h: Array, hdot: Array, law: ContactLaw, options: TomasOptions) -> Array:
    r"""An upper bound (J) on $G(x)$ at every overlap $x$ that a particle loading at
    $(h, \dot h)$ passes before it turns, its turning point included: if it is negative the
    particle is stuck, though it has not turned yet (docs/model.md §3). It decides the soft,
    strongly damped contacts that creep towards equilibrium and never reach $\dot h = 0$.

    The argument. On its way from $h$ to $x$ the particle spends kinetic energy against
    $F_{load}$ and damping: $\int_h^x F_{load} \le \tfrac12 m\dot h^2$. Along the loading curve
    $G' = F_{load}$ below yield ($h_A = 0$, $G = U_{load}$) and beyond it, differentiating
    eq. 9's continuity condition,

    $$G'(x) = A(z)\,F_{load}(x) - \frac{c\,(3Kz - 2k_{pl})(3|a_{F0}|/8 + z^2)}{3Kz + 2c},\qquad
      A(z) = \frac{2(k_{pl} + c)}{3Kz + 2c},$$

    with $z = (x - h_A)^{1/2}$ and $c = \pi R p_f\kappa_p$. Beyond yield $3Kz \ge 4.7\,k_{pl}$
    (eq. 11 makes $3K h_Y^{1/2} = 6k_{pl}$), so the second term is $\le 0$ and $A < 1$ falls
    as $z$ grows; with $A = 1$ below yield, $G' \le A F_{load}$ with $A$ non-increasing. For
    the continuous law $F_{load}$ rises through a single zero $h^*$, so with
    $A^* = A(\max(h, h^*))$: $AF_{load} \le A^*F_{load}$ on both sides of $h^*$, and

    $$G(x) \le G(h) + A^*\,\tfrac12 m\dot h^2.$$

    For the elastic model ($A = 1$, $G = U_{load}$) this is the mechanical energy itself. The
    printed yield law drops the force at $h_Y$, so $F_{load}$ may change sign twice; there
    $G(x) \le G(h) + A_h(\tfrac12 m\dot h^2 + W_{in}(h)) + J$, from
    $\max(0, F) = F + \max(0, -F)$, with $A_h = A(h)$, the rest of the well $W_{in}$
    (`inward_well`) and $J \ge 0$ the rise of $G$ at $h_Y$ (0 once $h > h_Y$). Internal or SI
    units alike.
    """
    kinetic = 0.5 * law.mass * hdot**2
    if not options.plastic:
        return turning_energy(h, law, options) + kinetic
    h_y = law.yield_overlap
    if options.yield_law == "continuous":
        x = jnp.maximum(h, _last_force_zero(law, options))
        h_a_x = detachment_overlap(x, law, options)
        # (Past the force's last zero x = h: one solve for h_A, not two.)
        h_a = _cond(x > h, lambda: detachment_overlap(h, law, options), lambda: h_a_x)
        return (
            turning_energy(h, law, options, h_a) + _turning_factor(x, law, options, h_a_x) * kinetic
        )
    g = turning_energy(h, law, options)
    bound = g + _turning_factor(h, law, options) * (kinetic + inward_well(h, law, options))
    # G may rise at h_Y, where the printed law halves the force: count a rise.
    above = turning_energy(h_y * (1.0 + 1e-7) + 1e-30, law, options)
    below = loading_potential(h_y, law, options)
    return bound + jnp.where(h < h_y, jnp.maximum(above - below, 0.0), 0.0)


def _turning_factor(
    x: Array, law: ContactLaw, options: TomasOptions, h_a: Array | None = None
) -> Array:
    r"""$A$ of `loading_escape_bound`: $2(k_{pl}+c)/(3Kz+2c)$ at and beyond yield, 1 below
    ($h_A$ at $x$ from `detachment_overlap`, unless given)."""
    k, c, k_pl = law.stiffness, law.limit_slope, law.plastic_stiffness
    h_a = detachment_overlap(x, law, options) if h_a is None else h_a
    z = jnp.sqrt(jnp.maximum(x - h_a, 0.0))
    a = 2.0 * (k_pl + c) / _safe_nonzero(3.0 * k * z + 2.0 * c)
    return jnp.where(x >= law.yield_overlap, jnp.minimum(a, 1.0), 1.0)


def reachable_overlap(h: Array, hdot: Array, law: ContactLaw, options: TomasOptions) -> Array:
    r"""The largest overlap (same units as `h`) that a particle loading at $(h, \dot h)$ can
    reach on the first-loading curve: the root $x \ge \max(h, h^*)$ of
    $U_{load}(x) = \tfrac12 m\dot h^2 + U_{load}(h)$, $h^*$ the last zero of $F_{load}$. Damping
    only lowers it, so it bounds the turning point from above; with `damped_reach` it gives the
    `max_overlap` of an impact found stuck before it turned (`jaxdem.Outcome`).

    $U_{load}$ increases beyond $h^*$, so the root is bracketed by doubling and bisected (64
    steps of each, finite for every input); one Newton step from the bracket's upper end gives
    the implicit derivative.
    """
    energy = 0.5 * law.mass * hdot**2 + loading_potential(h, law, options)
    sg = jax.lax.stop_gradient
    # The bracket is found on stopped values; the derivative comes from the Newton step.
    law_ = jax.tree.map(sg, law)
    u = lambda x: loading_potential(x, law_, options)  # noqa: E731
    lo_ = sg(jnp.maximum(h, _last_force_zero(law, options)))
    energy_ = sg(energy)
    scale_ = jnp.maximum(lo_, law_.separation)

    def widen(_, width):
        return jnp.where(u(lo_ + width) < energy_, 2.0 * width, width)

    width = jax.lax.fori_loop(0, 64, widen, scale_)

    def halve(_, bracket):
        a, b = bracket
        mid = 0.5 * (a + b)
        below = u(mid) < energy_
        return jnp.where(below, mid, a), jnp.where(below, b, mid)

    _, top = jax.lax.fori_loop(0, 64, halve, (lo_, lo_ + width))
    force = law.adhesion_force + loading_spring(top, law, options)
    step = (loading_potential(top, law, options) - energy) / _safe_nonzero(force)
    return jnp.where(force > 0, top - step, top)


def damped_reach(h: Array, hdot: Array, law: ContactLaw, options: TomasOptions) -> Array:
    r"""A bound on the turning point of a particle loading at $(h, \dot h)$ from the damping
    alone (same units as `h`; +inf without damping). While loading, eq. 7's damping is
    $\alpha_d(m^{eff}K)^{1/2}h^{1/4}\dot h$ (on $h$ for both `damping_overlap` options), so
    $\Phi = \dot h + \beta h^{5/4}$, $\beta = \tfrac45\alpha_d(K/m^{eff})^{1/2}$, has
    $\dot\Phi = -F_{load}/m^{eff} \le 0$ beyond $h^*$, the last zero of $F_{load}$; the turn
    ($\dot h = 0$) therefore lies below $(h_*^{5/4} + \dot h_*/\beta)^{4/5}$ at
    $h_* = \max(h, h^*)$, with $\dot h_*$ the speed there: at most $\dot h$ from beyond $h^*$,
    at most $(2(E - U_{load}(h^*))/m^{eff})^{1/2}$ from before it (damping only takes energy).
    Far tighter than the energy bound for a strongly damped contact that creeps in
    (`reachable_overlap`); the two are combined in `TomasModel.extent`."""
    zero = _last_force_zero(law, options)
    beyond = h >= zero
    energy = 0.5 * law.mass * hdot**2 + loading_potential(h, law, options)
    room = 2.0 * (energy - loading_potential(zero, law, options)) / law.mass
    # (the inner `where`s: finite derivatives at the square root's and the power's zero)
    speed = jnp.where(
        beyond, jnp.abs(hdot), jnp.where(room > 0, jnp.sqrt(jnp.where(room > 0, room, 1.0)), 0.0)
    )
    h_star = jnp.maximum(h, zero)
    damped = law.alpha_d > 0
    beta = 0.8 * jnp.where(damped, law.alpha_d, 1.0) * jnp.sqrt(law.stiffness / law.mass)
    reach = (_positive_power(h_star, 1.25) + speed / beta) ** 0.8
    return jnp.where(damped, reach, jnp.inf)


def _last_force_zero(law: ContactLaw, options: TomasOptions) -> Array:
    """The overlap beyond which $F_{load} = F_{h0} + F_{spring} > 0$ (eq. 12)."""
    zero = _hertz_zero(law)
    if not options.plastic:
        return zero
    h_y = law.yield_overlap
    rest = jnp.abs(law.adhesion_force)
    if options.yield_law == "continuous":
        beyond = (
            h_y + jnp.maximum(rest - hertz_force(h_y, law.stiffness), 0.0) / law.plastic_stiffness
        )
        return jnp.where(zero <= h_y, zero, beyond)
    beyond = rest / law.plastic_stiffness
    return jnp.where(beyond > h_y, beyond, jnp.minimum(zero, h_y))
