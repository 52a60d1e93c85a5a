r"""Thornton & Ning's (1998) adhesive elastic-plastic law as a contact model: `"thornton-ning"`.

Thornton, C. & Ning, Z. (1998), "A theoretical model for the stick/bounce behaviour of adhesive,
elastic-plastic spheres", Powder Technology 99, 154–162 (equation numbers theirs; docs/model.md
§8 for the decisions and for which source says what). Radius $R$ ($R^{eff}$), $E^*$, limiting
contact pressure $p_y$ (`Params.yield_strength`), work of adhesion $w$ (their $\Gamma$,
`Params.surface_energy`), $P_c = \tfrac32\pi wR$.

- **Loading**, elastic: JKR (`jaxdem.contact._jkr`) for $w > 0$, Hertz for $w = 0$, until the central
  contact pressure reaches $p_y$ at the contact radius $a_y$:
  $p_y = 2E^*a_y/(\pi R) - (2wE^*/(\pi a_y))^{1/2}$ (eq. 65; $a_y = \pi Rp_y/(2E^*)$, eq. 9,
  without adhesion), at $(\delta_y, F_y)$ on the elastic curve.
- **Plastic loading** (`plastic_loading="thornton-ning"`, default): the Hertzian part of the JKR
  pressure is capped at $p_y$ as without adhesion (eq. 19) and the adhesive part keeps the
  edge of the yield radius,
  $$F = P_{1y} + \pi p_y(a^2 - a_y^2) - a_y(8\pi wE^*a)^{1/2},\qquad
    \delta = \frac{a^2}{R} - \left(\frac{2\pi wa}{E^*}\right)^{1/2},$$
  $P_{1y} = 4E^*a_y^3/(3R)$: the contact radius keeps the JKR relation of the elastic curve.
  Its stiffness is their eq. 69,
  $dF/d\delta = (3\pi Rp_y P_1^{1/2} - 2a_yE^*P_c^{1/2})/(3P_1^{1/2} - P_c^{1/2})$ with
  $P_1 = 4E^*a^3/(3R)$; without adhesion it is eq. 19, $F = F_y + \pi p_yR(\delta - \delta_y)$.
  `plastic_loading="eq19"` keeps eq. 19 with adhesion too, $F = F_y + \pi p_yR(\delta -
  \delta_y)$ and $a^2 = a_y^2 + R(\delta - \delta_y)$ (an earlier decision of ours).
- **Unloading** from the largest overlap $\delta_{max}$ ($F_{max}$, $a_{max}$): the elastic
  curve (JKR or Hertz) of the enlarged radius $R_p$, shifted by $\delta_p$, through the turning
  point with the same contact radius (as their eq. 28 without adhesion), $R_pP_{1p} = RP_{1e}$
  with $P_{1e} = 4E^*a_{max}^3/(3R)$ and $P_{1p} = F_{max} + (4P_cP_{1e})^{1/2}$:
  $4E^*a_{max}^3/(3R_p) = F_{max} + (8\pi wE^*a_{max}^3)^{1/2}$, which for $w = 0$ is their
  eq. 28, $R_p = \frac{4E^*}{3F_{max}}\left(\frac{2F_{max} + F_y}{2\pi p_y}\right)^{3/2}$
  (eq. 29: $F = \tfrac43E^*R_p^{1/2}(\delta - \delta_p)^{3/2}$). The pull-off force is then
  $\tfrac32\pi wR_p$ (eq. 77). Unloaded before yield, $R_p = R$, $\delta_p = 0$: the loading
  curve. Reloading follows it up to $\delta_{max}$, then the plastic loading curve.
- **Detachment**: at the instability of the unloading JKR curve, $F = -\tfrac59\cdot\tfrac32\pi
  wR_p$ (their displacement-controlled criterion; `detachment="force"`: at its pull-off
  force); without adhesion at $\delta = \delta_p$.
- **Damping** (not in their paper; $\alpha_d = 0$ gives it): Tsuji's on the elastic part,
  $\alpha_d(m^{eff}\tfrac43E^*a)^{1/2}\dot\delta$, $a$ the current contact radius;
  $0 \le \alpha_d < \sqrt5$ (beyond, Hertz–Tsuji has no restitution: `check_params`).
- **Range**: their loading is elastic until yield, so the yield point must lie past first
  contact, $a_y > (2\pi wR^2/E^*)^{1/3}$ (the JKR radius at $\delta = 0$), i.e.
  $p_y > p_{min} = (2wE^{*2}/(\pi^2R))^{1/3}$, or $w < \pi^2Rp_y^3/(2E^{*2})$ (`check_params`
  refuses the rest, naming `surface_energy`; traced inputs outside it are `valid = False`,
  `in_range`, and then load plastically from first contact, as LIGGGHTS' `thornton_ning`).

Undamped, without adhesion: yield velocity $V_y = 1.56\,(p_y^5/(E^{*4}\rho))^{1/2}$ (eq. 11)
and $e(V/V_y)$ of eq. 44; without yield: JKR, $e = (1 - V_s^2/V^2)^{1/2}$.

**Internal units**: lengths in $\delta_{y0} = (\pi p_y/(2E^*))^2R$ (the yield overlap without
adhesion), forces in $K\delta_{y0}^{3/2}$ ($K = \tfrac43E^*R^{1/2}$; $F_y = 1$ without
adhesion), contact radii in $(R\delta_{y0})^{1/2}$, mass $m^{eff}$. **State**: $x = \delta -
x_o$, the overlap from the break point of the current unloading curve ($x_o = 0$ before the
first turning point): the steps are graded towards the break, and the float32 spacing of $x$
there is then that of numbers near zero, however deep the impact was (measured from
$\delta = 0$ the graded steps would stall below the spacing of $x_o$).

**Stuck**: on the unloading branch the mechanical energy below the potential at the break point
(definitive, as for JKR), from the break point's own terms (`_curve_work`: exact in float32).
While loading elastically, the same test on the loading curve when the particle cannot reach
yield; a particle that may still yield is decided after its turning point, or while loading
plastically once it can load at most `CREEP` = 1e-3 of its overlap further (a strongly damped
particle may creep towards the plastic curve's $F = 0$, where $F_y < 0$, and never turn):
against the lowest break potential of the unloading curves it can still reach,
$U_{break}(\delta_t) = U(\delta_t) - W_{back}(\delta_t)$ over turning points $\delta_t \ge
\delta$ ($W_{back}$ the work the unloading curve of $\delta_t$ gives back up to its break):
$U_{break}$ falls past yield (where $F_y < 0$) and rises beyond its one minimum at $\delta^*$
(`TNCoefficients.x_star`), so the bound is $\tfrac12m\dot\delta^2 + U(\delta) -
U_{break}(\max(\delta, \delta^*))$. `max_overlap` is then the turning point's overlap, or for an
impact stuck before its first turning point where its energy runs out on the loading curve
(exact undamped; with damping within `CREEP` of the truth when plastic, an upper bound when
elastic).
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from .._params import HERTZ_TIME_FACTOR, Params, concrete, restitution_from_damping, show_value
from ._dmt import _power
from ._jkr import DETACHMENTS, U_END, jkr_overlap
from ._model import ELASTIC_READS, ContactModel, register_model, yield_when_loaded
from ._thornton_ning_curves import (
    TNCoefficients,
    TNHistory,
    _break_overlap,
    _curve_work,
    _safe,
    break_potential,
    elastic_curve,
    loading_break_potential,
    loading_curve,
    max_surface_energy,
    plastic_curve_stiffness,
    scaled_coefficients,
    turning_point,
)

Array = jax.Array

LOADING = 0  #: elastic first loading (JKR, or Hertz without adhesion)
PLASTIC = 1  #: plastic loading beyond yield (module docstring)
UNLOADING = 2  #: unloading/reloading on the curve of radius R_p, shifted by delta_p
APART = 3  #: the contact has broken

#: The plastic loading curves (module docstring): Thornton & Ning's eqs. 66-69, or eq. 19 as
#: without adhesion.
PLASTIC_LOADINGS = ("thornton-ning", "eq19")

#: Tsuji's damping has a restitution only below this $\alpha_d$ (Antypov & Elliott 2011):
#: beyond it the Hertz–Tsuji contact is overdamped.
ALPHA_D_MAX = math.sqrt(5.0)

#: A plastically loading particle that can load at most this fraction of its overlap further
#: is decided by the bound on its turning points (`escape_energy`).
CREEP = 1e-3


@dataclasses.dataclass(frozen=True)
class ThorntonNingModel(ContactModel):
    """Thornton & Ning's adhesive elastic-plastic law (module docstring).

    - `detachment`: `"displacement"` (default, theirs) or `"force"` (at the unloading curve's
      pull-off force, as LAMMPS' JKR).
    - `plastic_loading`: `"thornton-ning"` (default, their eqs. 66–69) or `"eq19"` (eq. 19
      with adhesion too; the same without adhesion).
    """

    detachment: str = "displacement"
    plastic_loading: str = "thornton-ning"

    n_guards = 2
    n_phases = APART + 1

    def __post_init__(self) -> None:
        if self.detachment not in DETACHMENTS:
            raise ValueError(f"detachment must be one of {DETACHMENTS}, got {self.detachment!r}")
        if self.plastic_loading not in PLASTIC_LOADINGS:
            raise ValueError(
                f"plastic_loading must be one of {PLASTIC_LOADINGS}, got {self.plastic_loading!r}"
            )

    @property
    def name(self) -> str:
        return "thornton-ning"

    def reads(self) -> frozenset[str]:
        """The elastic constants, mass and damping, $w$ and the limiting pressure $p_y$
        (`yield_strength`)."""
        return ELASTIC_READS | {"surface_energy", "yield_strength"}

    @property
    def u_end(self) -> float:
        return U_END[self.detachment]

    def check_params(self, params: Params) -> None:
        """$\\alpha_d < \\sqrt5$ (`ALPHA_D_MAX`): beyond it Tsuji's damping has no restitution
        (the Hertz–Tsuji contact is overdamped, and an unloading without adhesion never ends
        in finite time). And the law's range (module docstring): yield past first contact,
        $w < w_{max} = \\pi^2Rp_y^3/(2E^{*2})$ (`max_surface_energy`)."""
        a = concrete(params.alpha_d)
        if a is not None and not np.all(a < ALPHA_D_MAX):
            raise ValueError(
                f"alpha_d must be < sqrt(5) = {ALPHA_D_MAX:.4f} for model 'thornton-ning' (beyond "
                f"it Tsuji's damping has no restitution: the contact is overdamped), got {show_value(a)}"
            )
        w, w_max = concrete(params.surface_energy), concrete(max_surface_energy(params))
        if w is not None and w_max is not None and not np.all(w < w_max):
            bad = np.broadcast_to(w >= w_max, np.broadcast_shapes(w.shape, w_max.shape))
            w_bad = np.broadcast_to(w, bad.shape)[bad]
            raise ValueError(
                "surface_energy must be < pi^2 R_eff p_y^3 / (2 E*^2) "
                f"= {show_value(np.broadcast_to(w_max, bad.shape)[bad])} J/m^2 for model "
                "'thornton-ning' (Thornton & Ning's loading is elastic until yield: above it the "
                "JKR contact exceeds yield_strength p_y as it forms, outside their law; "
                f"equivalently yield_strength > (2 w E*^2 / (pi^2 R_eff))^(1/3)), got {show_value(w_bad)}"
            )

    def coefficients(self, params: Params):
        return scaled_coefficients(params, self.plastic_loading, self.u_end)

    def sticking_velocity_estimate(self, params: Params) -> Array:
        """JKR's $V_s/e(\alpha_d)$ on the loading curve (0 without adhesion: nothing sticks
        then, give `v_min`, `v_max`). Yield raises the true value above it."""
        c, scales = self.coefficients(params)
        work = self._loading_break_potential(c) * scales.energy
        v_s = jnp.sqrt(2.0 * work / scales.mass)
        return v_s / restitution_from_damping(params.alpha_d)

    def start(self, c: TNCoefficients):
        """At first contact, $\\delta = 0$: loading, or plastic loading where the contact
        yields as it forms ($\\delta_y < 0$, outside their model: `in_range`)."""
        zero = jnp.zeros_like(c.alpha_d)
        plastic = c.x_y < 0
        phase = jnp.where(plastic, PLASTIC, LOADING).astype(jnp.int32)
        memory = TNHistory(zero, jnp.ones_like(zero), zero, zero, plastic.astype(zero.dtype))
        return phase, zero, memory

    def contact_time(self, c: TNCoefficients, v):
        """The Hertz contact time ($K = 1$) at $(v^2 + 2W)^{1/2}$, $W$ the JKR snap-off work."""
        work = self._loading_break_potential(c)
        return HERTZ_TIME_FACTOR * jnp.sqrt(v**2 + 2.0 * jnp.abs(work)) ** -0.2

    def mass(self, c):
        return jnp.ones_like(c.alpha_d)

    def overlap(self, x, memory: TNHistory):
        """$\\delta = x + x_o$ (module docstring: the state's origin)."""
        return x + memory.x_o

    # ---- the curves

    def in_range(self, c: TNCoefficients) -> Array:
        r"""Their loading is elastic until the contact pressure reaches $p_y$: the yield point
        must lie past first contact, $\delta_y > 0$. With adhesion and a low $p_y$ the
        adhesive contact is already above $p_y$ as it forms ($a_y$ below the JKR radius at
        $\delta = 0$), outside their model: such impacts are marked `valid = False`."""
        return c.x_y > 0

    def _loading(self, x, c: TNCoefficients):
        """`(F, a, U)` on first loading at overlap `x` (`loading_curve`)."""
        return loading_curve(x, c, self.plastic_loading)

    def _unloading(self, x, memory: TNHistory, c: TNCoefficients):
        """`(F, a, U)` on the unloading curve at state `x` (from its break point); $U$
        continuous with the loading potential at $\\delta_{max}$."""
        f, a, u = elastic_curve(x + self._break(memory, c), memory.rho, c)
        _, _, u_max = elastic_curve(memory.x_max - memory.x_p, memory.rho, c)
        _, _, u_load_max = self._loading(memory.x_max, c)
        return f, a, u - u_max + u_load_max

    def _break(self, memory: TNHistory, c: TNCoefficients):
        """Where the unloading curve breaks, from its contact point ($x_o - \\delta_p$)."""
        return _break_overlap(memory.rho, c, self.u_end)

    def _loading_break_potential(self, c: TNCoefficients):
        """$U$ at the break point of the loading curve (the JKR snap-off work; 0 for Hertz)."""
        return loading_break_potential(c, self.u_end)

    def _break_potential(self, x, c: TNCoefficients):
        """$U_{break}$ at a turning point at overlap `x` (`break_potential`)."""
        return break_potential(x, c, self.plastic_loading, self.u_end)

    # ---- the dynamics

    def forces(self, phase, x, v, memory: TNHistory, c: TNCoefficients):
        f_load, a_load, _ = self._loading(x + memory.x_o, c)
        f_unload, a_unload, _ = elastic_curve(x + self._break(memory, c), memory.rho, c)
        unloading = phase == UNLOADING
        touching = phase != APART
        f = jnp.where(touching, jnp.where(unloading, f_unload, f_load), 0.0)
        a = jnp.where(unloading, a_unload, a_load)
        damping = c.alpha_d * _power(a, 0.5) * v
        return f, jnp.where(touching, damping, 0.0)

    def guards(self, phase, x, v, memory: TNHistory, c: TNCoefficients, one_sided=False):
        """Turning point / reload past $\\delta_{max}$ (0); yield / the break (1). With
        `one_sided`, the break is `leaving_contact` (`event_guards`)."""
        one = jnp.ones_like(x)
        top = memory.x_max - memory.x_o
        g0 = jnp.select([phase == UNLOADING, phase == APART], [top - x, one], v)
        exit_ = self.leaving_contact(x, v, memory, c) if one_sided else x
        yield_ = c.x_y - memory.x_o - x
        g1 = jnp.select([phase == LOADING, phase == UNLOADING], [yield_, exit_], one)
        return jnp.stack([g0, g1])

    def event_guards(self, phase, x, v, memory: TNHistory, c: TNCoefficients):
        """`guards` for an integrator that tests their signs at step ends only (the diffrax
        reference): the same zeros, and negative after the break even where the plain guard
        would come back (`leaving_contact`). Gear finds such dips itself."""
        return self.guards(phase, x, v, memory, c, one_sided=True)

    def leaving_contact(self, x, v, memory: TNHistory, c: TNCoefficients):
        r"""The guard that ends the unloading phase at the break point $x = 0$ (internal units):

        $$g = x - 2\ell\,\frac{\dot\delta_+}{\dot\delta_+ + v_n},\qquad
          \dot\delta_+ = \max(\dot\delta, 0),$$

        $\ell = (\Delta_0 - \Delta_{end})D_p$ the neck, from the unloading curve's force zero
        ($u^3 = 3/2$) to its break, $v_n = (2\,W_n)^{1/2}$ with $W_n$ the work across the neck
        (0 and 1 without adhesion: there is no pull-back). Moving out ($\dot\delta \le 0$) it is
        $x$. Past the break the curve continued (`contact_radius` clips at the instability)
        pulls a slow particle back, and a step that overshoots and returns would end with
        $x > 0$ and hide the crossing; after the return the particle moves inwards
        by at most $\dot\delta\,\Delta t$, and $g < 0$ while $\Delta t(\dot\delta + v_n) < 2\ell$.
        Moving inwards before the break happens only to a particle stuck already (the force is
        attractive there: its energy is below the break's). A reference step is at most
        $1/16$ of the contact time (`jaxdem.integrate._system.reference_options`); in JKR units of the
        curve $\ell = 1.04$, $v_n = 0.44$ and the returning speed is at most $\tfrac59P_c\,
        \Delta t$, so $\Delta t(\dot\delta + v_n) \ll 2\ell$ for the steps of any impact.
        """
        end = self._break(memory, c)
        d = c.d_ratio * jnp.cbrt(memory.rho)
        u0 = 1.5 ** (1.0 / 3.0)
        neck = jnp.where(c.adhesive, d * (jkr_overlap(u0) - jkr_overlap(self.u_end)), 0.0)
        work = _curve_work(neck + end, memory.rho, c, self.u_end)
        speed = jnp.where(c.adhesive, jnp.sqrt(jnp.abs(2.0 * work)), 1.0)
        inward = jnp.maximum(v, 0.0)
        back = inward / (inward + speed)
        return x - 2.0 * neck * back

    def turn(self, x, c: TNCoefficients) -> TNHistory:
        """The history after a turning point at overlap `x` (`turning_point`)."""
        return turning_point(x, c, self.plastic_loading, self.u_end)

    def jump(self, phase, index, x, v, memory: TNHistory, c: TNCoefficients):
        first = index == 0
        delta = x + memory.x_o
        turned = self.turn(delta, c)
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
            jnp.where(first, delta - turned.x_o, c.x_y - memory.x_o),
            jnp.where(first, memory.x_max - memory.x_o, jnp.zeros_like(x)),
        )
        new_v = jnp.where(loading & first, jnp.zeros_like(v), v)
        new_memory = jax.tree.map(lambda t, m: jnp.where(loading & first, t, m), turned, memory)
        # (the yield point, guard 1 while loading, marks the contact yielded)
        yield_ = loading & ~first
        new_memory = new_memory._replace(
            yielded=jnp.where(yield_, jnp.ones_like(x), new_memory.yielded)
        )
        return new_phase.astype(jnp.int32), new_x, new_v, new_memory

    def is_apart(self, phase):
        return phase == APART

    def is_touching(self, phase):
        return phase != APART

    def escape_energy(self, phase, x, v, memory: TNHistory, c: TNCoefficients):
        kinetic = 0.5 * v**2
        # Unloading: E below U at the break point of the curve.
        unload = kinetic + _curve_work(x + self._break(memory, c), memory.rho, c, self.u_end)
        # Loading elastically without the energy to yield: E below U at the break point of
        # the loading curve (it would unload along it); a particle that may still yield is
        # decided later. Loading plastically and creeping (a damped particle may approach
        # F = 0 on the plastic curve, F_y < 0, and never turn): E below the lowest U_break of
        # the turning points still ahead, once they lie within CREEP of delta (so that the
        # largest overlap, `extent`, is known to that accuracy). Each a continuous function
        # (the reference locates its zero): a maximum of the margins, negative when all are.
        delta = x + memory.x_o
        energy = kinetic + self._loading(delta, c)[2]
        load = energy - c.u_escape_load  # min(U at the loading curve's break, U at yield)
        ahead = jnp.maximum(delta, c.x_star)
        u_break = jnp.where(delta > c.x_star, self._break_potential(ahead, c), c.u_break_min)
        creep = c.k_p * delta * (self._ahead(delta, v, c) - CREEP * delta)
        plastic = jnp.where(phase == PLASTIC, jnp.maximum(energy - u_break, creep), load)
        return jnp.select([phase == UNLOADING, phase == APART], [unload, kinetic], plastic)

    def _ahead(self, delta, v, c: TNCoefficients):
        r"""How much further a particle at overlap `delta` moving in at `v` can load
        plastically, at most: the stiffness grows with $a$ (eq. 69), so
        $\tfrac12k\Delta^2 + F\Delta \le \tfrac12\dot\delta^2$ bounds it with $k$ and $F$ at
        `delta`."""
        f = self._loading(delta, c)[0]
        k = jnp.maximum(plastic_curve_stiffness(delta, c, self.plastic_loading), 1e-3 * c.k_p)
        kinetic2 = v * v
        root = jnp.sqrt(f * f + k * kinetic2)
        return jnp.where(f > 0, kinetic2 / _safe(root + f, root + f > 0), (root - f) / k)

    def step_size(self, phase, x, v, memory: TNHistory, c: TNCoefficients, dt_contact, steps):
        r"""Plastic loading: at most the half period of the plastic spring $\pi/k_p^{1/2}$ and
        3.2 relaxation times of the damping, $1/(\alpha_d a^{1/2})$ at the largest contact
        radius the phase can reach (3.2 the ratio of the Hertz contact time to it at
        $\alpha_d = 1$, as for Tomas' yielding), over `steps`. The reach: the stiffness grows
        with $a$, so $\tfrac12k\Delta^2 + F\Delta \le \tfrac12\dot\delta^2$ bounds it with $k$ and
        $F$ where the phase starts. Elastic phases: the contact time, whose ratio to the
        damping time is fixed by $\alpha_d < \sqrt5$."""
        delta = x + memory.x_o
        a_reach = self._loading(delta + self._ahead(delta, v, c), c)[1]
        half_period = math.pi / jnp.sqrt(c.k_p)
        damping = c.alpha_d * _power(a_reach, 0.5)
        relaxation = jnp.where(damping > 0, 3.2 / _safe(damping, damping > 0), jnp.inf)
        dt_plastic = jnp.minimum(dt_contact, jnp.minimum(half_period, relaxation) / steps)
        return jnp.where(phase == PLASTIC, dt_plastic, dt_contact)

    def singular_time(self, phase, x, v, memory: TNHistory, c: TNCoefficients):
        # Hertz (w = 0) is singular where the overlap of its curve vanishes: at 0 while loading,
        # at delta_p unloading; JKR at the instability where the displacement criterion breaks.
        speed = jnp.abs(v)
        end = jnp.where(phase == UNLOADING, 0.0, -memory.x_o)
        tau = (x - end) / jnp.where(speed > 0, speed, 1.0)
        # (With adhesion the break is graded for either criterion: the neck must be resolved.)
        hertz_load = (phase == LOADING) & ~c.adhesive
        near = ((phase == UNLOADING) & (v < 0)) | hertz_load
        return jnp.where(near & (speed > 0), jnp.maximum(tau, 0.0), jnp.inf)

    # ---- the outcome

    def curve_potential(self, phase, x, memory: TNHistory, c: TNCoefficients):
        """$U$ of the branch the particle is on (0 at first contact); 0 once apart (the loss
        of plasticity and of the snap-off is then the hysteresis, `energy_plastic`)."""
        _, _, u_load = self._loading(x + memory.x_o, c)
        _, _, u_unload = self._unloading(x, memory, c)
        return jnp.select([phase == UNLOADING, phase == APART], [u_unload, 0.0 * x], u_load)

    def loading(self, phase, memory: TNHistory):
        return (phase == LOADING) | ((phase == PLASTIC) & (memory.x_max == 0))

    def continue_loading(self, phase, x, memory: TNHistory, c: TNCoefficients):
        """Loading on past the yield point: plastic, as `jump` does."""
        return yield_when_loaded(phase, x, memory, c.x_y - memory.x_o, LOADING, PLASTIC)

    def extent(self, phase, x, v, memory: TNHistory, c: TNCoefficients, stuck):
        """The largest overlap. Stuck before a turning point (loading, elastically or
        plastically): where the energy runs out on the loading curve (bisection from a bracket
        doubled until $U$ exceeds it; $U$ increases beyond its minimum) — exact undamped, an
        upper bound with damping."""
        delta = x + memory.x_o
        energy = 0.5 * v**2 + self._loading(delta, c)[2]
        lo = jnp.maximum(delta, 0.0)

        def grow(_, hi):
            return jnp.where(self._loading(hi, c)[2] < energy, 2.0 * hi, hi)

        hi = jax.lax.fori_loop(0, 40, grow, jnp.maximum(jnp.abs(c.x_y), lo) + lo)

        def bisect(_, bracket):
            lo_, hi_ = bracket
            mid = 0.5 * (lo_ + hi_)
            below = self._loading(mid, c)[2] < energy
            return jnp.where(below, mid, lo_), jnp.where(below, hi_, mid)

        lo, hi = jax.lax.fori_loop(0, 60, bisect, (lo, hi))
        reach = 0.5 * (lo + hi)
        loading = (phase == LOADING) | ((phase == PLASTIC) & (memory.x_max == 0))
        return jnp.where(stuck & loading, reach, jnp.maximum(memory.x_max, delta))

    def yielded(self, memory: TNHistory):
        return memory.yielded > 0

    def detachment_overlap(self, memory: TNHistory):
        return memory.x_p


def thornton_ning(
    detachment: str = "displacement", plastic_loading: str = "thornton-ning"
) -> ThorntonNingModel:
    """Thornton & Ning's law (module docstring)."""
    return ThorntonNingModel(detachment, plastic_loading)


register_model("thornton-ning", thornton_ning)
