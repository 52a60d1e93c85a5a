r"""Derivatives of an impact through the Gear integration: the gradient of an outcome with
respect to every parameter and to $v_0$ (`sensitivities`, forward mode, one tangent per input),
and that of the critical sticking velocity by the implicit-function theorem
(`critical_velocity_sensitivity`); with the one jitted impact (`_solve`) and the settings
(`_config`, `_steps`) that the fits share.
"""

from __future__ import annotations

import functools
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .._params import Params, check_params, check_velocity
from .._runtime.traces import persistent_jit
from ..contact import ContactModel, resolve_model
from ._impact import _common_dtype, check_steps
from ._lane_solve import ImpactConfig
from ._lane_solve import _solve as _solve_impact
from ._outcome import DETACHED

Array = jax.Array


class Sensitivity(NamedTuple):
    """An outcome and its gradient with respect to every parameter (a `Params` of derivatives)
    and to `v0`. `smooth` is False where the outcome jumps (stuck, or undecided): there the
    gradient of a stick/detach classification carries no information and is reported as NaN."""

    value: Array
    gradient: Params
    d_v0: Array
    smooth: Array
    status: Array


#: One impact, jitted on its own: the fits (`_calibrate`, `_curve_fit`) and the sensitivities
#: evaluate it at more than one place (the
#: Newton loop and its final values, the curve fit's Jacobian and the shapes optimistix asks
#: for), and a nested `jit` is traced and lowered once for all of them.
_solve = jax.jit(_solve_impact, static_argnums=0)


def _config(model: str | ContactModel, **options: Any) -> ImpactConfig:
    """The solve's static settings (the step count is a traced argument of the fits, as in
    `jaxdem.impact`: one compiled fit serves every step count)."""
    return ImpactConfig(model=resolve_model(model, **options))


def _steps(steps_per_contact: int, dtype) -> Array:
    check_steps(steps_per_contact)
    return jnp.asarray(steps_per_contact, dtype)


#: The smooth outcomes `sensitivities` differentiates.
QUANTITIES = (
    "restitution",
    "max_overlap",
    "detachment_overlap",
    "contact_time",
    "energy_damping",
    "energy_plastic",
)


@functools.partial(persistent_jit, static_argnums=(0,), outputs=(Params,))
def _sensitivity(config: ImpactConfig, params: Params, v0: Array, steps: Array):
    """Every quantity of `QUANTITIES` and its Jacobian (one forward-mode pass, 13 tangents)."""

    def f(p, v):
        out = _solve(config, p, v, steps)
        values = jnp.stack([out[q] for q in QUANTITIES])
        return values, (values, out["status"])

    grads, (values, status) = jax.jacfwd(f, argnums=(0, 1), has_aux=True)(params, v0)
    smooth = status == DETACHED
    nan = jnp.full_like(values, jnp.nan)
    gp = jax.tree.map(lambda g: jnp.where(smooth, g, nan), grads[0])
    gv = jnp.where(smooth, grads[1], nan)
    return values, gp, gv, smooth, status


def sensitivities(
    params: Params,
    v0: Any,
    model: str = "elastic-plastic",
    quantity: str = "restitution",
    *,
    steps_per_contact: int = 400,
) -> Sensitivity:
    r"""The gradient of an outcome (`"restitution"`, `"max_overlap"`, `"detachment_overlap"`,
    `"contact_time"`, `"energy_damping"`, `"energy_plastic"`) with respect to every parameter
    and to $v_0$, through the jitted Gear integration (forward mode, one tangent per input).

    Scalar `params` and `v0` (vmap this function for batches). Where the impact sticks or is
    undecided the outcome is a classification, not a smooth function of the parameters:
    `smooth` is False and the gradient NaN, which says so rather than returning a number that
    means nothing.
    """
    check_params(params)
    check_velocity(v0)
    if quantity not in QUANTITIES:
        raise ValueError(f"quantity must be one of {QUANTITIES}, got {quantity!r}")
    k = QUANTITIES.index(quantity)
    dtype = _common_dtype(params, v0)
    params = Params(*(jnp.asarray(x, dtype) for x in params))
    values, gp, gv, smooth, status = _sensitivity(
        _config(model), params, jnp.asarray(v0, dtype), _steps(steps_per_contact, dtype)
    )
    return Sensitivity(
        values[k], jax.tree.map(lambda g: g[k], gp), gv[k], smooth, status.astype(jnp.int32)
    )


def critical_velocity_sensitivity(
    params: Params,
    model: str = "elastic-plastic",
    *,
    rtol: float = 1e-5,
    steps_per_contact: int = 400,
) -> Sensitivity:
    r"""$v_{cs}$ (m/s) and its gradient with respect to every parameter, where it is smooth.

    $v_{cs}$ is the root of the exit kinetic energy $\Phi(v_0, p) = (v_0 e)^2$, which falls
    linearly to zero as $v_0 \to v_{cs}^+$ (the particle barely climbs out of the well). From the
    bisection bracket (`critical_sticking_velocity` to `rtol`), one Newton step on $\Phi$ refines
    $v_{cs}$, and the implicit-function theorem gives
    $\partial v_{cs}/\partial p = -(\partial\Phi/\partial p)/(\partial\Phi/\partial v_0)$, both
    derivatives taken through the Gear integration at the bracket's detached end (relative
    error of order `rtol`). Scalar `params`. `smooth` is False (and the gradient NaN) where
    $v_{cs}$ was not found cleanly (non-monotone classification, out of range, undecided).
    """
    from ._vcs import critical_sticking_velocity

    cv = critical_sticking_velocity(params, model, rtol=rtol)
    upper = float(np.asarray(cv.upper))
    ok = bool(np.asarray(cv.ok)) and np.isfinite(upper)
    v1 = upper if ok else 1.0
    sens = sensitivities(params, v1, model, "restitution", steps_per_contact=steps_per_contact)
    e, v = sens.value, jnp.asarray(v1, sens.value.dtype)
    phi = (v * e) ** 2
    phi_v = 2 * v * e**2 + 2 * v**2 * e * sens.d_v0
    smooth = jnp.asarray(ok) & sens.smooth & (phi_v > 0)
    lower = jnp.asarray(cv.lower, v.dtype)
    v_cs = jnp.clip(v - phi / jnp.where(smooth, phi_v, 1.0), lower, v)
    grad = jax.tree.map(
        lambda g: jnp.where(smooth, -2 * v**2 * e * g / phi_v, jnp.nan), sens.gradient
    )
    nan = jnp.full_like(v, jnp.nan)
    return Sensitivity(jnp.where(smooth, v_cs, nan), grad, nan, smooth, sens.status)
