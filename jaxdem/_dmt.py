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

**Internal units** (as Tomas' law): lengths in $z_0$, forces in $Kz_0^{3/2}$, mass $m^{eff}$.
**Stuck**: the law is conservative and damping only removes energy, so the escape energy is
the mechanical energy $\tfrac12m\dot\delta^2 + U(\delta)$ with $U = 0$ at the exit; undamped,
$e = 1$ exactly.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp

from ._model import ContactModel, Scales, register_model
from ._params import (
    Params,
    effective_mass,
    hertz_stiffness,
    hertz_time,
    restitution_from_damping,
)

Array = jax.Array

RANGE = 0  #: in the van der Waals tail, not touching (`tail=True` only)
LOADING = 1  #: in contact, approaching
UNLOADING = 2  #: in contact after the turning point
APART = 3  #: out of range


class DMTCoefficients(NamedTuple):
    """The DMT law in internal units: the adhesion $2\\pi wR/(Kz_0^{3/2})$ and $\\alpha_d$."""

    adhesion: Array
    alpha_d: Array


def _power(x: Array, p: float) -> Array:
    """$x^p$ for $x > 0$, 0 otherwise, with a finite gradient everywhere."""
    pos = x > 0
    return jnp.where(pos, jnp.where(pos, x, 1.0) ** p, 0.0)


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

    def guards(self, phase, x, v, memory, coeffs):
        one = jnp.ones_like(x)
        g0 = jnp.select([phase == RANGE, phase == LOADING], [-x, v], one)
        g1 = jnp.select([phase == RANGE, phase == UNLOADING], [x - self.edge, x], one)
        # A range that starts at its edge: its exit guard counts only after the contact.
        g1 = jnp.where((phase == RANGE) & (memory == 0), one, g1)
        return jnp.stack([g0, g1])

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
        """The mechanical energy ($U = 0$ at the exit); +1 while approaching in the tail,
        where nothing is lost and far below the well speed round-off would push it below 0."""
        energy = 0.5 * v**2 + self.curve_potential(phase, x, memory, coeffs)
        approach = (phase == RANGE) & (memory == 0)
        return jnp.where(approach, jnp.ones_like(energy), energy)

    def step_size(self, phase, x, v, memory, coeffs, dt_contact, steps):
        r"""In the tail, `steps` per crossing of a quarter of the tail at $\max(|\dot\delta|, v_{well})$
        ($v_{well}$ the speed at contact from rest at the cut-off), where the tail is steepest;
        in contact the Hertz contact time over `steps`."""
        if not self.tail:
            return dt_contact * jnp.ones_like(x)
        depth = -self._tail_potential_at_contact(coeffs)
        speed = jnp.maximum(jnp.abs(v), jnp.sqrt(2.0 * jnp.maximum(depth, 0.0)))
        dt_range = 0.25 * (1.0 + self.cutoff) / jnp.maximum(speed, 1e-30) / steps
        return jnp.where(phase == RANGE, dt_range, dt_contact)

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

    def extent(self, phase, x, v, memory, coeffs, stuck):
        """The largest overlap; stuck while loading, where the energy runs out (Newton)."""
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
        return jnp.where(stuck & (phase == LOADING), reach, jnp.maximum(memory, jnp.maximum(x, 0)))


def dmt(tail: bool = False, cutoff: float = 10.0) -> DMTModel:
    """The DMT law (module docstring)."""
    return DMTModel(bool(tail), float(cutoff))


register_model("dmt", dmt)
