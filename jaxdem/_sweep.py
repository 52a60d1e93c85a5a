r"""Sweeps: batched impacts over parameter grids, and the critical sticking velocity (paper Fig. 5).

Everything here is built on `jaxdem.impact`, which already vectorises one impact over broadcast
arrays with `vmap`; this module adds

- grids (`parse_range`, `grid`) and `sweep`, a tidy table of every impact's outcome with all its
  parameters, computed in fixed-size chunks (one compiled function reused for every chunk);
- `critical_sticking_velocity`, the velocity $v_{cs}$ that separates sticking (below) from
  detachment (above), by a lockstep bisection in $\ln v_0$ over every lane at once;
- `sticking_velocity_estimate`, the energy estimate of docs/model.md §5, and `scale_adhesion`, the
  option $F_{h0} \propto R^{eff}$;
- chunked, resumable runs sharded over all devices (`jaxdem._chunks`): a 1-D
  `jax.sharding.Mesh` over `jax.devices()` with the batch axis split across it, so the same call
  runs on one CPU, several GPUs, or several hosts after `jax.distributed.initialize`.

The numerical kernels import no plotting, CLI or progress-bar code; `tqdm` is imported lazily,
only when a progress bar is asked for.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from ._chunks import batch_sharding, run_chunks, shard_batch  # noqa: F401 (re-exported)
from ._impact import (
    DEFAULT_STEPS_PER_CONTACT,
    OUTCOME_FIELDS,
    STATUS_NAMES,
    STUCK,
    UNDECIDED,
    impact,
)
from ._params import (
    PARAM_NAMES,
    Params,
    check_params,
    check_velocity,
    effective_mass,
    restitution_from_damping,
)

Array = jax.Array

#: Reference radius of `adhesion_scaling="proportional"`: $F_{h0} = F_{h0}^{ref}R^{eff}/R_{ref}$ (m).
#: It is the paper's $R^{eff} = 0.3$ µm, the size at which $F_{h0} = -2.64$ nN is quoted.
R_REF = 0.3e-6

ADHESION_SCALINGS = ("fixed", "proportional")

#: Default Gear steps per contact time for classifying stuck/detached: the error of $e$
#: (against the exact Hertz–Tsuji value) is below 1e-6 at 50 steps, which moves $v_{cs}$ by
#: ~$|\delta e|/(e(1-e^2)) \approx 3\times10^{-6}$ relative, far below the tolerance of 1e-3.
VCS_STEPS_PER_CONTACT = 50

#: The columns of a sweep table after the parameters and v0, in order.
OUTCOME_COLUMNS = ("status", *OUTCOME_FIELDS, "energy_final", "n_steps")


# ----------------------------------------------------------------------------------------------
# Grids.


def parse_range(text: str) -> np.ndarray:
    """A 1-D grid from a command-line spec (SI values).

    - `"A:B:N"`: N values from A to B inclusive, **log-spaced** (A and B non-zero, same sign);
    - `"A:B:N:lin"`: N values, linearly spaced;
    - `"x1,x2,..."`: a list; `"x"`: one value.

    Raises `ValueError` with a one-line message for anything else.
    """
    text = text.strip()
    if not text:
        raise ValueError("empty range")
    if ":" in text:
        parts = text.split(":")
        if len(parts) not in (3, 4) or (len(parts) == 4 and parts[3] not in ("log", "lin")):
            raise ValueError(f"range must be A:B:N, A:B:N:log or A:B:N:lin, got {text!r}")
        a, b = _number(parts[0], text), _number(parts[1], text)
        try:
            n = int(parts[2])
        except ValueError:
            raise ValueError(f"the number of points in {text!r} must be an integer") from None
        if n < 1:
            raise ValueError(f"the number of points in {text!r} must be >= 1, got {n}")
        if len(parts) == 4 and parts[3] == "lin":
            return np.linspace(a, b, n)
        if a == 0 or b == 0 or (a > 0) != (b > 0):
            raise ValueError(
                f"a log-spaced range needs non-zero ends of one sign, got {text!r} "
                "(use A:B:N:lin for a linear one)"
            )
        return np.geomspace(a, b, n)
    return np.array([_number(x, text) for x in text.split(",")], dtype=float)


def _number(x: str, text: str) -> float:
    try:
        v = float(x)
    except ValueError:
        raise ValueError(f"invalid number {x!r} in {text!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"invalid number {x!r} in {text!r}")
    return v


def grid(**axes: Any) -> dict[str, np.ndarray]:
    """The outer product of 1-D axes as flat columns of equal length (first axis slowest).

    `grid(v0=[1, 2, 3], r_eff=[1e-7, 1e-6])` gives 6 rows. Scalars are axes of length 1.
    """
    names = list(axes)
    values = [np.atleast_1d(np.asarray(axes[n], dtype=float)) for n in names]
    for n, v in zip(names, values, strict=True):
        if v.ndim != 1:
            raise ValueError(f"grid axis {n} must be 1-D, got shape {v.shape}")
    mesh = np.meshgrid(*values, indexing="ij")
    return {n: m.reshape(-1) for n, m in zip(names, mesh, strict=True)}


# ----------------------------------------------------------------------------------------------
# Physics helpers.


def scale_adhesion(params: Params, adhesion_scaling: str = "fixed", r_ref: float = R_REF) -> Params:
    r"""The adhesion force for each radius: `"fixed"` keeps $F_{h0}$ (the paper's choice, one
    $F_{h0}$ for every size); `"proportional"` sets $F_{h0} = F_{h0}^{ref} R^{eff}/R_{ref}$ with
    $F_{h0}^{ref}$ the given `adhesion_force` and $R_{ref} = 0.3$ µm (the van der Waals
    sphere–sphere force, $F = A R^{eff}/(6 z_0^2)$, is proportional to the radius).
    """
    if adhesion_scaling not in ADHESION_SCALINGS:
        raise ValueError(
            f"adhesion_scaling must be one of {ADHESION_SCALINGS}, got {adhesion_scaling!r}"
        )
    if adhesion_scaling == "fixed":
        return params
    return params._replace(
        adhesion_force=jnp.asarray(params.adhesion_force) * jnp.asarray(params.r_eff) / r_ref
    )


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
# Batches.


def _flat_inputs(params: Params, extra: Sequence[Any] = ()) -> tuple[list[np.ndarray], tuple]:
    """Host copies of every params field (and `extra`), broadcast together and flattened."""
    dtype = jax.dtypes.canonicalize_dtype(np.float64)
    leaves = [np.asarray(x, dtype=dtype) for x in (*params, *extra)]
    shape = np.broadcast_shapes(*(x.shape for x in leaves))
    return [np.broadcast_to(x, shape).reshape(-1) for x in leaves], shape


# ----------------------------------------------------------------------------------------------
# Sweeps.


class SweepTable(NamedTuple):
    """A tidy table: one row per impact, every parameter and every outcome as a column.

    `columns` maps a name to a 1-D numpy array: the `Params` fields (SI), `v0` (m/s), then
    `status` (1 detached, 2 stuck, -1 undecided), `stuck`, `restitution`, `max_overlap` (m),
    `detachment_overlap` (m), `yielded`, `contact_time` (s), `energy_damping` (J),
    `energy_plastic` (J), `energy_final` (J), `n_steps`. `meta` holds the static settings
    (model, options, adhesion scaling).
    """

    columns: dict[str, np.ndarray]
    meta: dict[str, Any]

    def __len__(self) -> int:
        return len(next(iter(self.columns.values())))

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def write(self, path: str) -> None:
        """Write to `path` in the format its extension names: `.csv`, `.npz` or `.json`."""
        lower = path.lower()
        if lower.endswith(".csv"):
            self.write_csv(path)
        elif lower.endswith(".npz"):
            self.write_npz(path)
        elif lower.endswith(".json"):
            self.write_json(path)
        else:
            raise ValueError(f"table file must end in .csv, .npz or .json, got {path!r}")

    def write_csv(self, path: str) -> None:
        """CSV with a header row; `status_name` and the settings in `meta` as extra columns."""
        names = list(self.columns)
        status = [STATUS_NAMES.get(int(s), str(int(s))) for s in self.columns["status"]]
        meta_keys = list(self.meta)
        with open(path, "w", encoding="utf-8") as f:
            f.write(",".join(names + ["status_name"] + meta_keys) + "\n")
            meta_vals = [str(self.meta[k]) for k in meta_keys]
            for i in range(len(self)):
                row = [_csv_value(self.columns[n][i]) for n in names]
                f.write(",".join(row + [status[i]] + meta_vals) + "\n")

    def write_npz(self, path: str) -> None:
        """NPZ with one array per column and the settings as 0-d string arrays."""
        meta = {f"meta_{k}": np.asarray(str(v)) for k, v in self.meta.items()}
        np.savez(path, **self.columns, **meta)

    def to_json(self) -> dict[str, Any]:
        """Columnar JSON-ready dict (NaN and inf become None)."""
        cols = {}
        for name, col in self.columns.items():
            if col.dtype == bool:
                cols[name] = [bool(x) for x in col]
            else:
                cols[name] = [_json_float(x) for x in col]
        return {**self.meta, "n_rows": len(self), "columns": cols}

    def write_json(self, path: str) -> None:
        import json

        with open(path, "w", encoding="utf-8") as f:
            json.dump(self.to_json(), f, allow_nan=False)


def _csv_value(x: Any) -> str:
    if isinstance(x, np.bool_ | bool):
        return "true" if x else "false"
    if isinstance(x, np.integer | int):
        return str(int(x))
    return repr(float(x))


def _json_float(x: Any) -> float | int | None:
    if isinstance(x, np.integer):
        return int(x)
    x = float(x)
    return x if math.isfinite(x) else None


def _impact_options(model: str, steps_per_contact: int, extra: dict[str, Any]) -> tuple:
    """`impact`'s keywords as a sorted tuple (a static jit argument), every default spelled out
    so that equal settings share one compiled function."""
    options = {
        "model": model,
        "steps_per_contact": steps_per_contact,
        "yield_law": "continuous",
        "damping_overlap": "elastic",
        **extra,
    }
    return tuple(sorted(options.items()))


@functools.partial(jax.jit, static_argnames=("options",))
def _outcome_arrays(params: Params, v0: Array, options: tuple) -> dict[str, Array]:
    """One batched impact (1-D lanes) as a dict of arrays; `options` are `impact`'s keywords."""
    out = impact(params, v0, **dict(options))
    return {
        "status": out.status,
        **{name: getattr(out, name) for name in OUTCOME_FIELDS},
        "energy_final": out.energy_final,
        "n_steps": out.n_steps,
    }


def sweep(
    params: Params,
    v0: Any,
    model: str = "elastic-plastic",
    *,
    adhesion_scaling: str = "fixed",
    chunk_size: int | None = 4096,
    steps_per_contact: int = DEFAULT_STEPS_PER_CONTACT,
    progress: bool = False,
    devices: Sequence[Any] | None = None,
    checkpoint: str | None = None,
    **impact_options: Any,
) -> SweepTable:
    r"""Every impact of a batch, as a `SweepTable` (one row per impact).

    `params` fields and `v0` (m/s) are broadcast together, as in `jaxdem.impact`; use `grid` for
    an outer product. The flattened batch runs in chunks of `chunk_size` impacts (the last one
    padded, so one compiled function serves all), each sharded over `devices` (default all);
    `progress=True` shows a tqdm bar when there is more than one chunk. `checkpoint`: a folder
    where every finished chunk is written at once, so that the same call after an interruption
    resumes from it (`jaxdem._chunks.run_chunks`). `adhesion_scaling`: see `scale_adhesion`. Other keywords (`steps_per_contact`, `yield_law`, `damping_overlap`,
    `locate_events`, `max_steps`) go to `jaxdem.impact`.
    """
    if "trajectory" in impact_options:
        raise ValueError("sweep() records no trajectories; call impact(..., trajectory=True)")
    check_params(params)
    check_velocity(v0)
    params = scale_adhesion(params, adhesion_scaling)
    flat, _ = _flat_inputs(params, (v0,))
    options = _impact_options(model, steps_per_contact, impact_options)

    def kernel(*leaves):
        return _outcome_arrays(Params(*leaves[:-1]), leaves[-1], options)

    out = run_chunks(
        kernel,
        flat,
        chunk_size=chunk_size,
        devices=devices,
        progress=progress,
        desc="sweep",
        checkpoint=checkpoint,
        settings=(options, adhesion_scaling),
    )
    columns = {name: x for name, x in zip((*PARAM_NAMES, "v0"), flat, strict=True)}
    for name in OUTCOME_COLUMNS:
        columns[name] = out[name]
    meta = {"model": model, "adhesion_scaling": adhesion_scaling, **dict(options)}
    return SweepTable(columns, meta)


# ----------------------------------------------------------------------------------------------
# The critical sticking velocity.

#: `CriticalVelocity.status` codes.
VCS_OK = 0  #: one stuck→detached transition, bisected to the tolerance
VCS_ABOVE_RANGE = 1  #: stuck at every scanned velocity: $v_{cs} > v_{max}$
VCS_BELOW_RANGE = 2  #: detached at every scanned velocity: $v_{cs} < v_{min}$
VCS_NON_MONOTONE = 3  #: the classification changes more than once, or detached below stuck
VCS_UNDECIDED = 4  #: an impact ran out of `max_steps` (neither stuck nor detached)
VCS_STATUS_NAMES = {
    VCS_OK: "ok",
    VCS_ABOVE_RANGE: "above-range",
    VCS_BELOW_RANGE: "below-range",
    VCS_NON_MONOTONE: "non-monotone",
    VCS_UNDECIDED: "undecided",
}


class CriticalVelocity(NamedTuple):
    r"""The critical sticking velocity of each parameter set (arrays of the broadcast shape).

    - `v_cs` (m/s): the geometric midpoint of the final bracket, $\sqrt{v_{lo}v_{hi}}$, within
      the relative tolerance; **NaN** unless `status == 0` ("ok").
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


def _bisection(classify: Any, v_min: Array, v_max: Array, n_scan: int, n_bisect: int) -> _Bracket:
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
    options: tuple,
    n_scan: int,
    n_bisect: int,
) -> tuple[Array, ...]:
    """`lockstep_bisection` with `jaxdem.impact` as the classifier, on 1-D lanes."""
    kw = dict(options)

    def classify(v: Array) -> tuple[Array, Array, Array]:
        out = impact(params, v, **kw)
        return out.status == STUCK, out.status == UNDECIDED, out.valid

    b = _bisection(classify, v_min, v_max, n_scan, n_bisect)
    v_cs = jnp.where(b.status == VCS_OK, jnp.sqrt(b.lower * b.upper), jnp.nan)
    return v_cs, b.lower, b.upper, b.status, b.transitions, b.valid


_vcs_jit = jax.jit(_vcs_kernel, static_argnames=("options", "n_scan", "n_bisect"))


def critical_sticking_velocity(
    params: Params,
    model: str = "elastic-plastic",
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
    **impact_options: Any,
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
    (traced values: one fused computation). One compiled function per static configuration
    (model, options, `n_scan`, number of steps, lane count), reused across calls.
    """
    if not 0 < rtol < 1:
        raise ValueError(f"rtol must be in (0, 1), got {rtol!r}")
    if not isinstance(n_scan, int) or n_scan < 2:
        raise ValueError(f"n_scan must be an integer >= 2, got {n_scan!r}")
    factor_lo, factor_hi = (float(x) for x in search_range)
    if not 0 < factor_lo < factor_hi:
        raise ValueError(f"search_range must be (a, b) with 0 < a < b, got {search_range!r}")
    check_params(params)
    params = scale_adhesion(params, adhesion_scaling)
    estimate = sticking_velocity_estimate(params)
    lo = factor_lo * estimate if v_min is None else jnp.asarray(v_min, float)
    hi = factor_hi * estimate if v_max is None else jnp.asarray(v_max, float)
    options = _impact_options(model, steps_per_contact, impact_options)

    traced = any(isinstance(x, jax.core.Tracer) for x in (*params, lo, hi))
    if traced:
        ratio = factor_hi / factor_lo
        if v_min is not None or v_max is not None:
            raise ValueError("under jit/vmap give the range by search_range, not v_min/v_max")
        n_bisect = bisection_iterations(ratio, n_scan, rtol)
        leaves = list(params) + [lo, hi, estimate]
        shape = jnp.broadcast_shapes(*(jnp.shape(x) for x in leaves))
        flat = [jnp.broadcast_to(x, shape).reshape(-1) for x in leaves]
        res = _vcs_kernel(Params(*flat[:-3]), flat[-3], flat[-2], options, n_scan, n_bisect)
        res = [r.reshape(shape) for r in res]
        return CriticalVelocity(*res[:5], flat[-1].reshape(shape), res[5])

    flat, shape = _flat_inputs(params, (lo, hi, estimate))
    lo_flat, hi_flat, est_flat = flat[-3:]
    if not np.all((lo_flat > 0) & (hi_flat > lo_flat) & np.isfinite(hi_flat)):
        raise ValueError(
            "the search range must satisfy 0 < v_min < v_max < inf for every parameter set "
            "(with alpha_d = 0 the estimate is 0: give v_min and v_max)"
        )
    ratio = float(np.max(hi_flat / lo_flat))
    n_bisect = bisection_iterations(ratio, n_scan, rtol)

    def kernel(*leaves):
        res = _vcs_jit(Params(*leaves[:-2]), leaves[-2], leaves[-1], options, n_scan, n_bisect)
        return dict(zip(_VCS_FIELDS, res, strict=True))

    out = run_chunks(
        kernel,
        flat[:-1],
        chunk_size=chunk_size,
        devices=devices,
        progress=progress,
        desc="v_cs",
        checkpoint=checkpoint,
        settings=(options, n_scan, n_bisect, adhesion_scaling),
    )
    res = {name: out[name].reshape(shape) for name in _VCS_FIELDS}
    return CriticalVelocity(**res, estimate=est_flat.reshape(shape))


_VCS_FIELDS = ("v_cs", "lower", "upper", "status", "transitions", "valid")


def vcs_status_name(status: Any) -> str:
    """The name of a `CriticalVelocity.status` code."""
    return VCS_STATUS_NAMES.get(int(status), str(int(status)))
