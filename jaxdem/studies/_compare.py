r"""The contact laws side by side for one material: $e(v_0)$, $v_{cs}$ and force–displacement
loops (`jaxdem compare`, the comparison notebook).

Every registered adhesive law — Tomas' elastic and elastic-plastic models, JKR, DMT and
Thornton & Ning — integrated with the same Gear scheme on the same parameter set
(docs/model.md §8). Tabor's parameter says which of JKR and DMT applies to the material.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from .._params import Params, check_params, check_velocity, tabor_parameter
from ..contact import resolve_model
from ..integrate import STATUS_NAMES
from ._impact import impact
from ._outcome import Outcome
from ._vcs import VCS_STATUS_NAMES, critical_sticking_velocity

#: The laws compared by default, in the order of the table.
LAWS = ("elastic", "elastic-plastic", "jkr", "dmt", "thornton-ning")
#: Gear steps per contact time of a comparison (`compare_laws`).
COMPARE_STEPS_PER_CONTACT = 200


class LawResult(NamedTuple):
    """One law's results: restitution and status at every `v0`, the critical sticking
    velocity in the `v0` range (NaN if there is none, `vcs_status` says why), the impacts'
    small-strain flags, and the force–displacement loop at `v_loop`."""

    restitution: np.ndarray
    status: np.ndarray
    valid: np.ndarray
    v_cs: float
    vcs_status: str
    loop: Outcome


class LawComparison(NamedTuple):
    """`compare_laws`' result: `v0` (m/s), `v_loop` (m/s), Tabor's parameter, one `LawResult`
    per law (`laws`, in order) and the laws left out with the reason (`skipped`)."""

    v0: np.ndarray
    v_loop: float
    tabor: float
    laws: dict[str, LawResult]
    skipped: dict[str, str]


def compare_laws(
    params: Params,
    v0: Any,
    models: tuple[str, ...] = LAWS,
    *,
    v_loop: float | None = None,
    rtol: float = 1e-3,
    steps_per_contact: int = COMPARE_STEPS_PER_CONTACT,
) -> LawComparison:
    """Every law of `models` on the scalar parameter set `params` (SI) at the velocities `v0`
    (m/s, increasing): restitution, the critical sticking velocity bisected to `rtol` in
    `[v0[0], v0[-1]]`, and the loop at `v_loop` (default the geometric middle of `v0`). A law
    that cannot take the parameters (JKR without adhesion) is left out and named in
    `skipped`."""
    check_params(params)
    v = np.asarray(v0, dtype=float)
    check_velocity(v)
    if v.ndim != 1 or v.size < 2 or np.any(np.diff(v) <= 0):
        raise ValueError(f"v0 must be at least two increasing velocities, got {v0!r}")
    if any(np.ndim(x) for x in params):
        raise ValueError("compare_laws takes one parameter set (scalar fields)")
    v_loop = float(np.sqrt(v[0] * v[-1])) if v_loop is None else float(v_loop)
    check_velocity(v_loop)
    laws: dict[str, LawResult] = {}
    skipped: dict[str, str] = {}
    for name in models:
        model = resolve_model(name)
        try:
            model.check_params(params)
        except ValueError as err:
            skipped[name] = str(err)
            continue
        kw = dict(steps_per_contact=steps_per_contact)
        out = impact(params, v, model, **kw)
        vcs = critical_sticking_velocity(params, model, v_min=v[0], v_max=v[-1], rtol=rtol, **kw)
        loop = impact(params, v_loop, model, trajectory=True, **kw)
        laws[name] = LawResult(
            restitution=np.asarray(out.restitution),
            status=np.asarray(out.status),
            valid=np.asarray(out.valid),
            v_cs=float(np.asarray(vcs.v_cs)),
            vcs_status=VCS_STATUS_NAMES[int(np.asarray(vcs.status))],
            loop=loop,
        )
    return LawComparison(v, v_loop, float(tabor_parameter(params)), laws, skipped)


def comparison_table(cmp: LawComparison) -> list[dict[str, Any]]:
    """One row per law: name, v_cs (m/s) and its status, e at the lowest, middle and highest
    `v0`, and whether every impact stayed inside the law's small-strain range."""
    rows = []
    mid = cmp.v0.size // 2
    for name, r in cmp.laws.items():
        rows.append(
            dict(
                law=name,
                v_cs=r.v_cs,
                vcs_status=r.vcs_status,
                e_low=float(r.restitution[0]),
                e_mid=float(r.restitution[mid]),
                e_high=float(r.restitution[-1]),
                valid=bool(np.all(r.valid)),
                outcomes=[STATUS_NAMES[int(s)] for s in r.status],
            )
        )
    return rows
