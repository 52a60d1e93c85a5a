r"""A restitution curve $e(v_0)$ fitted: several parameters, with uncertainties.

A curve is a least-squares problem: `fit_restitution_curve` solves it by Levenberg–Marquardt
(`optimistix.LevenbergMarquardt`). The residuals $r_i(u) = w_i(e(v_{0,i}; p(u)) - e_i)$ are
differentiated in forward mode (one tangent per fitted parameter, `jaxdem.impact`'s
sensitivities), so an iteration costs one batched solve with $k$ tangents for $k$ fitted
parameters, and the Jacobian $J$ that the Gauss–Newton uncertainty estimate needs is the one
the last iteration used: $\mathrm{cov}(p) \approx s^2 (J^\top J)^{-1}$, $s^2 = \sum r_i^2/(n-k)$.

Positive parameters are fitted in log form ($p = p_0 e^{u}$, $u$ starts at 0; $\alpha_d$ by a
logistic map onto $(0, \alpha_{max})$), which keeps them positive and the problem well scaled.
`law_parameters` names the parameters a law reads, so a fit of one it ignores is refused.
"""

from __future__ import annotations

import functools
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from .._params import Params, check_params, check_velocity
from .._runtime.threads import lane_bucket, pad
from .._runtime.traces import persistent_jit
from ..contact import resolve_model
from ..io import limestone
from ._calibrate import CALIBRATION_STEPS, _alpha_from, _alpha_to
from ._impact import _common_dtype
from ._outcome import DETACHED
from ._sensitivity import _config, _solve, _steps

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
    """The fittable parameters that the law `model` (a `ContactModel`) reads: those of
    `model.reads()`; for a law that does not say, those whose change changes its
    coefficients, $\\partial c/\\partial p \\ne 0$ at `params` (one forward-mode derivative of
    `model.coefficients` each, no impact solved; this over-reports a parameter that enters a
    coefficient the law then ignores). A parameter
    outside it (e.g. `surface_energy` for Tomas' laws, `adhesion_force` for JKR) cannot move
    the law's restitution."""
    reads = model.reads()
    if reads is not None:
        return tuple(n for n in FITTABLE if n in reads)
    base = Params(*(jnp.asarray(x, dtype=float) for x in params))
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
