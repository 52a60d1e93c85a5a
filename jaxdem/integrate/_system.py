r"""One impact as a hybrid dynamical system, for any contact model (docs/architecture.md).

`ImpactSystem` adapts a `jaxdem.ContactModel` to the protocol the integrators integrate
(`jaxdem.integrate.HybridSystem`): $m\ddot x = -(F_{cons} + F_{diss})$ in the model's current
phase, the model's guards and jumps, the status (detached when the model says the particle left
the range, stuck when its escape energy is negative), and the integrands of the energy balance.
`setup` is the one place where an impact is set up — coefficients in internal units, the
step, the start — for `jaxdem.impact`, the ringing paths of the report and anyone integrating
an impact with `jaxdem.integrate.gear_solve` or `diffrax_solve` directly.
"""

from __future__ import annotations

import dataclasses
import enum
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from ..contact import ContactModel, Scales
from ._scheme import SolveStatus

Array = jax.Array


class Status(enum.IntEnum):
    """The outcome of one impact (`Outcome.status`)."""

    DETACHED = 1  #: left the interaction range moving apart
    STUCK = 2  #: below the escape threshold: it can never leave (docs/model.md §3)
    UNDECIDED = SolveStatus.MAX_STEPS_REACHED  #: the step budget ran out: a numerical failure

    @property
    def label(self) -> str:
        return self.name.lower()


#: `Status` code → name, for tables and messages.
STATUS_NAMES = {int(s): s.label for s in Status}

#: The reference takes at least this many steps per contact time: `reference_solve` gives it
#: the system's step at this count, which `max_step_factor` (1) bounds its steps by.
REFERENCE_STEPS_PER_CONTACT = 16


class ImpactArgs(NamedTuple):
    """The traced data of one impact in internal units: the model's coefficients, the contact
    time step and the number of steps per contact time (traced too, so that a solve compiled
    for one step count serves every other)."""

    law: Any
    dt_contact: Array  # contact time / steps per contact time
    steps: Array  # steps per contact time (a float of the state's dtype)


@dataclasses.dataclass(frozen=True)
class ImpactSystem:
    r"""One normal impact under `model` as a hybrid system (the protocol of `gear_solve`).

    - `acceleration`: $-(F_{cons} + F_{diss})/m$ in the current phase;
    - `guards`, `event_guards`, `jump`, `step_size`, `singular_time`: the model's;
    - `status`: `DETACHED` once `model.is_apart`, `STUCK` once `escape_energy < 0` (unless
      `decide_stuck` is False: then the solve goes on, e.g. to draw a stuck particle ringing);
    - `stop_guard`: the escape energy, so that Gear ends a stuck solve where it became stuck;
    - `integrands`: $F_{diss}\dot x$, $F_{cons}\dot x$ and the contact indicator, integrated
      along the path for the energy balance and the contact time — exactly, from
      `antiderivatives` (the diffrax reference integrates the integrands themselves);
    - `observe`: $(h, F)$, for the trajectory.
    """

    model: ContactModel
    # (keyword-only: the second positional field was the step count until it became traced,
    # `ImpactArgs.steps`; an old `ImpactSystem(model, 400)` is refused, not misread)
    decide_stuck: bool = dataclasses.field(default=True, kw_only=True)
    n_integrands: int = dataclasses.field(default=3, kw_only=True)

    @property
    def n_guards(self) -> int:
        return self.model.n_guards

    @property
    def n_phases(self) -> int | None:
        return self.model.n_phases

    def forces(self, phase, x, v, memory, args: ImpactArgs):
        return self.model.forces(phase, x, v, memory, args.law)

    def acceleration(self, phase, x, v, memory, args: ImpactArgs):
        f_cons, f_diss = self.forces(phase, x, v, memory, args)
        return -(f_cons + f_diss) / self.model.mass(args.law)

    def guards(self, phase, x, v, memory, args: ImpactArgs):
        return self.model.guards(phase, x, v, memory, args.law)

    def event_guards(self, phase, x, v, memory, args: ImpactArgs):
        return self.model.event_guards(phase, x, v, memory, args.law)

    def jump(self, phase, index, x, v, memory, args: ImpactArgs):
        return self.model.jump(phase, index, x, v, memory, args.law)

    def escape_energy(self, phase, x, v, memory, args: ImpactArgs):
        """The model's stuck criterion (negative: stuck for good)."""
        return self.model.escape_energy(phase, x, v, memory, args.law)

    @property
    def stop_guard(self):
        """Gear ends the solve where this falls through zero inside a step: the stuck
        criterion, so that the state reported for a stuck impact is where it became stuck."""
        return self.escape_energy if self.decide_stuck else None

    def status(self, phase, x, v, memory, args: ImpactArgs):
        apart = self.model.is_apart(phase)
        if not self.decide_stuck:
            return jnp.where(apart, Status.DETACHED, 0).astype(jnp.int32)
        stuck = self.escape_energy(phase, x, v, memory, args) < 0
        code = jnp.where(apart, Status.DETACHED, jnp.where(stuck, Status.STUCK, 0))
        return code.astype(jnp.int32)

    def step_size(self, phase, x, v, memory, args: ImpactArgs):
        return self.model.step_size(phase, x, v, memory, args.law, args.dt_contact, args.steps)

    def singular_time(self, phase, x, v, memory, args: ImpactArgs):
        return self.model.singular_time(phase, x, v, memory, args.law)

    def integrands(self, phase, x, v, memory, args: ImpactArgs):
        f_cons, f_diss = self.forces(phase, x, v, memory, args)
        touching = self.model.is_touching(phase)
        return jnp.stack([f_diss * v, f_cons * v, touching.astype(x.dtype)])

    def antiderivatives(self, phase, tau, x, v, memory, args: ImpactArgs):
        r"""$\Phi$ whose rate along the path inside a phase is `integrands` (Gear takes the
        integrals exactly from it): with $U$ the potential of the curve the particle is on
        (`ContactModel.curve_potential`, $U' = F_{cons}$ within a phase),
        $-(\tfrac12 m\dot x^2 + U)$ for the damping work (its rate is $F_{diss}\dot x$, since
        $m\ddot x = -F_{cons} - F_{diss}$), $U$ for the conservative work, and the time `tau`
        (since Gear's last restart) while touching, for the contact time. The damping work is then the mechanical energy the path loses
        inside the phases, the integrator's own energy error included (docs/model.md §3)."""
        law = args.law
        u = self.model.curve_potential(phase, x, memory, law)
        touching = self.model.is_touching(phase).astype(x.dtype)
        kinetic = 0.5 * self.model.mass(law) * v**2
        return jnp.stack([-(kinetic + u), u, tau * touching])

    def observe(self, phase, x, v, memory, args: ImpactArgs):
        f_cons, f_diss = self.forces(phase, x, v, memory, args)
        return jnp.stack([self.model.overlap(x, memory), f_cons + f_diss])


class ImpactSetup(NamedTuple):
    """An impact ready to integrate: the system, its traced args, the SI units, the start."""

    system: ImpactSystem
    args: ImpactArgs
    scales: Scales
    phase: Any
    x: Array
    v: Array
    memory: Any


def setup(
    model: ContactModel,
    params: Any,
    v0: Array,
    steps_per_contact: int | Array,
    decide_stuck: bool = True,
) -> ImpactSetup:
    """Set up one impact of `model` at approach speed `v0` (m/s): the coefficients in internal
    units, `steps_per_contact` steps per contact time (a number or a traced scalar), and the
    start at the range edge."""
    law, scales = model.coefficients(params)
    v = v0 / scales.velocity
    steps = jnp.asarray(steps_per_contact, jnp.result_type(v))
    dt_contact = model.contact_time(law, v) / steps
    phase, x, memory = model.start(law)
    system = ImpactSystem(model, decide_stuck=decide_stuck)
    return ImpactSetup(system, ImpactArgs(law, dt_contact, steps), scales, phase, x, v, memory)


def reference_options(record: bool, record_length: int):
    """The diffrax reference's options for an impact, for `reference_solve`: no step longer
    than the Gear step at `REFERENCE_STEPS_PER_CONTACT` steps per contact time (and per crossing
    of the attraction range), whatever Gear's `steps_per_contact`; recording and its buffer
    length as Gear's. The bound is `max_step_factor = 1` times `system.step_size` at the
    `ImpactArgs` that `reference_solve` passes (those of that step count): calling
    `diffrax_solve` directly with `setup`'s own args instead bounds the steps at Gear's count."""
    from ._reference import ReferenceOptions  # diffrax is imported only when it is used

    return ReferenceOptions(max_step_factor=1.0, record=record, record_length=record_length)


def reference_solve(impact: ImpactSetup, options: Any):
    r"""One impact integrated by the diffrax reference (`diffrax_solve`).

    The stuck decision uses the same definitive criterion as Gear's (`ImpactSystem.status`),
    located continuously: `ImpactSystem.escape_energy` (the quantity `status` tests) is the
    extra event guard, and the status becomes `STUCK` where it falls through zero.
    """
    from ._reference import diffrax_solve

    system = impact.system
    # The step bound (`ReferenceOptions.max_step_factor` times `system.step_size`) at
    # `REFERENCE_STEPS_PER_CONTACT` steps per contact time: the reference's path does not
    # depend on Gear's step count, nor its compiled program on the traced one.
    law = impact.args.law
    steps = jnp.asarray(REFERENCE_STEPS_PER_CONTACT, impact.args.steps.dtype)
    dt_contact = system.model.contact_time(law, impact.v) / steps
    args = ImpactArgs(law, dt_contact, steps)
    return diffrax_solve(
        system,
        impact.x,
        impact.v,
        impact.phase,
        impact.memory,
        args,
        options,
        system.escape_energy if system.decide_stuck else None,
        int(Status.STUCK),
    )
