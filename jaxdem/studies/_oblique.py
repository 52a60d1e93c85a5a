r"""The oblique impact of a sphere on a flat target, for users: `oblique_impact(speed, angle, friction)`
and `oblique_impact_components(V_n, V_t, ...)`, their checks and their `ObliqueOutcome`.

The hybrid system (modes stick, slip and free; the Hertz–Tsuji normal force, a tangential law of
`jaxdem.contact`) and its solve by diffrax with the transitions as events are
`jaxdem.integrate._oblique` (diffrax imported on first use), its solve by Gear's scheme
`jaxdem.integrate._oblique_gear` (`solver="gear"`). docs/model.md §9 has the physics,
the sign conventions and every decision.
"""

from __future__ import annotations

import contextlib
import contextvars
import math
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .._params import check_value, damping_from_restitution
from ..contact import (
    JKRModel,
    TangentialLaw,
    effective_shear_modulus,
    normal_effective_modulus,
    tangential_law,
)
from ..integrate import SLIP, ObliqueCoefficients, ObliqueEnd, solve_oblique, solve_oblique_gear
from ._impact import DEFAULT_STEPS_PER_CONTACT, check_steps

Array = jax.Array


class ObliqueOutcome(NamedTuple):
    r"""What one oblique impact returns (SI; angles in degrees; velocities after the impact).

    - `normal_restitution` $e = V'_n/V_n$; `tangential_restitution` $e_t = V'_t/V_t$ of the
      centre (NaN where $V_t = 0$: undefined).
    - `angular_velocity` $\omega'$ (rad/s, $> 0$ forward rolling for $V_t > 0$).
    - `contact_point_velocity_ratio` $V'_c/V_c$, $V_c = V_t - R\omega$ (NaN where $V_c = 0$).
    - `rebound_angle` $\arctan(V'_t/V'_n)$ of the centre; `contact_rebound_angle`
      $\arctan(V'_c/V'_n)$ of the contact point (deg).
    - `stuck`: captured by adhesion (`model="dmt"`, `"jkr"`): after the maximum compression
      the mechanical energy $\tfrac12m\dot\delta^2 + U(\delta)$ fell below the escape energy
      (the head-on laws' decision): it can never leave. The impact ends there: the
      restitutions, `contact_point_velocity_ratio` and the rebound angles are NaN (there is no
      rebound), while `normal_velocity`, `tangential_velocity`, `angular_velocity`, `sliding`,
      `contact_time` and the energies are those at the capture. The captured particle then
      rolls away along the target at $(V_t + jR\omega_0)/(1 + j)$ (its angular momentum about
      the contact point is kept; there is no rolling resistance). False for Hertz–Tsuji.
    - `sliding`: the contact slid from the maximum compression to the end (the break, or the
      capture) without sticking again (gross sliding in the restitution; a Mindlin contact
      always slips in its last instants, where the cap vanishes, so that alone does not
      count).
    - `normal_velocity` $V'_n$, `tangential_velocity` $V'_t$ (m/s); `contact_time` (s);
      `max_overlap` $\delta_{max}$ (m); `max_elastic_force` the law's elastic force at
      $\delta_{max}$, $K\delta_{max}^{3/2}$ for Hertz (N, the peak force when undamped).
    - energies (J): `energy_initial`, `energy_final` (kinetic, translation + rotation),
      `energy_damping` $W_d = \int\eta_n\dot\delta^2dt$ (Tsuji, normal), `energy_friction`
      $W_f = \int -F_tV_c\,dt$ over the contact: all the tangential work, lost, since the
      tangential spring is unloaded when the contact ends (Coulomb sliding, the history
      rules' non-conservation, tangential damping); `energy_slip`, the part done while
      slipping (either part alone may be negative: energy stored while sticking is returned
      while the shrinking cap pins the force); `energy_adhesion` $U$ at the end (the JKR
      snap-off work $U(\delta_c)$, lost; 0 for DMT and Hertz at the break; a captured
      particle's potential energy); `energy_residual`
      $(E_{in} - E_{out} - U_{end} - W_d - W_f)/E_{in}$, the integration error.
    - `converged`: every phase ended on its event within the budgets; `n_phases`.
    """

    normal_restitution: Array
    tangential_restitution: Array
    angular_velocity: Array
    contact_point_velocity_ratio: Array
    rebound_angle: Array
    contact_rebound_angle: Array
    sliding: Array
    stuck: Array
    normal_velocity: Array
    tangential_velocity: Array
    contact_time: Array
    max_overlap: Array
    max_elastic_force: Array
    energy_initial: Array
    energy_final: Array
    energy_damping: Array
    energy_friction: Array
    energy_slip: Array
    energy_adhesion: Array
    energy_residual: Array
    converged: Array
    n_phases: Array


#: The range conditions of the traced inputs of the oblique impact being set up (`_checks`).
_TRACED: contextvars.ContextVar[list | None] = contextvars.ContextVar("_TRACED", default=None)


def _check(name: str, x: Any, test: Any, allowed: str, finite: bool = True) -> None:
    """Refuse a concrete `x` that is not finite or not `test` (`ValueError` naming it); a traced
    one's condition (finite, unless not `finite`, and `test`) is kept for `_marked`, with it."""
    traced = _TRACED.get()
    if isinstance(x, jax.core.Tracer):
        if traced is not None:
            traced.append((test(x) & (jnp.isfinite(x) if finite else ~jnp.isnan(x)), x))
        return
    if finite:
        check_value(name, x, test, allowed)


@contextlib.contextmanager
def _checks():
    """Collect the range conditions of traced inputs (`_check`), once per impact set up
    (`oblique_impact` opens it for `oblique_impact_components`, which then uses it)."""
    if _TRACED.get() is not None:
        yield _TRACED.get()
        return
    token = _TRACED.set([])
    try:
        yield _TRACED.get()
    finally:
        _TRACED.reset(token)


def _in_range(conditions: list) -> Array | None:
    """Where every traced input is in range (None: no traced input)."""
    if not conditions:
        return None
    conditions = [c for c, _ in conditions]
    shape = jnp.broadcast_shapes(*(jnp.shape(c) for c in conditions))
    return jnp.all(jnp.stack([jnp.broadcast_to(c, shape) for c in conditions]), axis=0)


def _harmless(ok: Array, p: ObliqueCoefficients) -> ObliqueCoefficients:
    """The lanes with an input out of range (`ok` False) solve a plain elastic impact instead,
    head-on and without friction (a JKR lane keeps a finite adhesion), so that they neither
    fail nor hold up the batch; `_marked` then makes their outcome NaN."""
    jkr = p.law == 2
    safe = p._replace(
        kappa=1.0, eta=0.0, mu=0.0, j=0.4, xt=0.0, dref=1.0, u0=0.0, w0=0.0, tail=0.0,
        adhesion=jnp.where(jkr, 1.0, 0.0), lam=jnp.where(jkr, 0.1, 1.0),
    )  # fmt: skip
    return ObliqueCoefficients(
        *(jnp.where(ok, x, jnp.asarray(s, x.dtype)) for x, s in zip(p, safe, strict=True))
    )


def _marked(ok: Array | None, out: ObliqueOutcome, conditions: list) -> ObliqueOutcome:
    """An outcome whose traced inputs were out of range (`ok` False, under `jit` or `vmap`, where
    the checks see no values): every float NaN and `converged` False, its derivatives NaN too
    (the head-on `jaxdem.impact`'s `input` mark), never a plausible number."""
    if ok is None:
        return out
    traced = [jnp.asarray(x, float) for _, x in conditions]
    # NaN in the lanes out of range, with NaN derivatives there (the inner `where` keeps NaN * 0
    # off the lanes in range).
    taint = jnp.where(ok, 0.0, jnp.nan * jnp.where(ok, 0.0, sum(traced)))

    def mark(x):
        if jnp.issubdtype(x.dtype, jnp.floating):
            return jnp.where(ok, x, jnp.nan) + taint
        return jnp.where(ok, x, False) if x.dtype == bool else x

    out = ObliqueOutcome(*(mark(x) for x in out))
    return out._replace(converged=out.converged & ok)


#: The `model` names `oblique_impact` takes (the head-on `jaxdem.impact` names: `"elastic"` is
#: Hertz–Tsuji; `"hertz"` the same) and their codes in `ObliqueCoefficients.law`.
OBLIQUE_MODELS = {"elastic": 0, "hertz": 0, "dmt": 1, "jkr": 2}
#: The `solver` names of `oblique_impact`: the diffrax chain (`jaxdem.integrate.solve_oblique`)
#: and Gear's scheme (`jaxdem.integrate.solve_oblique_gear`).
OBLIQUE_SOLVERS = ("diffrax", "gear")


def _normal_law(model: Any, surface_energy: Any, restitution: Any) -> int:
    if model not in OBLIQUE_MODELS:
        raise ValueError(f"model must be one of {tuple(OBLIQUE_MODELS)}, got {model!r}")
    law = OBLIQUE_MODELS[model]
    if law == 0 and surface_energy is not None:
        raise ValueError(f"surface_energy is for model 'dmt' or 'jkr', not {model!r}")
    if law == 2:
        _check("surface_energy", surface_energy, lambda w: w > 0, "> 0 J/m^2 for model 'jkr'")
    elif law == 1 and surface_energy is not None:
        _check("surface_energy", surface_energy, lambda w: w >= 0, ">= 0 J/m^2")
    adhesive = law == 2 or (law == 1 and surface_energy is not None and not _zero(surface_energy))
    if restitution is not None and adhesive:
        raise ValueError(
            "restitution: the exact inverse holds for the non-adhesive Hertz-Tsuji law only; "
            f"model {model!r} with surface_energy > 0 needs alpha_d"
        )
    return law


def _break_point(law: int, detachment: str) -> float:
    """$u_{end}$ of JKR's `detachment` criterion (`jaxdem.contact.JKRModel.u_end`); the other
    laws take only the default."""
    if law != 2 and detachment != "displacement":
        raise ValueError(f"detachment is JKR's (model 'jkr') alone, got {detachment!r}")
    return JKRModel(detachment).u_end  # (refuses an unknown criterion, naming detachment)


def _zero(x: Any) -> bool:
    return not isinstance(x, jax.core.Tracer) and bool(np.all(np.asarray(x) == 0))


def _damping(restitution: Any, alpha_d: Any) -> Array:
    if restitution is not None and alpha_d is not None:
        raise ValueError("give restitution or alpha_d, not both")
    if restitution is not None:
        _check("restitution", restitution, lambda e: (e > 0) & (e <= 1), "in (0, 1]")
        return damping_from_restitution(restitution)
    if alpha_d is None:
        return jnp.zeros(())
    _check("alpha_d", alpha_d, lambda a: (a >= 0) & (a < math.sqrt(5.0)), "in [0, sqrt(5))")
    return jnp.asarray(alpha_d, dtype=float)


def _check_material(radius, density, youngs_modulus, poisson_ratio, target_e, target_nu, j):
    _check("radius", radius, lambda r: r > 0, "> 0 m")
    _check("density", density, lambda r: r > 0, "> 0 kg/m^3")
    _check("youngs_modulus", youngs_modulus, lambda e: e > 0, "> 0 Pa")
    _check("poisson_ratio", poisson_ratio, lambda n: (n >= 0) & (n < 0.5), "in [0, 0.5)")
    v = np.asarray(target_e, dtype=float) if not isinstance(target_e, jax.core.Tracer) else None
    if v is not None and not np.all(v > 0):  # inf (rigid) allowed
        raise ValueError(f"target_youngs_modulus must be > 0 Pa (inf: rigid), got {v}")
    _check("target_youngs_modulus", target_e, lambda e: e > 0, "> 0 Pa", finite=False)
    _check("target_poisson_ratio", target_nu, lambda n: (n >= 0) & (n < 0.5), "in [0, 0.5)")
    _check("inertia_factor", j, lambda x: x > 0, "> 0 (0.4: solid sphere)")


def oblique_impact_components(
    normal_velocity: Any,
    tangential_velocity: Any,
    friction: Any,
    *,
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
    tangential: str | TangentialLaw | None = None,
    model: str = "elastic",
    surface_energy: Any = None,
    detachment: str = "displacement",
    stiffness_ratio: Any = 1.0,
    solver: str = "diffrax",
    steps_per_contact: int = DEFAULT_STEPS_PER_CONTACT,
    separation: Any = None,
    cutoff: Any = 10.0,
) -> ObliqueOutcome:
    r"""Oblique impact of a sphere on a flat target from the velocity components: normal
    approach $V_n > 0$ and tangential $V_t$ of the centre (m/s), spin `omega0` (rad/s),
    friction $\mu \ge 0$. Material: `radius` (m), `density` (kg/m³), `youngs_modulus` (Pa),
    `poisson_ratio`; the target's `target_youngs_modulus` (Pa, `inf`: rigid, the default) and
    `target_poisson_ratio` (default the particle's). Normal damping from `restitution`
    ($0 < e \le 1$, exact for Hertz–Tsuji) or `alpha_d`; neither: elastic. `inertia_factor`
    $j = I/(mR^2)$; `tangential`: a law name or `TangentialLaw` (`jaxdem.contact`).
    `model`: the normal law, named as `jaxdem.impact` names it: `"elastic"` (Hertz–Tsuji,
    default; `"hertz"` the same), `"dmt"` ($K\delta^{3/2} - 2\pi wR$, Tsuji damping on the
    Hertz part) or `"jkr"` (`jaxdem.contact.JKRModel`, Thornton & Ning's detachment at
    $\delta = -\tfrac34S$), with `surface_energy` $w$ (J/m², the work of adhesion as
    `Params.surface_energy`; $> 0$ for JKR, default 0 for DMT); the adhesive laws cap the
    tangential force at Thornton's $\mu|F_{ne} + 2F_{po}|$ and may capture the particle
    (`ObliqueOutcome.stuck`). `restitution` is refused for them where $w > 0$ (its inverse is
    Hertz–Tsuji's): give `alpha_d`. `detachment` (JKR only): where the contact breaks,
    `"displacement"` (default, at $\delta = -\tfrac34S$) or `"force"` (at the pull-off force
    $-\tfrac32\pi wR$, LAMMPS'), as `jaxdem.contact.JKRModel`'s. `separation` $z_0$ (m, DMT
    only): the van der Waals tail of `jaxdem.contact.DMTModel(tail=True)`, cut off at `cutoff`
    $z_0$ (default 10), crossed in closed form (`_tail_depth`); None (default): no tail, as
    LAMMPS' `dmt`. docs/model.md §9.10.
    `stiffness_ratio` $s > 0$: the tangential stiffness is $k_t = s\cdot8G^*a$ (default 1,
    Mindlin's no-slip stiffness; otherwise the factor by which a code's or a measurement's
    tangential stiffness differs from Mindlin's, docs/model.md §9.3).
    `solver`: `"diffrax"` (default: the adaptive chain of phase solves) or `"gear"` (Gear's
    scheme at `steps_per_contact` steps per contact time, an integer >= 10, with the same
    events; docs/model.md §9.11; in float32 too, where it converges on every impact of a random
    box that the diffrax chain, on a few, marks unconverged).

    jit- and vmap-able; differentiable in every numerical input in forward and reverse mode
    with either solver (`jax.jvp`, `jax.grad`, `jax.jacrev`, `jax.hessian`: the Jacobian
    columns of the perturbed coefficients, transposed for reverse mode, docs/model.md §9.4,
    §9.11);
    concrete inputs are validated (`ValueError` naming the parameter)."""
    with _checks() as conditions:
        check_oblique_solver(solver, steps_per_contact)
        law = tangential_law(tangential)
        normal_law = _normal_law(model, surface_energy, restitution)
        u_end = _break_point(normal_law, detachment)
        w = jnp.asarray(0.0 if surface_energy is None else surface_energy, dtype=float)
        nu2 = poisson_ratio if target_poisson_ratio is None else target_poisson_ratio
        _check("normal_velocity", normal_velocity, lambda v: v > 0, "> 0 m/s")
        _check("tangential_velocity", tangential_velocity, lambda v: v == v, "finite (m/s)")
        _check("friction", friction, lambda m: m >= 0, ">= 0")
        _check("omega0", omega0, lambda w: w == w, "finite (rad/s)")
        _check("stiffness_ratio", stiffness_ratio, lambda s: s > 0, "> 0 (k_t = s 8G*a)")
        _check_material(radius, density, youngs_modulus, poisson_ratio, target_youngs_modulus, nu2,
                        inertia_factor)  # fmt: skip
        alpha = _damping(restitution, alpha_d)
        vn_in = jnp.asarray(normal_velocity, dtype=float)
        r = jnp.asarray(radius, dtype=float)
        mass = (4.0 / 3.0) * math.pi * jnp.asarray(density) * r**3
        depth = _tail_depth(model, separation, cutoff, w, r)  # V_n: then the speed at contact
        vn = vn_in if depth is None else jnp.sqrt(vn_in**2 + 2.0 * depth / mass)
        e_star = normal_effective_modulus(youngs_modulus, poisson_ratio, target_youngs_modulus, nu2)
        g_star = effective_shear_modulus(youngs_modulus, poisson_ratio, target_youngs_modulus, nu2)
        k = (4.0 / 3.0) * e_star * jnp.sqrt(r)
        d_star = (1.25 * mass * vn**2 / k) ** 0.4
        mindlin, rl, ru = law.coefficients()
        a_ref = law.reference_radius
        dref = jnp.ones_like(d_star) if a_ref is None else a_ref**2 / (r * d_star)
        dtype = jnp.result_type(vn, d_star, w)
        energy = mass * vn**2
        adhesion, lam = _adhesion(normal_law, w, r, e_star, d_star, energy, dtype)
        p = ObliqueCoefficients(
            *(
                jnp.asarray(x, dtype)
                for x in (
                    7.5 * jnp.asarray(stiffness_ratio) * g_star / e_star,
                    alpha * math.sqrt(1.25),
                    friction,
                    inertia_factor,
                    law.damping,
                    mindlin,
                    rl,
                    ru,
                    dref,
                    _ratio(tangential_velocity, vn),
                    _ratio(omega0, vn, times=r),
                    normal_law,
                    adhesion,
                    lam,
                    u_end,
                    jnp.zeros_like(d_star) if depth is None else depth / energy,
                )
            )
        )
        ok = _in_range(conditions)
        q = p if ok is None else _harmless(ok, p)
        end = solve_oblique(q) if solver == "diffrax" else solve_oblique_gear(q, steps_per_contact)
        out = _outcome(end, p, vn, tangential_velocity, omega0, r, mass, d_star, vn_in)
        return _marked(ok, out, conditions)


def _adhesion(law: int, w, r, e_star, d_star, energy, dtype) -> tuple[Array, Array]:
    r"""The adhesion $2\pi wR\delta^*/(mV_n^2)$ (DMT) or $4\pi wR\delta^*/(mV_n^2)$ (JKR; 0
    without adhesion) and JKR's length $D = (2\pi w/E^*)^{2/3}R^{1/3}$ over $\delta^*$ (1 for
    the other laws), in the solver's units; refuses a kinetic energy $mV_n^2$ that the float
    cannot hold with its precision (the energies would underflow to 0)."""
    least = float(jnp.finfo(dtype).tiny / jnp.finfo(dtype).eps)
    _check("the kinetic energy m V_n^2 of normal_velocity", energy, lambda e: e >= least,
           f">= {least:.3g} J in {jnp.dtype(dtype).name} (the energies underflow below it)")  # fmt: skip
    adhesion = {0: 0.0 * w, 1: 2.0, 2: 4.0}[law] * math.pi * w * r * d_star / energy
    if law != 2:
        return adhesion, jnp.ones_like(d_star)
    return adhesion, (2.0 * math.pi * w / e_star) ** (2.0 / 3.0) * r ** (1.0 / 3.0) / d_star


def _tail_depth(model: str, separation: Any, cutoff: Any, w: Array, r: Array) -> Array | None:
    r"""The depth of DMT's van der Waals tail, $W = \int_0^{cz_0} 2\pi wR\,z_0^2/(z_0 + g)^2\,dg
    = 2\pi wRz_0\,c/(1 + c)$ (J; `jaxdem.contact.DMTModel`'s tail potential at contact), or
    None without a tail (`separation` None). No tangential force acts out of contact, so the
    tail changes the normal speed alone: the contact is reached at $V_c = (V_n^2 + 2W/m)^{1/2}$,
    the particle leaves the range at $(V_c'^2 - 2W/m)^{1/2}$, and it is captured where its
    energy in contact cannot climb the tail (the escape energy counts $W$)."""
    if separation is None:
        return None
    if model != "dmt":
        raise ValueError(
            f"separation: the van der Waals tail is the DMT law's (model 'dmt'); model {model!r} "
            "has none"
        )
    _check("separation", separation, lambda z: z > 0, "> 0 m (z0, the tail's range)")
    _check("cutoff", cutoff, lambda c: c > 0, "> 0 (in units of the separation z0)")
    c = jnp.asarray(cutoff, dtype=float)
    return 2.0 * math.pi * w * r * jnp.asarray(separation, dtype=float) * c / (1.0 + c)


def check_oblique_solver(solver: str, steps_per_contact: Any = DEFAULT_STEPS_PER_CONTACT) -> None:
    """Refuse an oblique `solver` other than `OBLIQUE_SOLVERS`' and a step count that is not an
    integer >= 10 (`ValueError` naming the parameter)."""
    if solver not in OBLIQUE_SOLVERS:
        raise ValueError(f"solver must be one of {OBLIQUE_SOLVERS}, got {solver!r}")
    check_steps(steps_per_contact)


def _ratio(x: Any, scale: Array, times: Any = 1.0) -> Array:
    r"""x times / scale, without a tangent where x is a concrete zero (no Jacobian column for
    it). $R\omega_0/V_n$ as `(omega0 * R) / V_n`, the form of $V_t/V_n$ where $V_t = R\omega_0$,
    so that a contact point at rest ($V_c = V_t - R\omega_0 = 0$, Chung & Ooi's test 7) has
    $V_c = 0$ exactly in the solver's units, not to rounding."""
    if not isinstance(x, jax.core.Tracer) and not np.any(np.asarray(x)):
        shape = jnp.broadcast_shapes(np.shape(x), jnp.shape(scale), jnp.shape(times))
        return jnp.zeros(shape)
    return jnp.asarray(x) * times / scale


def _outcome(end: ObliqueEnd, p: ObliqueCoefficients, vn, vt, omega0, r, mass, d_star, vn_in):
    """The `ObliqueOutcome` of a solve: `vn` the normal speed at contact, `vn_in` the one given
    (they differ by the van der Waals tail, whose depth `p.tail` the energies count from the
    range's edge, where U = 0)."""
    y = end.y
    stuck = end.stuck
    tail = p.tail > 0
    # The changes, added to the inputs (a contact that never slips returns them exactly).
    u0, w0 = jnp.asarray(vt, y.dtype), r * jnp.asarray(omega0, y.dtype)
    # Out of the tail (a captured particle: at the capture, in contact).
    left = y[..., 1] ** 2 - 2.0 * p.tail
    climbed = jnp.where(left > 0, jnp.sqrt(jnp.where(left > 0, left, 1.0)), 0.0)
    v_n = jnp.where(tail & ~stuck, climbed, -y[..., 1]) * vn
    u, w = u0 + (y[..., 2] - p.u0) * vn, w0 + (y[..., 3] - p.w0) * vn
    vc0, vc = u0 - w0, u - w
    nan = jnp.full_like(u, jnp.nan)
    e_in = 0.5 * (1.0 + p.u0**2 + p.j * p.w0**2)
    e_out = 0.5 * (y[..., 1] ** 2 + y[..., 2] ** 2 + p.j * y[..., 3] ** 2)
    unit = mass * vn**2
    residual = (e_in - e_out - end.potential - y[..., 5] - y[..., 6] - y[..., 7]) / (e_in - p.tail)
    sliding = (end.turn_mode == SLIP) & ~end.restuck

    def rebound(x):  # no rebound of a captured particle
        return jnp.where(stuck, nan, x)

    return ObliqueOutcome(
        normal_restitution=rebound(jnp.where(tail, v_n / vn_in, -y[..., 1])),
        tangential_restitution=rebound(jnp.where(u0 != 0, u / jnp.where(u0 != 0, u0, 1.0), nan)),
        angular_velocity=jnp.asarray(omega0, y.dtype) + (y[..., 3] - p.w0) * vn / r,
        contact_point_velocity_ratio=rebound(
            jnp.where(vc0 != 0, vc / jnp.where(vc0 != 0, vc0, 1.0), nan)
        ),
        rebound_angle=rebound(jnp.degrees(jnp.arctan2(u, v_n))),
        contact_rebound_angle=rebound(jnp.degrees(jnp.arctan2(vc, v_n))),
        sliding=sliding,
        stuck=stuck,
        normal_velocity=v_n,
        tangential_velocity=u,
        contact_time=y[..., 8] * d_star / vn,
        max_overlap=end.d_max * d_star,
        max_elastic_force=end.f_max * unit / d_star,
        energy_initial=(e_in - p.tail) * unit,
        energy_final=(e_out - jnp.where(stuck, 0.0, p.tail)) * unit,
        energy_damping=y[..., 5] * unit,
        energy_friction=(y[..., 6] + y[..., 7]) * unit,
        energy_slip=y[..., 6] * unit,
        energy_adhesion=(end.potential - jnp.where(stuck, p.tail, 0.0)) * unit,
        energy_residual=residual,
        converged=end.done & end.ok,
        n_phases=end.k,
    )


def oblique_impact(
    speed: Any,
    angle: Any,
    friction: Any,
    **kwargs: Any,
) -> ObliqueOutcome:
    r"""Oblique impact at `speed` $|V|$ (m/s) of the centre and incidence `angle` $\theta$ from the
    normal (degrees, $0 \le \theta < 90$): $V_n = |V|\cos\theta$, $V_t = |V|\sin\theta$.
    The other arguments as `oblique_impact_components`."""
    with _checks():
        _check("speed", speed, lambda v: v > 0, "> 0 m/s")
        _check("angle", angle, lambda a: (a >= 0) & (a < 90), "in [0, 90) degrees from the normal")
        theta = jnp.radians(jnp.asarray(angle, dtype=float))
        s = jnp.asarray(speed, dtype=float)
        return oblique_impact_components(s * jnp.cos(theta), s * jnp.sin(theta), friction, **kwargs)
