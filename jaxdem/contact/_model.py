r"""The contact-model interface: what a normal contact law must provide, and the registry.

A *contact model* is everything the rest of jaxdem needs to know about one normal contact law.
The integrators (`jaxdem.integrate.gear_solve`, the diffrax reference), one impact
(`jaxdem.impact`), sweeps, the critical sticking velocity, calibration and the command line
(`--model NAME`) use a model only through the methods below, so a new law is one new module — a
`ContactModel` subclass and its force functions — plus its tests, registered under a name with
`register_model`. Tomas' law (`"elastic"`, `"elastic-plastic"`, `jaxdem.contact._tomas.TomasModel`) is
the first implementation.

A model describes a *hybrid system* in internal (dimensionless) units:

- **coefficients** — `coefficients(params)` turns the SI parameter pytree into the law's
  coefficients in internal units, and returns the SI value of those units (`Scales`), chosen so
  that the numbers of an impact are of order one (float32 stays accurate);
- **state** — the impact starts at the edge of the interaction range, `start(coeffs)`, with the
  approach velocity; the state is a position $x$ (the model chooses it: an overlap, or an
  elastic overlap), its rate $\dot x > 0$ approaching, the discrete *phase* (an int32; within a
  phase the force is a smooth function of $(x, \dot x)$) and the *memory* (a pytree: the contact
  history, e.g. the largest overlap);
- **forces per phase** — `forces` returns the conservative and the dissipative part of the
  normal force (repulsion positive); `mass` the effective mass. The motion is
  $m\ddot x = -(F_{cons} + F_{diss})$;
- **guards and jumps** — `guards` returns `n_guards` functions that fall through zero where the
  phase ends (`event_guards` may make them one-sided for integrators that test signs at step
  ends only), and `jump` the next phase, memory and state placed on the crossing;
- **the end** — `is_apart(phase)`: the particle has left the range (detached); the stuck
  criterion `escape_energy`, an upper bound on the energy with which the particle can ever
  reach the exit, negative exactly when it never can (a definitive test, never a time window);
- **time scales** — `contact_time` (the duration of a contact at an approach speed),
  `step_size` (the base step of each phase) and `singular_time` (the time to a point where the
  force is singular, where Gear grades its steps);
- **the outcome** — `curve_potential` (the potential of the curve the particle is on, for the
  energy balance), `overlap` (the overlap $h$ of a state), `extent` (the largest overlap),
  `detachment_overlap`, `yielded`, `is_touching`, and `strain_limit` (the largest $h/R^{eff}$
  inside the law's assumptions).

`reads` names the `Params` fields a law reads (`ELASTIC_READS` and its own), so that a flag or a
fit of a field it ignores is refused rather than silently without effect.

Models are frozen dataclasses: hashable, so a model is a static argument of `jit` and one
compiled function serves every parameter value.
"""

from __future__ import annotations

import abc
import dataclasses
import functools
import inspect
from collections.abc import Callable
from typing import Any, ClassVar, NamedTuple

import jax
import jax.numpy as jnp

Array = jax.Array


class Scales(NamedTuple):
    """SI value of a model's internal units: length (m), force (N), time (s), mass (kg)."""

    length: Array
    force: Array
    time: Array
    mass: Array

    @property
    def velocity(self) -> Array:
        return self.length / self.time

    @property
    def energy(self) -> Array:
        return self.force * self.length


#: The `Params` fields every built-in law reads: both bodies' elastic constants, the geometry,
#: the mass and Tsuji's damping.
ELASTIC_READS = frozenset(
    {
        "youngs_modulus",
        "poisson_ratio",
        "density",
        "r_eff",
        "mass_factor",
        "alpha_d",
        "target_youngs_modulus",
        "target_poisson_ratio",
    }
)


@dataclasses.dataclass(frozen=True)
class ContactModel(abc.ABC):
    """The contact-law interface (module docstring). Subclasses are frozen dataclasses whose
    fields are the law's static options; every method works in internal units."""

    #: Number of guard functions of every phase.
    n_guards: ClassVar[int] = 2
    #: Number of phases, coded exactly 0 .. n_phases - 1 (`lax.switch` clamps any other code),
    #: if the methods of a Gear step and of the stuck test (`forces`, `guards`,
    #: `singular_time`, `escape_energy`, `is_apart`) also take the phase as a Python int (the
    #: `jnp.select`/`where` on it then fold): an impact solved alone then evaluates its cheap
    #: step and its status in its own phase only (`lax.switch`). None: every phase is
    #: evaluated and selected. A subclass that adds a phase must update it.
    n_phases: ClassVar[int | None] = None
    #: $h_{max}/R^{eff}$ beyond which an impact leaves the law's assumptions (`Outcome.valid`).
    strain_limit: ClassVar[float] = 0.1
    #: The range of Tabor's parameter (`jaxdem.tabor_parameter`) in which the law holds
    #: (`jaxdem impact` notes a parameter set outside it).
    tabor_range: ClassVar[tuple[float, float]] = (0.0, float("inf"))

    # ---- identity and options

    @property
    @abc.abstractmethod
    def name(self) -> str:
        """The registered name of this model (`--model NAME`)."""

    def options(self) -> dict[str, Any]:
        """The static options of this model (its dataclass fields), for tables and JSON."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    @classmethod
    def named(cls, name: str, **options: Any) -> ContactModel:
        """The registered model `name` with `options` (`register_model`), e.g.
        `ContactModel.named("elastic-plastic", yield_law="printed")`."""
        return make_model(name, **options)

    # ---- parameters and the start

    def reads(self) -> frozenset[str] | None:
        """The `jaxdem.Params` fields this law reads: its outcomes depend on no other field
        (`tests/test_contact_model.py` checks both directions for the built-in laws). The
        command line refuses a material flag outside it (`--kappa-p` with JKR) and a fit of
        such a parameter. None (the default): the law does not say, and nothing is refused."""
        return None

    def check_params(self, params: Any) -> None:
        """Raise `ValueError` naming a parameter this law cannot take (concrete values only;
        `jaxdem.check_params` has checked the general ranges). By default none."""
        return None

    def sticking_velocity_estimate(self, params: Any) -> Array | None:
        """An estimate of the critical sticking velocity (m/s), the centre of
        `critical_sticking_velocity`'s default search range; None: the energy estimate of
        Tomas' elastic model (`jaxdem.sticking_velocity_estimate`)."""
        return None

    @abc.abstractmethod
    def coefficients(self, params: Any) -> tuple[Any, Scales]:
        """The law's coefficients in internal units, and the SI value of those units."""

    @abc.abstractmethod
    def start(self, coeffs: Any) -> tuple[Any, Array, Any]:
        """`(phase, x, memory)` at the edge of the interaction range, where an impact starts."""

    @abc.abstractmethod
    def contact_time(self, coeffs: Any, v: Array) -> Array:
        """The duration of a contact at approach speed `v`: the time scale of the steps."""

    # ---- the dynamics, per phase

    @abc.abstractmethod
    def mass(self, coeffs: Any) -> Array:
        """The effective mass (internal units)."""

    @abc.abstractmethod
    def forces(self, phase, x, v, memory, coeffs) -> tuple[Array, Array]:
        """`(F_cons, F_diss)` in `phase`, each smooth in `(x, v)` within the phase."""

    @abc.abstractmethod
    def guards(self, phase, x, v, memory, coeffs) -> Array:
        """Shape `(n_guards,)`: functions that fall through zero where the phase ends."""

    def event_guards(self, phase, x, v, memory, coeffs) -> Array:
        """`guards` for an integrator that tests signs at step ends only (the diffrax
        reference): the same zeros, negative after a crossing that a plain guard would undo
        within one step. By default the plain guards."""
        return self.guards(phase, x, v, memory, coeffs)

    @abc.abstractmethod
    def jump(self, phase, index, x, v, memory, coeffs) -> tuple[Array, Array, Array, Any]:
        """`(phase, x, v, memory)` after guard `index` crossed zero at `(x, v)`."""

    @abc.abstractmethod
    def is_apart(self, phase) -> Array:
        """The particle has left the interaction range moving apart: detached."""

    @abc.abstractmethod
    def is_touching(self, phase) -> Array:
        """The surfaces touch (for the contact time)."""

    @abc.abstractmethod
    def escape_energy(self, phase, x, v, memory, coeffs) -> Array:
        """The stuck criterion: an upper bound on the energy with which the particle can ever
        reach the exit of the range. Negative means stuck for good."""

    def step_size(self, phase, x, v, memory, coeffs, dt_contact: Array, steps: Array) -> Array:
        """The base step of `phase`; by default the contact time over `steps` (the steps per
        contact time, a traced float: `dt_contact` is the contact time over it)."""
        return dt_contact * jnp.ones_like(x)

    def singular_time(self, phase, x, v, memory, coeffs) -> Array:
        """Time to a point where the force is singular (inf if none): Gear grades its steps
        towards it."""
        return jnp.full_like(x, jnp.inf)

    # ---- the outcome

    @abc.abstractmethod
    def curve_potential(self, phase, x, memory, coeffs) -> Array:
        """The potential, from the range edge, of the curve the particle is on: the energy
        balance's conservative part is it plus the hysteresis loss (`Outcome.energy_plastic`)."""

    def overlap(self, x, memory) -> Array:
        """The overlap $h$ of a state (by default $x$ itself)."""
        return x

    def extent(self, phase, x, v, memory, coeffs, stuck) -> Array:
        """The largest overlap of the impact; by default the overlap at the end. Where the
        impact is stuck while `loading`, an upper bound on its turning point (the end of the
        interval `jaxdem.integrate.turning_point` searches)."""
        return jnp.maximum(self.overlap(x, memory), 0.0)

    def loading(self, phase, memory) -> Array:
        """Whether `phase` is a loading phase, moving in before a turning point: an impact
        found stuck there has not reached its largest overlap yet, which
        `jaxdem.integrate.turning_point` then finds ahead, below `extent` (False by default:
        the overlap at the end is the largest)."""
        return jnp.zeros(jnp.shape(phase), dtype=bool)

    def continue_loading(self, phase, x, memory, coeffs) -> tuple[Array, Any, Array]:
        """(phase, memory, x_change) of a contact that has gone on loading from `phase` and
        `memory` to the state `x`: the events on the way applied (the yield point), and the
        state where the law changes (inf if nowhere). By default nothing changes."""
        return phase, memory, jnp.full_like(x, jnp.inf)

    def detachment_overlap(self, memory) -> Array:
        """$h_A$, where the contact opens again after plastic deformation (0 by default)."""
        return jnp.zeros(())

    def yielded(self, memory) -> Array:
        """Whether the contact yielded (False by default)."""
        return jnp.zeros((), dtype=bool)

    def amplification(self, coeffs, v: Array) -> Array:
        r"""How much the attraction amplifies an energy error into the restitution: the
        kinetic energy at contact over that at the range edge, $(v_c/v)^2$ (1 by default, no
        well before contact). $e^2 = 1 - W/(\tfrac12 m v^2)$ then carries the integrator's
        relative energy error times this (docs/model.md §4)."""
        return jnp.ones_like(v)

    def in_range(self, coeffs) -> Array:
        """Whether the law's own assumptions hold for these coefficients, besides the strain
        limit (True by default); an impact outside them is marked `valid = False`."""
        return jnp.ones((), dtype=bool)


def yield_when_loaded(phase, x, memory, at, loading: int, yielding: int):
    """`ContactModel.continue_loading` of a law that yields at the state `at` while `loading`:
    past it the phase is `yielding` and `memory.yielded` set, as the law's yield event sets
    them; the change lies at `at` in the loading phase (inf in any other)."""
    yields = (phase == loading) & (x >= at)
    yielded = jnp.where(yields, jnp.ones_like(memory.yielded), memory.yielded)
    change = jnp.where(phase == loading, at, jnp.inf)
    return jnp.where(yields, yielding, phase), memory._replace(yielded=yielded), change


# ----------------------------------------------------------------------------------------------
# The registry: `--model NAME` for every path.

_REGISTRY: dict[str, Callable[..., ContactModel]] = {}


def register_model(name: str, factory: Callable[..., ContactModel]) -> None:
    """Make `factory(**options) -> ContactModel` available as `name` everywhere a model is
    named: `jaxdem.impact(..., model=name)`, sweeps, v_cs, calibration, `--model name`."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"a model name must be a non-empty string, got {name!r}")
    _REGISTRY[name] = factory


def model_names() -> tuple[str, ...]:
    """The registered model names, in registration order."""
    return tuple(_REGISTRY)


@functools.cache
def _parameters(factory: Callable[..., ContactModel]):
    return inspect.signature(factory).parameters


def make_model(name: str, **options: Any) -> ContactModel:
    """The registered model `name` with `options` (options set to None take the default)."""
    if name not in _REGISTRY:
        raise ValueError(f"model must be one of {model_names()}, got {name!r}")
    factory = _REGISTRY[name]
    given = {k: v for k, v in options.items() if v is not None}
    accepted = _parameters(factory)
    if not any(p.kind is p.VAR_KEYWORD for p in accepted.values()):
        unknown = sorted(set(given) - set(accepted))
        if unknown:
            raise ValueError(f"model {name!r} takes no option {', '.join(unknown)}")
    return factory(**given)


def resolve_model(model: str | ContactModel, **options: Any) -> ContactModel:
    """A `ContactModel` from a name (with its options) or a model instance (no options)."""
    if isinstance(model, ContactModel):
        given = sorted(k for k, v in options.items() if v is not None)
        if given:
            raise ValueError(f"options {given} go with a model name, not a model instance")
        return model
    return make_model(model, **options)
