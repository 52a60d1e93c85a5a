r"""One normal impact, end to end: parameters → force law → Gear → outcome (docs/model.md §3).

The particle starts at the edge of the attraction range, $h = a_{F0}$, approaching with
$\dot h = v_0 > 0$, and the relative motion $m^{eff}\ddot h = -F(h, \dot h, \text{history})$ is
integrated until it is

- **detached**: it leaves the range moving apart, $h - h_A < a_{F0}$ with $\dot h < 0$; the
  restitution $e = -\dot h_{out}/v_0$ is measured there (force-free); or
- **stuck**: $\tfrac12 m^{eff}\dot h^2 + U(h) < 0$ on the current elastic branch, so it can never
  leave (damping only removes energy, reloading past $h_U$ only deepens the well); $e = 0$.

If neither happens within `max_steps` the outcome is **undecided** (status
`UNDECIDED`), with `restitution` NaN so that it cannot pass for a number.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ._contact import (
    APART,
    LOADING,
    RANGE,
    SMALL_STRAIN_LIMIT,
    UNLOADING,
    YIELDING,
    ContactHistory,
    ContactLaw,
    ContactModel,
    adhesion_limit,
    contact_law,
    detachment_overlap,
    loading_escape_bound,
    loading_potential,
    loading_spring,
    phase_forces,
    potential_energy,
    reachable_overlap,
    scaled_law,
)
from ._gear import MAX_STEPS_REACHED, GearOptions, gear_solve
from ._params import HERTZ_TIME_FACTOR, Params, check_params, check_velocity

Array = jax.Array

DETACHED = 1  #: status: left the attraction range moving apart
STUCK = 2  #: status: mechanical energy below the escape threshold, can never leave
UNDECIDED = MAX_STEPS_REACHED  #: status: `max_steps` ran out before either happened
STATUS_NAMES = {DETACHED: "detached", STUCK: "stuck", UNDECIDED: "undecided"}

SOLVERS = ("gear", "diffrax")

#: Width of Gear's graded zone at each singular end of a contact, as a fraction of t_c.
GRADING_FRACTION = 0.1

#: Default Gear steps per Hertz contact time (and per crossing of the attraction range).
DEFAULT_STEPS_PER_CONTACT = 400


def curve_potential(phase, h, memory: ContactHistory, law: ContactLaw, model: ContactModel):
    r"""The potential (from the range edge) of the curve the particle is on: the first-loading
    curve in the loading phases (`jaxdem.contact.loading_potential`), the current elastic
    branch otherwise (`jaxdem.contact.potential_energy`). Along the path the conservative work
    is then $U$ plus the hysteresis loss of the loops closed so far (`energy_plastic`)."""
    loading = (phase == LOADING) | (phase == YIELDING)
    return jnp.where(loading, loading_potential(h, law, model), potential_energy(h, memory, law))


def _positive(x):
    """`x` where it is > 0, 1 elsewhere (a safe denominator)."""
    return jnp.where(x > 0, x, jnp.ones_like(x))


class ImpactArgs(NamedTuple):
    """The traced data of one impact in internal units: the law and the contact time step."""

    law: ContactLaw
    dt_contact: Array  # Hertz contact time / steps per contact time


@dataclasses.dataclass(frozen=True)
class ImpactSystem:
    r"""One normal impact as a hybrid dynamical system $m^{eff}\ddot h = -F(h,\dot h)$.

    The state is the *elastic overlap* $s = h - h_A$ and its rate (so that float32 resolves the
    ends of a contact near $h = h_A$ however deep the plastic indentation); the discrete mode is
    the phase of `jaxdem.contact` (range, loading, yielding, unloading, apart); the memory is the
    `ContactHistory`. The Gear integrator only sees these methods:

    - `acceleration`: $-F/m$ in the current phase (eq. 2);
    - `guards`: functions that cross zero from above where the phase ends — contact onset
      $s = 0$, leaving the range $s = a_{F0}$, the turning point $\dot h = 0$, yield $h = h_Y$,
      reloading past $h_U$, entering the detachment range $s = 0$;
    - `event_guards`: the same, one-sided at the range exit (`leaving_range`), for the diffrax
      reference, which tests signs at step ends only;
    - `jump`: the next phase and history (at a turning point $h_U \leftarrow h$ and $h_A$ from
      eq. 9, and $s$ re-anchored), the state placed exactly on the crossing;
    - `status`: detached or definitively stuck (docs/model.md §3);
    - `step_size`: `steps_per_contact` steps per Hertz contact time in contact, as many per
      crossing time of the attraction range outside it;
    - `singular_time`: $s/|\dot h|$ in contact, where $s^{3/2}$ and $s^{1/4}$ are singular at 0;
    - `integrands`: $F_{diss}\dot h$, $F_{cons}\dot h$ and the contact indicator, integrated
      along the path for the energy balance and the contact time;
    - `observe`: $(h, F)$, for the trajectory.
    """

    model: ContactModel
    steps_per_contact: int
    n_guards: int = 2
    n_integrands: int = 3

    def _forces(self, phase, s, v, memory: ContactHistory, args: ImpactArgs):
        return phase_forces(phase, s + memory.h_a, v, memory, args.law, self.model)

    def acceleration(self, phase, s, v, memory: ContactHistory, args: ImpactArgs):
        f_cons, f_diss = self._forces(phase, s, v, memory, args)
        return -(f_cons + f_diss) / args.law.mass

    def guards(self, phase, s, v, memory: ContactHistory, args: ImpactArgs, one_sided=False):
        """The phase's guards (see the class docstring); with `one_sided`, the range exit is
        `leaving_range` instead of $s + |a_{F0}|$ (`event_guards`)."""
        law = args.law
        one = jnp.ones_like(s)
        y = law.yield_overlap - memory.h_a - s if self.model.plastic else one
        g0 = jnp.select([phase == RANGE, phase == UNLOADING], [-s, memory.h_u - memory.h_a - s], v)
        exit_ = self.leaving_range(s, v, memory, args) if one_sided else s + law.separation
        g1 = jnp.select([phase == RANGE, phase == LOADING, phase == UNLOADING], [exit_, y, s], one)
        return jnp.stack([g0, g1])

    def event_guards(self, phase, s, v, memory: ContactHistory, args: ImpactArgs):
        """`guards` for an integrator that tests their signs at step ends only (the diffrax
        reference): zero at the same crossings, and negative after the range exit even where
        the plain guard would come back (`leaving_range`). Gear finds such dips itself (from
        the guard's minimum along the step), so it keeps the cheaper plain guards."""
        return self.guards(phase, s, v, memory, args, one_sided=True)

    def leaving_range(self, s, v, memory: ContactHistory, args: ImpactArgs):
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
        law = args.law
        inward = jnp.maximum(v, 0.0)
        speeds = inward + self.well_speed(memory, args)
        back = jnp.where(speeds > 0, inward / jnp.where(speeds > 0, speeds, 1.0), 0.0)
        turned = memory.h_u > 0
        return s + law.separation * (1.0 - jnp.where(turned, 2.0 * back, 0.0))

    def jump(self, phase, index, s, v, memory: ContactHistory, args: ImpactArgs):
        law = args.law
        first = index == 0
        zero = jnp.zeros_like(s)
        # Range: enter contact (guard 0) or leave the range (guard 1).
        range_phase = jnp.where(first, jnp.where(memory.h_u > 0, UNLOADING, LOADING), APART)
        range_s = jnp.where(first, zero, -law.separation)
        # Loading / yielding: turning point (0) or yield (1).
        h = s + memory.h_a
        h_a = detachment_overlap(h, law, self.model)
        turned = ContactHistory(h, h_a, memory.yielded)
        yielding = memory._replace(yielded=jnp.ones_like(memory.yielded))
        load_phase = jnp.where(first, UNLOADING, YIELDING)
        load_memory = jax.tree.map(lambda p, q: jnp.where(first, p, q), turned, yielding)
        load_s = jnp.where(first, h - h_a, law.yield_overlap - memory.h_a)
        load_v = jnp.where(first, jnp.zeros_like(v), v)
        # Unloading: reload past h_U (0) or enter the detachment range (1).
        if self.model.plastic:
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

    def escape_energy(self, phase, s, v, memory: ContactHistory, args: ImpactArgs):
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

        `status` tests its sign; the diffrax reference (`jaxdem._reference`) locates its zero
        crossing as an event.
        """
        law = args.law
        h = s + memory.h_a
        energy = 0.5 * law.mass * v**2 + potential_energy(h, memory, law)
        approach = (phase == RANGE) & (memory.h_u == 0)
        if not self.model.plastic:
            return jnp.where(approach, jnp.ones_like(energy), energy)
        loading = (phase == LOADING) | (phase == YIELDING)
        bound = loading_escape_bound(h, v, law, self.model)
        return jnp.where(loading, bound, jnp.where(approach, jnp.ones_like(energy), energy))

    def stop_guard(self, phase, s, v, memory: ContactHistory, args: ImpactArgs):
        """Gear ends the solve where this falls through zero inside a step: the stuck
        criterion, so that the state reported for a stuck impact is where it became stuck."""
        return self.escape_energy(phase, s, v, memory, args)

    def status(self, phase, s, v, memory: ContactHistory, args: ImpactArgs):
        stuck = self.escape_energy(phase, s, v, memory, args) < 0
        return jnp.where(phase == APART, DETACHED, jnp.where(stuck, STUCK, 0)).astype(jnp.int32)

    def well_speed(self, memory: ContactHistory, args: ImpactArgs):
        r"""$v_{well} = \sqrt{|F_A|\,|a_{F0}|/m^{eff}}$, the speed scale of the attraction range
        (internal units; 0 without adhesion, with a finite gradient there)."""
        law = args.law
        depth = jnp.abs(adhesion_limit(memory.h_a, law.adhesion_force, law.limit_slope))
        well = depth * law.separation / law.mass
        return jnp.where(well > 0, jnp.sqrt(jnp.where(well > 0, well, 1.0)), 0.0)

    def step_size(self, phase, s, v, memory: ContactHistory, args: ImpactArgs):
        r"""The base step of a phase (internal units), from the time scales of its dynamics,
        `steps_per_contact` steps per scale (docs/model.md §4):

        - range: the crossing time of the attraction range, $|a_{F0}|/\max(|\dot h|, v_{well})$;
        - loading and unloading: the Hertz contact time at the contact speed, $t_c$;
        - yielding: the half period of the elastic-plastic spring, $\pi(m/k_{pl})^{1/2}$, and
          the relaxation time of Tsuji damping at the largest overlap the phase can reach,
          $m/(\alpha_d\sqrt{mK}\,h_{max}^{1/4})$ (times 3.2, the ratio of $t_c$ to it in a Hertz
          impact at $\alpha_d = 1$), whichever is shorter. A soft yielding contact is much slower
          than Hertz ($k_{pl} \ll K h^{1/2}$), and at large overlap the damping much faster.

        Evaluated where a phase starts (after each event), so within a phase the step is fixed
        but for the grading at its ends.
        """
        law = args.law
        n = self.steps_per_contact
        speed = jnp.maximum(jnp.maximum(jnp.abs(v), self.well_speed(memory, args)), 1e-30)
        dt_range = law.separation / speed / n
        if not self.model.plastic:
            return jnp.where(phase == RANGE, dt_range, args.dt_contact)
        # The largest overlap of the yielding phase: U_load is quadratic there (eq. 13).
        h = s + memory.h_a
        k_pl = law.plastic_stiffness
        f = law.adhesion_force + loading_spring(h, law, self.model)
        kinetic2 = law.mass * v**2  # 2 x kinetic energy
        root = jnp.sqrt(f**2 + k_pl * kinetic2)
        reach = jnp.where(f > 0, kinetic2 / _positive(root + f), (root - f) / k_pl)
        h_max = jnp.maximum(h + reach, law.yield_overlap)
        half_period = math.pi * jnp.sqrt(law.mass / k_pl)
        damping = law.alpha_d * jnp.sqrt(law.mass * law.stiffness) * jnp.sqrt(jnp.sqrt(h_max))
        relaxation = 3.2 * law.mass / _positive(damping)
        dt_yield = jnp.minimum(half_period, jnp.where(damping > 0, relaxation, jnp.inf)) / n
        return jnp.select(
            [phase == RANGE, phase == YIELDING], [dt_range, dt_yield], args.dt_contact
        )

    def singular_time(self, phase, s, v, memory: ContactHistory, args: ImpactArgs):
        # In contact the force has s^{3/2} and s^{1/4} terms, singular at s = 0.
        contact = (phase == LOADING) | (phase == YIELDING) | (phase == UNLOADING)
        speed = jnp.abs(v)
        tau = s / jnp.where(speed > 0, speed, 1.0)
        return jnp.where(contact & (speed > 0), jnp.maximum(tau, 0.0), jnp.inf)

    def integrands(self, phase, s, v, memory: ContactHistory, args: ImpactArgs):
        f_cons, f_diss = self._forces(phase, s, v, memory, args)
        touching = (phase == LOADING) | (phase == YIELDING) | (phase == UNLOADING)
        return jnp.stack([f_diss * v, f_cons * v, touching.astype(s.dtype)])

    def observe(self, phase, s, v, memory: ContactHistory, args: ImpactArgs):
        f_cons, f_diss = self._forces(phase, s, v, memory, args)
        return jnp.stack([s + memory.h_a, f_cons + f_diss])


class Trajectory(NamedTuple):
    """The path of one impact, one entry per Gear step (SI): time t (s), overlap h (m),
    approach velocity hdot (m/s), total force F (N). Entries past `n` repeat the last state."""

    t: Array
    h: Array
    hdot: Array
    force: Array
    n: Array

    def trimmed(self) -> Trajectory:
        """The valid part as numpy arrays (needs concrete values)."""
        n = int(self.n) + 1
        return Trajectory(*(np.asarray(x)[:n] for x in self[:4]), n=np.asarray(self.n))


class Outcome(NamedTuple):
    r"""What one impact returns (SI units).

    - `status`: `DETACHED` (1), `STUCK` (2) or `UNDECIDED` (-1, `max_steps` ran out).
    - `stuck`: bool, `status == STUCK`.
    - `restitution` $e = -\dot h_{out}/v_0$ if detached, 0 if stuck, NaN if undecided.
    - `max_overlap` $h_{max}$ (m): the largest overlap; for an impact found stuck before its
      turning point, the largest it can still reach (`jaxdem.contact.reachable_overlap`).
    - `detachment_overlap` $h_A$ (m); `yielded` (bool).
    - `contact_time` (s): total time with the surfaces touching ($h > h_A$).
    - `energy_damping` (J): $\int F_{diss}\dot h\,dt$, the work of Tsuji damping.
    - `energy_plastic` (J): the work lost around the hysteresis loop of the conservative force
      (plasticity and the history-dependent adhesion), $\int F_{cons}\dot h\,dt - U_{end}$.
    - `energy_final` (J): $\tfrac12 m\dot h^2 + U(h)$ at the end; the balance is
      $\tfrac12 m v_0^2 = $ `energy_final + energy_damping + energy_plastic`.
    - `escape_energy` (J): the energy with which the particle reaches the range exit,
      $\tfrac12 m^{eff}(e v_0)^2$, if detached; if stuck, the negative bound of the stuck
      criterion (`ImpactSystem.escape_energy`) at the moment it decided. Stuck exactly when
      it is negative.
    - `valid` (bool): the impact stayed inside the small-strain assumptions of Hertz' and
      Tomas' laws, $h_{max} \le$ `SMALL_STRAIN_LIMIT` $R^{eff}$ (docs/model.md §3). The
      result is returned either way; outside, it is marked.
    - `n_steps`: Gear steps taken. `trajectory`: a `Trajectory` if asked for, else None.
    """

    status: Array
    stuck: Array
    restitution: Array
    max_overlap: Array
    detachment_overlap: Array
    yielded: Array
    contact_time: Array
    energy_damping: Array
    energy_plastic: Array
    energy_final: Array
    n_steps: Array
    escape_energy: Array
    valid: Array
    trajectory: Trajectory | None = None

    @property
    def detached(self) -> Array:
        return self.status == DETACHED

    @property
    def undecided(self) -> Array:
        return self.status == UNDECIDED


OUTCOME_FIELDS = (
    "stuck",
    "restitution",
    "max_overlap",
    "detachment_overlap",
    "yielded",
    "contact_time",
    "energy_damping",
    "energy_plastic",
    "escape_energy",
    "valid",
)


@dataclasses.dataclass(frozen=True)
class ImpactConfig:
    """The static settings of an impact solve (one compiled function per distinct value)."""

    model: ContactModel
    steps_per_contact: int = DEFAULT_STEPS_PER_CONTACT
    max_steps: int = 0  # 0: 60 * steps_per_contact + 4000
    locate_events: bool = True
    trajectory: bool = False
    solver: str = "gear"  # or "diffrax": the independent reference (jaxdem._reference)
    autodiff: str = "reverse"  # or "forward": plain forward mode (jvp, jacfwd, hessians)

    @property
    def gear_options(self) -> GearOptions:
        max_steps = self.max_steps or 60 * self.steps_per_contact + 4000
        # The graded zones at the two singular ends of a contact span a fixed fraction of the
        # contact time (not a fixed number of steps), so the scheme keeps its order as dt -> 0.
        return GearOptions(
            max_steps=max_steps,
            locate_events=self.locate_events,
            record=self.trajectory,
            grading_width=GRADING_FRACTION * self.steps_per_contact,
        )


def _solve(config: ImpactConfig, params: Params, v0: Array) -> dict[str, Array]:
    """One impact of scalar parameters; every output a float array (for `custom_vjp`)."""
    law, scales = scaled_law(contact_law(params))
    v = v0 / scales.velocity
    # Hertz contact time in internal units (m = K = 1), docs/model.md §4.
    v_contact = jnp.sqrt(v**2 + jnp.abs(law.adhesion_force) * law.separation / law.mass)
    t_contact = HERTZ_TIME_FACTOR * (law.mass / law.stiffness) ** 0.4 * v_contact**-0.2
    dt_contact = t_contact / config.steps_per_contact
    args = ImpactArgs(law, dt_contact)
    system = ImpactSystem(config.model, config.steps_per_contact)
    h0 = -law.separation
    memory0 = ContactHistory.fresh(h0)
    if config.solver == "gear":
        sol = gear_solve(system, h0, v, RANGE, memory0, args, config.gear_options)
    else:
        from ._reference import reference_solve

        sol = reference_solve(system, h0, v, RANGE, memory0, args, config)
    memory: ContactHistory = sol.memory
    h_end = sol.x + memory.h_a
    # Leaving the range means moving apart (hdot < 0); an exit landed otherwise would be a
    # numerical failure, reported as undecided rather than as a negative restitution.
    status = jnp.where((sol.status == DETACHED) & ~(sol.v < 0), UNDECIDED, sol.status)
    detached = status == DETACHED
    stuck = status == STUCK
    nan = jnp.full_like(v, jnp.nan)
    e = jnp.where(detached, -sol.v / v, jnp.where(stuck, jnp.zeros_like(v), nan))
    u_end = curve_potential(sol.phase, h_end, memory, law, config.model)
    escape = system.escape_energy(sol.phase, sol.x, sol.v, memory, args)
    escape = jnp.where(detached, 0.5 * law.mass * sol.v**2, escape)
    # Stuck before its turning point, the impact has not reached its largest overlap yet: report
    # the energy bound on it (docs/model.md §3).
    loading = (sol.phase == LOADING) | (sol.phase == YIELDING)
    reachable = reachable_overlap(h_end, sol.v, law, config.model)
    h_max = jnp.where(stuck & loading, reachable, jnp.maximum(memory.h_u, h_end))
    max_overlap = h_max * scales.length
    out = dict(
        status=status.astype(v.dtype),
        restitution=e,
        max_overlap=max_overlap,
        detachment_overlap=memory.h_a * scales.length,
        yielded=memory.yielded.astype(v.dtype),
        contact_time=sol.integrals[2] * scales.time,
        energy_damping=sol.integrals[0] * scales.energy,
        energy_plastic=(sol.integrals[1] - u_end) * scales.energy,
        energy_final=(0.5 * sol.v**2 + u_end) * scales.energy,
        n_steps=sol.n_steps.astype(v.dtype),
        escape_energy=escape * scales.energy,
        valid=(max_overlap <= SMALL_STRAIN_LIMIT * params.r_eff).astype(v.dtype),
    )
    if config.trajectory:
        out["t"] = sol.ts * scales.time
        out["h"] = sol.observed[:, 0] * scales.length
        out["hdot"] = sol.vs * scales.velocity
        out["force"] = sol.observed[:, 1] * scales.force
    return out


@functools.partial(jax.custom_vjp, nondiff_argnums=(0,))
def _solve_differentiable(config: ImpactConfig, params: Params, v0: Array) -> dict[str, Array]:
    return _solve(config, params, v0)


def _solve_fwd(config, params, v0):
    return _solve(config, params, v0), (params, v0)


def _solve_bwd(config, residuals, cotangents):
    # Reverse mode through a while_loop is not available, and the inputs are a dozen scalars:
    # the Jacobian by forward mode (one jvp per input, batched) is the efficient way anyway.
    params, v0 = residuals
    jac = jax.jacfwd(functools.partial(_solve, config), argnums=(0, 1))(params, v0)

    def contract(path_jac):
        # Only outputs with a non-zero cotangent contribute (0 * NaN of an unused one is no
        # information); a NaN in a used one propagates, as it must.
        total = 0.0
        for key, cot in cotangents.items():
            j = path_jac[key]
            total = total + jnp.sum(jnp.where(cot == 0, 0.0, cot * j))
        return total

    d_params = Params(*(contract({k: jac[k][0][i] for k in jac}) for i in range(len(params))))
    d_v0 = contract({k: jac[k][1] for k in jac})
    return d_params, d_v0


_solve_differentiable.defvjp(_solve_fwd, _solve_bwd)


@functools.partial(jax.jit, static_argnums=(0,))
def _impact_batched(config: ImpactConfig, params: Params, v0: Array) -> dict[str, Array]:
    """The solve vmapped over the flattened broadcast of all inputs."""
    leaves = list(params) + [v0]
    shape = jnp.broadcast_shapes(*(jnp.shape(x) for x in leaves))
    flat = [jnp.broadcast_to(x, shape).reshape(-1) for x in leaves]
    solve = functools.partial(
        _solve_differentiable if config.autodiff == "reverse" else _solve, config
    )
    if config.trajectory:
        # A trajectory buffer written at a per-lane step index is copied whole at every step
        # under vmap; one lane after another (lax.map) writes it in place.
        out = jax.lax.map(lambda a: solve(*a), (Params(*flat[:-1]), flat[-1]))
    else:
        out = jax.vmap(solve)(Params(*flat[:-1]), flat[-1])
    return {k: o.reshape(shape + o.shape[1:]) for k, o in out.items()}


def _common_dtype(params: Params, v0: Any):
    return jnp.result_type(*(jnp.asarray(x).dtype for x in list(params) + [v0]), jnp.float32)


def impact(
    params: Params,
    v0: Any,
    model: str = "elastic-plastic",
    *,
    steps_per_contact: int = DEFAULT_STEPS_PER_CONTACT,
    trajectory: bool = False,
    yield_law: str = "continuous",
    damping_overlap: str = "elastic",
    locate_events: bool = True,
    max_steps: int = 0,
    solver: str = "gear",
    autodiff: str = "reverse",
) -> Outcome:
    r"""Simulate one normal impact at velocity `v0` (m/s) and return its `Outcome`.

    **Arguments:**

    - `params`: a `jaxdem.Params` (e.g. `jaxdem.limestone()`), SI units. Its fields and `v0` may
      be arrays: they broadcast together and every element is one impact (vectorised with
      `vmap`; the outcome has the broadcast shape).
    - `v0`: approach velocity at the edge of the attraction range, > 0 (m/s).
    - `model`: `"elastic"` (Hertz, no yield) or `"elastic-plastic"` (Tomas' model, eqs. 9–13).
    - `steps_per_contact`: Gear steps per Hertz contact time (docs/model.md §4).
    - `trajectory`: also return the path (t, h, ḣ, F), e.g. for force–displacement loops.
    - `yield_law`, `damping_overlap`: the paper-as-printed options (see `jaxdem.ContactModel`).
    - `locate_events`: land Gear steps on phase boundaries and restart (default) or not.
    - `max_steps`: bound on Gear steps (default `60 * steps_per_contact + 4000`).
    - `solver`: `"gear"` (default) or `"diffrax"`, the independent adaptive reference that
      integrates the same law phase by phase (`jaxdem._reference`).

    - `autodiff`: `"reverse"` (default) makes `jax.grad`/`jax.vjp` work: reverse mode is taken
      by a `custom_vjp` whose backward pass is the forward-mode Jacobian with respect to every
      input (a `while_loop` has no reverse mode, and the inputs are a dozen scalars).
      `"forward"` skips that wrapper, so `jax.jvp`, `jax.jacfwd` and forward-over-forward
      Hessians work directly (and a derivative along one parameter costs one tangent, not 13).

    Works under `jax.jit` and `jax.vmap`. Concrete inputs are validated (`ValueError` naming
    the parameter).
    """
    check_params(params)
    check_velocity(v0)
    if not isinstance(steps_per_contact, int) or steps_per_contact < 10:
        raise ValueError(f"steps_per_contact must be an integer >= 10, got {steps_per_contact!r}")
    if solver not in SOLVERS:
        raise ValueError(f"solver must be one of {SOLVERS}, got {solver!r}")
    if autodiff not in ("reverse", "forward"):
        raise ValueError(f"autodiff must be 'reverse' or 'forward', got {autodiff!r}")
    config = ImpactConfig(
        model=ContactModel.named(model, yield_law=yield_law, damping_overlap=damping_overlap),
        steps_per_contact=steps_per_contact,
        max_steps=int(max_steps),
        locate_events=bool(locate_events),
        trajectory=bool(trajectory),
        solver=solver,
        autodiff=autodiff,
    )
    dtype = _common_dtype(params, v0)
    params = Params(*(jnp.asarray(x, dtype) for x in params))
    out = _impact_batched(config, params, jnp.asarray(v0, dtype))
    return outcome_from_arrays(out)


def outcome_from_arrays(out: dict[str, Array]) -> Outcome:
    """Build an `Outcome` from the float arrays of a solve (shared with the diffrax reference)."""
    status = jax.lax.stop_gradient(out["status"]).astype(jnp.int32)
    traj = None
    if "t" in out:
        n = jax.lax.stop_gradient(out["n_steps"]).astype(jnp.int32)
        traj = Trajectory(out["t"], out["h"], out["hdot"], out["force"], n)
    return Outcome(
        status=status,
        stuck=status == STUCK,
        restitution=out["restitution"],
        max_overlap=out["max_overlap"],
        detachment_overlap=out["detachment_overlap"],
        yielded=jax.lax.stop_gradient(out["yielded"]) > 0.5,
        contact_time=out["contact_time"],
        energy_damping=out["energy_damping"],
        energy_plastic=out["energy_plastic"],
        energy_final=out["energy_final"],
        n_steps=jax.lax.stop_gradient(out["n_steps"]).astype(jnp.int32),
        escape_energy=out["escape_energy"],
        valid=jax.lax.stop_gradient(out["valid"]) > 0.5,
        trajectory=traj,
    )
