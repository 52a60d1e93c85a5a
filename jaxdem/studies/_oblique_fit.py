r"""The friction coefficient $\mu$ (and the tangential stiffness ratio $s$) fitted to a measured
tangential restitution curve $e_t(\theta)$.

`fit_friction` solves the least-squares problem
$\min_{\mu[, s]} \tfrac12\sum_i w_i^2(e_t(\theta_i; \mu, s) - e_{t,i})^2$ by Levenberg–Marquardt
(`optimistix.LevenbergMarquardt`), with
$e_t = V'_t/V_t$ of the centre from the oblique solve (`oblique_impact`, docs/model.md §9) at
the measured incidence angles $\theta_i$ and one speed $|V|$, as `fit_restitution_curve` does
for the normal curve $e(v_0)$ (`_curve_fit`, whose conventions it follows). The Jacobian is
`jax.jacfwd`'s, one tangent per fitted parameter (`_with_jacobian`; forward mode, the cheaper
for one or two parameters against many points), and the Gauss–Newton uncertainty is
$\mathrm{cov} \approx \hat s^2 (J^\top J)^{-1}$, $\hat s^2 = \sum r_i^2/(n-k)$.

$\mu > 0$ is fitted in log form, $\mu = \mu_0 e^{u}$ ($u$ starts at 0), which keeps it positive;
so is the stiffness ratio $s$ of $k_t = s\cdot8G^*a$ where `fit` names it beside `friction`
(`stiffness_ratio`, which starts at the value given, default 1). $s$ changes $e_t$ only where the
contact sticks or micro-slips (small angles): data in gross sliding alone cannot determine it.
The default start $\mu_0$ is the rigid-body gross-sliding estimate from the data (`friction_start`),
which lies below $\mu$ where impacts roll: from there Levenberg–Marquardt descends onto $\mu$,
whereas from a start far above it (on the plateau where every impact sticks until the end and
$e_t$ barely moves with $\mu$) it can run off to large $\mu$ (then `converged` is False).
Data that cannot determine $\mu$ are refused: $\theta = 0$ ($V_t = 0$: $e_t$ undefined), and data
whose $e_t$ does not move with $\mu$ at the start (every impact sticking throughout: $e_t$ is
then independent of $\mu$).

"""

from __future__ import annotations

import functools
import math
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from .._params import check_value, damping_from_restitution, restitution_from_damping
from .._runtime.threads import lane_bucket, pad
from .._runtime.traces import persistent_jit
from ..contact import tangential_law
from ._curve_fit import CURVE_ATOL, CURVE_RTOL, _with_jacobian
from ._impact import DEFAULT_STEPS_PER_CONTACT
from ._oblique import (
    _break_point,
    _check_material,
    _normal_law,
    check_oblique_solver,
    oblique_impact,
)

Array = jax.Array

#: The parameters `fit_friction` can fit (friction always; the stiffness ratio beside it).
OBLIQUE_FITTABLE = ("friction", "stiffness_ratio")
#: The largest $|\partial e_t/\partial\ln x|$ (weighted) at the start below which the data
#: cannot determine a fitted parameter $x$.
UNDETERMINED = 1e-12
#: The smallest default start (`friction_start`).
MIN_START = 1e-4


class FrictionFit(NamedTuple):
    r"""Result of `fit_friction` (SI units; angles in degrees).

    - `friction`: the fitted $\mu$; `start`: the $\mu_0$ it started from; `friction_std`: its
      1-sigma uncertainty from the Gauss–Newton covariance $\hat s^2(J^\top J)^{-1}$,
      $\hat s^2 = \sum r^2/(n-k)$ (or 1 if the data's error `sigma` is given);
    - `stiffness_ratio` $s$ ($k_t = s\cdot8G^*a$): fitted where `names` has it, else the value
      held; `stiffness_ratio_std` (0 where held);
    - `names`, `values`, `std`, `covariance`: the same for every fitted parameter, in the order
      `("friction", "stiffness_ratio")`;
    - `jacobian` $\partial e_{t,i}/\partial x_k$ at the fit ($n \times k$);
    - `residual_norm` $|r| = (\sum_i w_i^2(e_t(\theta_i) - e_{t,i})^2)^{1/2}$; `loss`
      $\tfrac12|r|^2$; `history` (the loss of every iterate, the start first); `iterations`;
    - `tangential_restitution`: the fitted curve $e_t(\theta_i)$; `sliding`: whether each
      impact left the contact sliding (gross sliding); `solved`: each oblique solve converged;
    - `converged`: Levenberg–Marquardt stopped on its criterion (`CURVE_RTOL`, `CURVE_ATOL`)
      before `max_iter`, every solve converged and the covariance is finite and positive.
    """

    friction: float
    friction_std: float
    start: float
    stiffness_ratio: float
    stiffness_ratio_std: float
    names: tuple[str, ...]
    values: np.ndarray
    std: np.ndarray
    covariance: np.ndarray
    jacobian: np.ndarray
    residual_norm: float
    loss: float
    history: np.ndarray
    iterations: int
    tangential_restitution: np.ndarray
    sliding: np.ndarray
    solved: np.ndarray
    converged: bool


@functools.partial(persistent_jit, static_argnums=(0, 1, 2, 3, 4))
def _fit_mu(
    law, max_iter, fit, model, integrator, x0, angle, e_data, weights, speed, material, steps
):
    r"""Minimise $\tfrac12|r(u)|^2$, $r_i = w_i(e_t(\theta_i; x_0e^{u}) - e_{t,i})$ over the
    parameters `fit` (friction first, then the stiffness ratio) with the normal law
    `model` (its name and JKR's detachment), each curve by `integrator` (`oblique_impact`'s `solver`; Gear's at `steps` steps per
    contact time, a traced scalar), by Levenberg–Marquardt,
    stepped as `_curve_fit._fit_curve` does (the loss of every iterate kept; the curve and the
    Jacobian at the fit from the solver's state, no further solve). Also returns the Jacobian
    at the start (the refusal of data that cannot determine a parameter)."""
    import equinox as eqx  # imported when a fit runs: `import jaxdem` stays quick
    import optimistix as optx

    def residual(u, data):
        x0, a, e, w, v, mat = data
        x = x0 * jnp.exp(u)
        if "stiffness_ratio" in fit:
            mat = {**mat, "stiffness_ratio": x[1]}
        out = oblique_impact(v, a, x[0], tangential=law, model=model[0], detachment=model[1],
                             solver=integrator, steps_per_contact=steps, **mat)  # fmt: skip
        e_t = out.tangential_restitution
        return (e_t - e) * w, (e_t, out.sliding, out.converged)

    fn = _with_jacobian(residual, (x0, angle, e_data, weights, speed, material))
    solver = optx.LevenbergMarquardt(rtol=CURVE_RTOL, atol=CURVE_ATOL)
    u0 = jnp.zeros((len(fit),), angle.dtype)

    def loss_of(aux):
        (curve, _, _), _ = aux
        return 0.5 * jnp.sum(((curve - e_data) * weights) ** 2)

    f = lambda y, _: fn(y)  # noqa: E731 (optimistix's signature: fn(y, args))
    f_struct, aux_struct = jax.eval_shape(fn, u0)
    state = solver.init(f, u0, None, {}, f_struct, aux_struct, frozenset())
    dynamic, static = eqx.partition(state, eqx.is_array)

    def step(c):
        u, dynamic, i, hist, j0 = c
        u, state, aux = solver.step(f, u, None, {}, eqx.combine(dynamic, static), frozenset())
        j0 = jnp.where(i == 0, aux[1], j0)  # (aux: at the iterate this step starts from)
        return u, eqx.filter(state, eqx.is_array), i + 1, hist.at[i].set(loss_of(aux)), j0

    def running(c):
        u, dynamic, i, _, _ = c
        done, _ = solver.terminate(f, u, None, {}, eqx.combine(dynamic, static), frozenset())
        return (i < max_iter) & ~done

    hist = jnp.full((max_iter + 1,), jnp.inf, u0.dtype)
    j0 = jnp.zeros((angle.shape[0], len(fit)), u0.dtype)
    carry = (u0, dynamic, jnp.asarray(0), hist, j0)
    u, dynamic, n, hist, j0 = lax.while_loop(running, step, carry)
    aux = eqx.combine(dynamic, static).aux
    (curve, sliding, solved), jac_u = aux
    final = loss_of(aux)
    hist = jnp.where(jnp.arange(max_iter + 1) < n, hist, final)
    x = x0 * jnp.exp(u)
    return x, jac_u / x, j0, curve, sliding, solved, final, hist, n  # (dx/du = x)


def friction_start(angle_deg: Any, e_t: Any, restitution: float, weights: Any = 1.0) -> float:
    r"""The rigid-body gross-sliding estimate of $\mu$ from a curve $e_t(\theta)$: the least
    squares of $e_t = 1 - \mu c_i$, $c_i = (1+e)/\tan\theta_i$ (Thornton, Cummins & Cleary 2013;
    docs/model.md §9.6), $\hat\mu = \sum_iw_i^2c_i(1 - e_{t,i})/\sum_iw_i^2c_i^2$, at least
    `MIN_START`. Exact where every impact slides; where one rolls, $1 - e_{t,i} < \mu c_i$ (it
    loses less tangential velocity than sliding would), so $\hat\mu$ lies below $\mu$."""
    a = np.radians(np.asarray(angle_deg, dtype=float))
    c = (1.0 + restitution) / np.tan(a)
    w2 = np.broadcast_to(np.asarray(weights, dtype=float), c.shape) ** 2
    mu = np.sum(w2 * c * (1.0 - np.asarray(e_t, dtype=float))) / np.sum(w2 * c**2)
    return float(max(mu, MIN_START)) if np.isfinite(mu) else MIN_START


def _check_fit(fit: Any) -> tuple[str, ...]:
    """`fit` in the order of `OBLIQUE_FITTABLE`: ("friction",) or ("friction",
    "stiffness_ratio")."""
    fit = (fit,) if isinstance(fit, str) else tuple(fit)
    if (
        "friction" not in fit
        or any(n not in OBLIQUE_FITTABLE for n in fit)
        or len(set(fit)) != len(fit)
    ):
        raise ValueError(
            f"fit must be ('friction',) or ('friction', 'stiffness_ratio'), got {fit!r} (the "
            "stiffness ratio is fitted beside friction; hold it with stiffness_ratio=S)"
        )
    return tuple(n for n in OBLIQUE_FITTABLE if n in fit)


def _alpha(restitution: Any, alpha_d: Any) -> float:
    """$\\alpha_d$ from `restitution` (the exact inverse for Hertz–Tsuji) or as given (0: none)."""
    if restitution is not None and alpha_d is not None:
        raise ValueError("give restitution or alpha_d, not both")
    if restitution is not None:
        check_value("restitution", restitution, lambda x: (x > 0) & (x <= 1), "in (0, 1]")
        alpha_d = float(damping_from_restitution(restitution))
    alpha_d = 0.0 if alpha_d is None else alpha_d
    check_value("alpha_d", alpha_d, lambda x: (x >= 0) & (x < math.sqrt(5.0)), "in [0, sqrt(5))")
    return alpha_d


def _data(angle_deg: Any, e_t: Any, n_fit: int) -> tuple[np.ndarray, np.ndarray]:
    a = np.asarray(angle_deg, dtype=float)
    e = np.asarray(e_t, dtype=float)
    if a.ndim != 1 or a.shape != e.shape or a.size <= n_fit:
        raise ValueError(
            f"angle_deg and e_t must be 1-D of the same length > {n_fit} (the number of fitted "
            f"parameters), got shapes {a.shape} and {e.shape}"
        )
    check_value("angle_deg", a, lambda x: (x >= 0) & (x < 90), "in [0, 90) degrees")
    if np.any(a == 0):
        raise ValueError(
            "angle_deg: 0 (a normal impact, V_t = 0) leaves e_t undefined and cannot "
            "determine friction; drop it"
        )
    check_value("e_t", e, lambda x: np.isfinite(x), "finite")
    return a, e


def _material(dtype, surface_energy, **values) -> dict:
    """The oblique solve's material keywords as arrays (`surface_energy` only where given)."""
    if surface_energy is not None:
        values["surface_energy"] = surface_energy
    return {k: jnp.asarray(v, dtype) for k, v in values.items()}


def fit_friction(
    angle_deg: Any,
    e_t: Any,
    *,
    speed: Any,
    radius: Any,
    density: Any,
    youngs_modulus: Any,
    poisson_ratio: Any,
    target_youngs_modulus: Any = math.inf,
    target_poisson_ratio: Any = None,
    restitution: Any = None,
    alpha_d: Any = None,
    omega0: Any = 0.0,
    inertia_factor: Any = 0.4,
    tangential: Any = None,
    model: str = "elastic",
    surface_energy: Any = None,
    detachment: str = "displacement",
    stiffness_ratio: Any = 1.0,
    separation: Any = None,
    cutoff: Any = 10.0,
    fit: tuple[str, ...] = ("friction",),
    start: float | None = None,
    sigma: Any = None,
    max_iter: int = 60,
    solver: str = "diffrax",
    steps_per_contact: int = DEFAULT_STEPS_PER_CONTACT,
) -> FrictionFit:
    r"""Fit the friction coefficient $\mu$ to a measured curve $e_t(\theta)$ of a sphere on a
    flat target (`oblique_impact`, docs/model.md §9): $e_t = V'_t/V_t$ of the centre at the
    incidence angles `angle_deg` (degrees from the normal, in $(0, 90)$), all at the speed
    `speed` $|V|$ (m/s) with spin `omega0` (rad/s). The material and the normal damping
    (`restitution` or `alpha_d`), `tangential` law, `inertia_factor` and the normal law
    (`model`, `surface_energy`: `"dmt"`, `"jkr"` with Thornton's adhesive cap; JKR's
    `detachment`; DMT's van der Waals tail, `separation` and `cutoff`) are
    `oblique_impact_components`'s; with adhesion every impact of the data must rebound (a
    captured one has no $e_t$), and the default start is the Hertz closed form below. `start`:
    the starting $\mu > 0$ (fitted in log form); None: `friction_start` of the data.
    `stiffness_ratio` $s > 0$ ($k_t = s\cdot8G^*a$): held, or the start where
    `fit = ("friction", "stiffness_ratio")` fits it too (in log form).

    Minimises $\tfrac12\sum_i w_i^2(e_t(\theta_i) - e_{t,i})^2$ by Levenberg–Marquardt
    (`optimistix`; forward-mode Jacobian, at most `max_iter` iterations), each curve solved by
    `solver` (`oblique_impact`'s: `"diffrax"`, or `"gear"` at `steps_per_contact`); `sigma` (a number or
    one per point) is the standard error of the data, $w = 1/\sigma$ (default: equal weights,
    the error estimated from the residuals). In gross sliding (rigid body, $\tan\theta >
    3.5\mu(1+e)$) $e_t = 1 - \mu(1+e)/\tan\theta$ is linear in $\mu$ and the fit is the
    closed-form $\mu = \sum_i w_i^2c_i(1-e_{t,i})/\sum_i w_i^2c_i^2$, $c_i = (1+e)/\tan\theta_i$.

    `ValueError` (naming the parameter) for bad input, a `fit` other than those two,
    $\theta = 0$ and data that cannot determine a fitted parameter (see the module)."""
    fit = _check_fit(fit)
    check_oblique_solver(solver, steps_per_contact)
    if not isinstance(max_iter, int) or max_iter < 1:
        raise ValueError(f"max_iter must be an integer >= 1, got {max_iter!r}")
    a, e = _data(angle_deg, e_t, len(fit))
    check_value("speed", speed, lambda v: v > 0, "> 0 m/s")
    check_value("omega0", omega0, lambda w: np.isfinite(w), "finite (rad/s)")
    nu2 = poisson_ratio if target_poisson_ratio is None else target_poisson_ratio
    _check_material(radius, density, youngs_modulus, poisson_ratio, target_youngs_modulus, nu2,
                    inertia_factor)  # fmt: skip
    _break_point(_normal_law(model, surface_energy, restitution), detachment)
    alpha_d = _alpha(restitution, alpha_d)
    if sigma is not None:
        sig = np.broadcast_to(np.asarray(sigma, dtype=float), e.shape)
        check_value("sigma", sig, lambda s: s > 0, "> 0 (the standard error of e_t)")
        w = 1.0 / sig
    else:
        w = np.ones_like(e)
    if start is None:
        start = friction_start(a, e, float(restitution_from_damping(alpha_d)), w)
    check_value("start", start, lambda m: m > 0, "> 0 (friction, fitted in log form)")
    check_value("stiffness_ratio", stiffness_ratio, lambda s: s > 0, "> 0 (k_t = s 8G*a)")
    x0 = [start] + ([stiffness_ratio] if "stiffness_ratio" in fit else [])
    law = tangential_law(tangential)
    dtype = jnp.result_type(float)
    material = _material(dtype, surface_energy, radius=radius, density=density,
                         youngs_modulus=youngs_modulus, poisson_ratio=poisson_ratio,
                         target_youngs_modulus=target_youngs_modulus, target_poisson_ratio=nu2,
                         alpha_d=alpha_d, omega0=omega0, inertia_factor=inertia_factor)  # fmt: skip
    if "stiffness_ratio" not in fit:
        material["stiffness_ratio"] = jnp.asarray(stiffness_ratio, dtype)
    if separation is not None:  # (checked by the solve, at trace time)
        material["separation"] = jnp.asarray(separation, dtype)
        material["cutoff"] = jnp.asarray(cutoff, dtype)
    # Padded to the lane bucket with copies of the last point of weight 0, so that curves of
    # similar lengths share one compiled fit.
    n, lanes = a.size, lane_bucket(a.size)
    out = _fit_mu(
        law,
        int(max_iter),
        fit,
        (model, detachment),
        solver,
        jnp.asarray(x0, dtype),
        jnp.asarray(pad(a, lanes), dtype),
        jnp.asarray(pad(e, lanes), dtype),
        jnp.asarray(np.concatenate([w, np.zeros(lanes - n)]), dtype),
        jnp.asarray(speed, dtype),
        material,
        jnp.asarray(steps_per_contact, dtype),
    )
    j0 = np.asarray(out[2])  # the Jacobian at the start
    for k, name in enumerate(fit):
        if not np.max(np.abs(np.nan_to_num(j0[:n, k]))) > UNDETERMINED:
            why = {
                "friction": "every impact sticks throughout",
                "stiffness_ratio": "every impact slides grossly",
            }[name]
            raise ValueError(
                f"e_t does not change with {name} at the data's angles from the start "
                f"{float(x0[k]):g} ({why}, or none converged): these data cannot determine "
                f"{name}; start from another value"
            )
    fixed = {"start": float(start), "stiffness_ratio": float(stiffness_ratio)}
    return _result(fit, fixed, out, e, w, sigma is not None, max_iter)


def _result(fit, fixed, out, e, w, sigma_given: bool, max_iter: int) -> FrictionFit:
    """The `FrictionFit` of `_fit_mu`'s output `out` on the `n` data points `e` (weights `w`):
    the Gauss–Newton covariance and the convergence verdict."""
    x, jac, _, curve, sliding, solved, loss, hist, iters = (np.asarray(v) for v in out)
    n = e.size
    jw, curve = jac[:n], curve[:n]  # (the Jacobian of the weighted residuals, w de_t/dmu)
    resid = (curve - e) * w
    dof = n - len(fit)
    s2 = 1.0 if sigma_given else float(np.sum(resid**2) / dof)
    with np.errstate(divide="ignore", invalid="ignore"):
        k = len(fit)
        cov = s2 * np.linalg.pinv(jw.T @ jw) if np.all(np.isfinite(jw)) else np.full((k, k), np.nan)
    std = np.sqrt(np.abs(np.diag(cov)))
    solved = solved[:n].astype(bool)
    converged = bool(
        int(iters) < max_iter
        and np.all(solved)
        and np.all(np.isfinite(cov))
        and np.all(np.diag(cov) > 0)
    )
    fitted_s = "stiffness_ratio" in fit
    return FrictionFit(
        friction=float(x[0]),
        friction_std=float(std[0]),
        start=fixed["start"],
        stiffness_ratio=float(x[1]) if fitted_s else fixed["stiffness_ratio"],
        stiffness_ratio_std=float(std[1]) if fitted_s else 0.0,
        names=fit,
        values=x,
        std=std,
        covariance=cov,
        jacobian=jw / w[:, None],
        residual_norm=float(np.sqrt(np.sum(resid**2))),
        loss=float(loss),
        history=hist[: int(iters) + 1],
        iterations=int(iters),
        tangential_restitution=curve,
        sliding=sliding[:n].astype(bool),
        solved=solved,
        converged=converged,
    )
