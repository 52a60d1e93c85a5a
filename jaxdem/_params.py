r"""The parameters of one binary contact, as a pytree of arrays, and the derived constants.

Every physical field of `Params` is an array, so any of them can be `vmap`ped over or
differentiated. All values are SI. Validation (`check_params`) runs on concrete values only:
traced values pass through, so `jax.grad(lambda a: f(limestone(alpha_d=a)))` works.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

Array = jax.Array
ArrayLike = Any


class Params(NamedTuple):
    r"""Material, geometry and contact-law parameters of one binary contact (SI units).

    Fields (the paper's symbols):

    - `youngs_modulus` $E$ (Pa), `poisson_ratio` $\nu$ (-), `density` $\rho$ (kg/m³): one
      material for both bodies (eq. 5 with $E_i = E_j$, $\nu_i = \nu_j$).
    - `r_eff` $R^{eff}$ (m): effective radius, eq. 5, $R_iR_j/(R_i+R_j)$.
    - `mass_factor` $\mu$ (-): $m^{eff} = \mu\,\tfrac43\pi\rho (R^{eff})^3$. It depends only on the
      radius ratio: 4 for two identical spheres (the paper's case), 1 for a sphere on a wall,
      $(R_i+R_j)^3/(R_i^3+R_j^3)$ in general (`sphere_pair`, `sphere_on_wall`).
    - `adhesion_force` $F_{h0}$ (N, $\le 0$): the jump-in adhesion force at contact, eq. 8.
    - `separation` $|a_{F0}|$ (m, $> 0$): range of the van der Waals attraction, eq. 8.
    - `yield_strength` $p_f$ (Pa): micro-yield strength, eqs. 9–13.
    - `kappa_p` $\kappa_p$ (-): plastic repulsion coefficient, eqs. 9–10.
    - `kappa_a` $\kappa_A$ (-): elastic-plastic contact area coefficient, eqs. 11, 13.
    - `alpha_d` $\alpha_d$ (-): Tsuji damping factor, eq. 7.
    - `surface_energy` $w$ (J/m², $\ge 0$): the work of adhesion $w = \gamma_1 + \gamma_2 -
      \gamma_{12}$ ($2\gamma$ for two like surfaces) of the JKR, DMT and Thornton–Ning laws:
      JKR pull-off $\tfrac32\pi wR^{eff}$, DMT $2\pi wR^{eff}$. LAMMPS' `jkr`/`dmt` cohesion
      parameter is the surface energy $\gamma = w/2$ (docs/model.md §8). Tomas' law does not use
      it (its adhesion is `adhesion_force`).
    - `target_youngs_modulus` $E_2$ (Pa), `target_poisson_ratio` $\nu_2$ (-): the second body
      (the other sphere or the wall). $1/E^* = (1-\nu^2)/E + (1-\nu_2^2)/E_2$
      (`effective_modulus`). The presets set them equal to the particle's unless given: one
      material, the paper's case.
    """

    youngs_modulus: ArrayLike
    poisson_ratio: ArrayLike
    density: ArrayLike
    r_eff: ArrayLike
    mass_factor: ArrayLike
    adhesion_force: ArrayLike
    separation: ArrayLike
    yield_strength: ArrayLike
    kappa_p: ArrayLike
    kappa_a: ArrayLike
    alpha_d: ArrayLike
    surface_energy: ArrayLike
    target_youngs_modulus: ArrayLike
    target_poisson_ratio: ArrayLike


#: The override keywords of `limestone` and the CLI, in the order of `Params`.
PARAM_NAMES: tuple[str, ...] = Params._fields

#: SI unit of each field, for messages, tables and the CLI.
UNITS: dict[str, str] = {
    "youngs_modulus": "Pa",
    "poisson_ratio": "-",
    "density": "kg/m^3",
    "r_eff": "m",
    "mass_factor": "-",
    "adhesion_force": "N",
    "separation": "m",
    "yield_strength": "Pa",
    "kappa_p": "-",
    "kappa_a": "-",
    "alpha_d": "-",
    "surface_energy": "J/m^2",
    "target_youngs_modulus": "Pa",
    "target_poisson_ratio": "-",
}

#: The target's fields, and the particle's field each follows in a preset unless given.
TARGET_FOLLOWS = {
    "target_youngs_modulus": "youngs_modulus",
    "target_poisson_ratio": "poisson_ratio",
}


def as_array(x: ArrayLike) -> Array:
    if isinstance(x, jax.Array) or isinstance(x, jax.core.Tracer):
        return x if jnp.issubdtype(x.dtype, jnp.floating) else x.astype(float)
    if isinstance(x, (int, float, np.ndarray, np.generic)):
        # Plain numbers, converted on the host and put on the device: `jnp.asarray(x,
        # dtype=float)` would compile a conversion program in each new process (~70 ms of a
        # warm `jaxdem impact`). Anything else (a list that may hold traced values, an object
        # with `__jax_array__`) is JAX's to convert.
        return jax.device_put(np.asarray(x, dtype=jax.dtypes.canonicalize_dtype(float)))
    return jnp.asarray(x, dtype=float)


def sphere_pair(
    params: Params,
    radius_1: ArrayLike,
    radius_2: ArrayLike,
    density_2: ArrayLike | None = None,
    youngs_modulus_2: ArrayLike | None = None,
    poisson_ratio_2: ArrayLike | None = None,
) -> Params:
    r"""Two spheres of radii $R_i$, $R_j$ (m): eq. 5 and the reduced mass. The second sphere has
    the first's material unless `density_2` (kg/m³), `youngs_modulus_2` (Pa) or
    `poisson_ratio_2` are given.

    $R^{eff} = R_iR_j/(R_i+R_j)$, $m^{eff} = m_im_j/(m_i+m_j)$, i.e. `mass_factor`
    $= m^{eff}/(\tfrac43\pi\rho_i (R^{eff})^3)$, $(R_i+R_j)^3/(R_i^3+R_j^3)$ for one density.
    """
    r1, r2 = as_array(radius_1), as_array(radius_2)
    _check_positive("radius_1", r1, "m")
    _check_positive("radius_2", r2, "m")
    rho1 = jnp.asarray(params.density)
    rho2 = rho1 if density_2 is None else as_array(density_2)
    _check_positive("density_2", rho2, "kg/m^3")
    # m_eff / (4/3 pi rho_1 R_eff^3) with m_k = 4/3 pi rho_k R_k^3.
    factor = (r1 + r2) ** 3 * rho2 / (rho1 * r1**3 + rho2 * r2**3)
    return _with_target(
        params._replace(r_eff=r1 * r2 / (r1 + r2), mass_factor=factor),
        youngs_modulus_2,
        poisson_ratio_2,
    )


def sphere_on_wall(
    params: Params,
    radius: ArrayLike,
    youngs_modulus_2: ArrayLike | None = None,
    poisson_ratio_2: ArrayLike | None = None,
) -> Params:
    r"""A sphere of radius $R$ (m) on a flat wall: $R^{eff} = R$, $m^{eff} = m$. The wall keeps
    the target's elastic constants of `params` unless `youngs_modulus_2` (Pa) or
    `poisson_ratio_2` are given.

    The wall is the limit $R_j \to \infty$ of eq. 5: $E^{eff}$ is the same formula
    (`effective_modulus`), $E/(2(1-\nu^2))$ for a wall of the particle's material.
    """
    r = as_array(radius)
    _check_positive("radius", r, "m")
    wall = params._replace(r_eff=r, mass_factor=jnp.ones_like(r))
    return _with_target(wall, youngs_modulus_2, poisson_ratio_2)


def _with_target(params: Params, youngs_modulus: Any, poisson_ratio: Any) -> Params:
    if youngs_modulus is not None:
        params = params._replace(target_youngs_modulus=as_array(youngs_modulus))
    if poisson_ratio is not None:
        params = params._replace(target_poisson_ratio=as_array(poisson_ratio))
    check_params(params)
    return params


# ----------------------------------------------------------------------------------------------
# Derived constants (SI). Each takes the pytree and returns an array.


def effective_modulus(params: Params) -> Array:
    r"""$E^{eff} = E^* = \left[(1-\nu^2)/E + (1-\nu_2^2)/E_2\right]^{-1}$ (Pa): eq. 5, the
    particle ($E$, $\nu$) against the target ($E_2$, $\nu_2$); $E/(2(1-\nu^2))$ for one
    material, the paper's case.

    (Eq. 5 as printed swaps the indices of the usual $1/E^* = (1-\nu_i^2)/E_i + (1-\nu_j^2)/E_j$;
    for one material both read the same.)
    """
    compliance = (1.0 - params.poisson_ratio**2) / params.youngs_modulus
    target = (1.0 - params.target_poisson_ratio**2) / params.target_youngs_modulus
    return 1.0 / (compliance + target)


def effective_mass(params: Params) -> Array:
    r"""$m^{eff} = \mu\,\tfrac43\pi\rho(R^{eff})^3$ (kg); $\mu = 4$ for two identical spheres."""
    return params.mass_factor * (4.0 / 3.0) * math.pi * params.density * params.r_eff**3


def hertz_stiffness(params: Params) -> Array:
    r"""$K^n_{el} = \tfrac43 E^{eff} (R^{eff})^{1/2}$ (N/m^{3/2}): eq. 4 with $\alpha = 3/2$."""
    return (4.0 / 3.0) * effective_modulus(params) * jnp.sqrt(params.r_eff)


def yield_overlap(params: Params) -> Array:
    r"""$h_Y = R^{eff}\,[3\pi p_f(\kappa_A-\kappa_p)/(2E^{eff})]^2$ (m): eq. 11."""
    ratio = 3.0 * math.pi * params.yield_strength * (params.kappa_a - params.kappa_p)
    return params.r_eff * (ratio / (2.0 * effective_modulus(params))) ** 2


def plastic_stiffness(params: Params) -> Array:
    r"""$k_{pl} = \pi R^{eff} p_f (\kappa_A - \kappa_p)$ (N/m): the slope of eq. 13."""
    return math.pi * params.r_eff * params.yield_strength * (params.kappa_a - params.kappa_p)


def adhesion_limit_slope(params: Params) -> Array:
    r"""$\pi R^{eff} p_f \kappa_p$ (N/m): slope of the adhesion-limit line, eq. 9."""
    return math.pi * params.r_eff * params.yield_strength * params.kappa_p


def tabor_parameter(params: Params) -> Array:
    r"""Tabor's parameter $\mu = (R^{eff}w^2/(E^{*2}z_0^3))^{1/3}$ (-), with $w$ =
    `surface_energy`, $E^*$ = `effective_modulus` and $z_0$ = `separation`: the ratio of the
    elastic neck at pull-off to the range of the surface forces. The JKR law holds for
    $\mu \gtrsim 5$, DMT for $\mu \lesssim 0.1$ (Johnson & Greenwood 1997's adhesion map);
    the limestone preset has $\mu = 0.018$.
    """
    ratio = params.r_eff * params.surface_energy**2 / (effective_modulus(params) ** 2)
    return (ratio / params.separation**3) ** (1.0 / 3.0)


def contact_velocity(params: Params, v0: ArrayLike) -> Array:
    r"""Speed at first contact (m/s): $v_c^2 = v_0^2 + |F_{h0}||a_{F0}|/m^{eff}$.

    The jump-in well of eq. 8 does the work $|F_{h0}||a_{F0}|/2$ between the range edge and contact.
    """
    return jnp.sqrt(
        v0**2 + jnp.abs(params.adhesion_force) * params.separation / effective_mass(params)
    )


def hertz_contact_time(params: Params, v0: ArrayLike) -> Array:
    r"""Hertz contact duration $t_c \approx 2.87\,(m_{eff}^2/(R^{eff} E_{eff}^2 v_c))^{1/5}$ (s).

    $v_c$ is `contact_velocity`. Used to choose the Gear step (docs/model.md §4). Evaluated as
    $2.87\,(16/9)^{1/5}(m^{eff}/K)^{2/5}v_c^{-1/5}$ (with $R E^2 = \tfrac{9}{16}K^2$), whose
    intermediate values stay representable in float32.
    """
    return hertz_time(effective_mass(params), hertz_stiffness(params), contact_velocity(params, v0))


def hertz_time(mass: ArrayLike, stiffness: ArrayLike, v_contact: ArrayLike) -> Array:
    r"""$t_c = 2.87\,(16/9)^{1/5}(m/K)^{2/5}v_c^{-1/5}$ in any consistent units: the one formula
    behind `hertz_contact_time` (SI) and the step of Tomas' model (internal units)."""
    return HERTZ_TIME_FACTOR * (mass / stiffness) ** 0.4 * v_contact**-0.2


#: $2.87\,(16/9)^{1/5}$: $t_c = $ this $\times (m/K)^{2/5} v_c^{-1/5}$.
HERTZ_TIME_FACTOR = 2.87 * (16.0 / 9.0) ** 0.2


def restitution_from_damping(alpha_d: ArrayLike) -> Array:
    r"""Exact restitution of Hertz + Tsuji damping without adhesion (Antypov & Elliott 2011).

    Inverse of $\alpha_d = -\sqrt5\,\ln e/\sqrt{\ln^2 e + \pi^2}$ (docs/model.md §5):
    $\ln e = -\pi\alpha_d/\sqrt{5 - \alpha_d^2}$, valid for $0 \le \alpha_d < \sqrt5$.
    """
    a = jnp.asarray(alpha_d)
    return jnp.exp(-math.pi * a / jnp.sqrt(5.0 - a**2))


def damping_from_restitution(e: ArrayLike) -> Array:
    r"""$\alpha_d = -\sqrt5\,\ln e/\sqrt{\ln^2 e + \pi^2}$ (Antypov & Elliott 2011), $0 < e \le 1$."""
    le = jnp.log(jnp.asarray(e))
    return -math.sqrt(5.0) * le / jnp.sqrt(le**2 + math.pi**2)


#: Reference radius of `adhesion_scaling="proportional"`: $F_{h0} = F_{h0}^{ref}R^{eff}/R_{ref}$ (m).
#: It is the paper's $R^{eff} = 0.3$ µm, the size at which $F_{h0} = -2.64$ nN is quoted.
R_REF = 0.3e-6

ADHESION_SCALINGS = ("fixed", "proportional")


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


# ----------------------------------------------------------------------------------------------
# Validation of concrete values.

#: (test, description of the allowed range) for every field.
_RULES: dict[str, tuple[Any, str]] = {
    "youngs_modulus": (lambda x: x > 0, "> 0 Pa"),
    "poisson_ratio": (lambda x: (x >= 0) & (x < 0.5), "in [0, 0.5)"),
    "density": (lambda x: x > 0, "> 0 kg/m^3"),
    "r_eff": (lambda x: x > 0, "> 0 m"),
    "mass_factor": (lambda x: x > 0, "> 0 (1: sphere on wall, 4: two equal spheres)"),
    "adhesion_force": (lambda x: x <= 0, "<= 0 N (attraction is negative)"),
    "separation": (lambda x: x > 0, "> 0 m"),
    "yield_strength": (lambda x: x > 0, "> 0 Pa"),
    "kappa_p": (lambda x: x >= 0, ">= 0"),
    "kappa_a": (lambda x: x > 0, "> 0"),
    "alpha_d": (lambda x: x >= 0, ">= 0"),
    "surface_energy": (lambda x: x >= 0, ">= 0 J/m^2"),
    "target_youngs_modulus": (lambda x: x > 0, "> 0 Pa"),
    "target_poisson_ratio": (lambda x: (x >= 0) & (x < 0.5), "in [0, 0.5)"),
}


def concrete(x: Any) -> np.ndarray | None:
    """The value of `x` as a numpy array, or None when it is traced."""
    if isinstance(x, jax.core.Tracer):
        return None
    try:
        return np.asarray(x, dtype=float)
    except (TypeError, jax.errors.TracerArrayConversionError, jax.errors.ConcretizationTypeError):
        return None


def check_value(name: str, x: Any, test: Any, allowed: str) -> None:
    v = concrete(x)
    if v is None:
        return
    if v.ndim == 0 and math.isfinite(v) and test(float(v)):
        return  # (a scalar in range: the common case, without numpy's per-call cost)
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be a finite number ({allowed}), got {show_value(v)}")
    ok = np.asarray(test(v))
    if not np.all(ok):
        bad = v[~ok] if v.ndim else v
        raise ValueError(f"{name} must be {allowed}, got {show_value(bad)}")


def show_value(v: np.ndarray) -> str:
    flat = np.ravel(v)
    s = ", ".join(f"{x:.6g}" for x in flat[:3])
    return s if flat.size == 1 else f"[{s}{', ...' if flat.size > 3 else ''}]"


def _check_positive(name: str, x: Any, unit: str) -> None:
    check_value(name, x, lambda v: v > 0, f"> 0 {unit}")


def check_params(params: Params) -> None:
    """Raise `ValueError` naming the first parameter outside its allowed range.

    Checks concrete values only (traced values pass): positive modulus, density, radius,
    yield strength and separation; Poisson ratio in [0, 0.5); $F_{h0} \\le 0$;
    $0 \\le \\kappa_p < \\kappa_A$; $\\alpha_d \\ge 0$; no NaN or inf anywhere.
    """
    if not isinstance(params, Params):
        raise TypeError(f"expected jaxdem.Params, got {type(params).__name__}")
    for name in PARAM_NAMES:
        test, allowed = _RULES[name]
        check_value(name, getattr(params, name), test, allowed)
    kp, ka = concrete(params.kappa_p), concrete(params.kappa_a)
    if kp is not None and ka is not None and not np.all(kp < ka):
        raise ValueError(
            f"kappa_p must be < kappa_a (0 <= kappa_p < kappa_A), got kappa_p={show_value(kp)}, "
            f"kappa_a={show_value(ka)}"
        )


def inputs_in_range(params: Params, v0: Array) -> Array:
    """Whether every input of an impact is inside the range `check_params` and
    `check_velocity` demand, as a traced boolean (elementwise over the broadcast inputs): the
    check that still holds under `jax.jit`, where those Python checks see no values."""
    ok = jnp.isfinite(v0) & (v0 > 0)
    for name in PARAM_NAMES:
        x = getattr(params, name)
        ok = ok & jnp.isfinite(x) & _RULES[name][0](x)
    return ok & (params.kappa_p < params.kappa_a)


def check_velocity(v0: Any) -> None:
    """Raise `ValueError` unless the impact velocity `v0` is finite and > 0 m/s."""
    check_value("v0", v0, lambda v: v > 0, "> 0 m/s")
