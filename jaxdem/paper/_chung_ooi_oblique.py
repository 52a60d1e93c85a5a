r"""The Chung & Ooi suite's oblique tests 4–8 run by jaxdem beside their rigid-body closed forms
(`jaxdem.paper._chung_ooi`): the rows and figure lines of `jaxdem.paper._chung_ooi_runs`.

- Test 4: a sphere on a rigid plane at $|V| = 3.9$ m/s, incidence θ from 5° to 85°: $e_t$ and
  $\omega'$.
- Test 5: $V_n = 5$ m/s, $V_t$ from 0.1 to 70 m/s: $e_t$ and $R\omega'/(\mu V_n)$.
- Test 6: $V_t = 0$, spin $R\omega_0 = V_n\tan\theta$: $V'_t/V_n$ and $\omega'/\omega_0$.
- Test 7: two identical spheres whose contact points move together: their spins and
  tangential velocities are unchanged, exactly.
- Test 8 (`jaxdem.paper._chung_ooi_pair`): test 6 against a much larger sphere, through
  `jaxdem.oblique_impact_pair`.

The rigid body (Thornton, Cummins & Cleary 2013, eqs. 14–18) slides throughout when
$|V_c| \ge (1 + 1/j)\mu(1+e)V_n$, else leaves rolling; SI units, angles in degrees.
"""

from __future__ import annotations

import math

import numpy as np

from . import _chung_ooi as co
from ._chung_ooi_pair import _pair_large_sphere_test
from ._chung_ooi_runs import (
    SLIDING,
    TOL_MOMENTUM,
    TOL_ROUNDING,
    TOL_SLIDING,
    BenchmarkRun,
    Panel,
    Settings,
    _add,
    _dense,
    _material,
    _table_mask,
    solve,
    spin_verdicts,
)


def _momentum(out, vt0, rw0, r, j: float = 0.4):
    r"""("L'/L", jaxdem, 1, tolerance): the angular momentum about the contact point after the
    impact over before, $(V'_t + jR\omega')/(V_t + jR\omega_0)$ — conserved exactly (the
    tangential force acts at the contact point), rigid or compliant."""
    after = np.asarray(out.tangential_velocity) + j * r * np.asarray(out.angular_velocity)
    ratio = after / (vt0 + j * rw0)
    return ("L'/L, L = V_t + jRω", ratio, np.ones_like(ratio), TOL_MOMENTUM)


def _angle_test(s: Settings) -> BenchmarkRun:
    """Test 4: |V| fixed, θ from 5° to 85°, both materials: e_t and ω' against the rigid body."""
    spec = co.TESTS[4]
    mu, e, r, v = spec["friction"], spec["restitution"], spec["radius"], spec["speed"]
    curve, table = (np.asarray(a, float) for a in s.angles)
    th = np.radians(curve)
    vn, vt = v * np.cos(th), v * np.sin(th)
    rigid = co.rigid_oblique(vn, vt, 0.0, mu, e)
    fine_deg = _dense([0.5, 89.5])
    fine = co.rigid_oblique(
        v * np.cos(np.radians(fine_deg)), v * np.sin(np.radians(fine_deg)), 0.0, mu, e
    )
    fine_vt = v * np.sin(np.radians(fine_deg))
    threshold = math.degrees(math.atan(float(co.sliding_threshold(mu, e))))
    panels = [
        Panel("e_t = V'_t/V_t", [], vlines=(threshold,), vlabel=SLIDING),
        Panel("ω' (rad/s)", [], vlines=(threshold,), vlabel=SLIDING),
    ]
    rows: list = []
    for name in spec["materials"]:
        n = len(curve)
        out = solve(
            solver=s.solver,
            normal_velocity=vn,
            tangential_velocity=vt,
            friction=mu,
            restitution=e,
            omega0=0.0,
            **_material(name, n, radius=r),
        )
        quantities = (
            (
                "e_t",
                np.asarray(out.tangential_restitution),
                np.asarray(rigid.tangential_velocity) / vt,
                TOL_SLIDING,
            ),
            (
                "ω' (rad/s)",
                np.asarray(out.angular_velocity),
                np.asarray(rigid.rolling_velocity) / r,
                TOL_SLIDING,
            ),
            _momentum(out, vt, 0.0, r),
        )
        explained = np.where(np.asarray(rigid.sliding), None, "a")
        _add(
            panels,
            rows,
            name,
            curve,
            _table_mask(curve, table),
            quantities,
            explained,
            out.converged,
            fine_deg,
            (np.asarray(fine.tangential_velocity) / fine_vt, np.asarray(fine.rolling_velocity) / r),
        )
    setup = (
        f"a sphere on a rigid plane at |V| = {v:g} m/s, no spin, R = {r:g} m, μ = {mu:g}, "
        f"e = {e:g}; the rigid body slides throughout above θ = {threshold:.1f}° "
        "(tan θ = 3.5μ(1+e))"
    )
    return BenchmarkRun(
        4,
        "Oblique impact at a constant speed and different incidence angles",
        setup,
        "θ (deg)",
        "incidence angle θ (deg)",
        panels,
        rows,
        2 * len(curve),
    )


def _tangential_test(s: Settings) -> BenchmarkRun:
    """Test 5: V_n fixed, V_t from 0.1 to 70 m/s: e_t and Rω'/(μV_n) against the rigid body."""
    spec = co.TESTS[5]
    mu, e, r, vn = spec["friction"], spec["restitution"], spec["radius"], spec["normal_velocity"]
    curve, table = (np.asarray(a, float) for a in s.tangential)
    rigid = co.rigid_oblique(vn, curve, 0.0, mu, e)
    fine_vt = _dense(curve, log=True)
    fine = co.rigid_oblique(vn, fine_vt, 0.0, mu, e)
    unit = mu * vn
    threshold = float(co.sliding_threshold(mu, e)) * vn
    panels = [
        Panel("e_t = V'_t/V_t", [], logx=True, vlines=(threshold,), vlabel=SLIDING),
        Panel("Rω'/(μV_n)", [], logx=True, vlines=(threshold,), vlabel=SLIDING),
    ]
    rows: list = []
    for name in spec["materials"]:
        n = len(curve)
        out = solve(
            solver=s.solver,
            normal_velocity=vn,
            tangential_velocity=curve,
            friction=mu,
            restitution=e,
            omega0=0.0,
            **_material(name, n, radius=r),
        )
        quantities = (
            (
                "e_t",
                np.asarray(out.tangential_restitution),
                np.asarray(rigid.tangential_velocity) / curve,
                TOL_SLIDING,
            ),
            (
                "Rω'/(μV_n)",
                r * np.asarray(out.angular_velocity) / unit,
                np.asarray(rigid.rolling_velocity) / unit,
                TOL_SLIDING,
            ),
            _momentum(out, curve, 0.0, r),
        )
        explained = np.where(np.asarray(rigid.sliding), None, "a")
        _add(
            panels,
            rows,
            name,
            curve,
            _table_mask(curve, table),
            quantities,
            explained,
            out.converged,
            fine_vt,
            (
                np.asarray(fine.tangential_velocity) / fine_vt,
                np.asarray(fine.rolling_velocity) / unit,
            ),
        )
    setup = (
        f"a sphere on a rigid plane at V_n = {vn:g} m/s, V_t from {curve.min():g} to "
        f"{curve.max():g} m/s, no spin, R = {r:g} m, μ = {mu:g}, e = {e:g}; the rigid body "
        f"slides throughout above V_t = {threshold:g} m/s (V_t/(μV_n) = 3.5(1+e))"
    )
    return BenchmarkRun(
        5,
        "Oblique impact at a constant normal and different tangential velocities",
        setup,
        "V_t (m/s)",
        "tangential velocity V_t (m/s)",
        panels,
        rows,
        2 * len(curve),
    )


def _spin_test(s: Settings) -> BenchmarkRun:
    """Test 6: V_t = 0, spin Rω0 = V_n tan θ: V'_t/V_n and ω'/ω0 against the rigid body."""
    spec = co.TESTS[6]
    mu, e, r, vn = spec["friction"], spec["restitution"], spec["radius"], spec["normal_velocity"]
    curve, table = (np.asarray(a, float) for a in s.angles)
    w0 = vn * np.tan(np.radians(curve)) / r
    rigid = co.rigid_oblique(vn, 0.0, r * w0, mu, e)
    fine_deg = _dense([0.5, 89.0])
    fine_w0 = vn * np.tan(np.radians(fine_deg)) / r
    fine = co.rigid_oblique(vn, 0.0, r * fine_w0, mu, e)
    threshold = math.degrees(math.atan(float(co.sliding_threshold(mu, e))))
    panels = [
        Panel("V'_t/V_n", [], vlines=(threshold,), vlabel=SLIDING),
        Panel("ω'/ω₀", [], vlines=(threshold,), vlabel=SLIDING),
    ]
    rows: list = []
    for name in spec["materials"]:
        n = len(curve)
        out = solve(
            solver=s.solver,
            normal_velocity=vn,
            tangential_velocity=0.0,
            friction=mu,
            restitution=e,
            omega0=w0,
            **_material(name, n, radius=r),
        )
        vt_out = np.asarray(out.tangential_velocity)
        explained = spin_verdicts(vt_out, rigid.tangential_velocity, rigid.sliding)
        quantities = (
            ("V'_t/V_n", vt_out / vn, np.asarray(rigid.tangential_velocity) / vn, TOL_SLIDING),
            (
                "ω'/ω₀",
                np.asarray(out.angular_velocity) / w0,
                np.asarray(rigid.rolling_velocity) / (r * w0),
                TOL_SLIDING,
            ),
            _momentum(out, 0.0, r * w0, r),
        )
        _add(
            panels,
            rows,
            name,
            curve,
            _table_mask(curve, table),
            quantities,
            explained,
            out.converged,
            fine_deg,
            (
                np.asarray(fine.tangential_velocity) / vn,
                np.asarray(fine.rolling_velocity) / (r * fine_w0),
            ),
        )
    setup = (
        f"a sphere on a rigid plane at V_n = {vn:g} m/s, V_t = 0, spin "
        f"Rω₀ = V_n tan θ (ω₀ from {w0.min():.3g} to {w0.max():.3g} rad/s), R = {r:g} m, "
        f"μ = {mu:g}, e = {e:g}; the rigid body slides throughout above θ = {threshold:.1f}°"
    )
    return BenchmarkRun(
        6,
        "Impact of a spinning sphere at a constant normal velocity",
        setup,
        "θ (deg)",
        "θ = atan(Rω₀/V_n) (deg)",
        panels,
        rows,
        2 * len(curve),
    )


def _pair_spin_test(s: Settings) -> BenchmarkRun:
    """Test 7: two identical spheres, ±V_n/2 each, spinning so that their contact points move
    together (V_c = 0): no tangential force ever acts, so each sphere keeps its spin and its
    tangential velocity (0), exactly (`no_slip_answer`)."""
    spec = co.TESTS[7]
    mu, e, big_r = spec["friction"], spec["restitution"], spec["radius"]
    vn = 2.0 * spec["speed"]
    curve, table = (np.asarray(a, float) for a in s.spins)
    panels = [Panel("ω'₁ (rad/s)", [], logx=True, logy=True), Panel("V'_t,1 (m/s)", [], logx=True)]
    rows: list = []
    for name in spec["materials"]:
        m = co.material(name)
        r, rho = co.pair_as_wall(big_r, m["density"])
        n = len(curve)
        # The pair's relative problem (m* = m/2, R* = R/2) as one sphere on a wall; it rolls
        # (V_t = R*ω, spin ω): any split with V_c = 0 is the same problem. Each sphere takes
        # m*/m of the reduced impulse: R Δω₁ = (m*/m) R* Δω, ΔV_t,1 = (m*/m) ΔV_t.
        out = solve(
            solver=s.solver,
            normal_velocity=vn,
            tangential_velocity=r * curve,
            friction=mu,
            restitution=e,
            omega0=curve,
            **_material(
                name,
                n,
                radius=r,
                density=np.full(n, rho),
                target_youngs_modulus=np.full(n, m["youngs_modulus"]),
            ),
        )
        d_w = np.asarray(out.angular_velocity) - curve
        d_vt = np.asarray(out.tangential_velocity) - r * curve
        w1, vt1 = curve + 0.5 * (r / big_r) * d_w, 0.5 * d_vt
        closed_vt, closed_w = co.no_slip_answer(np.zeros(n), curve)
        quantities = (
            ("ω'₁ (rad/s)", w1, np.asarray(closed_w), TOL_ROUNDING),
            ("V'_t,1 (m/s)", vt1, np.asarray(closed_vt), TOL_ROUNDING),
        )
        fine = _dense(curve, log=True)
        _add(
            panels,
            rows,
            name,
            curve,
            _table_mask(curve, table),
            quantities,
            np.full(n, None),
            out.converged,
            fine,
            (fine, np.zeros_like(fine)),
            closed_label="no slip",
        )
    setup = (
        f"two identical spheres, ±{spec['speed']:g} m/s ({vn:g} m/s relative), R = {big_r:g} m, "
        f"μ = {mu:g}, e = {e:g}, spins ω₁ = ω from {curve.min():g} to {curve.max():g} rad/s "
        "with the contact points moving together (V_c = 0); run as the pair's relative "
        "problem on a wall (`pair_as_wall`); the closed form holds exactly: to rounding, "
        f"{TOL_ROUNDING:g} (the diffrax chain bit for bit, Gear to a few units in the last place)"
    )
    return BenchmarkRun(
        7,
        "Impact of two identical spheres whose contact points move together",
        setup,
        "ω₁ (rad/s)",
        "spin ω₁ before the impact (rad/s)",
        panels,
        rows,
        2 * len(curve),
    )


#: The suite's oblique tests as jaxdem builds them, in order (test 8: `_chung_ooi_pair`).
OBLIQUE_TESTS = (
    _angle_test,
    _tangential_test,
    _spin_test,
    _pair_spin_test,
    _pair_large_sphere_test,
)
