r"""Calibration: differentiate the impact and fit α_d (and more) to restitution data.

The inverse problem of DEM practice: a measured restitution coefficient $e$ (or a curve
$e(v_0)$) is given, the damping factor $\alpha_d$ (and possibly $F_{h0}$, $p_f$, ...) is not.
Derivatives are taken *through* the jitted Gear integration. One coefficient is one equation in
one unknown: `calibrate_damping` solves $e(\alpha_d) = e^*$ by a bracketed Newton iteration
(after checking that the target is reachable at all). A curve is a least-squares problem:
`fit_restitution_curve` solves it by Levenberg–Marquardt (`optimistix.LevenbergMarquardt`).

The residuals $r_i(u) = w_i(e(v_{0,i}; p(u)) - e_i)$ are differentiated in forward mode (one
tangent per fitted parameter, `jaxdem.impact`'s sensitivities), so an iteration costs one
batched solve with $k$ tangents for $k$ fitted parameters, and the Jacobian $J$ that the
Gauss–Newton uncertainty estimate needs is the one the last iteration used:
$\mathrm{cov}(p) \approx s^2 (J^\top J)^{-1}$, $s^2 = \sum r_i^2/(n-k)$.

Positive parameters are fitted in log form ($p = p_0 e^{u}$, $u$ starts at 0 for $\alpha_d$ at
$\alpha_{d,0}$), which keeps them positive and the problem well scaled.
"""

from __future__ import annotations

import functools
import math
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from .._params import Params, check_params, check_velocity
from .._runtime.threads import lane_bucket, pad
from .._runtime.traces import persistent_jit
from ..contact import ContactModel, resolve_model
from ..io import limestone
from ._impact import DETACHED, ImpactConfig, _common_dtype, check_steps
from ._impact import _solve as _solve_impact

Array = jax.Array

#: Parameters that `fit_restitution_curve` can fit, all positive in magnitude (F_h0 by |F_h0|).
FITTABLE = (
    "alpha_d",
    "adhesion_force",
    "yield_strength",
    "youngs_modulus",
    "separation",
    "kappa_p",
    "r_eff",
    "surface_energy",
)


class Sensitivity(NamedTuple):
    """An outcome and its gradient with respect to every parameter (a `Params` of derivatives)
    and to `v0`. `smooth` is False where the outcome jumps (stuck, or undecided): there the
    gradient of a stick/detach classification carries no information and is reported as NaN."""

    value: Array
    gradient: Params
    d_v0: Array
    smooth: Array
    status: Array


#: One impact, jitted on its own: the fits below evaluate it at more than one place (the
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


# ----------------------------------------------------------------------------------------------
# A restitution curve e(v0): several parameters, with uncertainties.


class CurveFit(NamedTuple):
    """Result of `fit_restitution_curve` (SI units).

    - `params`: the fitted `Params`; `names`: the fitted fields; `values`: their values;
    - `std`: 1-sigma uncertainties from the Gauss–Newton covariance $s^2(J^\\top J)^{-1}$,
      $s^2 = \\sum r^2/(n-k)$ (or `sigma^2` if the data's error is given);
    - `covariance` of the fitted values; `jacobian` $\\partial e_i/\\partial p_j$;
    - `loss`, `history` (the loss of every iterate, the start first), `iterations`,
      `restitution` (the fitted curve), `status` of each impact at the fit;
    - `correlation` of the fitted values; `converged`: Levenberg–Marquardt stopped on its
      criterion (a step that moves neither $u$ nor the residuals by more than `CURVE_ATOL` +
      `CURVE_RTOL` of them) before `max_iter`, with every fitted impact detached and a
      finite, positive-definite covariance.
    """

    params: Params
    names: tuple[str, ...]
    values: np.ndarray
    std: np.ndarray
    covariance: np.ndarray
    jacobian: np.ndarray
    loss: float
    history: np.ndarray
    iterations: int
    restitution: np.ndarray
    status: np.ndarray
    correlation: np.ndarray
    converged: bool


#: Levenberg–Marquardt stops once a step changes neither $u$ nor the residuals by more than
#: `atol + rtol * |x|` (`optimistix`'s Cauchy criterion, max norm).
CURVE_RTOL, CURVE_ATOL = 1e-8, 1e-12


def _with_jacobian(fun, data):
    """`fun(u, data) -> (r, aux)` as `f(u) -> (r, (aux, J))`, `J = dr/du` by forward mode
    (`jacfwd`, one tangent per fitted parameter), whose own derivative is `J` (a `custom_jvp`).
    So the least-squares solver's linearisation (`jax.linearize`) costs one forward pass through
    the Gear integration per iteration, and its Jacobian-vector products a matrix product: the
    solve appears once in the compiled fit, not once per place that evaluates it. (`evaluate`
    is jitted with `data` as an argument, so that its trace is shared by every call site.)"""

    def with_residual(u, data):
        r, aux = fun(u, data)
        return r, (r, aux)

    @jax.jit
    def evaluate(u, data):
        jac, (r, aux) = jax.jacfwd(with_residual, has_aux=True)(u, data)
        return r, (aux, jac)

    @jax.custom_jvp
    def f(u):
        return evaluate(u, data)

    @f.defjvp
    def f_jvp(primals, tangents):
        (u,), (du,) = primals, tangents
        r, (aux, jac) = evaluate(u, data)
        zero = jax.tree.map(_zero_tangent, (aux, jac))
        return (r, (aux, jac)), (jac @ du, zero)

    return f


def _zero_tangent(x: Array) -> Array:
    if jnp.issubdtype(x.dtype, jnp.inexact):
        return jnp.zeros_like(x)
    return np.zeros(x.shape, dtype=jax.dtypes.float0)


@functools.partial(persistent_jit, static_argnums=(0, 1, 7))
def _fit_curve(config, names, params, v0, e_data, weights, steps, max_iter):
    r"""Minimise $\tfrac12|r(u)|^2$, $r_i = w_i(e(v_{0,i}; p(u)) - e_i)$, by Levenberg–Marquardt
    (`optimistix.LevenbergMarquardt`, stepped here so that the loss of every iterate is kept):
    one Jacobian $J = \partial r/\partial u$ per iteration (`_with_jacobian`), which also gives
    the final curve, status and Jacobian (no further solve)."""
    import equinox as eqx  # imported when a fit runs: `import jaxdem` stays quick
    import optimistix as optx

    is_alpha = np.asarray([n == "alpha_d" for n in names])

    def values_of(u, p):
        # Log form around the starting values p (alpha_d: a logistic map onto (0, ALPHA_MAX)).
        scale = jnp.stack([jnp.abs(getattr(p, n)) for n in names])
        sign = jnp.stack([jnp.sign(getattr(p, n)) for n in names])
        return jnp.where(is_alpha, _alpha_from(u), sign * scale * jnp.exp(u))

    def residual(u, data):
        p, v, e, w = data
        values = values_of(u, p)
        p = p._replace(**{n: values[i] for i, n in enumerate(names)})
        out = jax.vmap(lambda vi: _solve(config, p, vi, steps))(v)
        return (out["restitution"] - e) * w, (out["restitution"], out["status"])

    fn = _with_jacobian(residual, (params, v0, e_data, weights))
    solver = optx.LevenbergMarquardt(rtol=CURVE_RTOL, atol=CURVE_ATOL)
    u0 = jnp.where(is_alpha, _alpha_to(params.alpha_d), 0.0).astype(v0.dtype)

    def loss_of(aux):
        (curve, _), _ = aux
        return 0.5 * jnp.sum(((curve - e_data) * weights) ** 2)

    f = lambda y, _: fn(y)  # noqa: E731 (optimistix's signature: fn(y, args))
    f_struct, aux_struct = jax.eval_shape(fn, u0)
    state = solver.init(f, u0, None, {}, f_struct, aux_struct, frozenset())
    # The state's arrays are the loop's carry; the rest (the linearisation's jaxpr) is static,
    # as in optimistix's own loop.
    dynamic, static = eqx.partition(state, eqx.is_array)

    def step(c):
        u, dynamic, i, hist = c
        # (`aux`: `fn`'s aux at the iterate `u` this step starts from)
        u, state, aux = solver.step(f, u, None, {}, eqx.combine(dynamic, static), frozenset())
        return u, eqx.filter(state, eqx.is_array), i + 1, hist.at[i].set(loss_of(aux))

    def running(c):
        u, dynamic, i, _ = c
        done, _ = solver.terminate(f, u, None, {}, eqx.combine(dynamic, static), frozenset())
        return (i < max_iter) & ~done

    hist = jnp.full((max_iter + 1,), jnp.inf, u0.dtype)
    u, dynamic, n, hist = lax.while_loop(running, step, (u0, dynamic, jnp.asarray(0), hist))
    state = eqx.combine(dynamic, static)
    # The solver's state holds `fn`'s aux at its accepted iterate `u`: the fit's own curve,
    # status and Jacobian, at no further solve.
    aux = state.aux
    (curve, status), jac_u = aux
    final = loss_of(aux)
    hist = jnp.where(jnp.arange(max_iter + 1) < n, hist, final)  # the loss of iterates 0..n
    # The Jacobian in the parameters themselves, by the chain rule through the log form (each
    # value depends on its own u only; d value/du != 0).
    values, dvalues = jax.jvp(lambda u_: values_of(u_, params), (u,), (jnp.ones_like(u),))
    return values, jac_u / dvalues, curve, status, final, hist, n


def law_parameters(model, params) -> tuple[str, ...]:
    """The fittable parameters that the law `model` (a `ContactModel`) reads: those whose
    change changes its coefficients, $\\partial c/\\partial p \\ne 0$ at `params` (one
    forward-mode derivative of `model.coefficients` each, no impact solved). A parameter
    outside it (e.g. `surface_energy` for Tomas' laws, `adhesion_force` for JKR) cannot move
    the law's restitution."""
    base = Params(*(jnp.asarray(x, jnp.float64) for x in params))
    used = []
    for name in FITTABLE:

        def coefficients(x, name=name):
            return jax.tree.leaves(model.coefficients(base._replace(**{name: x})))

        value = getattr(base, name)
        _, tangents = jax.jvp(coefficients, (value,), (jnp.ones_like(value),))
        if any(
            np.any(np.asarray(t) != 0) for t in tangents if jnp.issubdtype(t.dtype, jnp.inexact)
        ):
            used.append(name)
    return tuple(used)


def fit_restitution_curve(
    v0: Any,
    restitution: Any,
    params: Params | None = None,
    model: str = "elastic-plastic",
    *,
    fit: tuple[str, ...] = ("alpha_d", "adhesion_force", "yield_strength"),
    sigma: Any = None,
    relative: bool = False,
    steps_per_contact: int = CALIBRATION_STEPS,
    max_iter: int = 60,
) -> CurveFit:
    r"""Fit parameters (default $\alpha_d$, $F_{h0}$, $p_f$) to a measured curve $e(v_0)$.

    `v0` (m/s) and `restitution` are 1-D arrays of the same length $n > k$; every point must be
    a detaching impact. `params` (default `limestone()`) supplies the starting values and the
    fixed parameters. Minimises $\tfrac12\sum_i w_i^2(e(v_{0,i}) - e_i)^2$ by Levenberg–Marquardt
    (`optimistix`; at most `max_iter` iterations, one forward-mode Jacobian each) and returns the values with Gauss–Newton 1-sigma uncertainties (see `CurveFit`).

    Weights: `sigma` (a number or one per point) is the standard error of the data, $w = 1/\sigma$;
    `relative=True` takes errors proportional to $e$ ($w = 1/e_i$, e.g. "1 % noise"); with
    neither, equal weights and an error estimated from the residuals, $s^2 = \sum r^2/(n-k)$.
    """
    params = limestone() if params is None else params
    check_params(params)
    if not isinstance(max_iter, int) or max_iter < 1:
        raise ValueError(f"max_iter must be an integer >= 1, got {max_iter!r}")
    bad = [n for n in fit if n not in FITTABLE]
    if bad or not fit:
        raise ValueError(f"fit must name parameters from {FITTABLE}, got {fit!r}")
    twice = sorted({n for n in fit if list(fit).count(n) > 1})
    if twice:
        raise ValueError(f"fit names {twice} more than once")
    used = law_parameters(resolve_model(model), params)
    unused = [n for n in fit if n not in used]
    if unused:
        raise ValueError(
            f"fit: the {resolve_model(model).name} law does not use {unused} (its restitution "
            f"cannot determine them); it reads {', '.join(used)}"
        )
    v = np.asarray(v0, dtype=float)
    e = np.asarray(restitution, dtype=float)
    if v.ndim != 1 or v.shape != e.shape or v.size <= len(fit):
        raise ValueError(
            f"v0 and restitution must be 1-D of the same length > {len(fit)} (the number of "
            f"fitted parameters), got shapes {v.shape} and {e.shape}"
        )
    check_velocity(v)
    if not np.all(np.isfinite(e)) or np.any((e <= 0) | (e >= 1)):
        raise ValueError("restitution data must be in (0, 1) (detaching impacts)")
    dtype = _common_dtype(params, v)
    p = Params(*(jnp.asarray(x, dtype) for x in params))
    if any(float(getattr(p, n)) == 0 for n in fit):
        raise ValueError(
            f"the starting values of {fit} must be non-zero (they are fitted in log form)"
        )
    if sigma is not None:
        sig = np.broadcast_to(np.asarray(sigma, dtype=float), e.shape)
        if not np.all(np.isfinite(sig) & (sig > 0)):
            raise ValueError(f"sigma must be > 0, got {sigma!r}")
        w = 1.0 / sig
    else:
        w = 1.0 / e if relative else np.ones_like(e)
    # The data padded to its lane bucket with points of weight 0 (they add nothing to the loss),
    # so that curves of similar lengths share one compiled fit.
    n, lanes = v.size, lane_bucket(v.size)
    values, jac, curve, status, loss, hist, iters = _fit_curve(
        _config(model),
        tuple(fit),
        p,
        jnp.asarray(pad(v, lanes), dtype),
        jnp.asarray(pad(e, lanes), dtype),
        jnp.asarray(np.concatenate([w, np.zeros(lanes - n)]), dtype),
        _steps(steps_per_contact, dtype),
        int(max_iter),
    )
    # (the Jacobian of the weighted residuals)
    jac, curve, status = np.asarray(jac)[:n], np.asarray(curve)[:n], np.asarray(status)[:n]
    resid = (np.asarray(curve) - e) * w
    dof = v.size - len(fit)
    s2 = 1.0 if sigma is not None else float(np.sum(resid**2) / dof)
    # Gauss-Newton covariance, formed in relative units (the columns of J differ by 1e17).
    scale = np.abs(np.asarray(values))
    jr = jac * scale
    cov = s2 * np.linalg.inv(jr.T @ jr) * np.outer(scale, scale)
    fitted = p._replace(**{n: values[i] for i, n in enumerate(fit)})
    std = np.sqrt(np.abs(np.diag(cov)))
    correlation = cov / np.outer(std, std)
    status_ = np.asarray(status).astype(int)
    converged = bool(
        int(iters) < max_iter
        and np.all(status_ == int(DETACHED))
        and np.all(np.isfinite(cov))
        and np.all(np.diag(cov) > 0)
    )
    return CurveFit(
        params=fitted,
        names=tuple(fit),
        values=np.asarray(values),
        std=std,
        covariance=cov,
        jacobian=jac,
        loss=float(loss),
        history=np.asarray(hist)[: int(iters) + 1],
        iterations=int(iters),
        restitution=np.asarray(curve),
        status=status_,
        correlation=correlation,
        converged=converged,
    )


# ----------------------------------------------------------------------------------------------
# The critical sticking velocity's gradient.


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
