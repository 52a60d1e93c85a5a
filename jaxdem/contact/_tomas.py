r"""Tomas' law as a contact model: the paper's elastic and elastic-plastic models.

`TomasModel` is the first implementation of the contact-model interface (`jaxdem.contact._model`): it
describes one impact under the force law of `jaxdem.contact._tomas_law` (eqs. 2–13) as a hybrid system.
Registered as `"elastic"` (Hertz, no yield; Fig. 5's straight lines) and `"elastic-plastic"`
(Tomas' model with yield and history-dependent adhesion).

- **State.** The *elastic overlap* $s = h - h_A$ and its rate (so that float32 resolves the ends
  of a contact near $h = h_A$ however deep the plastic indentation); the phase is one of range,
  loading, yielding, unloading, apart (`jaxdem.contact`); the memory is the `ContactHistory`.
- **Guards.** Contact onset $s = 0$ and leaving the range $s = a_{F0}$ (range); the turning
  point $\dot h = 0$ and yield $h = h_Y$ (loading); reloading past $h_U$ and entering the
  detachment range $s = 0$ (unloading). The range exit is one-sided for the diffrax reference
  (`leaving_range`).
- **Jumps.** At a turning point $h_U \leftarrow h$ and $h_A$ from eq. 9, with $s$ re-anchored;
  the state is placed exactly on the crossing.
- **Stuck.** `escape_energy` (docs/model.md §3).
- **Steps.** `step_size` per phase (docs/model.md §4); `singular_time` $s/|\dot h|$ in contact,
  where $s^{3/2}$ and $s^{1/4}$ are singular at 0.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp

from .._params import Params, hertz_time
from ._model import ELASTIC_READS, ContactModel, Scales, register_model, yield_when_loaded
from ._tomas_energy import (
    damped_reach,
    loading_escape_bound,
    loading_potential,
    potential_energy,
    reachable_overlap,
)
from ._tomas_law import (
    APART,
    DAMPING_OVERLAPS,
    LOADING,
    RANGE,
    SMALL_STRAIN_LIMIT,
    UNLOADING,
    YIELD_LAWS,
    YIELDING,
    ContactHistory,
    ContactLaw,
    TomasOptions,
    adhesion_limit,
    contact_law,
    detachment_overlap,
    loading_spring,
    phase_forces,
    scaled_law,
)

Array = jax.Array

#: The names under which Tomas' law is registered.
MODELS = ("elastic", "elastic-plastic")


def _positive(x):
    """`x` where it is > 0, 1 elsewhere (a safe denominator)."""
    return jnp.where(x > 0, x, jnp.ones_like(x))


@dataclasses.dataclass(frozen=True)
class TomasModel(ContactModel):
    """Tomas' elastic-plastic adhesive law (Jasevičius, Kačianauskas & Tomas 2009, eqs. 2–13).

    - `plastic`: `False` for the paper's *elastic* model (no yield, $h_Y = \\infty$, $h_A = 0$),
      `True` for the *elastic-plastic* model.
    - `yield_law`: `"continuous"` (default) or `"printed"` (eq. 13 literally; docs/model.md §2).
    - `damping_overlap`: `"elastic"` (default) or `"total"` (eq. 7 literally; docs/model.md §2).
    """

    plastic: bool = True
    yield_law: str = "continuous"
    damping_overlap: str = "elastic"

    n_guards = 2
    n_phases = APART + 1
    strain_limit = SMALL_STRAIN_LIMIT

    def __post_init__(self) -> None:
        if self.yield_law not in YIELD_LAWS:
            raise ValueError(f"yield_law must be one of {YIELD_LAWS}, got {self.yield_law!r}")
        if self.damping_overlap not in DAMPING_OVERLAPS:
            raise ValueError(
                f"damping_overlap must be one of {DAMPING_OVERLAPS}, got {self.damping_overlap!r}"
            )

    @property
    def name(self) -> str:
        return MODELS[int(self.plastic)]

    def options(self) -> dict[str, str]:
        return {"yield_law": self.yield_law, "damping_overlap": self.damping_overlap}

    def reads(self) -> frozenset[str]:
        """The elastic constants, mass and damping; the jump-in adhesion $F_{h0}$ and its range
        $|a_{F0}|$ (eq. 8); with yield, $p_f$, $\\kappa_p$, $\\kappa_A$ (eqs. 9–13)."""
        law = {"adhesion_force", "separation"}
        if self.plastic:
            law |= {"yield_strength", "kappa_p", "kappa_a"}
        return ELASTIC_READS | law

    @property
    def law_options(self) -> TomasOptions:
        """The options the equations of the law read (`jaxdem.contact.TomasOptions`)."""
        return TomasOptions(self.plastic, self.yield_law, self.damping_overlap)

    # ---- parameters and the start

    def coefficients(self, params: Params) -> tuple[ContactLaw, Scales]:
        """Eqs. 4, 5, 9, 11, 13 in internal units (`jaxdem.contact.scaled_law`)."""
        return scaled_law(contact_law(params))

    def start(self, law: ContactLaw):
        h0 = -law.separation
        return RANGE, h0, ContactHistory.fresh(h0)

    def contact_time(self, law: ContactLaw, v: Array) -> Array:
        r"""The Hertz contact time at the contact speed $v_c^2 = v^2 + |F_{h0}||a_{F0}|/m$
        (docs/model.md §4), $t_c = 2.87\,(16/9)^{1/5}(m/K)^{2/5}v_c^{-1/5}$."""
        v_contact = jnp.sqrt(v**2 + jnp.abs(law.adhesion_force) * law.separation / law.mass)
        return hertz_time(law.mass, law.stiffness, v_contact)

    # ---- the dynamics

    def mass(self, law: ContactLaw) -> Array:
        return law.mass

    def forces(self, phase, s, v, memory: ContactHistory, law: ContactLaw):
        return phase_forces(phase, s + memory.h_a, v, memory, law, self.law_options)

    def guards(self, phase, s, v, memory: ContactHistory, law: ContactLaw, one_sided=False):
        """The phase's guards (module docstring); with `one_sided`, the range exit is
        `leaving_range` instead of $s + |a_{F0}|$ (`event_guards`)."""
        one = jnp.ones_like(s)
        y = law.yield_overlap - memory.h_a - s if self.plastic else one
        g0 = jnp.select([phase == RANGE, phase == UNLOADING], [-s, memory.h_u - memory.h_a - s], v)
        exit_ = self.leaving_range(s, v, memory, law) if one_sided else s + law.separation
        g1 = jnp.select([phase == RANGE, phase == LOADING, phase == UNLOADING], [exit_, y, s], one)
        return jnp.stack([g0, g1])

    def event_guards(self, phase, s, v, memory: ContactHistory, law: ContactLaw):
        """`guards` for an integrator that tests their signs at step ends only (the diffrax
        reference): zero at the same crossings, and negative after the range exit even where
        the plain guard would come back (`leaving_range`). Gear finds such dips itself (from
        the guard's minimum along the step), so it keeps the cheaper plain guards."""
        return self.guards(phase, s, v, memory, law, one_sided=True)

    def leaving_range(self, s, v, memory: ContactHistory, law: ContactLaw):
        r"""The guard that ends the range phase at its outer edge $s = a_{F0}$ (internal units):

        $$g = s + |a_{F0}| - 2|a_{F0}|\,\frac{\dot h_+}{\dot h_+ + v_{well}},\qquad
          \dot h_+ = \max(\dot h, 0),\quad v_{well} = \sqrt{|F_A|\,|a_{F0}|/m^{eff}},$$

        after the first turning point, and $g = s + |a_{F0}|$ before it. Moving out
        ($\dot h \le 0$) it is the distance to the edge, so it vanishes exactly at the crossing
        with the same gradient there. The second term makes it negative once the particle moves
        inward again: the law the integrators use in this phase (eq. 10 continued past the edge,
        `range_adhesion`) pulls a slow particle back across the edge, and a step that overshoots
        and returns would end with $s + |a_{F0}| > 0$ and hide the crossing. After the return
        the particle moves at most $\dot h\,\Delta t$ inward in a step of length $\Delta t$,
        and $g < 0$ as long as $\Delta t(\dot h + v_{well}) < 2|a_{F0}|$. A step of the diffrax
        reference in this phase is at most $1/16$ of a crossing of the range at
        $\max(|\dot h_0|, v_{well})$, $\dot h_0$ the speed leaving contact, which no speed in
        the phase exceeds (`step_size` and `max_step_factor`): $\Delta t(\dot h + v_{well})
        \le |a_{F0}|/8$, a margin of 16. (After the turning point $\dot h > 0$ in the range
        happens only so: a particle that cannot leave is stuck before.) `event_guards` uses it;
        `guards` keeps the plain $s + |a_{F0}|$ for Gear, which finds such dips itself.
        """
        inward = jnp.maximum(v, 0.0)
        speeds = inward + self.well_speed(memory, law)
        back = jnp.where(speeds > 0, inward / jnp.where(speeds > 0, speeds, 1.0), 0.0)
        turned = memory.h_u > 0
        return s + law.separation * (1.0 - jnp.where(turned, 2.0 * back, 0.0))

    def jump(self, phase, index, s, v, memory: ContactHistory, law: ContactLaw):
        first = index == 0
        zero = jnp.zeros_like(s)
        # Range: enter contact (guard 0) or leave the range (guard 1).
        range_phase = jnp.where(first, jnp.where(memory.h_u > 0, UNLOADING, LOADING), APART)
        range_s = jnp.where(first, zero, -law.separation)
        # Loading / yielding: turning point (0) or yield (1).
        h = s + memory.h_a
        h_a = detachment_overlap(h, law, self.law_options)
        turned = ContactHistory(h, h_a, memory.yielded)
        yielding = memory._replace(yielded=jnp.ones_like(memory.yielded))
        load_phase = jnp.where(first, UNLOADING, YIELDING)
        load_memory = jax.tree.map(lambda p, q: jnp.where(first, p, q), turned, yielding)
        load_s = jnp.where(first, h - h_a, law.yield_overlap - memory.h_a)
        load_v = jnp.where(first, jnp.zeros_like(v), v)
        # Unloading: reload past h_U (0) or enter the detachment range (1).
        if self.plastic:
            reload = jnp.where(memory.h_u > law.yield_overlap, YIELDING, LOADING)
        else:
            reload = LOADING
        unload_phase = jnp.where(first, reload, RANGE)
        unload_s = jnp.where(first, memory.h_u - memory.h_a, zero)

        is_range = phase == RANGE
        is_load = (phase == LOADING) | (phase == YIELDING)
        new_phase = jnp.select([is_range, is_load], [range_phase, load_phase], unload_phase)
        new_s = jnp.select([is_range, is_load], [range_s, load_s], unload_s)
        new_v = jnp.where(is_load, load_v, v)
        new_memory = jax.tree.map(lambda p, q: jnp.where(is_load, p, q), load_memory, memory)
        return new_phase.astype(jnp.int32), new_s, new_v, new_memory

    def is_apart(self, phase):
        return phase == APART

    def is_touching(self, phase):
        return (phase == LOADING) | (phase == YIELDING) | (phase == UNLOADING)

    def escape_energy(self, phase, s, v, memory: ContactHistory, law: ContactLaw):
        r"""The stuck criterion (docs/model.md §3) as a function that falls through zero,
        internal units: an upper bound on the mechanical energy the particle can have when it
        reaches the range exit. Negative means stuck for good.

        - Elastic model, every phase: the mechanical energy $E = \tfrac12 m^{eff}\dot h^2 + U(h)$
          (`jaxdem.contact.potential_energy`). The law is conservative along one curve and
          damping only removes energy.
        - Elastic-plastic model, after the first turning point (unloading/reloading and the
          attraction range): $E$ on the current elastic branch. Damping only lowers $E$, and
          reloading past $h_U$ would need $E \ge U(h_U) = E_{turn}$, which damping has
          already taken away (at $\alpha_d = 0$ it can only touch $h_U$ again).
        - Elastic-plastic model, loading or yielding: `jaxdem.contact.loading_escape_bound`, a
          bound on the energy at every turning point the particle can still reach. It decides
          the soft, strongly damped contacts that creep towards equilibrium without ever
          turning.
        - Approaching in the range: $+1$. Nothing is lost there, and far below the well speed
          $E = \tfrac12 m^{eff}v_0^2$ is a tiny difference of large terms that round-off would
          push below zero.

        The impact's `status` tests its sign; the diffrax reference (`jaxdem.integrate._reference`)
        locates its zero crossing as an event, Gear on the last step (`stop_guard`).
        """
        h = s + memory.h_a
        energy = 0.5 * law.mass * v**2 + potential_energy(h, memory, law)
        approach = (phase == RANGE) & (memory.h_u == 0)
        if not self.plastic:
            return jnp.where(approach, jnp.ones_like(energy), energy)
        loading = (phase == LOADING) | (phase == YIELDING)
        bound = loading_escape_bound(h, v, law, self.law_options)
        return jnp.where(loading, bound, jnp.where(approach, jnp.ones_like(energy), energy))

    def well_speed(self, memory: ContactHistory, law: ContactLaw):
        r"""$v_{well} = \sqrt{|F_A|\,|a_{F0}|/m^{eff}}$, the speed scale of the attraction range
        (internal units; 0 without adhesion, with a finite gradient there)."""
        depth = jnp.abs(adhesion_limit(memory.h_a, law.adhesion_force, law.limit_slope))
        well = depth * law.separation / law.mass
        return jnp.where(well > 0, jnp.sqrt(jnp.where(well > 0, well, 1.0)), 0.0)

    def amplification(self, law: ContactLaw, v: Array) -> Array:
        r"""$(v_c/v)^2 = 1 + |F_{h0}||a_{F0}|/(m v^2)$: the jump-in well's work over the
        kinetic energy at the range edge (`jaxdem.contact_velocity`)."""
        return 1.0 + jnp.abs(law.adhesion_force) * law.separation / (law.mass * v**2)

    def step_size(self, phase, s, v, memory: ContactHistory, law: ContactLaw, dt_contact, steps):
        r"""The base step of a phase (internal units), from the time scales of its dynamics,
        `steps` steps per scale (docs/model.md §4):

        - range: the crossing time of the attraction range, $|a_{F0}|/\max(|\dot h|, v_{well})$;
        - loading and unloading: the Hertz contact time at the contact speed, $t_c$, or the
          relaxation time of Tsuji damping at the largest overlap the Hertz spring can reach
          (below), whichever is shorter: strong damping ($\alpha_d \gg 1$) relaxes the motion much
          faster than the contact lasts, and Gear's step must follow it to stay stable;
        - yielding: the half period of the elastic-plastic spring, $\pi(m/k_{pl})^{1/2}$, and
          the relaxation time of Tsuji damping at the largest overlap the phase can reach,
          $m/(\alpha_d\sqrt{mK}\,h_{max}^{1/4})$ (times 3.2, the ratio of $t_c$ to it in a Hertz
          impact at $\alpha_d = 1$), whichever is shorter. A soft yielding contact is much slower
          than Hertz ($k_{pl} \ll K h^{1/2}$), and at large overlap the damping much faster.

        Evaluated where a phase starts (after each event), so within a phase the step is fixed
        but for the grading at its ends.
        """
        speed = jnp.maximum(jnp.maximum(jnp.abs(v), self.well_speed(memory, law)), 1e-30)
        dt_range = law.separation / speed / steps
        h = s + memory.h_a
        # Loading and unloading: the contact time, or Tsuji's relaxation time at the largest
        # overlap the Hertz spring can reach from here, (h^{5/2} + 5 m v^2 / (4K))^{2/5}.
        h_hertz = (jnp.maximum(h, 0.0) ** 2.5 + 1.25 * law.mass * v**2 / law.stiffness) ** 0.4
        dt_elastic = jnp.minimum(dt_contact, self._relaxation(h_hertz, law) / steps)
        if not self.plastic:
            return jnp.where(phase == RANGE, dt_range, dt_elastic)
        # The largest overlap of the yielding phase: U_load is quadratic there (eq. 13).
        k_pl = law.plastic_stiffness
        f = law.adhesion_force + loading_spring(h, law, self.law_options)
        kinetic2 = law.mass * v**2  # 2 x kinetic energy
        root = jnp.sqrt(f**2 + k_pl * kinetic2)
        reach = jnp.where(f > 0, kinetic2 / _positive(root + f), (root - f) / k_pl)
        h_max = jnp.maximum(h + reach, law.yield_overlap)
        half_period = math.pi * jnp.sqrt(law.mass / k_pl)
        dt_yield = jnp.minimum(half_period, self._relaxation(h_max, law)) / steps
        return jnp.select([phase == RANGE, phase == YIELDING], [dt_range, dt_yield], dt_elastic)

    def _relaxation(self, h_max, law: ContactLaw):
        r"""Tsuji damping's relaxation time at overlap $h_{max}$, $3.2\,m/(\alpha_d\sqrt{mK}\,
        h_{max}^{1/4})$ (3.2: the ratio of $t_c$ to it in a Hertz impact at $\alpha_d = 1$, so
        that it binds only above); inf without damping."""
        damping = law.alpha_d * jnp.sqrt(law.mass * law.stiffness) * jnp.sqrt(jnp.sqrt(h_max))
        return jnp.where(damping > 0, 3.2 * law.mass / _positive(damping), jnp.inf)

    def singular_time(self, phase, s, v, memory: ContactHistory, law: ContactLaw):
        # In contact the force has s^{3/2} and s^{1/4} terms, singular at s = 0.
        speed = jnp.abs(v)
        tau = s / jnp.where(speed > 0, speed, 1.0)
        return jnp.where(self.is_touching(phase) & (speed > 0), jnp.maximum(tau, 0.0), jnp.inf)

    # ---- the outcome

    def curve_potential(self, phase, s, memory: ContactHistory, law: ContactLaw):
        r"""The potential (from the range edge) of the curve the particle is on: the
        first-loading curve in the loading phases (`jaxdem.contact.loading_potential`), the
        current elastic branch otherwise (`jaxdem.contact.potential_energy`). Along the path
        the conservative work is then $U$ plus the hysteresis loss of the loops closed so far
        (`Outcome.energy_plastic`)."""
        h = s + memory.h_a
        loading = (phase == LOADING) | (phase == YIELDING)
        return jnp.where(
            loading, loading_potential(h, law, self.law_options), potential_energy(h, memory, law)
        )

    def overlap(self, s, memory: ContactHistory):
        return s + memory.h_a

    def loading(self, phase, memory: ContactHistory):
        return (phase == LOADING) | (phase == YIELDING)

    def continue_loading(self, phase, s, memory: ContactHistory, law: ContactLaw):
        """Loading on past the yield point $h_Y$ (the plastic model): yielding, as `jump` does."""
        if not self.plastic:
            return phase, memory, jnp.full_like(s, jnp.inf)
        at = law.yield_overlap - memory.h_a
        return yield_when_loaded(phase, s, memory, at, LOADING, YIELDING)

    def extent(self, phase, s, v, memory: ContactHistory, law: ContactLaw, stuck):
        """The largest overlap. Stuck before its turning point, the impact has not reached it
        yet: a bound on it, the smaller of the energy bound (`jaxdem.contact.reachable_overlap`)
        and the damping bound (`jaxdem.contact.damped_reach`; docs/model.md §3), within which
        `jaxdem.integrate.turning_point` finds it."""
        h = s + memory.h_a
        loading = (phase == LOADING) | (phase == YIELDING)
        reachable = jnp.minimum(
            reachable_overlap(h, v, law, self.law_options),
            damped_reach(h, v, law, self.law_options),
        )
        return jnp.where(stuck & loading, reachable, jnp.maximum(memory.h_u, h))

    def detachment_overlap(self, memory: ContactHistory):
        return memory.h_a

    def yielded(self, memory: ContactHistory):
        return memory.yielded


def elastic() -> TomasModel:
    """The paper's elastic model: Hertz, Tsuji damping and jump-in adhesion, no yield. (It
    takes neither of Tomas' options: without yield there is no yield law, and the elastic
    overlap is the overlap.)"""
    return TomasModel(False)


def elastic_plastic(yield_law: str = "continuous", damping_overlap: str = "elastic") -> TomasModel:
    """Tomas' elastic-plastic model: yield, plastic unloading and history-dependent adhesion."""
    return TomasModel(True, yield_law, damping_overlap)


register_model("elastic", elastic)
register_model("elastic-plastic", elastic_plastic)
