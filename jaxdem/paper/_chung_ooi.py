r"""The Chung & Ooi (2011) benchmark suite: its materials, its set-ups and the closed forms it
rests on.

Y. C. Chung and J. Y. Ooi, "Benchmark tests for verifying discrete element modelling codes at
particle impact level", Granular Matter 13 (2011) 643–656. The set-ups are as the public codes
that implement the suite read them (Kratos DEMApplication's `DEM3D_chung_ooi_tests`, Yade's
test scripts, PySPH's `chung_test_*` examples); docs/model.md §9 lists them and the choices.

The closed forms (SI units): Hertz (tests 1–2) and the rigid-body oblique impact of a sphere
with $I = jmR^2$ on a flat (tests 4–6; Thornton, Cummins & Cleary 2013, eqs. 14–18), test
7's no-slip answer, and the rigid-body impact of a pair (test 8: `rigid_pair`).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import jax.numpy as jnp

#: The suite's materials: Young's modulus (Pa), Poisson's ratio, density (kg/m³). The
#: aluminium alloy of test 2 (ν 0.30, ρ 2699) differs from that of tests 4 and 6 (ν 0.33,
#: ρ 2700), as the suite specifies them. Test 3's second material, cast iron, is as Yade's
#: `Test3.py` reads it (E 100 GPa, ν 0.25, ρ 7000).
MATERIALS: dict[str, dict[str, float]] = {
    "glass": {"youngs_modulus": 4.8e10, "poisson_ratio": 0.20, "density": 2800.0},
    "limestone": {"youngs_modulus": 2.0e10, "poisson_ratio": 0.25, "density": 2500.0},
    "aluminium-alloy": {"youngs_modulus": 7.0e10, "poisson_ratio": 0.30, "density": 2699.0},
    "magnesium-alloy": {"youngs_modulus": 4.0e10, "poisson_ratio": 0.35, "density": 1800.0},
    "aluminium-oxide": {"youngs_modulus": 3.8e11, "poisson_ratio": 0.23, "density": 4000.0},
    "aluminium-alloy-oblique": {"youngs_modulus": 7.0e10, "poisson_ratio": 0.33, "density": 2700.0},
    "steel": {"youngs_modulus": 2.08e11, "poisson_ratio": 0.30, "density": 7850.0},
    "polyethylene": {"youngs_modulus": 1.0e9, "poisson_ratio": 0.40, "density": 1400.0},
    "nylon": {"youngs_modulus": 2.5e9, "poisson_ratio": 0.40, "density": 1000.0},
    "copper": {"youngs_modulus": 1.2e11, "poisson_ratio": 0.35, "density": 8900.0},
    "cast-iron": {"youngs_modulus": 1.0e11, "poisson_ratio": 0.25, "density": 7000.0},
}

#: The tests' set-ups (SI; angles in degrees): radius, speeds, friction, restitution and the
#: materials compared. Planes are rigid.
TESTS: dict[int, dict[str, Any]] = {
    1: {"what": "two identical spheres head-on, +-10 m/s, e = 1", "radius": 0.01,
        "speed": 10.0, "restitution": 1.0, "materials": ("glass", "limestone")},
    2: {"what": "sphere on a rigid plane, e = 1", "radius": 0.1, "speed": 0.2,
        "restitution": 1.0, "materials": ("aluminium-alloy", "magnesium-alloy")},
    3: {"what": "sphere on a rigid plane, e set", "radius": 2.5e-3, "speed": 3.9,
        "restitution": (0.9, 0.7, 0.5, 0.3), "materials": ("aluminium-oxide", "cast-iron")},
    4: {"what": "oblique, |V| fixed, theta 5..85", "radius": 2.5e-3, "speed": 3.9,
        "friction": 0.092, "restitution": 0.98, "angles": tuple(range(5, 90, 5)),
        "materials": ("aluminium-oxide", "aluminium-alloy-oblique")},
    5: {"what": "oblique, V_n fixed, V_t 0.1..70", "radius": 1e-5, "normal_velocity": 5.0,
        "friction": 0.3, "restitution": 1.0, "materials": ("steel", "polyethylene")},
    6: {"what": "spinning, V_t = 0, R omega0 = V_n tan(theta)", "radius": 0.1,
        "normal_velocity": 0.2, "friction": 0.4, "restitution": 0.5,
        "materials": ("aluminium-alloy-oblique", "nylon")},
    7: {"what": "two spheres, spins so the contact points move together", "radius": 0.1,
        "speed": 0.2, "friction": 0.4, "restitution": 0.5,
        "materials": ("aluminium-alloy", "copper")},
    8: {"what": "test 6 against a much larger sphere: radius 5R, density 1000 times, at rest",
        "radius": 0.1, "radius_ratio": 5.0, "density_ratio": 1000.0, "normal_velocity": 0.2,
        "friction": 0.4, "restitution": 0.5, "angle_range": (5.0, 85.0),
        "materials": ("aluminium-alloy-oblique", "nylon")},
}  # fmt: skip


def material(name: str) -> dict[str, float]:
    """The suite's material `name` as keyword arguments of `jaxdem.studies.oblique_impact`."""
    if name not in MATERIALS:
        raise ValueError(f"Chung & Ooi material must be one of {tuple(MATERIALS)}, got {name!r}")
    return dict(MATERIALS[name])


def pair_as_wall(radius: float, density: float) -> tuple[float, float]:
    r"""Two identical spheres (radius $R$, density $\rho$) as one sphere on a wall of the same
    material: the radius $R^* = R/2$ and the density $4\rho$ that give the reduced mass
    $m^* = m/2$ (the relative normal motion is then the same; the wall takes the second
    sphere's elastic constants, `target_youngs_modulus`)."""
    return radius / 2.0, 4.0 * density


# ----------------------------------------------------------------------------------------------
# Hertz (tests 1-2).

#: $\int_0^1(1-x^{5/2})^{-1/2}dx = \tfrac25B(\tfrac25,\tfrac12)$;
#: $t_c = 2\times$ this $\times\delta_{max}/v$.
_HALF_PERIOD = 0.4 * math.gamma(0.4) * math.gamma(0.5) / math.gamma(0.9)


def hertz_max_overlap(mass: Any, r_eff: Any, e_eff: Any, speed: Any) -> Any:
    r"""$\delta_{max} = \left(\frac{15m^*v^2}{16E^*R^{*1/2}}\right)^{2/5}$ (m): elastic Hertz
    impact at relative speed $v$ (m/s), reduced mass $m^*$ (kg), $R^*$ (m), $E^*$ (Pa)
    (Johnson 1985, §11.4)."""
    return (15.0 * mass * speed**2 / (16.0 * e_eff * jnp.sqrt(r_eff))) ** 0.4


def hertz_max_force(mass: Any, r_eff: Any, e_eff: Any, speed: Any) -> Any:
    r"""$F_{max} = \tfrac43E^*R^{*1/2}\delta_{max}^{3/2}$ (N)."""
    d = hertz_max_overlap(mass, r_eff, e_eff, speed)
    return (4.0 / 3.0) * e_eff * jnp.sqrt(r_eff) * d**1.5


def hertz_contact_time(mass: Any, r_eff: Any, e_eff: Any, speed: Any) -> Any:
    r"""$t_c = 2\cdot\tfrac25B(\tfrac25,\tfrac12)\,\delta_{max}/v = 2.9432\,\delta_{max}/v$ (s),
    the exact duration of the elastic Hertz impact (Johnson 1985, eq. 11.24; the often quoted
    $2.87(m^{*2}/(R^*E^{*2}v))^{1/5}$ is the same to 0.1 %)."""
    return 2.0 * _HALF_PERIOD * hertz_max_overlap(mass, r_eff, e_eff, speed) / speed


# ----------------------------------------------------------------------------------------------
# The rigid-body oblique impact (tests 4-6), test 7 and the pair of test 8.


class RigidOblique(NamedTuple):
    """The rigid-body answer (SI): centre `tangential_velocity` $V'_t$, `rolling_velocity`
    $R\\omega'$, contact-point `contact_velocity` $V'_c = V'_t - R\\omega'$, `sliding`."""

    tangential_velocity: Any
    rolling_velocity: Any
    contact_velocity: Any
    sliding: Any


def sliding_threshold(friction: Any, restitution: Any, inertia_factor: float = 0.4) -> Any:
    r"""$|V_c|/V_n$ above which a rigid sphere slides throughout: $(1 + 1/j)\mu(1+e)$,
    $3.5\mu(1+e)$ for a solid sphere ($j = 0.4$)."""
    return (1.0 + 1.0 / inertia_factor) * friction * (1.0 + restitution)


def rigid_oblique(
    normal_velocity: Any,
    tangential_velocity: Any,
    rolling_velocity: Any,
    friction: Any,
    restitution: Any,
    inertia_factor: float = 0.4,
) -> RigidOblique:
    r"""The oblique impact of a rigid sphere on a flat with Coulomb friction (Thornton, Cummins
    & Cleary 2013, eqs. 14–18; Chung & Ooi 2011): normal impulse $P = m(1+e)V_n$; with
    $V_c = V_t - R\omega_0$ and $s = \mathrm{sign}(V_c)$,

    - gross sliding if $|V_c| \ge (1+1/j)\mu(1+e)V_n$: $V'_t = V_t - s\mu(1+e)V_n$,
      $R\omega' = R\omega_0 + s\mu(1+e)V_n/j$ ($\Delta R\omega = 2.5\mu(1+e)V_n$ for $j = 0.4$);
    - otherwise it leaves rolling, $V'_c = 0$: $V'_t = R\omega' = (V_t + jR\omega_0)/(1+j)$,
      $(5V_t + 2R\omega_0)/7$.
    """
    vc = tangential_velocity - rolling_velocity
    s = jnp.sign(vc)
    impulse = friction * (1.0 + restitution) * normal_velocity
    sliding = (
        jnp.abs(vc) >= sliding_threshold(friction, restitution, inertia_factor) * normal_velocity
    )
    roll = (tangential_velocity + inertia_factor * rolling_velocity) / (1.0 + inertia_factor)
    vt = jnp.where(sliding, tangential_velocity - s * impulse, roll)
    rw = jnp.where(sliding, rolling_velocity + s * impulse / inertia_factor, roll)
    return RigidOblique(vt, rw, vt - rw, sliding)


class RigidPair(NamedTuple):
    r"""The rigid-body answer of a pair (SI): the contact points' slip after the impact
    `contact_velocity` $V'_c$, sphere 1's `rolling_velocity_1` $R_1\omega'_1$ and centre
    `tangential_velocity_1` $v'_{1t}$, `sliding`."""

    contact_velocity: Any
    rolling_velocity_1: Any
    tangential_velocity_1: Any
    sliding: Any


def reduced_pair(mass_1: Any, mass_2: Any, j_1: Any = 0.4, j_2: Any = 0.4) -> tuple[Any, Any]:
    r"""The pair's $m^* = m_1m_2/(m_1 + m_2)$ and $j^*$, $1/(j^*m^*) = 1/(j_1m_1) + 1/(j_2m_2)$
    ($j^* = j$ for $j_1 = j_2 = j$, whatever the masses)."""
    m_star = mass_1 * mass_2 / (mass_1 + mass_2)
    return m_star, 1.0 / (m_star * (1.0 / (j_1 * mass_1) + 1.0 / (j_2 * mass_2)))


def rigid_pair(
    normal_velocity: Any,
    rolling_velocity_1: Any,
    friction: Any,
    restitution: Any,
    mass_ratio: Any,
    inertia_factors: tuple[float, float] = (0.4, 0.4),
) -> RigidPair:
    r"""Test 8's rigid body: sphere 1 (spin $R_1\omega_1$ = `rolling_velocity_1`) on sphere 2
    at rest, without spin, $m_2 = $ `mass_ratio` $\times m_1$, $j_1, j_2$ = `inertia_factors`;
    both centres without tangential velocity, so $V_c = -R_1\omega_1$
    (`jaxdem.oblique_impact_pair`'s conventions). The slip changes by
    $\Delta V_c = (1 + 1/j^*)J/m^*$ for the tangential impulse $J$ on sphere 1, the normal
    impulse is $P = m^*(1+e)V_n$: the pair is `rigid_oblique` of one sphere with $m^*$, $j^*$
    (`reduced_pair`), its threshold $|V_c| \ge (1 + 1/j^*)\mu(1+e)V_n$. In gross sliding
    $-V'_c/V_c = (1 + 1/j^*)\mu(1+e)V_n/|V_c| - 1$; rolling, $V'_c = 0$. For $j_1 = j_2$ this is
    test 6's answer for any masses (the masses cancel: $J$ and $1/m^*$ scale together); sphere
    1 itself takes $m^*/m_1$ of the reduced change, $R_1\Delta\omega_1 = -J/(j_1m_1)$,
    $\Delta v_{1t} = J/m_1$: test 6's as $m_2/m_1 \to \infty$."""
    j_1, j_2 = inertia_factors
    m_star, j_star = reduced_pair(1.0, mass_ratio, j_1, j_2)  # in units of m1
    rel = rigid_oblique(normal_velocity, 0.0, rolling_velocity_1, friction, restitution, j_star)
    impulse = m_star * rel.tangential_velocity  # J/m1 on sphere 1 (V_t = 0 before)
    return RigidPair(rel.contact_velocity, rolling_velocity_1 - impulse / j_1, impulse, rel.sliding)


def no_slip_answer(tangential_velocity: Any, omega0: Any) -> tuple[Any, Any]:
    r"""Test 7: the contact points move together ($V_c = 0$), so no tangential force ever acts:
    the tangential velocity and the spin are unchanged, $V'_t = V_t$ (0 for the suite's
    centres), $\omega' = \omega_0$, exactly."""
    return tangential_velocity, omega0
