r"""The critical sticking velocity $v_{cs}$ (paper Fig. 5): stuck below it, detached above.

`critical_sticking_velocity` classifies impacts at a log-spaced scan of velocities, then bisects
the cell where the outcome changes from stuck to detached, in $\ln v_0$, every lane in lockstep
(`lockstep_bisection`); lanes whose classification is not monotone, out of range or undecided
are reported with NaN and a `VcsStatus` saying why. `sticking_velocity_estimate` is the energy
estimate of docs/model.md §5, the centre of the default search range.
"""

from __future__ import annotations

import enum
import functools
import math
from collections.abc import Sequence
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from .._params import Params, check_params, effective_mass, restitution_from_damping, scale_adhesion
from .._runtime.threads import flat_inputs
from .._runtime.traces import persistent_jit
from ..contact import ContactModel
from ..io import run_chunks
from ._impact import impact, impact_options, options_meta, traced_steps
from ._outcome import STUCK, UNDECIDED

Array = jax.Array

#: Default Gear steps per contact time for classifying stuck/detached: the error of $e$
#: (against the exact Hertz–Tsuji value) is below 1e-6 at 50 steps, which moves $v_{cs}$ by
#: ~$|\delta e|/(e(1-e^2)) \approx 3\times10^{-6}$ relative, far below the tolerance of 1e-3.
VCS_STEPS_PER_CONTACT = 50


def sticking_velocity_estimate(params: Params) -> Array:
    r"""The energy estimate of $v_{cs}$ for the elastic model (docs/model.md §5), m/s:

    $$v_{cs} \approx \sqrt{\frac{2W}{m^{eff}}\,\frac{1-e^2}{e^2}},\qquad W = \tfrac12|F_{h0}||a_{F0}|,$$

    with $e = e(\alpha_d)$ the exact Hertz–Tsuji restitution (`restitution_from_damping`). The
    particle enters contact with $v_c^2 = v_0^2 + 2W/m$ and must leave it with $\tfrac12 m e^2v_c^2 > W$.
    It ignores $F_{h0}$ acting during contact, so it falls short of the simulated value. With
    $F_{h0}$ fixed it scales as $(R^{eff})^{-3/2}$.
    """
    e = restitution_from_damping(params.alpha_d)
    well = jnp.abs(params.adhesion_force) * params.separation / effective_mass(params)  # 2W/m
    return jnp.sqrt(well * (1.0 - e**2)) / e


# ----------------------------------------------------------------------------------------------
# The critical sticking velocity.


class VcsStatus(enum.IntEnum):
    """`CriticalVelocity.status`: why a lane has a critical velocity, or has none."""

    OK = 0  #: one stuck→detached transition, bisected to the tolerance
    ABOVE_RANGE = 1  #: stuck at every scanned velocity: $v_{cs} > v_{max}$
    BELOW_RANGE = 2  #: detached at every scanned velocity: $v_{cs} < v_{min}$
    NON_MONOTONE = 3  #: the classification changes more than once, or detached below stuck
    UNDECIDED = 4  #: an impact ran out of `max_steps` (neither stuck nor detached)

    @property
    def label(self) -> str:
        return self.name.lower().replace("_", "-")


VCS_OK = VcsStatus.OK
VCS_ABOVE_RANGE = VcsStatus.ABOVE_RANGE
VCS_BELOW_RANGE = VcsStatus.BELOW_RANGE
VCS_NON_MONOTONE = VcsStatus.NON_MONOTONE
VCS_UNDECIDED = VcsStatus.UNDECIDED
#: `VcsStatus` code → name ("ok", "above-range", ...).
VCS_STATUS_NAMES = {int(s): s.label for s in VcsStatus}


class CriticalVelocity(NamedTuple):
    r"""The critical sticking velocity of each parameter set (arrays of the broadcast shape).

    - `v_cs` (m/s): the geometric midpoint of the final bracket, $\sqrt{v_{lo}v_{hi}}$, within
      the relative tolerance; **NaN** unless `status == VcsStatus.OK` (0, "ok").
    - `lower`, `upper` (m/s): the final bracket, stuck at `lower`, detached at `upper`. Above
      range: `lower = v_max`, `upper = NaN`; below range: `lower = NaN`, `upper = v_min`.
    - `status`: 0 ok, 1 above range (stuck everywhere), 2 below range (detached everywhere),
      3 non-monotone classification in the scan, 4 an undecided impact; `VCS_STATUS_NAMES`.
    - `transitions`: the number of changes stuck↔detached along the scan (1 when monotone).
    - `estimate` (m/s): `sticking_velocity_estimate`, the centre of the default search range.
    - `valid` (bool): the impacts at both ends of the final bracket stayed inside the contact
      law's small-strain range (`jaxdem.Outcome.valid`); for lanes out of range, the impact at
      the end of the range that was reached.
    """

    v_cs: Array
    lower: Array
    upper: Array
    status: Array
    transitions: Array
    estimate: Array
    valid: Array

    @property
    def ok(self) -> Array:
        return self.status == VCS_OK


def bisection_iterations(ratio: float, n_scan: int, rtol: float) -> int:
    r"""Bisection steps after an `n_scan`-point log scan over `ratio` $= v_{max}/v_{min}$ so that
    $\sqrt{v_{hi}/v_{lo}} - 1 \le$ `rtol`: the scan leaves a cell of $\ln$-width
    $w = \ln(\text{ratio})/(n_{scan}-1)$, each step halves it, and the midpoint is within half."""
    width = math.log(ratio) / (n_scan - 1)
    target = 2.0 * math.log1p(rtol)
    return max(0, math.ceil(math.log2(width / target)))


def lockstep_bisection(
    is_stuck: Any,
    v_min: Array,
    v_max: Array,
    n_scan: int,
    n_bisect: int,
) -> tuple[Array, Array, Array, Array]:
    r"""Find where a classification flips from stuck (low $v$) to detached (high $v$), per lane.

    `is_stuck(v) -> (stuck, undecided)` classifies a 1-D batch of velocities (one per lane, all
    lanes together). First `n_scan` log-spaced velocities from `v_min` to `v_max` are classified
    one after the other (the *scan*): a lane is monotone when it reads stuck…stuck,
    detached…detached, with exactly one change. Then `n_bisect` steps halve the scan cell that
    holds the change, in $\ln v$, all lanes in lockstep (a `lax.fori_loop`: one classification
    per step, the same compiled body for scan and bisection). Pure JAX: jittable and vmappable.

    Non-monotonicity is detected at the resolution of the scan: a stuck or detached window
    narrower than one scan cell can go unseen (raise `n_scan` to look closer).

    Returns `(lower, upper, status, transitions)` (status codes `VCS_*`).
    """

    def classify(v):
        stuck, undecided = is_stuck(v)
        return stuck, undecided, jnp.ones(v.shape, bool)

    bracket = _bisection(classify, v_min, v_max, n_scan, n_bisect)
    return bracket.lower, bracket.upper, bracket.status, bracket.transitions


class _Bracket(NamedTuple):
    lower: Array
    upper: Array
    status: Array
    transitions: Array
    valid: Array  # the classifier's flag at the bracket's ends (both must hold)


def _bisection(
    classify: Any, v_min: Array, v_max: Array, n_scan: int, n_bisect: int | Array
) -> _Bracket:
    """`lockstep_bisection` with a classifier `v -> (stuck, undecided, valid)` that also flags
    each impact (e.g. inside the law's small-strain range); the flag is kept at both ends of the
    final bracket (at `v_max` for lanes stuck everywhere, at `v_min` for lanes detached
    everywhere)."""
    log_lo, log_hi = jnp.log(v_min), jnp.log(v_max)
    fractions = jnp.linspace(0.0, 1.0, n_scan, dtype=log_lo.dtype)
    scan_v = jnp.exp(log_lo[:, None] + (log_hi - log_lo)[:, None] * fractions)  # (lanes, n_scan)
    n_lanes = v_min.shape[0]

    class State(NamedTuple):
        lower: Array
        upper: Array
        scan_stuck: Array
        scan_valid: Array
        valid_lower: Array
        valid_upper: Array
        undecided: Array

    def from_scan(scan_stuck: Array, scan_valid: Array) -> tuple[Array, ...]:
        n_stuck = jnp.sum(scan_stuck, axis=1)
        j = jnp.clip(n_stuck, 1, n_scan - 1)[:, None]  # the cell [j-1, j] of a monotone lane

        def at(table, column):
            return jnp.take_along_axis(table, column, axis=1)[:, 0]

        return at(scan_v, j - 1), at(scan_v, j), at(scan_valid, j - 1), at(scan_valid, j)

    def body(k: Array, s: State) -> State:
        in_scan = k < n_scan
        column = jnp.minimum(k, n_scan - 1)
        v_mid = jnp.sqrt(s.lower * s.upper)
        v = jnp.where(in_scan, scan_v[:, column], v_mid)
        stuck, undecided, valid = classify(v)
        scan_stuck = jnp.where(in_scan, s.scan_stuck.at[:, column].set(stuck), s.scan_stuck)
        scan_valid = jnp.where(in_scan, s.scan_valid.at[:, column].set(valid), s.scan_valid)
        lo_scan, hi_scan, valid_lo_scan, valid_hi_scan = from_scan(scan_stuck, scan_valid)
        lower = jnp.where(in_scan, lo_scan, jnp.where(stuck, v, s.lower))
        upper = jnp.where(in_scan, hi_scan, jnp.where(stuck, s.upper, v))
        valid_lower = jnp.where(in_scan, valid_lo_scan, jnp.where(stuck, valid, s.valid_lower))
        valid_upper = jnp.where(in_scan, valid_hi_scan, jnp.where(stuck, s.valid_upper, valid))
        return State(
            lower, upper, scan_stuck, scan_valid, valid_lower, valid_upper, s.undecided | undecided
        )

    flags = jnp.zeros((n_lanes, n_scan), dtype=bool)
    lanes = jnp.zeros((n_lanes,), dtype=bool)
    start = State(v_min, v_max, flags, flags, lanes, lanes, lanes)
    end = lax.fori_loop(0, n_scan + n_bisect, body, start)
    flips = end.scan_stuck[:, 1:] != end.scan_stuck[:, :-1]
    transitions = jnp.sum(flips, axis=1)
    first, last = end.scan_stuck[:, 0], end.scan_stuck[:, -1]
    status = jnp.select(
        [
            end.undecided,
            (transitions == 0) & first,
            (transitions == 0) & ~first,
            (transitions != 1) | ~first | last,
        ],
        [VCS_UNDECIDED, VCS_ABOVE_RANGE, VCS_BELOW_RANGE, VCS_NON_MONOTONE],
        VCS_OK,
    )
    unbracketed = status == VCS_ABOVE_RANGE
    below = status == VCS_BELOW_RANGE
    lower = jnp.where(unbracketed, v_max, jnp.where(below, jnp.nan, end.lower))
    upper = jnp.where(unbracketed, jnp.nan, jnp.where(below, v_min, end.upper))
    valid = jnp.where(
        unbracketed,
        end.scan_valid[:, -1],
        jnp.where(below, end.scan_valid[:, 0], end.valid_lower & end.valid_upper),
    )
    return _Bracket(lower, upper, status.astype(jnp.int32), transitions.astype(jnp.int32), valid)


def _vcs_kernel(
    params: Params,
    v_min: Array,
    v_max: Array,
    steps: Array,
    options: tuple,
    n_scan: int,
    n_bisect: int | Array,
) -> tuple[Array, ...]:
    """`lockstep_bisection` with `jaxdem.impact` as the classifier, on 1-D lanes, at `steps`
    steps per contact time, with `n_bisect` bisection steps (both traced in `_vcs_jit`: one
    compiled kernel for every step count and every tolerance)."""
    kw = dict(options)

    def classify(v: Array) -> tuple[Array, Array, Array]:
        out = impact(params, v, steps_per_contact=steps, **kw)
        return out.status == STUCK, out.status == UNDECIDED, out.valid

    b = _bisection(classify, v_min, v_max, n_scan, n_bisect)
    v_cs = jnp.where(b.status == VCS_OK, jnp.sqrt(b.lower * b.upper), jnp.nan)
    return v_cs, b.lower, b.upper, b.status, b.transitions, b.valid


@functools.partial(jax.custom_jvp, nondiff_argnums=(4, 5))
def _vcs_differentiable(params, v_min, v_max, steps, options, n_scan, n_bisect):
    """`_vcs_kernel` with the derivative of $v_{cs}$ by the implicit-function theorem (a
    bisection of a classification has none of its own): `_vcs_tangent`."""
    return _vcs_kernel(params, v_min, v_max, steps, options, n_scan, n_bisect)


@functools.partial(_vcs_differentiable.defjvp, symbolic_zeros=True)
def _vcs_tangent(options, n_scan, primals, tangents):
    r"""$v_{cs}$ is the root of the exit kinetic energy $\Phi(v_0, p) = (v_0e)^2$, which falls
    linearly to zero as $v_0 \to v_{cs}^+$, so
    $dv_{cs} = -(\partial\Phi/\partial p\cdot dp)/(\partial\Phi/\partial v_0)$, both taken
    through the impact at the bracket's detached end (`critical_velocity_sensitivity`'s
    formula; relative error of order `rtol`), forward mode in the perturbed parameters only
    (linear in their tangents, so reverse mode transposes it). NaN where $v_{cs}$ is not
    found, or $\Phi$ does not fall to it (the search range's tangent does not enter: the
    root does not depend on where the search started). The bracket's ends move with it."""
    params, v_min, v_max, steps, n_bisect = primals
    res = _vcs_kernel(params, v_min, v_max, steps, options, n_scan, n_bisect)
    v_cs, upper = res[0], res[2]
    kw = dict(options)
    found = jnp.isfinite(v_cs)
    v1 = jnp.where(found, upper, 1.0)

    def phi(p, v):
        return (v * impact(p, v, steps_per_contact=steps, **kw).restitution) ** 2

    dp = tangents[0]
    moved = [i for i, t in enumerate(dp) if not isinstance(t, jax.custom_derivatives.SymbolicZero)]
    if moved:

        def phi_of(v, *x):
            q = list(params)
            for i, xi in zip(moved, x, strict=True):
                q[i] = xi
            return phi(Params(*q), v)

        # One linearisation (one impact with the columns of v0 and the moved parameters),
        # applied along v0 and along the parameters' tangents.
        x0 = tuple(params[i] for i in moved)
        dx = tuple(jnp.broadcast_to(dp[i], jnp.shape(params[i])) for i in moved)
        _, linear = jax.linearize(phi_of, v1, *x0)
        phi_p = linear(jnp.zeros_like(v1), *dx)
        phi_v = linear(jnp.ones_like(v1), *(jnp.zeros_like(x) for x in x0))
        smooth = found & (phi_v > 0)
        dv = jnp.where(smooth, -phi_p / jnp.where(smooth, phi_v, 1.0), jnp.nan)
    else:
        dv = jnp.zeros_like(v_cs)
    float0 = [np.zeros(jnp.shape(r), dtype=jax.dtypes.float0) for r in res[3:]]
    return res, (dv, dv, dv, *float0)


#: The kernel on concrete inputs: jitted, its traced program kept on disk (`jaxdem._runtime.traces`);
#: static: the impact options and the scan (it sizes the scan's table); traced: the step count
#: and the number of bisections (an int32 scalar: the loop's trip count).
_vcs_jit = persistent_jit(_vcs_kernel, static_argnums=(4, 5))


def critical_sticking_velocity(
    params: Params,
    model: str | ContactModel = "elastic-plastic",
    *,
    rtol: float = 1e-3,
    adhesion_scaling: str = "fixed",
    search_range: tuple[float, float] = (0.5, 128.0),
    v_min: Any = None,
    v_max: Any = None,
    n_scan: int = 6,
    steps_per_contact: int = VCS_STEPS_PER_CONTACT,
    chunk_size: int | None = None,
    progress: bool = False,
    devices: Sequence[Any] | None = None,
    checkpoint: str | None = None,
    **options: Any,
) -> CriticalVelocity:
    r"""The critical sticking velocity $v_{cs}$ (m/s): stuck below it, detached above (Fig. 5).

    For every parameter set (array-valued `params` fields broadcast; the result has their
    shape), the impact is classified at `n_scan` log-spaced velocities from `v_min` to `v_max`
    (default `search_range` times `sticking_velocity_estimate`, i.e. $[0.5, 128]\,v_{est}$), then
    the cell where it changes from stuck to detached is bisected in $\ln v_0$, all lanes in
    lockstep, until $\sqrt{v_{hi}/v_{lo}} - 1 \le$ `rtol` (`lockstep_bisection`). Only the
    stuck/detached classification is used. Lanes whose scan is not monotone (more than one
    change, or detached below stuck), has no change, or met an undecided impact get
    `v_cs = NaN` and a `status` saying why (`CriticalVelocity`): never a silent number.

    **Arguments:** `model` `"elastic"` | `"elastic-plastic"`; `rtol` relative tolerance on
    $v_{cs}$; `adhesion_scaling` `"fixed"` | `"proportional"` (`scale_adhesion`);
    `steps_per_contact` for the Gear solve (default 50: the classification needs no more);
    `chunk_size` lanes per compiled call (default all; a tqdm bar with `progress=True` when
    there are several chunks); `devices` to shard the lanes over (default all); `checkpoint` a
    folder that makes an interrupted run resumable (as in `sweep`); other keywords
    (`yield_law`, `damping_overlap`, `max_steps`, ...) go to `jaxdem.impact`.

    Works on concrete values (sharded, chunked, validated) and under `jax.jit`/`jax.vmap`
    (traced values: one fused computation); differentiable there (`jax.grad`, `jax.jvp`) by
    the implicit-function theorem at the bracket's detached end (`_vcs_tangent`, docs/model.md
    §4), NaN where `v_cs` was not found. One compiled function per static configuration
    (model, options, `n_scan`, lane count), reused across calls, across step counts and
    across tolerances (`steps_per_contact` and the number of bisections that `rtol` asks for
    are traced inputs of the kernel).
    """
    if "trajectory" in options:
        raise ValueError(
            "critical_sticking_velocity() records no trajectories; call "
            "impact(..., trajectory=True)"
        )
    if not 0 < rtol < 1:
        raise ValueError(f"rtol must be in (0, 1), got {rtol!r}")
    if not isinstance(n_scan, int) or n_scan < 2:
        raise ValueError(f"n_scan must be an integer >= 2, got {n_scan!r}")
    factor_lo, factor_hi = (float(x) for x in search_range)
    if not 0 < factor_lo < factor_hi:
        raise ValueError(f"search_range must be (a, b) with 0 < a < b, got {search_range!r}")
    check_params(params)
    static = impact_options(model, steps_per_contact, **options)
    steps, rest = traced_steps(static)  # the kernels' traced step count, their static rest
    params, estimate = _scaled_estimate(dict(static)["model"], params, adhesion_scaling)
    dict(static)["model"].check_params(params)
    lo = factor_lo * estimate if v_min is None else jnp.asarray(v_min, float)
    hi = factor_hi * estimate if v_max is None else jnp.asarray(v_max, float)

    traced = any(isinstance(x, jax.core.Tracer) for x in (*params, lo, hi))
    if traced:
        ratio = factor_hi / factor_lo
        if v_min is not None or v_max is not None:
            raise ValueError("under jit/vmap give the range by search_range, not v_min/v_max")
        n_bisect = bisection_iterations(ratio, n_scan, rtol)
        leaves = list(params) + [lo, hi, estimate]
        shape = jnp.broadcast_shapes(*(jnp.shape(x) for x in leaves))
        flat = [jnp.broadcast_to(x, shape).reshape(-1) for x in leaves]
        res = _vcs_differentiable(
            Params(*flat[:-3]), flat[-3], flat[-2], steps, rest, n_scan, n_bisect
        )
        res = [r.reshape(shape) for r in res]
        return CriticalVelocity(*res[:5], flat[-1].reshape(shape), res[5])

    flat, shape = flat_inputs((*params, lo, hi, estimate))
    lo_flat, hi_flat, est_flat = flat[-3:]
    if not np.all((lo_flat > 0) & (hi_flat > lo_flat) & np.isfinite(hi_flat)):
        raise ValueError(
            "the search range must satisfy 0 < v_min < v_max < inf for every parameter set "
            "(with alpha_d = 0 the estimate is 0: give v_min and v_max)"
        )
    ratio = float(np.max(hi_flat / lo_flat))
    n_bisect = bisection_iterations(ratio, n_scan, rtol)
    # Traced: another rtol runs in the same compiled kernel. A 0-d array, not a numpy scalar
    # (np.int32), which `persistent_jit` would not key, and so not keep on disk.
    bisections = np.asarray(n_bisect, dtype=np.int32)

    def kernel(*leaves):
        res = _vcs_jit(
            Params(*leaves[:-2]), leaves[-2], leaves[-1], steps, rest, n_scan, bisections
        )
        return dict(zip(_VCS_FIELDS, res, strict=True))

    out = run_chunks(
        kernel,
        flat[:-1],
        chunk_size=chunk_size,
        devices=devices,
        progress=progress,
        desc="v_cs",
        checkpoint=checkpoint,
        settings=(options_meta(static), n_scan, n_bisect, adhesion_scaling),
    )
    res = {name: out[name].reshape(shape) for name in _VCS_FIELDS}
    return CriticalVelocity(**res, estimate=est_flat.reshape(shape))


_VCS_FIELDS = ("v_cs", "lower", "upper", "status", "transitions", "valid")


@functools.partial(jax.jit, static_argnums=(0, 2))
def _scaled_estimate(model: ContactModel, params: Params, adhesion_scaling: str):
    """The parameters with the adhesion scaled (`scale_adhesion`) and the model's estimate of
    $v_{cs}$ (`sticking_velocity_estimate` for a model without its own): one compiled call,
    not a dozen small ones op by op."""
    params = scale_adhesion(params, adhesion_scaling)
    estimate = model.sticking_velocity_estimate(params)
    return params, sticking_velocity_estimate(params) if estimate is None else estimate


def vcs_status_name(status: Any) -> str:
    """The name of a `CriticalVelocity.status` code."""
    return VCS_STATUS_NAMES.get(int(status), str(int(status)))
