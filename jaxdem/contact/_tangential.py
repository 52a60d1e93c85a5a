r"""Tangential contact laws: Mindlin–Deresiewicz stiffness, history rules, friction caps.

Sign convention (docs/model.md §9): the tangential force $F_t$ acts on the particle along the
tangential axis $x$ (the direction of the incident tangential velocity); the slip velocity of
the contact point is $V_c = V_t - R\omega$, with $\omega > 0$ the spin of forward rolling
(top spin) for $V_t > 0$. A sticking contact stores $F_t$ opposite to the accumulated slip.

Every function is pure JAX and finite, with a finite gradient, for every input: powers and
quotients are taken of `where`-guarded arguments (the double-`where` trick), as in
`jaxdem._contact`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import jax
import jax.numpy as jnp

Array = jax.Array

#: The tangential laws `TangentialLaw.name` may name.
TANGENTIAL_LAWS = ("mindlin-rescaled", "mindlin-total", "linear-history")


@dataclasses.dataclass(frozen=True)
class TangentialLaw:
    r"""The tangential law of a contact, as plain options (static: one compiled solve serves
    every law, their coefficients are traced numbers, `coefficients`).

    - `name`: `"mindlin-rescaled"` (default), the incremental Mindlin–Deresiewicz law
      $dF_t = -k_t\,dV_c\,dt$ with $k_t = 8G^*a$, whose stored force is rescaled by
      $a/a_{prev}$ while the contact shrinks (Thornton, Cummins & Cleary 2013, the form that
      agreed with finite elements; LAMMPS' `mindlin_rescale/force`); `"mindlin-total"`,
      $F_t = -k_t(a)\,\xi$ on the total elastic displacement $\xi$ (LAMMPS' `mindlin`): in
      rate form the rescaling by $a/a_{prev}$ acts while the contact grows too;
      `"linear-history"`, a constant $k_t = 8G^*a_{ref}$ on the incremental history (LAMMPS'
      `linear_history` with a Mindlin stiffness).
    - `damping`: $x_t \ge 0$, the tangential damping force $-\eta_t V_c$ with
      $\eta_t = x_t\eta_n$, $\eta_n = \alpha_d\sqrt{m^*K}\,\delta^{1/4}$ the Tsuji normal
      damping coefficient (LAMMPS' `damping tsuji` with `x_gamma,t`); 0 (default): none.
    - `reference_radius`: $a_{ref}$ (m) of `"linear-history"`; None (default): the Hertz
      contact radius at the maximum overlap of the undamped impact, $(R^*\delta_{max})^{1/2}$.
    """

    name: str = "mindlin-rescaled"
    damping: float = 0.0
    reference_radius: float | None = None

    def __post_init__(self) -> None:
        if self.name not in TANGENTIAL_LAWS:
            raise ValueError(f"tangential law must be one of {TANGENTIAL_LAWS}, got {self.name!r}")
        if not (math.isfinite(self.damping) and self.damping >= 0):
            raise ValueError(
                f"tangential damping must be a finite number >= 0, got {self.damping!r}"
            )
        r = self.reference_radius
        if r is not None and not (math.isfinite(r) and r > 0):
            raise ValueError(f"reference_radius must be > 0 m, got {r!r}")
        if r is not None and self.name != "linear-history":
            raise ValueError(
                f"reference_radius is a parameter of 'linear-history' only: {self.name!r} "
                "follows the contact radius a itself (k_t = 8 G* a)"
            )

    def coefficients(self) -> tuple[float, float, float]:
        r"""(`mindlin`, `rescale_loading`, `rescale_unloading`): 1 where $k_t$ follows $a$, and
        whether the stored force is rescaled by $\dot a/a$ on loading ($\dot a > 0$) and on
        unloading (`tangential_force_rate`)."""
        return {
            "mindlin-rescaled": (1.0, 0.0, 1.0),
            "mindlin-total": (1.0, 1.0, 1.0),
            "linear-history": (0.0, 0.0, 0.0),
        }[self.name]


def tangential_law(law: str | TangentialLaw | None) -> TangentialLaw:
    """A `TangentialLaw` from a name (or itself; None: the default)."""
    if law is None:
        return TangentialLaw()
    if isinstance(law, TangentialLaw):
        return law
    if isinstance(law, str):
        return TangentialLaw(name=law)
    raise TypeError(f"tangential law must be a name or a TangentialLaw, got {type(law).__name__}")


def shear_modulus(youngs_modulus: Any, poisson_ratio: Any) -> Array:
    r"""$G = E/(2(1+\nu))$ (Pa), isotropic elasticity."""
    return jnp.asarray(youngs_modulus) / (2.0 * (1.0 + jnp.asarray(poisson_ratio)))


def _shear_compliance(youngs_modulus: Any, poisson_ratio: Any) -> Array:
    """$(2-\\nu)/G = 2(2-\\nu)(1+\\nu)/E$ (1/Pa); 0 for a rigid body ($E = \\infty$)."""
    e = jnp.asarray(youngs_modulus, dtype=float)
    nu = jnp.asarray(poisson_ratio, dtype=float)
    rigid = jnp.isinf(e)
    safe = jnp.where(rigid, jnp.ones_like(e), e)
    return jnp.where(rigid, jnp.zeros_like(e), 2.0 * (2.0 - nu) * (1.0 + nu) / safe)


def effective_shear_modulus(e1: Any, nu1: Any, e2: Any, nu2: Any) -> Array:
    r"""$G^* = \left[(2-\nu_1)/G_1 + (2-\nu_2)/G_2\right]^{-1}$ (Pa), $G_i = E_i/(2(1+\nu_i))$
    (Mindlin 1949; Thornton, Cummins & Cleary 2013, eq. 5). A rigid body ($E = \infty$)
    contributes 0: $G^* = G_1/(2-\nu_1)$ on a rigid plane."""
    return 1.0 / (_shear_compliance(e1, nu1) + _shear_compliance(e2, nu2))


def normal_effective_modulus(e1: Any, nu1: Any, e2: Any, nu2: Any) -> Array:
    r"""$E^* = \left[(1-\nu_1^2)/E_1 + (1-\nu_2^2)/E_2\right]^{-1}$ (Pa), Hertz; a rigid body
    ($E = \infty$) contributes 0 (`jaxdem.effective_modulus` for two finite bodies)."""

    def compliance(e, nu):
        e = jnp.asarray(e, dtype=float)
        rigid = jnp.isinf(e)
        safe = jnp.where(rigid, jnp.ones_like(e), e)
        return jnp.where(rigid, jnp.zeros_like(e), (1.0 - jnp.asarray(nu) ** 2) / safe)

    return 1.0 / (compliance(e1, nu1) + compliance(e2, nu2))


def hertz_contact_radius(r_eff: Any, overlap: Any) -> Array:
    r"""Hertz contact radius $a = (R^*\delta)^{1/2}$ (m) for $\delta > 0$, 0 otherwise."""
    d = jnp.asarray(overlap)
    pos = d > 0
    return jnp.where(pos, jnp.sqrt(jnp.asarray(r_eff) * jnp.where(pos, d, 1.0)), 0.0)


def mindlin_stiffness(g_eff: Any, radius: Any) -> Array:
    r"""Mindlin–Deresiewicz no-slip tangential stiffness $k_t = 8G^*a$ (N/m) (Mindlin 1949;
    Thornton, Cummins & Cleary 2013, eq. 4), $a$ the contact radius (m)."""
    return 8.0 * jnp.asarray(g_eff) * jnp.asarray(radius)


def radius_rate(overlap: Any, overlap_rate: Any) -> Array:
    r"""$\dot a/a = \dot\delta/(2\delta)$ (1/s) of $a = (R^*\delta)^{1/2}$; 0 for $\delta \le 0$."""
    d = jnp.asarray(overlap)
    pos = d > 0
    return jnp.where(pos, jnp.asarray(overlap_rate) / (2.0 * jnp.where(pos, d, 1.0)), 0.0)


def tangential_force_rate(
    force: Any,
    stiffness: Any,
    slip_velocity: Any,
    radius_rate_: Any,
    rescale_loading: Any,
    rescale_unloading: Any,
) -> Array:
    r"""Rate of the stored (elastic) tangential force while sticking (N/s):

    $$\dot F_t = -k_t V_c + F_t\,\frac{\dot a}{a}\,c, \qquad
      c = \begin{cases} c_{load} & \dot a > 0\\ c_{unload} & \dot a \le 0\end{cases}.$$

    `"mindlin-rescaled"` ($c_{load} = 0$, $c_{unload} = 1$) is the incremental law with the
    force rescaled by $a/a_{prev}$ as the contact shrinks (Thornton, Cummins & Cleary 2013);
    `"mindlin-total"` ($c = 1$) is $\frac{d}{dt}(-k_t\xi)$ with $k_t \propto a$, $\dot\xi = V_c$;
    `"linear-history"` ($c = 0$, constant $k_t$) is $F_t = -k_t\xi$.
    """
    rate = jnp.asarray(radius_rate_)
    c = jnp.where(rate > 0, rescale_loading, rescale_unloading)
    return -stiffness * slip_velocity + force * rate * c


def coulomb_limit(friction: Any, normal_force: Any) -> Array:
    r"""Coulomb's cap on the tangential force, $\mu|F_n|$ (N) (LAMMPS' `F_n0 = |F_n|` for
    non-cohesive laws)."""
    return jnp.asarray(friction) * jnp.abs(normal_force)


def adhesive_limit(friction: Any, elastic_normal_force: Any, pull_off_force: Any) -> Array:
    r"""Thornton's adhesive cap $\mu|F_{ne} + 2F_{po}|$ (N): $F_{ne}$ the elastic (Hertz, or
    the law's conservative) normal force, $F_{po} > 0$ the pull-off force (`jkr_pull_off`,
    `dmt_pull_off`). At pull-off ($F_{ne} = -F_{po}$) the cap is $\mu F_{po}$ (Thornton 1991;
    Marshall 2009, eq. 43; LAMMPS `pair granular`, `F_n0 = |F_ne + 2F_pulloff|`)."""
    return jnp.asarray(friction) * jnp.abs(elastic_normal_force + 2.0 * pull_off_force)


def jkr_pull_off(work_of_adhesion: Any, r_eff: Any) -> Array:
    r"""JKR pull-off force $F_{po} = \tfrac32\pi wR^*$ (N), $w$ the work of adhesion (J/m²).

    LAMMPS writes $3\pi\gamma R$ with its cohesion parameter the surface energy $\gamma = w/2$:
    the same force (docs/model.md §9)."""
    return 1.5 * math.pi * jnp.asarray(work_of_adhesion) * jnp.asarray(r_eff)


def dmt_pull_off(work_of_adhesion: Any, r_eff: Any) -> Array:
    r"""DMT pull-off force $F_{po} = 2\pi wR^*$ (N) (LAMMPS' $4\pi\gamma R$, $\gamma = w/2$)."""
    return 2.0 * math.pi * jnp.asarray(work_of_adhesion) * jnp.asarray(r_eff)
