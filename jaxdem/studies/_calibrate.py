r"""Calibration of the damping: $\alpha_d$ from one measured restitution coefficient.

The inverse problem of DEM practice: a measured restitution coefficient $e$ is given, the
damping factor $\alpha_d$ is not. One coefficient is one equation in one unknown:
`calibrate_damping` solves $e(\alpha_d) = e^*$ by a bracketed Newton iteration, its derivative
taken *through* the jitted Gear integration (after checking that the target is reachable at
all, `restitution_range`). Also the settings every fit shares (`CALIBRATION_STEPS`,
`ALPHA_MAX` and the logistic map that keeps a fitted $\alpha_d$ inside it). A curve
$e(v_0)$ and several parameters: `_curve_fit`.
"""

from __future__ import annotations

import functools
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from .._params import Params, check_params, check_velocity
from .._runtime.traces import persistent_jit
from ..io import limestone
from ._impact import _common_dtype
from ._lane_solve import ImpactConfig
from ._sensitivity import _config, _solve, _steps

Array = jax.Array


# ----------------------------------------------------------------------------------------------
# Settings of the fits.


#: Gear steps per contact time in the fits: the error on e is ~1e-8 there (docs/model.md §5 check),
#: far below any measurement's, and each iteration costs 4x less than at the default 400.
CALIBRATION_STEPS = 100

#: Fitted damping factors are kept in (0, ALPHA_MAX): e(2) = 0.002 without adhesion, and near
#: sqrt(5) the Hertz-Tsuji impact stops rebounding at all.
ALPHA_MAX = 2.0


def _alpha_from(u: Array) -> Array:
    return ALPHA_MAX * jax.nn.sigmoid(u)


def _alpha_to(alpha: Array) -> Array:
    x = alpha / ALPHA_MAX
    return jnp.log(x) - jnp.log1p(-x)


def _log_restitution(e: Array) -> Array:
    """ln e, nearly linear in alpha_d (ln e = -pi a / sqrt(5 - a^2) without adhesion): the
    residual that makes the 1-D fit well conditioned. A stuck impact (e = 0) maps to ln 1e-6."""
    return jnp.log(jnp.maximum(e, 1e-6))


# ----------------------------------------------------------------------------------------------
# alpha_d from one restitution coefficient.


class DampingFit(NamedTuple):
    """Result of `calibrate_damping`: the fitted `alpha_d`, the `restitution` it gives, the
    Newton `iterations`, the `loss` $\\tfrac12(\\ln e - \\ln e^*)^2$ and its `history`, and
    `converged` ($|e - e^*| \\le$ `tol_restitution`).

    `restitution_max` and `restitution_min` are the reachable range of $e$ over
    $0 \\le \\alpha_d \\le$ `ALPHA_MAX` (at $\\alpha_d = 0$ and at `ALPHA_MAX`), computed before
    optimising; `reachable` says whether the target lies in it. An unreachable target is not
    optimised: `converged` is False, and `alpha_d`, `restitution` are those of the nearer end
    of the range (the closest the model comes), with no iterations.
    """

    alpha_d: Array
    restitution: Array
    iterations: Array
    loss: Array
    history: Array
    converged: Array
    restitution_max: Array
    restitution_min: Array
    reachable: Array


@functools.partial(persistent_jit, static_argnums=(0, 5))
def _fit_damping(
    config: ImpactConfig, params: Params, v0: Array, target: Array, steps: Array, max_iter: int
):
    r"""Solve $r(\alpha_d) = \ln e(\alpha_d) - \ln e^* = 0$ per lane by Newton's method, the
    derivative by forward mode through the Gear integration, safeguarded by bisection in the
    bracket $[0, \alpha_{max}]$ ($r(0) \ge 0 \ge r(\alpha_{max})$ for a reachable target). One
    solve and its tangent per iteration; lanes stop when $|r| \le 10^{-12}$."""

    def residual(alpha, p, v, e_star):
        e = _solve(config, p._replace(alpha_d=alpha), v, steps)["restitution"]
        return _log_restitution(e) - jnp.log(e_star)

    def one(p, v, e_star):
        def step(c):
            alpha, lo, hi, i, r, hist = c
            r, dr = jax.jvp(lambda a: residual(a, p, v, e_star), (alpha,), (jnp.ones_like(alpha),))
            lo, hi = jnp.where(r >= 0, alpha, lo), jnp.where(r >= 0, hi, alpha)
            ok = dr < 0  # e falls as damping grows: a rising or flat r (stuck) bisects
            trial = alpha - r / jnp.where(ok, dr, -1.0)
            inside = ok & (trial > lo) & (trial < hi)
            alpha = jnp.where(inside, trial, 0.5 * (lo + hi))
            return alpha, lo, hi, i + 1, r, hist.at[i].set(0.5 * r**2)

        def running(c):
            return (c[3] < max_iter) & ~(jnp.abs(c[4]) <= 1e-12)

        zero = jnp.zeros_like(p.alpha_d)
        start = jnp.clip(p.alpha_d, 0.0, ALPHA_MAX)
        hist = jnp.full((max_iter,), jnp.inf, zero.dtype)
        c0 = (start, zero, zero + ALPHA_MAX, jnp.asarray(0), zero + jnp.inf, hist)
        alpha, _, _, n, _, hist = lax.while_loop(running, step, c0)
        e = _solve(config, p._replace(alpha_d=alpha), v, steps)["restitution"]
        r = _log_restitution(e) - jnp.log(e_star)
        return alpha, e, n, 0.5 * r**2, hist

    return jax.vmap(one)(params, v0, target)


def restitution_range(
    params: Params,
    v0: Any = 1.0,
    model: str = "elastic-plastic",
    *,
    steps_per_contact: int = CALIBRATION_STEPS,
) -> tuple[Array, Array]:
    r"""The restitution coefficients that damping can give, $(e(\alpha_d = 0),\ e(\alpha_d =$
    `ALPHA_MAX`$))$: the largest and the smallest, since more damping only takes more energy.
    `params` and `v0` broadcast (their `alpha_d` is ignored); one batched impact per end. A
    stuck impact has $e = 0$. Used by `calibrate_damping` to refuse a target out of reach
    before optimising.
    """
    from ._impact import impact

    check_params(params)
    check_velocity(v0)
    shape = np.broadcast_shapes(*(np.shape(x) for x in params), np.shape(v0))
    ends = jnp.asarray([0.0, ALPHA_MAX]).reshape((2,) + (1,) * len(shape))
    out = impact(
        params._replace(alpha_d=ends),
        v0,
        model,
        steps_per_contact=steps_per_contact,
    )
    return out.restitution[0], out.restitution[1]


def calibrate_damping(
    target: Any,
    params: Params | None = None,
    v0: Any = 1.0,
    model: str = "elastic-plastic",
    *,
    alpha_d0: float = 0.3,
    steps_per_contact: int = CALIBRATION_STEPS,
    max_iter: int = 40,
    tol_restitution: float = 1e-6,
) -> DampingFit:
    r"""The damping factor $\alpha_d$ at which an impact at `v0` (m/s) has restitution `target`.

    Solves $\ln e(\alpha_d) = \ln e^*$ from `alpha_d0` by Newton's method with the derivative
    $\partial e/\partial\alpha_d$ taken through the Gear integration (forward mode),
    safeguarded by bisection in the bracket $[0,$ `ALPHA_MAX`$]$ that the reachability check
    guarantees: one equation in one unknown, so a root-finder, not a least-squares optimiser
    (`fit_restitution_curve` fits several parameters by least squares). `target` may be an array:
    every target is fitted in one
    vmapped call (so may `v0`, broadcast against it). `params` defaults to `jaxdem.limestone()`
    (its `alpha_d` is ignored). Without adhesion the answer is the exact
    $\alpha_d = -\sqrt5\ln e/\sqrt{\ln^2e+\pi^2}$ (Antypov & Elliott 2011), independent of `v0`.

    A target the model cannot reach is refused before optimising: `restitution_range` gives
    $e$ at $\alpha_d = 0$ (the largest: plastic and adhesive losses cap it) and at
    `ALPHA_MAX`; a target outside comes back with `reachable = False`, `converged = False` and
    that range (`DampingFit`), in the time of two impacts.
    """
    params = limestone() if params is None else params
    check_params(params)
    check_velocity(v0)
    t = np.asarray(target, dtype=float)
    if not np.all(np.isfinite(t)) or np.any((t <= 0) | (t >= 1)):
        raise ValueError(f"target restitution must be in (0, 1), got {target!r}")
    if not 0 < alpha_d0 < ALPHA_MAX:
        raise ValueError(f"alpha_d0 must be in (0, {ALPHA_MAX}), got {alpha_d0!r}")
    dtype = _common_dtype(params, v0)
    shape = np.broadcast_shapes(t.shape, np.shape(v0))
    flat_t = jnp.asarray(np.broadcast_to(t, shape).reshape(-1), dtype)
    flat_v = jnp.asarray(np.broadcast_to(np.asarray(v0, float), shape).reshape(-1), dtype)
    n = flat_t.shape[0]
    p = Params(*(jnp.broadcast_to(jnp.asarray(x, dtype), (n,)) for x in params))
    p = p._replace(alpha_d=jnp.full((n,), alpha_d0, dtype))
    e_max, e_min = restitution_range(p, flat_v, model, steps_per_contact=steps_per_contact)
    # An impact left undecided at ALPHA_MAX (a law that never separates when so damped) gives no
    # lower end: then only e(0) bounds the range (a target below reach ends not converged).
    e_min = jnp.where(jnp.isnan(e_min), 0.0, e_min)
    reachable = (flat_t <= e_max + tol_restitution) & (flat_t >= e_min - tol_restitution)
    nearest_alpha = jnp.where(flat_t > e_max, 0.0, ALPHA_MAX).astype(dtype)
    nearest_e = jnp.where(flat_t > e_max, e_max, e_min)
    if bool(jnp.any(reachable)):
        # Unreachable lanes get a reachable stand-in target (the middle of their range), so
        # that they do not hold the vmapped optimisation for `max_iter` iterations.
        stand_in = jnp.where(reachable, flat_t, jnp.clip(0.5 * (e_max + e_min), 1e-3, 1 - 1e-3))
        alpha, e, iters, loss, hist = _fit_damping(
            _config(model),
            p,
            flat_v,
            stand_in,
            _steps(steps_per_contact, dtype),
            int(max_iter),
        )
    else:
        alpha, e = nearest_alpha, nearest_e
        iters = jnp.zeros((n,), jnp.int32)
        loss = jnp.full((n,), jnp.inf, dtype)
        hist = jnp.full((n, int(max_iter)), jnp.inf, dtype)
    alpha = jnp.where(reachable, alpha, nearest_alpha)
    e = jnp.where(reachable, e, nearest_e)
    iters = jnp.where(reachable, iters, 0)
    loss = jnp.where(reachable, loss, jnp.inf)
    hist = jnp.where(reachable[:, None], hist, jnp.inf)
    converged = reachable & (jnp.abs(e - flat_t) <= tol_restitution)

    def r(x):
        return x.reshape(shape + x.shape[1:])

    return DampingFit(
        r(alpha),
        r(e),
        r(iters),
        r(loss),
        r(hist),
        r(converged),
        r(e_max),
        r(e_min),
        r(reachable),
    )
