r"""The DMT law (Derjaguin, Muller & Toporov 1975) as a contact model: `"dmt"`.

In contact ($\delta > 0$) the Hertz force less the constant DMT adhesion,

$$F = K\delta^{3/2} - 2\pi wR,\qquad K = \tfrac43E^*R^{1/2},$$

with $w$ the work of adhesion (`Params.surface_energy`); Tsuji damping on the Hertz part,
$F_{diss} = \alpha_d(m^{eff}K)^{1/2}\delta^{1/4}\dot\delta$. Without the tail (`tail=False`,
default, as LAMMPS' `dmt`) nothing acts outside contact: the force jumps to $-2\pi wR$ at
$\delta = 0$ (no work) and the contact breaks there again. With `tail=True` the van der Waals
sphere–plane attraction acts across the gap $g = -\delta$,

$$F = -\frac{A R}{6(z_0 + g)^2} = -2\pi wR\,\frac{z_0^2}{(z_0+g)^2},\qquad A = 12\pi wz_0^2$$

(the Hamaker constant $A$ consistent with the DMT adhesion at contact), with $z_0$ =
`Params.separation`, cut off at $g = $ `cutoff` $z_0$: the impact starts and ends there.

**Internal units** (as Tomas' law): lengths in $z_0$, forces in $Kz_0^{3/2}$, mass $m^{eff}$;
the damping rate in contact is $\alpha_d\,g$ with $g = \delta^{1/4}$.
**Stuck**: the law is conservative and damping only removes energy, so the particle can leave
only if its mechanical energy $E = \tfrac12m\dot\delta^2 + U(\delta)$ ($U = 0$ at the exit) is
positive, and with strong damping ($\alpha_d \ge \sqrt5$) only if it also moves faster than
$s = cH$ (`damping_path`; the argument of `jaxdem.contact._jkr`, with $f/(gH) = \tfrac54(1 -
f_a\delta^{-3/2}) < \tfrac54$); undamped, $e = 1$ exactly.
**Steps**: in contact the Hertz contact time or 3.2 relaxation times of the damping at the
largest overlap the phase can reach, whichever is shorter; in the tail its crossing time.
**Exits** (`event_guards`): for the diffrax reference the exits after the turning point (the
contact break, the cut-off of the tail) stay negative once crossed (`leaving`).
**Limits**: without adhesion ($w = 0$: Hertz–Tsuji) the rebound just below critical damping,
$2.2 \lesssim \alpha_d < \sqrt5$ ($e < 3\cdot10^{-8}$), creeps out for longer than Gear's step
budget: undecided (NaN); with any adhesion (down to $10^{-7}$ J/m² tried) such impacts stick.
float32 decides what float64 decides except within about $10^{-6}$ of $v_{cs}$ and where the
well holds more than $10^5$ times the kinetic energy (tests/test_jkr_dmt_robust.py).
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp

from .._params import Params, effective_mass, hertz_stiffness, hertz_time, restitution_from_damping
from ._jkr import DAMPING_RATIO, RELAXATION_STEPS, escape_speed_margin, overdamped_factor
from ._model import ELASTIC_READS, ContactModel, Scales, register_model

Array = jax.Array

RANGE = 0  #: in the van der Waals tail, not touching (`tail=True` only)
LOADING = 1  #: in contact, approaching
UNLOADING = 2  #: in contact after the turning point
APART = 3  #: out of range

#: The length $L$ of the one-sided exit guards (`DMTModel.leaving`), in units of
#: $1 + \delta_{eq}$.
EXIT_LENGTH = 2.0


class DMTCoefficients(NamedTuple):
    """The DMT law in internal units: the adhesion $2\\pi wR/(Kz_0^{3/2})$ and $\\alpha_d$."""

    adhesion: Array
    alpha_d: Array


def _power(x: Array, p: float) -> Array:
    """$x^p$ for $x > 0$, 0 otherwise, with a finite gradient everywhere."""
    pos = x > 0
    return jnp.where(pos, jnp.where(pos, x, 1.0) ** p, 0.0)


def damping_path(x: Array) -> Array:
    r"""$H(\delta) = \int_0^\delta g\,d\delta' = \tfrac45\delta^{5/4}$ ($g = \delta^{1/4}$; 0 out of
    contact): the damping impulse per unit $\alpha_d$ and speed between the contact break and
    $\delta$ (internal units). A particle at $\delta$ moving slower than $s = cH$
    (`jaxdem.contact._jkr.overdamped_factor` with $M = \sup f/(gH) = \tfrac54$, since
    $f/(gH) = \tfrac54(1 - f_a\delta^{-3/2})$) can never leave (`jaxdem.contact._jkr`, "Stuck")."""
    return 0.8 * _power(x, 1.25)


@dataclasses.dataclass(frozen=True)
class DMTModel(ContactModel):
    """The DMT law (module docstring).

    - `tail`: the van der Waals attraction outside contact (default False: none).
    - `cutoff`: where the tail is cut, in units of $z_0$ (`Params.separation`); default 10,
      where it has fallen to $1/121$ of its contact value.
    """

    tail: bool = False
    cutoff: float = 10.0

    n_guards = 2
    n_phases = APART + 1
    tabor_range = (0.0, 0.1)  # Johnson & Greenwood (1997)

    def __post_init__(self) -> None:
        if not self.cutoff > 0:
            raise ValueError(f"cutoff must be > 0 (in units of z0), got {self.cutoff!r}")

    @property
    def name(self) -> str:
        return "dmt"

    def options(self):
        return {"tail": self.tail, "cutoff": self.cutoff} if self.tail else {"tail": False}

    def reads(self) -> frozenset[str]:
        """The elastic constants, mass and damping, $w$; with the tail also its range $z_0$."""
        return ELASTIC_READS | {"surface_energy"} | ({"separation"} if self.tail else set())

    @property
    def edge(self) -> float:
        """$\\delta$ where the impact starts and ends (internal units)."""
        return -self.cutoff if self.tail else 0.0

    def coefficients(self, params: Params):
        k = hertz_stiffness(params)
        length = jnp.asarray(params.separation)
        force = k * length**1.5
        mass = effective_mass(params)
        adhesion = 2.0 * jnp.pi * jnp.asarray(params.surface_energy) * params.r_eff / force
        scales = Scales(length, force, jnp.sqrt(mass * length / force), mass)
        return DMTCoefficients(adhesion, jnp.asarray(params.alpha_d)), scales

    def sticking_velocity_estimate(self, params: Params) -> Array:
        r"""$(2W(1-e^2)/m^{eff})^{1/2}/e$ with $W$ the depth of the well and $e(\alpha_d)$ the
        Hertz–Tsuji restitution (as Tomas' energy estimate, docs/model.md §5)."""
        coeffs, scales = self.coefficients(params)
        well = self.well_depth(coeffs) * scales.energy / scales.mass
        e = restitution_from_damping(params.alpha_d)
        return jnp.sqrt(2.0 * well * (1.0 - e**2)) / e

    def start(self, coeffs):
        x = self.edge * jnp.ones_like(coeffs.alpha_d)
        return (RANGE if self.tail else LOADING), x, jnp.zeros_like(x)

    def contact_time(self, coeffs, v):
        """The Hertz contact time at the contact speed $(v^2 + 2|U_{min}|)^{1/2}$."""
        return hertz_time(1.0, 1.0, jnp.sqrt(v**2 + 2.0 * self.well_depth(coeffs)))

    def well_depth(self, coeffs):
        r"""$-\min U$: the depth of the potential well (internal units); the minimum is at
        $\delta^{3/2} = f_a$ in contact."""
        f = coeffs.adhesion
        d = _power(f, 2.0 / 3.0)
        return -(0.4 * f * d - f * d + self._tail_potential_at_contact(coeffs))

    def _tail_potential_at_contact(self, coeffs):
        c = self.cutoff
        return -coeffs.adhesion * c / (1.0 + c) if self.tail else 0.0 * coeffs.adhesion

    def mass(self, coeffs):
        return jnp.ones_like(coeffs.alpha_d)

    def forces(self, phase, x, v, memory, coeffs):
        hertz = _power(x, 1.5)
        contact = hertz - coeffs.adhesion
        gap = jnp.maximum(1.0 - x, 1.0)  # 1 + g/z0; continued smoothly past the cut-off
        tail = -coeffs.adhesion / (gap * gap) if self.tail else 0.0 * x
        in_range = phase == RANGE
        f_cons = jnp.select([in_range, phase == APART], [tail, 0.0 * x], contact)
        touching = (phase == LOADING) | (phase == UNLOADING)
        f_diss = jnp.where(touching, coeffs.alpha_d * _power(x, 0.25) * v, 0.0)
        return f_cons, f_diss

    def guards(self, phase, x, v, memory, coeffs, one_sided=False):
        """Contact (range) or the turning point (loading); the range exit or the contact
        break (unloading). With `one_sided` these two exits are `leaving` (`event_guards`)."""
        one = jnp.ones_like(x)
        g0 = jnp.select([phase == RANGE, phase == LOADING], [-x, v], one)
        # One-sided after the turning point only: loading moves inward by definition.
        back = jnp.where(phase == LOADING, 0.0, self.leaving(v, coeffs)) if one_sided else 0.0
        g1 = jnp.select([phase == RANGE, phase == UNLOADING], [x - self.edge, x], one) - back
        # A range that starts at its edge: its exit guard counts only after the contact.
        g1 = jnp.where((phase == RANGE) & (memory == 0), one, g1)
        return jnp.stack([g0, g1])

    def event_guards(self, phase, x, v, memory, coeffs):
        """`guards` for the diffrax reference, which tests signs at step ends only: the exits
        stay negative after the crossing (`leaving`). Gear finds such dips itself."""
        return self.guards(phase, x, v, memory, coeffs, one_sided=True)

    def leaving(self, v, coeffs):
        r"""What the one-sided exit guards subtract from the distance to the exit (the contact
        break $\delta = 0$, or the cut-off of the tail), as Tomas' `leaving_range`:

        $$L\,\frac{\dot\delta_+}{\dot\delta_+ + v_{well}},\qquad \dot\delta_+ = \max(\dot\delta, 0),
          \quad L = 2(1 + \delta_{eq}),\quad v_{well} = (2|U_{min}|)^{1/2}.$$

        Zero moving out, so the guard vanishes at the same crossing with the same gradient.
        After the contact the particle moves inward again only once it is stuck ($\dot\delta
        = 0$ where the force pulls inward means $U < 0$), so $\dot\delta > 0$ means it crossed
        and came back: the law continued past the exit ($-f_a$ beyond the break, the tail
        beyond its cut-off) pulls a slow particle back within one step, which a plain guard
        would hide. After the return the guard is negative while $\tau(\dot\delta + v_{well})
        < L$ in a time $\tau$; the reference's step is at most $1/16$ of the contact time at
        $v_{well}$ or of a quarter tail crossing at it, and the speed after a return within
        it at most $f_a\tau$: $\tau(\dot\delta + v_{well}) \le 0.2L$ for every $f_a$ (at
        $f_a = 140$, the ammonium fluorescein preset's, $0.13L$)."""
        inward = jnp.maximum(v, 0.0)
        well = jnp.sqrt(2.0 * jnp.maximum(self.well_depth(coeffs), 0.0))
        length = EXIT_LENGTH * (1.0 + _power(coeffs.adhesion, 2.0 / 3.0))
        speeds = inward + well
        return length * jnp.where(speeds > 0, inward / jnp.where(speeds > 0, speeds, 1.0), 0.0)

    def jump(self, phase, index, x, v, memory, coeffs):
        first = index == 0
        zero = jnp.zeros_like(x)
        # Range: contact (0) or out of range (1). Loading: turning point (0).
        # Unloading: the contact breaks (1): into the tail, or apart without it.
        range_phase = jnp.where(first, jnp.where(memory > 0, UNLOADING, LOADING), APART)
        unload_phase = RANGE if self.tail else APART
        new_phase = jnp.select(
            [phase == RANGE, phase == LOADING], [range_phase, UNLOADING], unload_phase
        )
        on_edge = jnp.where(first, zero, self.edge * jnp.ones_like(x))
        new_x = jnp.select([phase == RANGE, phase == LOADING], [on_edge, x], zero)
        new_v = jnp.where(phase == LOADING, zero, v)
        new_memory = jnp.where(phase == LOADING, jnp.maximum(memory, x), memory)
        return new_phase.astype(jnp.int32), new_x, new_v, new_memory

    def is_apart(self, phase):
        return phase == APART

    def is_touching(self, phase):
        return (phase == LOADING) | (phase == UNLOADING)

    def escape_energy(self, phase, x, v, memory, coeffs):
        r"""The mechanical energy $E$ ($U = 0$ at the exit), in contact with strong damping
        $\min(E, \tfrac12(\dot\delta^2 - s^2))$ (module docstring; the second as a product, without
        cancellation); +1 while approaching in the tail, where nothing is lost and far below the
        well speed round-off would push it below 0."""
        energy = 0.5 * v**2 + self.curve_potential(phase, x, memory, coeffs)
        c = overdamped_factor(coeffs.alpha_d, DAMPING_RATIO)
        speed, s = jnp.abs(v), c * damping_path(x)
        damped = jnp.minimum(energy, escape_speed_margin(speed, s))
        energy = jnp.where((c > 0) & self.is_touching(phase), damped, energy)
        approach = (phase == RANGE) & (memory == 0)
        return jnp.where(approach, jnp.ones_like(energy), energy)

    def step_size(self, phase, x, v, memory, coeffs, dt_contact, steps):
        r"""In the tail, `steps` per crossing of a quarter of the tail at $\max(|\dot\delta|, v_{well})$
        ($v_{well}$ the speed at contact from rest at the cut-off), where the tail is steepest;
        in contact the Hertz contact time over `steps`, or `RELAXATION_STEPS` relaxation times
        $1/(\alpha_d\delta_{max}^{1/4})$ of the damping over `steps` if shorter, $\delta_{max}$
        bounding the largest overlap the phase can reach (`_reach_bound`): an explicit step much
        longer than the relaxation time is unstable. Evaluated where a phase starts."""
        energy = 0.5 * v**2 + self.curve_potential(phase, x, memory, coeffs)
        rate = coeffs.alpha_d * _power(self._reach_bound(energy, coeffs), 0.25)
        relaxation = RELAXATION_STEPS / jnp.where(rate > 0, rate, 1.0) / steps
        dt_touching = jnp.where(rate > 0, jnp.minimum(dt_contact, relaxation), dt_contact)
        if not self.tail:
            return dt_touching
        depth = -self._tail_potential_at_contact(coeffs)
        speed = jnp.maximum(jnp.abs(v), jnp.sqrt(2.0 * jnp.maximum(depth, 0.0)))
        dt_range = 0.25 * (1.0 + self.cutoff) / jnp.maximum(speed, 1e-30) / steps
        return jnp.where(phase == RANGE, dt_range, dt_touching)

    def _reach_bound(self, energy, coeffs):
        r"""An upper bound on the largest overlap a phase at mechanical energy `energy` can
        integrate to: where $U = E$, bounded by Young's inequality
        $f_a\delta \le \tfrac15\delta^{5/2} + \tfrac35 2^{2/3}f_a^{5/3}$, so that
        $\delta^{5/2} \le 5(E - U(0) + \tfrac35 2^{2/3}f_a^{5/3})$ ($2^{2/5}$ times the overlap
        itself for a deep impact, about 2 for a shallow one; the step needs only
        $\delta^{1/4}$); and with strong damping where the escape speed $s = cH$ exceeds the
        largest speed $(2(E - U_{min}))^{1/2}$: there the particle is stuck (`escape_energy`)
        and the solve ends, so the step need not resolve the damping deeper."""
        f = coeffs.adhesion
        young = 0.6 * 2.0 ** (2.0 / 3.0) * _power(f, 5.0 / 3.0)
        budget = energy - self._tail_potential_at_contact(coeffs) + young
        reach = _power(5.0 * budget, 0.4)
        c = overdamped_factor(coeffs.alpha_d, DAMPING_RATIO)
        v_max = jnp.sqrt(2.0 * jnp.maximum(energy + self.well_depth(coeffs), 0.0))
        stuck_by = _power(v_max / jnp.where(c > 0, 0.8 * c, 1.0), 0.8)  # where cH = v_max
        return jnp.where(c > 0, jnp.minimum(reach, stuck_by), reach)

    def singular_time(self, phase, x, v, memory, coeffs):
        speed = jnp.abs(v)
        tau = x / jnp.where(speed > 0, speed, 1.0)
        touching = self.is_touching(phase) & (speed > 0)
        return jnp.where(touching, jnp.maximum(tau, 0.0), jnp.inf)

    def curve_potential(self, phase, x, memory, coeffs):
        r"""$U(\delta)$, 0 at the exit: $\tfrac25\delta^{5/2} - f_a\delta + U(0)$ in contact,
        $-f_a(1/(1-\delta) - 1/(1+c))$ in the tail."""
        f = coeffs.adhesion
        at_contact = self._tail_potential_at_contact(coeffs)
        contact = 0.4 * _power(x, 2.5) - f * x + at_contact
        if self.tail:
            gap = jnp.maximum(1.0 - x, 1.0)
            tail = -f * (1.0 / gap - 1.0 / (1.0 + self.cutoff))
        else:
            tail = 0.0 * x
        return jnp.select([phase == RANGE, phase == APART], [tail, 0.0 * x], contact)

    def loading(self, phase, memory):
        return phase == LOADING

    def extent(self, phase, x, v, memory, coeffs, stuck):
        r"""The largest overlap; stuck while loading, a bound on the turning point: the smaller of
        where the energy runs out (Newton) and where the damping stops it: $\Phi = \dot\delta +
        \alpha_d H(\delta)$ (`damping_path`) has $\dot\Phi = -f \le 0$ beyond the equilibrium
        $\delta_{eq} = f_a^{2/3}$, so the turn lies where $\alpha_d H \le \Phi$ at $\delta_* =
        \max(\delta, \delta_{eq})$, the speed there at most $\dot\delta$ (from beyond it) or
        $(2(E - U(\delta_{eq})))^{1/2}$ (from before it)."""
        energy = 0.5 * v**2 + self.curve_potential(phase, x, memory, coeffs)
        at_contact = self._tail_potential_at_contact(coeffs)
        f = coeffs.adhesion
        # U(d) = 0.4 d^{5/2} - f d + U(0) is convex and increasing beyond d^{3/2} = f.
        d = jnp.maximum(jnp.maximum(x, 1.05 * _power(f, 2.0 / 3.0)), 1.0)

        def newton(_, d):
            slope = d**1.5 - f
            value = 0.4 * d**2.5 - f * d + at_contact - energy
            return jnp.where(slope > 0, d - value / jnp.where(slope > 0, slope, 1.0), d)

        reach = jax.lax.fori_loop(0, 30, newton, d)
        d_eq = _power(f, 2.0 / 3.0)
        u_eq = 0.4 * f * d_eq - f * d_eq + at_contact
        speed = jnp.where(x >= d_eq, jnp.abs(v), _power(2.0 * (energy - u_eq), 0.5))
        damped = coeffs.alpha_d > 0
        path = damping_path(jnp.maximum(x, d_eq)) + speed / jnp.where(damped, coeffs.alpha_d, 1.0)
        reach = jnp.where(damped, jnp.minimum(reach, _power(path / 0.8, 0.8)), reach)
        return jnp.where(stuck & (phase == LOADING), reach, jnp.maximum(memory, jnp.maximum(x, 0)))


def dmt(tail: bool = False, cutoff: float = 10.0) -> DMTModel:
    """The DMT law (module docstring)."""
    return DMTModel(bool(tail), float(cutoff))


register_model("dmt", dmt)
