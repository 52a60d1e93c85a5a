r"""One normal impact, end to end: parameters → contact model → integrator → outcome.

The particle starts at the edge of the attraction range, $h = a_{F0}$ for Tomas' law, approaching
with $\dot h = v_0 > 0$, and the relative motion $m^{eff}\ddot h = -F(h, \dot h, \text{history})$
is integrated (`jaxdem.integrate._system`, by Gear or the diffrax reference) until it is

- **detached**: it leaves the range moving apart; the restitution $e = -\dot h_{out}/v_0$ is
  measured there (force-free); or
- **stuck**: the model's escape energy is negative, so it can never leave (docs/model.md §3);
  $e = 0$.

If neither happens within `max_steps` the outcome is **undecided** (status
`Status.UNDECIDED`), with `restitution` NaN so that it cannot pass for a number: an honest
report of a numerical failure.

This module holds the front end, `impact`: its inputs checked and brought to one dtype, a
batch dealt into lanes (padded to shared sizes) and parts (host threads), and the compiled
programs over them. The lane solve itself is `_lane_solve`'s; the `Outcome` and its marks are
`_outcome`'s.
"""

from __future__ import annotations

import functools
import math
import warnings
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from .._params import Params, check_params, check_velocity
from .._runtime.threads import lane_bucket, run_parts, threads_for
from .._runtime.traces import persistent_jit
from ..contact import ContactModel, resolve_model
from ._lane_solve import ImpactConfig, _solve_lanes, default_max_steps
from ._outcome import Outcome, Trajectory, outcome_from_arrays

Array = jax.Array

SOLVERS = ("gear", "diffrax")
#: `impact(autodiff=...)`: the derivative rule (one, for every mode).
AUTODIFF = ("sensitivities",)

#: Default Gear steps per Hertz contact time (and per crossing of the attraction range).
DEFAULT_STEPS_PER_CONTACT = 400


@functools.partial(persistent_jit, static_argnums=(0,))
def _impact_lanes(
    config: ImpactConfig, params: Params, v0: Array, steps: Array
) -> dict[str, Array]:
    """The solve over 1-D lanes at `steps` steps per contact time (a 0-d array of `v0`'s
    dtype): the compiled program, one per configuration and lane count, for every step count
    (its traced program kept on disk, `jaxdem._runtime.traces`)."""
    return _solve_lanes(config, params, v0, steps)


@functools.partial(jax.jit, static_argnums=(0, 1))
def _to_parts(parts: int, lanes: int, params: Params, v0: Array) -> tuple:
    """Every input broadcast together and flattened, dealt into `parts` interleaved parts
    (lane `i` to part `i % parts`), each padded to `lanes` with copies of its own last lane
    (which end with it): a `(Params, v0)` pair per part."""
    leaves = list(params) + [v0]
    shape = jnp.broadcast_shapes(*(jnp.shape(x) for x in leaves))
    n = math.prod(shape)
    flat = [jnp.broadcast_to(x, shape).reshape(-1) for x in leaves]
    # Part i holds lanes i, i + parts, ...: len(range(i, n, parts)) of them, then its last.
    count = np.array([len(range(i, n, parts)) for i in range(parts)])
    index = np.arange(parts)[:, None] + parts * np.minimum(np.arange(lanes), count[:, None] - 1)
    dealt = [x[index] for x in flat]
    return tuple((Params(*[x[i] for x in dealt[:-1]]), dealt[-1][i]) for i in range(parts))


def _to_lanes(lanes: int, params: Params, v0: Array) -> tuple[Params, Array]:
    """Every input broadcast together, flattened, and padded to `lanes` with copies of the
    last lane: `_to_parts` in one part."""
    return _to_parts(1, lanes, params, v0)[0]


@functools.partial(jax.jit, static_argnums=(0,))
def _from_parts(shape: tuple, outs: tuple) -> Outcome:
    """The `Outcome` of the lanes `_to_parts` dealt out, back in their order and in the inputs'
    broadcast `shape` (in one compiled call: built op by op, an `Outcome` cost more than a
    small solve)."""
    n = math.prod(shape)
    parts, share = len(outs), -(-n // len(outs))

    def gather(*arrays):
        stacked = jnp.stack([a[:share] for a in arrays], axis=1)  # (share, parts, ...)
        return stacked.reshape((share * parts,) + stacked.shape[2:])[:n].reshape(
            shape + stacked.shape[2:]
        )

    return outcome_from_arrays({k: gather(*(o[k] for o in outs)) for k in outs[0]})


@functools.partial(persistent_jit, static_argnums=(0,), outputs=(Outcome, Trajectory))
def _impact_one(config: ImpactConfig, params: Params, v0: Array, steps: Array) -> Outcome:
    """One impact of 0-d inputs: the one-lane solve and its `Outcome` in one compiled call
    (as three calls, padding, solve and unpacking, a small impact cost more in dispatch than
    in solving), its traced program kept on disk (`jaxdem._runtime.traces`: a new process, e.g. each
    `jaxdem impact`, neither traces nor compiles it again)."""
    lane = functools.partial(jnp.reshape, shape=(1,))
    out = _impact_lanes(config, Params(*map(lane, params)), lane(v0), steps)
    return outcome_from_arrays({k: o[0] for k, o in out.items()})


@jax.jit
def _scalars(params: Params, v0: Array) -> tuple[Params, Array]:
    """The inputs of one impact as 0-d arrays (in one call: op by op, a dispatch each)."""
    return jax.tree.map(lambda x: jnp.reshape(x, ()), (params, v0))


@functools.partial(jax.jit, static_argnums=(0,))
def _reshaped(shape: tuple, one: Outcome) -> Outcome:
    """The `Outcome` of one impact in the inputs' `shape` (one element)."""
    return jax.tree.map(lambda o: jnp.reshape(o, shape + o.shape), one)


def _impact_batched(config: ImpactConfig, params: Params, v0: Array, steps: Array) -> Outcome:
    """The solve over the broadcast of all inputs, run as 1-D lanes padded to their
    `lane_bucket`, so that batches of similar sizes share one compiled program. Not padded:
    batches whose lanes run in turn (`ImpactConfig.lanes_in_turn`: one compiled program per
    batch size), and a call traced inside the caller's
    `jit` or `vmap` (compiled as part of the caller's program, for its shapes: padding would
    share nothing; the sweeps' and v_cs kernels get blocks already padded by `run_blocks`).
    A single impact runs in `_impact_one`."""
    leaves = list(params) + [v0]  # numpy or JAX arrays (`impact` converted them)
    if all(x.ndim == 0 for x in leaves):  # one impact: no broadcast (~15 µs of its ~0.3 ms)
        return _impact_one(config, params, v0, steps)
    shape = np.broadcast_shapes(*(x.shape for x in leaves))
    n = math.prod(shape)
    if n == 1:
        return _reshaped(shape, _impact_one(config, *_scalars(params, v0), steps))
    traced = any(isinstance(x, jax.core.Tracer) for x in leaves)
    # A large concrete batch on the CPU in interleaved parts, one compiled call each, run at
    # once from host threads (`jaxdem._runtime.threads.run_parts`: XLA:CPU runs one call on one core);
    # otherwise one part, one call.
    parts = 1 if traced else threads_for(n)
    share = -(-n // parts)
    lanes = share if config.lanes_in_turn or traced else lane_bucket(share)
    pieces = _to_parts(parts, lanes, params, v0)
    outs = run_parts(lambda piece: _impact_lanes(config, *piece, steps), pieces)
    return _from_parts(shape, tuple(outs))


def _dtype_of(x: Any):
    dtype = getattr(x, "dtype", None)
    return np.asarray(x).dtype if dtype is None else dtype


def _common_dtype(params: Params, v0: Any):
    """The floating dtype of a solve: the inputs' floating dtypes together, at least float32
    (integers count as no wider), float64 only where JAX's x64 mode is on."""
    dtypes = tuple(map(_dtype_of, list(params) + [v0]))
    return _promoted(dtypes, bool(jax.config.jax_enable_x64))


@functools.lru_cache(maxsize=64)
def _promoted(dtypes: tuple, x64: bool):
    """`_common_dtype` of inputs of these dtypes (cached: numpy's promotion costs ~20 µs a call,
    a lone impact's whole call ~0.5 ms); `x64` keys the cache on JAX's mode."""
    floats = [d for d in dtypes if np.issubdtype(d, np.floating)]
    return jax.dtypes.canonicalize_dtype(np.result_type(np.float32, *floats))


def _as_dtype(x: Any, dtype) -> Any:
    """`x` in `dtype`: a JAX array (or a traced value) converted by JAX, anything else on the
    host (a numpy array; the compiled call takes it over with no dispatch of its own).

    A weakly typed JAX array (`jnp.asarray(0.1)`) is converted too: the compiled solve is keyed
    on weak types, so passing it through would compile one program per mix of weak and strong
    inputs."""
    if isinstance(x, jax.Array):
        return x if x.dtype == dtype and not x.aval.weak_type else x.astype(dtype)
    return np.asarray(x, dtype)


def impact(
    params: Params,
    v0: Any,
    model: str | ContactModel = "elastic-plastic",
    *,
    steps_per_contact: int = DEFAULT_STEPS_PER_CONTACT,
    trajectory: bool = False,
    locate_events: bool = True,
    max_steps: int = 0,
    solver: str = "gear",
    autodiff: str = "sensitivities",
    **model_options: Any,
) -> Outcome:
    r"""Simulate one normal impact at velocity `v0` (m/s) and return its `Outcome`.

    **Arguments:**

    - `params`: a `jaxdem.Params` (e.g. `jaxdem.limestone()`), SI units. Its fields and `v0` may
      be arrays: they broadcast together and every element is one impact (Gear's run together as
      one batch, the reference's one after another; the outcome has the broadcast shape). On the
      CPU a large concrete batch (256 impacts or more) runs in interleaved parts at once from
      host threads, one per core (`JAXDEM_THREADS` sets the number; 1: one), with the same
      outcome: XLA:CPU runs a compiled solve on one core.
    - `v0`: approach velocity at the edge of the attraction range, > 0 (m/s).
    - `model`: a registered model name (`jaxdem.model_names()`: `"elastic"`, Hertz without
      yield, and `"elastic-plastic"`, Tomas' model with eqs. 9–13) or a `jaxdem.ContactModel`.
    - `steps_per_contact`: Gear steps per contact time (docs/model.md §4), an integer >= 10.
      It is a traced input of the compiled solve, as `v0` is: another step count reuses the
      compiled program (and may be a traced scalar under the caller's `jit`). Not with
      `trajectory=True` and no `max_steps`: the trajectory's length, `max_steps + 1`, follows
      the count there, so each count compiles its own.
    - `trajectory`: also return the path (t, h, ḣ, F), e.g. for force–displacement loops.
    - `**model_options`: the named model's options, e.g. Tomas' `yield_law`,
      `damping_overlap` (`jaxdem.TomasModel`), JKR's `detachment` (`jaxdem.JKRModel`), DMT's
      `tail`, `cutoff` (`jaxdem.DMTModel`); None takes the model's default, an option the
      model does not have is refused.
    - `locate_events`: land Gear steps on phase boundaries and restart (default) or not.
    - `max_steps`: bound on Gear steps (default `60 * steps_per_contact + 4000`).
    - `solver`: `"gear"` (default) or `"diffrax"`, the independent adaptive reference that
      integrates the same law phase by phase (`jaxdem.integrate._reference`).

    - `autodiff`: `"sensitivities"`, the only rule: every JAX transformation works —
      `jax.jvp`, `jax.jacfwd`, `jax.grad`, `jax.jacrev`, `vmap` of any of them,
      `jax.hessian`, `grad` of `grad` — and a derivative costs one solve carrying one forward
      sensitivity per perturbed input (`jaxdem.integrate._lanes`): the Gear loop and its event landing
      differentiated along the inputs that carry a tangent (α_d alone: one), however the
      derivative is asked for. The former `"reverse"` and `"forward"` (each did one mode) are
      accepted with a `DeprecationWarning` and mean the same.

    Works under `jax.jit` and `jax.vmap`, nested too: the lanes of every mapped axis run as one
    batch of the screened Gear loop (`jaxdem.integrate._lanes`). Concrete inputs are validated (`ValueError` naming
    the parameter).
    """
    check_params(params)
    check_velocity(v0)
    check_steps(steps_per_contact)
    if solver not in SOLVERS:
        raise ValueError(f"solver must be one of {SOLVERS}, got {solver!r}")
    if autodiff in ("reverse", "forward"):  # each did one mode, before one rule did both
        warnings.warn(
            f'autodiff="{autodiff}" is now autodiff="sensitivities" (the default), which '
            "does forward and reverse mode alike",
            DeprecationWarning,
            stacklevel=2,
        )
        autodiff = "sensitivities"
    if autodiff not in AUTODIFF:
        raise ValueError(f"autodiff must be one of {AUTODIFF}, got {autodiff!r}")
    max_steps = int(max_steps)
    if trajectory and not max_steps:
        # The trajectory's buffers hold max_steps + 1 entries: a static length.
        if isinstance(steps_per_contact, jax.core.Tracer):
            raise ValueError(
                "trajectory=True with a traced steps_per_contact needs max_steps (the "
                "trajectory's length must be known when the solve is compiled)"
            )
        max_steps = default_max_steps(int(steps_per_contact))
    config = ImpactConfig(
        model=resolve_model(model, **model_options),
        max_steps=max_steps,
        locate_events=bool(locate_events),
        trajectory=bool(trajectory),
        solver=solver,
    )
    config.model.check_params(params)
    dtype = _common_dtype(params, v0)
    params = Params(*(_as_dtype(x, dtype) for x in params))
    steps = _as_dtype(steps_per_contact, dtype)
    return _impact_batched(config, params, _as_dtype(v0, dtype), steps)


def check_steps(steps_per_contact: Any) -> None:
    """Refuse a step count that is not an integer >= 10 (a Python or numpy integer, or a 0-d
    integer array; a traced scalar, of any dtype, is checked for its shape only)."""
    bad = ValueError(f"steps_per_contact must be an integer >= 10, got {steps_per_contact!r}")
    if isinstance(steps_per_contact, bool):
        raise bad
    if isinstance(steps_per_contact, (int, np.integer)):
        if steps_per_contact < 10:
            raise bad
        return
    if np.ndim(steps_per_contact) != 0:
        raise ValueError(
            "steps_per_contact must be a scalar (one step count for the whole batch), "
            f"got shape {np.shape(steps_per_contact)}"
        )
    if isinstance(steps_per_contact, jax.core.Tracer):
        return
    value = np.asarray(steps_per_contact)
    if not (np.issubdtype(value.dtype, np.integer) and value >= 10):
        raise bad


#: `impact`'s own keywords besides the model and its options.
IMPACT_KEYWORDS = ("trajectory", "locate_events", "max_steps", "solver", "autodiff")


def impact_options(model: str | ContactModel, steps_per_contact: int, **extra: Any) -> tuple:
    """`impact`'s keywords as a sorted tuple, the model resolved to an instance with its
    options (every keyword that is not one of `impact`'s own: e.g. `yield_law`,
    `damping_overlap` for Tomas' law), so that equal settings share one compiled function. The
    step count is in it, for the settings a table records; `traced_steps` splits it off before
    the rest becomes a static `jit` argument."""
    model_options = {k: extra.pop(k) for k in list(extra) if k not in IMPACT_KEYWORDS}
    options = {
        "model": resolve_model(model, **model_options),
        "steps_per_contact": steps_per_contact,
        **extra,
    }
    return tuple(sorted(options.items(), key=lambda item: item[0]))


def traced_steps(options: tuple) -> tuple[np.ndarray, tuple]:
    """An `impact_options` tuple split into its step count, as an array to pass to a compiled
    kernel as a traced argument (one program for every count, as in `impact`), and the other,
    static, settings."""
    rest = dict(options)
    steps = rest.pop("steps_per_contact")
    check_steps(steps)
    return np.asarray(steps), tuple(rest.items())


def options_meta(options: tuple) -> dict[str, Any]:
    """The settings of an `impact_options` tuple as plain values (tables, JSON, fingerprints):
    the model's name and its options in place of the model."""
    meta = dict(options)
    model = meta.pop("model")
    return {"model": model.name, **dict(sorted({**model.options(), **meta}.items()))}
