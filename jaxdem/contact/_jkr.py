r"""The JKR law (Johnson, Kendall & Roberts 1971) as a contact model: `"jkr"`.

Elastic adhesive spheres of work of adhesion $w$ (J/m², `Params.surface_energy`), effective
modulus $E^*$ and radius $R$ ($R^{eff}$). The contact radius $a$ and the overlap $\delta$:

$$\delta(a) = \frac{a^2}{R} - \left(\frac{2\pi w a}{E^*}\right)^{1/2},\qquad
  F(a) = \frac{4E^*a^3}{3R} - \left(8\pi w E^* a^3\right)^{1/2}$$

(repulsion positive). **Internal units** (docs/model.md §8): lengths $\delta$ in
$D = A^2/R = 2^{2/3}S$ with $A = (2\pi wR^2/E^*)^{1/3}$ and $S = (\pi^2w^2R/E^{*2})^{1/3}$,
contact radii in $A$ ($a = A\,u^2$), forces in $4\pi wR = \tfrac83 P_c$ ($P_c = \tfrac32\pi wR$
the pull-off force), mass $m^{eff}$. Then

$$\Delta = u^4 - u,\qquad f = \tfrac23 u^6 - u^3,$$

and the stable branch $u(\Delta)$ is the largest root of the quartic $u^4 - u - \Delta = 0$,
in closed form by Ferrari's method (`contact_radius`; no iteration, as LAMMPS does).

**The impact.** The contact forms at $\delta = 0$ (the force jumps from 0 to $-\tfrac89 P_c$
at fixed $\delta$: no work), loads and unloads along the same curve, and breaks

- `detachment="displacement"` (default, Thornton & Ning's criterion): at the instability
  $d\delta/da = 0$, $\delta = -\tfrac34 S$, $F = -\tfrac59 P_c$, $a^3 = \pi w R^2/(2E^*)$;
- `detachment="force"` (LAMMPS' `jkr`): at the force minimum $F = -P_c$,
  $\delta = -\tfrac14(\tfrac34)^{1/3}D = -0.3605\,S$.

The snap-off releases the work $W = \int_{\delta_{end}}^0 |F|\,d\delta = U(\delta_{end})$
(the adhesion hysteresis; `Outcome.energy_plastic`), in internal units $\tfrac3{20} +
\tfrac1{40}4^{-1/3}$ for the displacement criterion (`JKRModel.snap_off_work`).

**Damping** (Tsuji on the elastic part): $F_{diss} = \alpha_d\,(m^{eff}k_a)^{1/2}\dot\delta$
with $k_a = \tfrac43E^*a$, which is Tsuji's $\alpha_d(m^{eff}K)^{1/2}\delta^{1/4}$ where Hertz
holds ($a = (R\delta)^{1/2}$), and finite everywhere in contact ($a \ge a_{end} > 0$). In
internal units the damping rate is $\alpha_d\,g(u)$ with $g = (2/3)^{1/2}u$.

**Stuck.** The law is conservative along one curve and damping only removes energy, so the
particle can leave only if its mechanical energy $E = \tfrac12\dot\delta^2 + U(\delta)$ exceeds
the potential at the break point, $W = U(\delta_{end})$; and with strong damping
($\alpha_d \ge \sqrt5$) only if it also moves faster than $s = c\,H(u)$ (`overdamped_factor`,
`damping_path`): `escape_energy` $= \min(E - W,\ \tfrac12(\dot\delta^2 - s^2))$, negative only
when it never can. Why: moving out at $y = -\dot\delta > 0$, $dy/d(-\delta) = f/y - \alpha_d g$
(internal units, $m = 1$), so where $y = cH$, $d(y - cH)/d(-\delta) = f/(cH) - (\alpha_d - c)g
\le 0$ as long as $f/(gH) \le c(\alpha_d - c) = M$: a particle slower than $cH$ stays slower up
to the break point, where $H = 0$, and stops before it (a particle moving inward turns first,
at $y = 0 < cH$). $M = \sup f/(gH) = \tfrac54$ (`DAMPING_RATIO`, the Hertz limit) has a real
$c$ from $\alpha_d = \sqrt5$ on: Hertz–Tsuji's critical damping, beyond which $e = 0$ (Antypov &
Elliott 2011); adhesion only holds the particle harder, so every JKR impact sticks there.
Without damping it sticks below $V_s = (2W/m^{eff})^{1/2}$ and otherwise leaves with
$e = (1 - V_s^2/V^2)^{1/2}$ (Thornton & Ning 1998, eq. 54 for a sphere on a wall).

**Steps** (`step_size`): the Hertz contact time or $3.2$ relaxation times of the damping at the
largest contact radius the phase can reach, whichever is shorter, over `steps_per_contact` (an
explicit step much longer than the relaxation time $1/(\alpha_d g)$ is unstable: at
$\alpha_d = 40$ the old contact-time step gave $e = 2\cdot10^4$); the grading towards the break
point stops 64 rounding units short of it (`singular_time`), so that float32 steps still move
the particle. **Exits** (`event_guards`): for the diffrax reference, which tests signs at step
ends only, the break guard after the turning point stays negative once crossed
(`leaving_contact`). **float32** decides what float64 decides (issue 31's presets, both
criteria) except within about $10^{-6}$ of $v_{cs}$ and far below the well speed, where the
adhesion energy exceeds $10^5$ times the kinetic energy (tests/test_jkr_dmt_robust.py).
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .._params import (
    HERTZ_TIME_FACTOR,
    Params,
    concrete,
    effective_mass,
    effective_modulus,
    restitution_from_damping,
    show_value,
)
from ._model import ELASTIC_READS, ContactModel, Scales, register_model

Array = jax.Array

LOADING = 0  #: in contact, approaching ($\dot\delta > 0$)
UNLOADING = 1  #: in contact after the turning point
APART = 2  #: the contact has broken

DETACHMENTS = ("displacement", "force")

#: $u = (a/A)^{1/2}$ where the contact breaks: the instability $u^3 = 1/4$, the force minimum
#: $u^3 = 3/4$.
U_END = {"displacement": 0.25 ** (1.0 / 3.0), "force": 0.75 ** (1.0 / 3.0)}

#: $M = \sup f/(gH)$ over the repulsive branch (`damping_path`): $\tfrac54$, the Hertz limit
#: ($u \to \infty$). With $H_{eq}$, the path from the equilibrium $u_{eq}^3 = 3/2$ (where
#: $G(u_{eq}) = \tfrac{7}{10}u_{eq}^2$), $\tfrac54gH_{eq} - f = \tfrac{7}{12}u(u^2 - u_{eq}^2)
#: \ge 0$ on it, and $H \ge H_{eq}$ there.
DAMPING_RATIO = 1.25

#: The damping step: this many relaxation times $m/(\alpha_d(mk_a)^{1/2})$ per
#: `steps_per_contact` steps, as Tomas' yielding phase (the ratio of $t_c$ to it in a Hertz
#: impact at $\alpha_d = 1$).
RELAXATION_STEPS = 3.2


def jkr_overlap(u: Array) -> Array:
    r"""$\Delta = \delta/D = u^4 - u$: the overlap of contact radius $a = A u^2$."""
    return u**4 - u


def jkr_force(u: Array) -> Array:
    r"""$f = F/(4\pi wR) = \tfrac23u^6 - u^3$: the JKR force of contact radius $a = Au^2$."""
    u3 = u**3
    return (2.0 / 3.0) * u3 * u3 - u3


def jkr_potential(u: Array) -> Array:
    r"""$U(\Delta(u)) = \int_0^\Delta f\,d\Delta' = \tfrac4{15}u^{10} - \tfrac23u^7 + \tfrac14u^4
    + \tfrac3{20}$ (internal units; 0 at $\delta = 0$, where the contact forms)."""
    u3 = u**3
    u4 = u3 * u
    return (4.0 / 15.0) * u4 * u3 * u3 - (2.0 / 3.0) * u4 * u3 + 0.25 * u4 + 0.15


def contact_radius(delta: Array) -> Array:
    r"""$u = (a/A)^{1/2}$ on the stable branch for $\Delta = \delta/D \ge -\tfrac34 4^{-1/3}$:
    the largest root of $u^4 - u - \Delta = 0$ (Ferrari). With $P = \tfrac43\Delta$ and
    $c = (\tfrac12 + (\tfrac14 + P^3)^{1/2})^{1/3}$ the resolvent cubic $t^3 + 3Pt - 1 = 0$
    has the root $t = 1/(c^2 + P + P^2/c^2)$ (the form without cancellation for any sign of
    $P$), and with $s = t^{1/2}$, $u = \tfrac12\left(s + (2/s - s^2)^{1/2}\right)$.

    Below the instability the roots are complex; the square roots are clipped there (and at
    the instability itself, where $du/d\Delta$ is infinite, the gradient is kept finite), so
    the function is finite for every input: $u = 4^{-1/3}$ for $\Delta$ below it.
    """
    p = (4.0 / 3.0) * delta
    disc = 0.25 + p**3
    root = jnp.where(disc > 0, jnp.sqrt(jnp.where(disc > 0, disc, 1.0)), 0.0)
    c = jnp.cbrt(0.5 + root)
    t = 1.0 / (c * c + p + (p / c) ** 2)
    s = jnp.sqrt(t)
    inner = 2.0 / s - s * s
    return 0.5 * (s + jnp.where(inner > 0, jnp.sqrt(jnp.where(inner > 0, inner, 1.0)), 0.0))


def overdamped_factor(alpha_d: Array, ratio: float) -> Array:
    r"""$c = \tfrac12\left(\alpha_d + (\alpha_d^2 - 4M)^{1/2}\right)$ for $\alpha_d^2 \ge 4M$, else
    0: the larger root of $c(\alpha_d - c) = M$ (`ratio`), the factor of the escape speed
    $s = cH$ (`damping_path`). With $M \ge \sup f/(gH)$ over the repulsive branch it makes $s$
    a lower bound on the speed needed to leave (module docstring); below $\alpha_d = 2M^{1/2}$
    there is none. Written as $\tfrac12\alpha_d(1 + ((1 - r)(1 + r))^{1/2})$, $r =
    2M^{1/2}/\alpha_d$, so that no square of $\alpha_d$ overflows (float32 from $10^{19}$)."""
    strong = alpha_d >= 2.0 * math.sqrt(ratio)
    r = 2.0 * math.sqrt(ratio) / jnp.where(strong, alpha_d, 1.0)
    disc = (1.0 - r) * (1.0 + r)
    # the inner `where` keeps the derivative finite at alpha_d = 2 M^{1/2} itself
    root = jnp.where(disc > 0, jnp.sqrt(jnp.where(disc > 0, disc, 1.0)), 0.0)
    return jnp.where(strong, 0.5 * alpha_d * (1.0 + root), 0.0)


def escape_speed_margin(speed: Array, s: Array) -> Array:
    r"""$\tfrac12(\dot\delta^2 - s^2)$ in the form
    $\tfrac12(|\dot\delta| - s_c)(|\dot\delta| + s_c)$, $s_c = \min(s, 2|\dot\delta| + 1)$
    (internal units): the same sign and the same zero (at
    $s = |\dot\delta|$, where the cap does not act), without cancellation, and finite however
    large $\alpha_d$ makes $s$ (a stuck criterion, not an energy to report: only its sign and
    its zero are used)."""
    capped = jnp.minimum(s, 2.0 * speed + 1.0)
    return 0.5 * (speed - capped) * (speed + capped)


def damping_path(u: Array, u_end: float) -> Array:
    r"""$H(u) = \int_{\delta_{end}}^{\delta} g\,d\delta' = (2/3)^{1/2}\,(G(u) - G(u_{end}))$, with
    $G = \tfrac45u^5 - \tfrac12u^2$ and $g = (2/3)^{1/2}u$: the damping impulse per unit
    $\alpha_d$ and speed between the break point $u_{end}$ and $u$ (internal units). A particle
    at $u$ moving slower than $s = cH$ (`overdamped_factor`, $M = 5/4$) can never reach the
    break point, however much energy it has (module docstring, "Stuck")."""

    def big_g(x):
        return 0.8 * x**5 - 0.5 * x**2

    return math.sqrt(2.0 / 3.0) * jnp.maximum(big_g(u) - big_g(u_end), 0.0)


class JKRCoefficients(NamedTuple):
    """The JKR law in internal units (module docstring): only the damping factor is left."""

    alpha_d: Array


def jkr_units(params: Params) -> Scales:
    r"""The SI value of the internal units: length $D = (2\pi w/E^*)^{2/3}R^{1/3}$, force
    $4\pi wR$, mass $m^{eff}$, time $(m^{eff}D/(4\pi wR))^{1/2}$."""
    w = jnp.asarray(params.surface_energy)
    r = jnp.asarray(params.r_eff)
    length = (2.0 * math.pi * w / effective_modulus(params)) ** (2.0 / 3.0) * r ** (1.0 / 3.0)
    force = 4.0 * math.pi * w * r
    mass = effective_mass(params)
    return Scales(length, force, jnp.sqrt(mass * length / force), mass)


@dataclasses.dataclass(frozen=True)
class JKRModel(ContactModel):
    r"""The JKR law with Tsuji damping on the elastic part (module docstring).

    - `detachment`: `"displacement"` (default; the instability at $\delta = -\tfrac34S$,
      Thornton & Ning's criterion) or `"force"` (the pull-off force $-P_c$, LAMMPS').
    """

    detachment: str = "displacement"

    n_guards = 2
    n_phases = APART + 1
    tabor_range = (5.0, float("inf"))  # Johnson & Greenwood (1997)

    def __post_init__(self) -> None:
        if self.detachment not in DETACHMENTS:
            raise ValueError(f"detachment must be one of {DETACHMENTS}, got {self.detachment!r}")

    @property
    def name(self) -> str:
        return "jkr"

    def reads(self) -> frozenset[str]:
        """The elastic constants, mass and damping, and $w$."""
        return ELASTIC_READS | {"surface_energy"}

    @property
    def u_end(self) -> float:
        return U_END[self.detachment]

    @property
    def delta_end(self) -> float:
        """$\\Delta$ where the contact breaks (internal units)."""
        return self.u_end**4 - self.u_end

    def check_params(self, params: Params) -> None:
        """The JKR units need adhesion: $w > 0$ (without it JKR is Hertz: `"elastic"` with
        `adhesion_force=0`, or `"dmt"` / `"thornton-ning"` with $w = 0$)."""
        w = concrete(params.surface_energy)
        if w is not None and not np.all(w > 0):
            raise ValueError(
                "surface_energy must be > 0 J/m^2 for model 'jkr' (without adhesion JKR is "
                f"Hertz: use 'dmt' or 'thornton-ning' with w = 0), got {show_value(w)}"
            )

    def sticking_velocity_estimate(self, params: Params) -> Array:
        r"""$V_s/e(\alpha_d)$ with $V_s = (2W/m^{eff})^{1/2}$ (exact without damping) and
        $e(\alpha_d)$ the Hertz–Tsuji restitution: damping takes $1 - e^2$ of the energy."""
        scales = jkr_units(params)
        v_s = jnp.sqrt(2.0 * self.snap_off_work() * scales.energy / scales.mass)
        return v_s / restitution_from_damping(params.alpha_d)

    def coefficients(self, params: Params):
        return JKRCoefficients(jnp.asarray(params.alpha_d)), jkr_units(params)

    def start(self, coeffs):
        zero = jnp.zeros_like(coeffs.alpha_d)
        return LOADING, zero, zero  # memory: the largest overlap so far

    def contact_time(self, coeffs, v):
        r"""The Hertz contact time with $K = \tfrac23$ (internal units) at the speed
        $(v^2 + 2W)^{1/2}$, $W$ the snap-off work: the adhesive oscillation sets the time
        scale of slow impacts."""
        speed = jnp.sqrt(v**2 + 2.0 * self.snap_off_work())
        return HERTZ_TIME_FACTOR * 1.5**0.4 * speed**-0.2

    def snap_off_work(self) -> float:
        r"""$W = U(\delta_{end})$: the work of separation, internal units ($\tfrac{3}{20} +
        \tfrac{u}{40}$ with $u = 4^{-1/3}$ for the displacement criterion; Thornton & Ning's
        $7.09\,(w^5R^4/E^{*2})^{1/3}$ in SI)."""
        u = self.u_end
        return (4.0 / 15.0) * u**10 - (2.0 / 3.0) * u**7 + 0.25 * u**4 + 0.15

    def mass(self, coeffs):
        return jnp.ones_like(coeffs.alpha_d)

    def forces(self, phase, x, v, memory, coeffs):
        u = contact_radius(x)
        touching = phase != APART
        f_cons = jnp.where(touching, jkr_force(u), 0.0)
        f_diss = jnp.where(touching, coeffs.alpha_d * jnp.sqrt((2.0 / 3.0) * u * u) * v, 0.0)
        return f_cons, f_diss

    def guards(self, phase, x, v, memory, coeffs, one_sided=False):
        r"""The turning point ($\dot\delta = 0$, loading) and the break ($\delta = \delta_{end}$);
        with `one_sided`, the break after the turning point is `leaving_contact`
        (`event_guards`)."""
        one = jnp.ones_like(x)
        g0 = jnp.where(phase == LOADING, v, one)  # the turning point
        exit_ = x - self.delta_end
        if one_sided:  # after the turning point only: loading moves inward by definition
            exit_ = jnp.where(phase == UNLOADING, self.leaving_contact(x, v), exit_)
        g1 = jnp.where(phase == APART, one, exit_)  # the contact breaks
        return jnp.stack([g0, g1])

    def event_guards(self, phase, x, v, memory, coeffs):
        """`guards` for the diffrax reference, which tests signs at step ends only: the break
        guard stays negative after the crossing (`leaving_contact`). Gear finds such dips
        itself (from the guard's minimum along the step) and keeps the plain guards."""
        return self.guards(phase, x, v, memory, coeffs, one_sided=True)

    def leaving_contact(self, x, v):
        r"""The one-sided break guard (internal units), as Tomas' `leaving_range`:

        $$g = \delta - \delta_{end} - L\,\frac{\dot\delta_+}{\dot\delta_+ + 1},\qquad
          \dot\delta_+ = \max(\dot\delta, 0),\quad L = 2.$$

        Moving out ($\dot\delta \le 0$) it is the distance to the break, so it vanishes at the
        same crossing with the same gradient. In contact the particle moves inward again only
        once it is stuck (where $\dot\delta = 0$ with $f > 0$ it accelerates outward; with
        $f \le 0$, $U < W$), so $\dot\delta > 0$ means it crossed and came back: the law
        continued past $\delta_{end}$ pulls a slow particle back within a step, and a plain guard
        would end the step positive and hide the crossing. After the return it is at most
        $\tau(\dot\delta + \tfrac12|f|\tau)$ inside in a time $\tau$, and $g < 0$ while
        $\tau(\dot\delta + 1) < L$. The reference's step is at most $1/16$ of the contact time at
        the speed $(v^2 + 2W)^{1/2} \ge (2W)^{1/2}$, $\tau \le 0.29$, and a particle that
        returns within one step comes back slower than $|f|\tau \le 0.1$ ($|f| \le 3/8$ beyond
        the break): $\tau(\dot\delta + 1) \le 0.32$, a margin of 6."""
        inward = jnp.maximum(v, 0.0)
        return x - self.delta_end - 2.0 * inward / (inward + 1.0)

    def jump(self, phase, index, x, v, memory, coeffs):
        turned = index == 0
        new_phase = jnp.where(turned, UNLOADING, APART).astype(jnp.int32)
        new_x = jnp.where(turned, x, self.delta_end * jnp.ones_like(x))
        new_v = jnp.where(turned, jnp.zeros_like(v), v)
        return new_phase, new_x, new_v, jnp.where(turned, jnp.maximum(memory, x), memory)

    def is_apart(self, phase):
        return phase == APART

    def is_touching(self, phase):
        return phase != APART

    def escape_energy(self, phase, x, v, memory, coeffs):
        r"""$\min(E - W,\ \tfrac12(\dot\delta^2 - s^2))$ in contact (module docstring), $\tfrac12
        \dot\delta^2$ once apart; the second term as a product, without cancellation."""
        u = contact_radius(x)
        above = 0.5 * v**2 + jkr_potential(u) - self.snap_off_work()
        speed, c = jnp.abs(v), overdamped_factor(coeffs.alpha_d, DAMPING_RATIO)
        s = c * damping_path(u, self.u_end)
        bound = jnp.where(c > 0, jnp.minimum(above, escape_speed_margin(speed, s)), above)
        return jnp.where(phase == APART, 0.5 * v**2, bound)

    def step_size(self, phase, x, v, memory, coeffs, dt_contact, steps):
        r"""The contact time over `steps`, or `RELAXATION_STEPS` relaxation times of the
        damping at the largest contact radius $u_{max}$ the phase can reach (where $U = E$,
        `_overlap_at_energy`) over `steps`, whichever is shorter: the damping rate
        $\alpha_d\,g(u_{max})$ grows with $\alpha_d$, the contact time does not, and an explicit
        step much longer than $1/(\alpha_d g)$ is unstable. Evaluated where a phase starts."""
        u = contact_radius(x)
        energy = 0.5 * v**2 + jkr_potential(u)
        u_max = contact_radius(_overlap_at_energy(energy, u))
        rate = coeffs.alpha_d * math.sqrt(2.0 / 3.0) * u_max
        relaxation = RELAXATION_STEPS / jnp.where(rate > 0, rate, 1.0) / steps
        return jnp.where(rate > 0, jnp.minimum(dt_contact, relaxation), dt_contact)

    def singular_time(self, phase, x, v, memory, coeffs):
        r"""Time to the break point while moving out: Gear grades its steps towards it. For the
        displacement criterion $da/d\delta$ is infinite there; for either, the adhesive neck
        (an $O(D)$ range of $\delta$) must be resolved however deep the impact was."""
        speed = jnp.abs(v)
        gap = jnp.maximum(x - self.delta_end, 64 * jnp.finfo(x.dtype).eps * abs(self.delta_end))
        tau = gap / jnp.where(speed > 0, speed, 1.0)
        moving_out = (phase == UNLOADING) & (v < 0)
        return jnp.where(moving_out, jnp.maximum(tau, 0.0), jnp.inf)

    def curve_potential(self, phase, x, memory, coeffs):
        """$U(\\delta)$ in contact; 0 once apart (the snap-off work is the hysteresis loss)."""
        return jnp.where(phase == APART, 0.0, jkr_potential(contact_radius(x)))

    def loading(self, phase, memory):
        return phase == LOADING

    def extent(self, phase, x, v, memory, coeffs, stuck):
        r"""The largest overlap; stuck while still loading, a bound on the turning point: the
        smaller of where the energy runs out, $U(\delta_{max}) = \tfrac12 m\dot\delta^2 +
        U(\delta)$ (Newton on $u$), and where the damping stops it (`_damped_reach`)."""
        u = contact_radius(x)
        energy = 0.5 * v**2 + jkr_potential(u)
        reach = jnp.minimum(_overlap_at_energy(energy, u), _damped_reach(u, v, energy, coeffs))
        loading = stuck & (phase == LOADING)
        return jnp.where(loading, reach, jnp.maximum(memory, x))


def _damped_reach(u: Array, v: Array, energy: Array, coeffs: JKRCoefficients) -> Array:
    r"""A bound on the turning point of a particle moving in at $\dot\delta = v$ from $u$ (internal
    units), from the damping alone: $\Phi = \dot\delta + \alpha_d H_0(\delta)$, $H_0 =
    (2/3)^{1/2}G(u)$ ($G = \tfrac45u^5 - \tfrac12u^2$, `damping_path`), has $\dot\Phi = -f
    \le 0$ beyond the equilibrium $u_{eq}^3 = 3/2$, so the turn ($\dot\delta = 0$) lies where
    $\alpha_d H_0 \le \Phi$ at $u_* = \max(u, u_{eq})$, the speed there at most $v$ (from
    beyond it) or $(2(E - U(u_{eq})))^{1/2}$ (from before it). Newton on $u$ from above ($G$ is
    increasing and convex there); +inf without damping."""
    u_eq = 1.5 ** (1.0 / 3.0)
    beyond = u >= u_eq
    room = 2.0 * (energy - jkr_potential(u_eq))  # (the inner `where`: a finite derivative at 0)
    speed = jnp.where(
        beyond, jnp.abs(v), jnp.where(room > 0, jnp.sqrt(jnp.where(room > 0, room, 1.0)), 0.0)
    )
    u_star = jnp.maximum(u, u_eq)
    damped = coeffs.alpha_d > 0
    step = speed / jnp.where(damped, coeffs.alpha_d, 1.0) / math.sqrt(2.0 / 3.0)
    target = 0.8 * u_star**5 - 0.5 * u_star**2 + step
    # G >= 0.3 u^5 for u >= 1: the start lies above the root.
    g = jnp.maximum(u_star, (target / 0.3) ** 0.2)

    def newton(_, g):
        slope = 4.0 * g**4 - g
        return g - (0.8 * g**5 - 0.5 * g**2 - target) / slope

    g = jax.lax.fori_loop(0, 30, newton, g)
    return jnp.where(damped, jkr_overlap(g), jnp.inf)


def _overlap_at_energy(energy: Array, u0: Array) -> Array:
    r"""$\Delta$ on the repulsive side where $U = $ `energy`, by Newton on $u$. $U$ is
    increasing and convex in $u$ beyond $u^3 = 3/2$ (where $f = 0$), so Newton from any start
    there converges from above; 12 steps reach round-off."""
    u = jnp.maximum(jnp.maximum(u0, 1.2), (3.75 * jnp.maximum(energy, 0.0)) ** 0.1)

    def newton(_, u):
        slope = jkr_force(u) * (4.0 * u**3 - 1.0)
        step = (jkr_potential(u) - energy) / jnp.where(slope > 0, slope, 1.0)
        return jnp.where(slope > 0, u - step, u)

    u = jax.lax.fori_loop(0, 12, newton, u)
    return jkr_overlap(u)


def jkr(detachment: str = "displacement") -> JKRModel:
    """The JKR law (module docstring)."""
    return JKRModel(detachment)


register_model("jkr", jkr)
