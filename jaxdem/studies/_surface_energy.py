r"""The work of adhesion calibrated to a critical sticking velocity: Newton on
$\ln v_{cs}(\ln w) = \ln v^*$, the derivative from `critical_velocity_sensitivity`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .._params import Params, check_params
from ..contact import ContactModel
from ._sensitivity import critical_velocity_sensitivity

Array = jax.Array


class SurfaceEnergyFit(NamedTuple):
    """Result of `calibrate_surface_energy`: the work of adhesion `surface_energy` (J/m²) that
    gives the target critical sticking velocity, the `v_cs` it gives (m/s), the sensitivity
    `d_vcs_d_w` $= \\partial v_{cs}/\\partial w$ there (m/s per J/m²), the Newton `iterations`
    and `converged` ($|v_{cs}/v^* - 1| \\le$ `rtol`)."""

    surface_energy: Array
    v_cs: Array
    d_vcs_d_w: Array
    iterations: int
    converged: bool


def calibrate_surface_energy(
    target_v_cs: float,
    params: Params,
    model: str | ContactModel = "jkr",
    *,
    max_iter: int = 12,
    rtol: float = 1e-4,
    steps_per_contact: int = 400,
) -> SurfaceEnergyFit:
    r"""The work of adhesion $w$ (`Params.surface_energy`) at which the critical sticking
    velocity is `target_v_cs` (m/s), e.g. a measured sticking threshold.

    Newton on $\ln v_{cs}(\ln w) = \ln v^*$ with the derivative from
    `critical_velocity_sensitivity` (the implicit-function gradient through the Gear
    integration), starting from `params.surface_energy`; for JKR without damping
    $v_{cs} \propto w^{5/6}$ and one step is exact. Scalar `params`; for the laws that use $w$
    (JKR, DMT, Thornton–Ning).
    """
    check_params(params)
    target = float(target_v_cs)
    if not (math.isfinite(target) and target > 0):
        raise ValueError(f"target_v_cs must be > 0 m/s, got {target_v_cs!r}")
    w = float(np.asarray(params.surface_energy))
    if not w > 0:
        raise ValueError(f"the start surface_energy must be > 0 J/m^2, got {w!r}")
    v = slope = w_eval = float("nan")
    for iteration in range(1, max_iter + 1):
        w_eval = w
        p = params._replace(surface_energy=jnp.asarray(w))
        sens = critical_velocity_sensitivity(
            p, model, rtol=min(rtol, 1e-5), steps_per_contact=steps_per_contact
        )
        v = float(np.asarray(sens.value))
        slope = float(np.asarray(sens.gradient.surface_energy))
        if not (bool(np.asarray(sens.smooth)) and v > 0 and slope > 0):
            raise ValueError(
                f"no smooth critical sticking velocity at surface_energy = {w:.6g} J/m^2 "
                "(critical_velocity_sensitivity): give a start surface_energy nearer the target"
            )
        if abs(v / target - 1.0) <= rtol:
            return SurfaceEnergyFit(
                jnp.asarray(w), jnp.asarray(v), jnp.asarray(slope), iteration, True
            )
        # ln w <- ln w - (ln v - ln v*) / (d ln v / d ln w), the step kept within a factor 10.
        step = (math.log(v) - math.log(target)) / (w * slope / v)
        w *= math.exp(-max(-2.3, min(2.3, step)))
    # Not converged: the last evaluated w with its v_cs.
    return SurfaceEnergyFit(
        jnp.asarray(w_eval), jnp.asarray(v), jnp.asarray(slope), max_iter, False
    )
