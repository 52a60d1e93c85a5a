r"""The normal laws of the oblique solve (`jaxdem.integrate._oblique`), in its units: lengths in
$\delta^* = (5mV_n^2/4K)^{2/5}$, velocities in $V_n$, mass $m$ (forces in $mV_n^2/\delta^*$,
energies in $mV_n^2$), $K = \tfrac43E^*R^{1/2}$ (docs/model.md §9.2).

- `HERTZ`: $F = \tfrac54\delta^{3/2} + \eta\,\delta^{1/4}\dot\delta$ (Hertz–Tsuji).
- `DMT`: $F = \tfrac54\delta^{3/2} - f_a + \eta\,\delta^{1/4}\dot\delta$, $f_a = 2\pi wR\,\delta^*/
  (mV_n^2)$ (`jaxdem.contact.DMTModel`): the contact forms at $\delta = 0$ and breaks there;
  contact radius $a = (R\delta)^{1/2}$. The van der Waals tail (`tail=True`) acts out of
  contact, where no tangential force does: `jaxdem.studies.oblique_impact_components` crosses
  it in closed form ($V_n$ is then the speed at contact), and the solve sees only its depth
  $W/(mV_n^2)$ (`ObliqueCoefficients.tail`), in the escape energy.
- `JKR`: $F = \phi\,(\tfrac23u^6 - u^3) + \eta\,\tilde a^{1/2}\dot\delta$, $\delta = \lambda(u^4 - u)$,
  $a = Au^2$ (`jaxdem.contact.JKRModel`'s units: $u$ and its force in $4\pi wR$), with
  $\phi = 4\pi wR\,\delta^*/(mV_n^2)$, $\lambda = D/\delta^*$, $D = (2\pi w/E^*)^{2/3}R^{1/3}$; the
  contact forms at $\delta = 0$ ($u = 1$) and breaks at $u_{end}$ (`ObliqueCoefficients.u_end`):
  the instability $u^3 = \tfrac14$ ($\delta = -\tfrac34S$, Thornton & Ning's criterion,
  `detachment="displacement"`) or the force minimum $u^3 = \tfrac34$ ($F = -P_c$, LAMMPS',
  `detachment="force"`). The Tsuji
  term is $\alpha_d(mk_a)^{1/2}\dot\delta$, $k_a = \tfrac43E^*a$, as `JKRModel`'s.

$\tilde a = a/(R\delta^*)^{1/2}$ is the contact radius in the solver's units ($\delta^{1/2}$ for
Hertz and DMT, $u^2\lambda^{1/2}$ for JKR), so that $k_t = 8G^*a$ is $\kappa\tilde a$,
$\kappa = 7.5G^*/E^*$.

**JKR's state and clock.** At the instability $da/d\delta$ is infinite: the contact radius
collapses at an infinite rate, and with it the stored tangential force ($\propto a$) and the cap.
The JKR solve therefore carries $u$ in place of $\delta$ and runs on a clock $s$ with
$dt/ds = q = (4u^3 - 1)/3$ ($q = 1$ at first contact, 0 at the break; Hertz and DMT: $q = 1$,
$s = t$): then $du/ds = \dot\delta/(3\lambda)$ and every rate is a polynomial in $u$, the break a
transversal zero of $u - u_{end}$. The real time is a state component.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ..contact import jkr_force, jkr_potential

Array = jax.Array

HERTZ, DMT, JKR = 0, 1, 2
#: The oblique solver's normal laws, by their code in `ObliqueCoefficients.law`.
NORMAL_LAWS = ("hertz", "dmt", "jkr")


def _pos(x: Array, p: float) -> Array:
    pos = x > 0
    return jnp.where(pos, jnp.where(pos, x, 1.0) ** p, 0.0)


def start_coordinate(p) -> Array:
    """The first state component at first contact: $\\delta = 0$, or $u = 1$ for JKR."""
    return jnp.where(p.law == JKR, 1.0, 0.0).astype(p.u0.dtype)


def overlap(x: Array, p) -> Array:
    """$\\delta$ (units of $\\delta^*$) from the first state component."""
    return jnp.where(p.law == JKR, p.lam * (x**4 - x), x)


def clock(x: Array, p) -> Array:
    """$q = dt/ds$: 1, or $(4u^3 - 1)/3$ for JKR (module docstring)."""
    return jnp.where(p.law == JKR, (4.0 * x**3 - 1.0) / 3.0, jnp.ones_like(x))


def coordinate_rate(y: Array, p) -> Array:
    """$d x/ds$ of the first state component: $\\dot\\delta$, or $\\dot\\delta/(3\\lambda)$ for JKR."""
    return jnp.where(p.law == JKR, y[1] / (3.0 * p.lam), y[1])


def radius(x: Array, p) -> Array:
    r"""$\tilde a = a/(R\delta^*)^{1/2}$: $\delta^{1/2}$, or $u^2\lambda^{1/2}$ for JKR."""
    return jnp.where(p.law == JKR, x * x * jnp.sqrt(p.lam), _pos(x, 0.5))


def scaled_radius_rate(y: Array, p) -> Array:
    r"""$q\,\dot a/a$: $\dot\delta/(2\delta)$ (0 for $\delta \le 0$), or $2\dot\delta/(3\lambda u)$
    for JKR ($\dot a/a = 2\dot u/u$)."""
    x, v = y[0], y[1]
    pos = x > 0
    hertz = jnp.where(pos, v / (2.0 * jnp.where(pos, x, 1.0)), 0.0)
    return jnp.where(p.law == JKR, 2.0 * v / (3.0 * p.lam * jnp.where(pos, x, 1.0)), hertz)


def elastic(x: Array, p) -> Array:
    """The conservative normal force $F_{ne}$ (repulsion positive)."""
    hertz = 1.25 * _pos(x, 1.5)
    return jnp.select(
        [p.law == DMT, p.law == JKR], [hertz - p.adhesion, p.adhesion * jkr_force(x)], hertz
    )


def damping_coefficient(x: Array, p) -> Array:
    r"""$\eta_n = \eta\,\tilde a^{1/2}$ (Tsuji: $\eta\delta^{1/4}$ where $a = (R\delta)^{1/2}$)."""
    return jnp.where(p.law == JKR, p.eta * x * p.lam**0.25, p.eta * _pos(x, 0.25))


def normal(y: Array, p) -> tuple[Array, Array]:
    """The total normal force and $\\eta_n$."""
    eta_n = damping_coefficient(y[0], p)
    return elastic(y[0], p) + eta_n * y[1], eta_n


def pull_off(p) -> Array:
    r"""$F_{po}$: DMT $2\pi wR = f_a$, JKR $\tfrac32\pi wR = \tfrac38\phi$; 0 for Hertz."""
    return jnp.select([p.law == DMT, p.law == JKR], [p.adhesion, 0.375 * p.adhesion], 0.0 * p.mu)


def cap(y: Array, p) -> Array:
    r"""The friction cap: $\mu F_n$ (Hertz–Tsuji, the total force: it reaches 0 at the tensile
    end) or Thornton's $\mu|F_{ne} + 2F_{po}|$ for the adhesive laws
    (`jaxdem.contact.adhesive_limit`: the elastic force, no damping)."""
    hertz = p.mu * normal(y, p)[0]
    adhesive = p.mu * jnp.abs(elastic(y[0], p) + 2.0 * pull_off(p))
    return jnp.where(p.law == HERTZ, hertz, adhesive)


def potential(x: Array, p) -> Array:
    r"""$U = \int_0^\delta F_{ne}\,d\delta'$ (0 at first contact): $\tfrac12\delta^{5/2}$
    ($- f_a\delta$ for DMT), $\phi\lambda\,U_{JKR}(u)$ (`jaxdem.contact.jkr_potential`)."""
    hertz = 0.5 * _pos(x, 2.5)
    return jnp.select(
        [p.law == DMT, p.law == JKR],
        [hertz - p.adhesion * x, p.adhesion * p.lam * jkr_potential(x)],
        hertz,
    )


def exit_distance(x: Array, p) -> Array:
    """How far the contact is from its break: $\\delta$, or $u - u_{end}$ for JKR."""
    return jnp.where(p.law == JKR, x - p.u_end, x)


def escape_energy(y: Array, p) -> Array:
    r"""$\tfrac12\dot\delta^2 + U(\delta) - U_{exit}$ ($U_{exit}$: for DMT 0, or with the van der
    Waals tail its depth $W$ (`ObliqueCoefficients.tail`), the work to climb from contact to
    the cut-off; the JKR snap-off work $\phi\lambda U_{JKR}(u_{end})$): below 0 the particle
    can never leave (damping only removes energy and $U$ rises monotonically towards the exit on
    the way out; the head-on laws' criterion, `jaxdem.contact.DMTModel.escape_energy`,
    `JKRModel.escape_energy`, for $\alpha_d < \sqrt5$)."""
    exit_u = jnp.where(p.law == JKR, p.adhesion * p.lam * jkr_potential(p.u_end), p.tail)
    return 0.5 * y[1] ** 2 + potential(y[0], p) - exit_u
