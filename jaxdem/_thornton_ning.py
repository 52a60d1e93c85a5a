r"""Thornton & Ning's (1998) adhesive elastic-plastic law as a contact model: `"thornton-ning"`.

Thornton, C. & Ning, Z. (1998), "A theoretical model for the stick/bounce behaviour of adhesive,
elastic-plastic spheres", Powder Technology 99, 154–162 (equation numbers theirs; docs/model.md
§8 for the decisions). Radius $R$ ($R^{eff}$), $E^*$, limiting contact pressure $p_y$
(`Params.yield_strength`), work of adhesion $w$ (their $\Gamma$, `Params.surface_energy`).

- **Loading**, elastic: JKR (`jaxdem._jkr`) for $w > 0$, Hertz for $w = 0$, until the contact
  pressure reaches $p_y$ at the contact radius $a_y$:
  $p_y = 2E^*a_y/(\pi R) - (2wE^*/(\pi a_y))^{1/2}$ (eq. 65; $a_y = \pi Rp_y/(2E^*)$, eq. 9,
  without adhesion), at $(\delta_y, F_y)$ on the elastic curve.
- **Plastic loading** (eq. 19): $F = F_y + \pi p_yR(\delta - \delta_y)$, with the contact
  radius $a^2 = a_y^2 + R(\delta - \delta_y)$ (the plastic annulus carries $p_y$).
- **Unloading** from the largest overlap $\delta_{max}$ ($F_{max}$, $a_{max}$): the elastic
  curve (JKR or Hertz) of the enlarged radius $R_p$, shifted by $\delta_p$, through the turning
  point with the same contact radius: $4E^*a_{max}^3/(3R_p) = F_{max} + (8\pi wE^*a_{max}^3)^{1/2}$,
  which for $w = 0$ is their eq. 28, $R_p = \frac{4E^*}{3F_{max}}\left(\frac{2F_{max} + F_y}
  {2\pi p_y}\right)^{3/2}$ (eq. 29: $F = \tfrac43E^*R_p^{1/2}(\delta - \delta_p)^{3/2}$). The
  pull-off force is then $\tfrac32\pi wR_p$ (eq. 77). Unloaded before yield, $R_p = R$,
  $\delta_p = 0$: the loading curve. Reloading follows it up to $\delta_{max}$.
- **Detachment**: at the instability of the unloading JKR curve, $F = -\tfrac59\cdot\tfrac32\pi
  wR_p$ (their displacement-controlled criterion); without adhesion at $\delta = \delta_p$.
- **Damping** (not in their paper; $\alpha_d = 0$ gives it): Tsuji's on the elastic part,
  $\alpha_d(m^{eff}\tfrac43E^*a)^{1/2}\dot\delta$, $a$ the current contact radius.

Undamped, without adhesion: yield velocity $V_y = 1.56\,(p_y^5/(E^{*4}\rho))^{1/2}$ (eq. 11)
and $e(V/V_y)$ of eq. 44; without yield: JKR, $e = (1 - V_s^2/V^2)^{1/2}$.

**Internal units**: lengths in $\delta_{y0} = (\pi p_y/(2E^*))^2R$ (the yield overlap without
adhesion), forces in $K\delta_{y0}^{3/2}$ ($K = \tfrac43E^*R^{1/2}$; $F_y = 1$ without
adhesion), contact radii in $(R\delta_{y0})^{1/2}$, mass $m^{eff}$.

**Stuck**: on the unloading branch the mechanical energy below the potential at the break point
(definitive, as for JKR). While loading elastically, the same test on the loading curve when the
particle cannot reach yield; a particle that may still yield is decided after its turning point.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp

from ._dmt import _power
from ._jkr import DETACHMENTS, U_END, contact_radius, jkr_force, jkr_overlap, jkr_potential
from ._model import ContactModel, Scales, register_model
from ._params import (
    HERTZ_TIME_FACTOR,
    Params,
    effective_mass,
    effective_modulus,
    restitution_from_damping,
)

Array = jax.Array

LOADING = 0  #: elastic first loading (JKR, or Hertz without adhesion)
PLASTIC = 1  #: plastic loading beyond yield, eq. 19
UNLOADING = 2  #: unloading/reloading on the curve of radius R_p, shifted by delta_p
APART = 3  #: the contact has broken


class TNCoefficients(NamedTuple):
    """Thornton & Ning's law in internal units (module docstring)."""

    adhesive: Array  # w > 0
    d_ratio: Array  # JKR length unit D = (2 pi w / E*)^{2/3} R^{1/3}, in delta_y0
    a_ratio: Array  # JKR radius unit A = (2 pi w R^2 / E*)^{1/3}, in (R delta_y0)^{1/2}
    f_ratio: Array  # JKR force unit 4 pi w R, in K delta_y0^{3/2}
    x_y: Array  # yield overlap delta_y
    a_y: Array  # yield contact radius
    f_y: Array  # yield force F_y
    k_p: Array  # plastic stiffness pi p_y R
    alpha_d: Array


class TNHistory(NamedTuple):
    """The contact history: the largest overlap, $R_p/R$ and $\\delta_p$ (internal units)."""

    x_max: Array
    rho: Array
    x_p: Array


def _safe(x, ok):
    return jnp.where(ok, x, jnp.ones_like(x))


def elastic_curve(x_rel: Array, rho: Array, c: TNCoefficients):
    r"""The elastic curve of radius $\rho R$ at overlap `x_rel` from its contact point:
    `(F, a, U)` — force, contact radius and potential ($U = 0$ at `x_rel` = 0). JKR for
    $w > 0$ (`jaxdem._jkr`, in the curve's own JKR units: length $D\rho^{1/3}$, radius
    $A\rho^{2/3}$, force $4\pi w R\rho$), Hertz for $w = 0$."""
    cube_root = jnp.cbrt(rho)  # (cheaper than pow, and this runs at every step)
    d = _safe(c.d_ratio, c.adhesive) * cube_root
    u = contact_radius(x_rel / d)
    f_unit = c.f_ratio * rho
    jkr = (f_unit * jkr_force(u), _safe(c.a_ratio, c.adhesive) * cube_root**2 * u * u)
    u_jkr = f_unit * d * jkr_potential(u)
    root = jnp.sqrt(rho)
    hertz = (root * _power(x_rel, 1.5), _power(rho * x_rel, 0.5))
    u_hertz = 0.4 * root * _power(x_rel, 2.5)
    pick = lambda a, b: jnp.where(c.adhesive, a, b)  # noqa: E731
    return pick(jkr[0], hertz[0]), pick(jkr[1], hertz[1]), pick(u_jkr, u_hertz)


def _break_overlap(rho: Array, c: TNCoefficients, u_end: float) -> Array:
    """`x_rel` where the curve of radius $\\rho R$ breaks (0 without adhesion)."""
    d = c.d_ratio * jnp.cbrt(rho)
    return jnp.where(c.adhesive, d * jkr_overlap(u_end), 0.0)


@dataclasses.dataclass(frozen=True)
class ThorntonNingModel(ContactModel):
    """Thornton & Ning's adhesive elastic-plastic law (module docstring).

    - `detachment`: `"displacement"` (default, theirs) or `"force"` (at the unloading curve's
      pull-off force, as LAMMPS' JKR).
    """

    detachment: str = "displacement"

    n_guards = 2
    n_phases = APART + 1

    def __post_init__(self) -> None:
        if self.detachment not in DETACHMENTS:
            raise ValueError(f"detachment must be one of {DETACHMENTS}, got {self.detachment!r}")

    @property
    def name(self) -> str:
        return "thornton-ning"

    @property
    def u_end(self) -> float:
        return U_END[self.detachment]

    def coefficients(self, params: Params):
        e_star = effective_modulus(params)
        r = jnp.asarray(params.r_eff)
        w = jnp.asarray(params.surface_energy)
        p_y = jnp.asarray(params.yield_strength)
        length = (math.pi * p_y / (2.0 * e_star)) ** 2 * r
        stiffness = (4.0 / 3.0) * e_star * jnp.sqrt(r)
        force = stiffness * length**1.5
        mass = effective_mass(params)
        adhesive = w > 0
        w_safe = _safe(w, adhesive)
        d_ratio = (2 * math.pi * w_safe / e_star) ** (2 / 3) * r ** (1 / 3) / length
        a_ratio = (2 * math.pi * w_safe * r**2 / e_star) ** (1 / 3) / jnp.sqrt(r * length)
        f_ratio = jnp.where(adhesive, 4.0 * math.pi * w * r / force, 0.0)
        # Eq. 65 in internal units: a - g / a^{1/2} = 1 with g = (2 w E* / (pi a_y0))^{1/2} / p_y;
        # y = a^{1/2} solves y^3 - y - g = 0 (Newton from y = 1 + g, above the root: monotone).
        a_y0 = math.pi * r * p_y / (2.0 * e_star)
        g = jnp.where(adhesive, jnp.sqrt(2.0 * w_safe * e_star / (math.pi * a_y0)), 0.0) / p_y

        def newton(_, y):
            return y - (y**3 - y - g) / (3.0 * y**2 - 1.0)

        y = jax.lax.fori_loop(0, 40, newton, 1.0 + g)
        a_y = y * y
        # The yield point on the loading curve: delta = a^2 - D (a/A)^{1/2}, F = a^3 - ...
        hertz_a = a_y / _safe(a_ratio, adhesive)
        x_y = a_y**2 - jnp.where(adhesive, d_ratio * jnp.sqrt(hertz_a), 0.0)
        f_y = a_y**3 - f_ratio * hertz_a**1.5
        k_p = math.pi * p_y * r * length / force
        coeffs = TNCoefficients(
            adhesive, d_ratio, a_ratio, f_ratio, x_y, a_y, f_y, k_p, jnp.asarray(params.alpha_d)
        )
        return coeffs, Scales(length, force, jnp.sqrt(mass * length / force), mass)

    def sticking_velocity_estimate(self, params: Params) -> Array:
        """JKR's $V_s/e(\alpha_d)$ on the loading curve (0 without adhesion: nothing sticks
        then, give `v_min`, `v_max`). Yield raises the true value above it."""
        c, scales = self.coefficients(params)
        work = self._loading_break_potential(c) * scales.energy
        v_s = jnp.sqrt(2.0 * work / scales.mass)
        return v_s / restitution_from_damping(params.alpha_d)

    def start(self, c: TNCoefficients):
        zero = jnp.zeros_like(c.alpha_d)
        return LOADING, zero, TNHistory(zero, jnp.ones_like(zero), zero)

    def contact_time(self, c: TNCoefficients, v):
        """The Hertz contact time ($K = 1$) at $(v^2 + 2W)^{1/2}$, $W$ the JKR snap-off work."""
        work = self._loading_break_potential(c)
        return HERTZ_TIME_FACTOR * jnp.sqrt(v**2 + 2.0 * jnp.abs(work)) ** -0.2

    def mass(self, c):
        return jnp.ones_like(c.alpha_d)

    # ---- the curves

    def in_range(self, c: TNCoefficients) -> Array:
        r"""Their loading is elastic until the contact pressure reaches $p_y$: the yield point
        must lie past first contact, $\delta_y > 0$. With adhesion and a low $p_y$ the
        adhesive contact is already above $p_y$ as it forms ($a_y$ below the JKR radius at
        $\delta = 0$), outside their model: such impacts are marked `valid = False`."""
        return c.x_y > 0

    def _loading(self, x, c: TNCoefficients):
        """`(F, a, U)` on first loading: the elastic curve, then eq. 19 beyond yield."""
        one = jnp.ones_like(x)
        f_el, a_el, u_el = elastic_curve(x, one, c)
        _, _, u_y = elastic_curve(c.x_y, one, c)
        dx = x - c.x_y
        f_pl = c.f_y + c.k_p * dx
        a_pl = _power(c.a_y**2 + dx, 0.5)
        u_pl = u_y + c.f_y * dx + 0.5 * c.k_p * dx * dx
        plastic = dx > 0
        pick = lambda a, b: jnp.where(plastic, a, b)  # noqa: E731
        return pick(f_pl, f_el), pick(a_pl, a_el), pick(u_pl, u_el)

    def _unloading(self, x, memory: TNHistory, c: TNCoefficients):
        """`(F, a, U)` on the unloading curve; $U$ continuous with the loading potential at
        $\\delta_{max}$."""
        f, a, u = elastic_curve(x - memory.x_p, memory.rho, c)
        _, _, u_max = elastic_curve(memory.x_max - memory.x_p, memory.rho, c)
        _, _, u_load_max = self._loading(memory.x_max, c)
        return f, a, u - u_max + u_load_max

    def _break(self, memory: TNHistory, c: TNCoefficients):
        """$\\delta$ where the unloading curve breaks."""
        return memory.x_p + _break_overlap(memory.rho, c, self.u_end)

    def _loading_break_potential(self, c: TNCoefficients):
        """$U$ at the break point of the loading curve (the JKR snap-off work; 0 for Hertz)."""
        one = jnp.ones_like(c.alpha_d)
        return elastic_curve(_break_overlap(one, c, self.u_end), one, c)[2]

    # ---- the dynamics

    def forces(self, phase, x, v, memory: TNHistory, c: TNCoefficients):
        f_load, a_load, _ = self._loading(x, c)
        f_unload, a_unload, _ = self._unloading(x, memory, c)
        unloading = phase == UNLOADING
        touching = phase != APART
        f = jnp.where(touching, jnp.where(unloading, f_unload, f_load), 0.0)
        a = jnp.where(unloading, a_unload, a_load)
        damping = c.alpha_d * _power(a, 0.5) * v
        return f, jnp.where(touching, damping, 0.0)

    def guards(self, phase, x, v, memory: TNHistory, c: TNCoefficients):
        one = jnp.ones_like(x)
        g0 = jnp.select([phase == UNLOADING, phase == APART], [memory.x_max - x, one], v)
        g1 = jnp.select(
            [phase == LOADING, phase == UNLOADING], [c.x_y - x, x - self._break(memory, c)], one
        )
        return jnp.stack([g0, g1])

    def turn(self, x, c: TNCoefficients) -> TNHistory:
        """The history after a turning point at `x`: $R_p$ and $\\delta_p$ (module docstring)."""
        yielded = x > c.x_y
        f_max, a_max, _ = self._loading(x, c)
        ratio = a_max / _safe(c.a_ratio, c.adhesive)
        adhesion = c.f_ratio * _power(ratio, 1.5)
        rho = a_max**3 / _safe(f_max + adhesion, yielded)
        d_adh = jnp.where(c.adhesive, c.d_ratio * _power(ratio, 0.5), 0.0)
        x_rel = a_max**2 / _safe(rho, yielded) - d_adh
        one = jnp.ones_like(x)
        return TNHistory(
            x, jnp.where(yielded, rho, one), jnp.where(yielded, x - x_rel, jnp.zeros_like(x))
        )

    def jump(self, phase, index, x, v, memory: TNHistory, c: TNCoefficients):
        first = index == 0
        zero = jnp.zeros_like(x)
        turned = self.turn(x, c)
        loading = (phase == LOADING) | (phase == PLASTIC)
        # Loading/plastic: turning point (0) -> unloading; loading: yield (1) -> plastic.
        # Unloading: reload past x_max (0) -> plastic or loading; the break (1) -> apart.
        reload = jnp.where(memory.x_max > c.x_y, PLASTIC, LOADING)
        new_phase = jnp.where(
            loading,
            jnp.where(first, UNLOADING, PLASTIC),
            jnp.where(first, reload, APART),
        )
        new_x = jnp.where(
            loading,
            jnp.where(first, x, c.x_y),
            jnp.where(first, memory.x_max, self._break(memory, c)),
        )
        new_v = jnp.where(loading & first, zero, v)
        new_memory = jax.tree.map(lambda t, m: jnp.where(loading & first, t, m), turned, memory)
        return new_phase.astype(jnp.int32), new_x, new_v, new_memory

    def is_apart(self, phase):
        return phase == APART

    def is_touching(self, phase):
        return phase != APART

    def escape_energy(self, phase, x, v, memory: TNHistory, c: TNCoefficients):
        kinetic = 0.5 * v**2
        _, _, u_load = self._loading(x, c)
        _, _, u_unload = self._unloading(x, memory, c)
        # Unloading: E below U at the break point. Loading elastically without the energy to
        # yield: the same on the loading curve (it would unload along it).
        _, _, u_break = self._unloading(self._break(memory, c), memory, c)
        unload = kinetic + u_unload - u_break
        _, _, u_yield = self._loading(c.x_y, c)
        energy = kinetic + u_load
        elastic = energy - self._loading_break_potential(c)
        load = jnp.where(energy < u_yield, elastic, jnp.ones_like(x))
        return jnp.select(
            [phase == UNLOADING, phase == APART, phase == LOADING], [unload, kinetic, load], 1.0
        )

    def step_size(self, phase, x, v, memory, c: TNCoefficients, dt_contact, steps):
        """Plastic loading: at most the half period of the plastic spring over `steps`."""
        half_period = math.pi / jnp.sqrt(c.k_p) / steps
        return jnp.where(phase == PLASTIC, jnp.minimum(dt_contact, half_period), dt_contact)

    def singular_time(self, phase, x, v, memory: TNHistory, c: TNCoefficients):
        # Hertz (w = 0) is singular where the overlap of its curve vanishes: at 0 while loading,
        # at delta_p unloading; JKR at the instability where the displacement criterion breaks.
        speed = jnp.abs(v)
        end = jnp.where(phase == UNLOADING, self._break(memory, c), 0.0)
        tau = (x - end) / jnp.where(speed > 0, speed, 1.0)
        # (With adhesion the break is graded for either criterion: the neck must be resolved.)
        hertz_load = (phase == LOADING) & ~c.adhesive
        near = ((phase == UNLOADING) & (v < 0)) | hertz_load
        return jnp.where(near & (speed > 0), jnp.maximum(tau, 0.0), jnp.inf)

    # ---- the outcome

    def curve_potential(self, phase, x, memory: TNHistory, c: TNCoefficients):
        """$U$ of the branch the particle is on (0 at first contact); 0 once apart (the loss
        of plasticity and of the snap-off is then the hysteresis, `energy_plastic`)."""
        _, _, u_load = self._loading(x, c)
        _, _, u_unload = self._unloading(x, memory, c)
        return jnp.select([phase == UNLOADING, phase == APART], [u_unload, 0.0 * x], u_load)

    def extent(self, phase, x, v, memory: TNHistory, c: TNCoefficients, stuck):
        """The largest overlap. Stuck while loading elastically: where the energy runs out on
        the loading curve (bisection: $U$ increases beyond its minimum)."""
        energy = 0.5 * v**2 + self._loading(x, c)[2]
        lo, hi = jnp.maximum(x, 0.0), jnp.maximum(c.x_y, x)

        def bisect(_, bracket):
            lo_, hi_ = bracket
            mid = 0.5 * (lo_ + hi_)
            below = self._loading(mid, c)[2] < energy
            return jnp.where(below, mid, lo_), jnp.where(below, hi_, mid)

        lo, hi = jax.lax.fori_loop(0, 60, bisect, (lo, hi))
        reach = 0.5 * (lo + hi)
        return jnp.where(stuck & (phase == LOADING), reach, jnp.maximum(memory.x_max, x))

    def yielded(self, memory: TNHistory):
        return memory.rho != 1.0

    def detachment_overlap(self, memory: TNHistory):
        return memory.x_p


def thornton_ning(detachment: str = "displacement") -> ThorntonNingModel:
    """Thornton & Ning's law (module docstring)."""
    return ThorntonNingModel(detachment)


register_model("thornton-ning", thornton_ning)
