r"""The Chung & Ooi suite's test 8: test 6's spinning sphere against a much larger sphere, two
spheres through `jaxdem.oblique_impact_pair` beside the pair's rigid-body closed form
(`jaxdem.paper._chung_ooi.rigid_pair`) and test 6's own jaxdem curve.

Sphere 1 (test 6's: $R_1 = 0.1$ m, $V_n = 0.2$ m/s, $v_{1t} = 0$, spin $\omega_0$) strikes
sphere 2 at rest ($R_2 = 5R_1$, density 1000 times, the same material: PySPH's
`chung_test_8`), $\mu = 0.4$, $e = 0.5$; $\theta = \operatorname{atan}(R_1\omega_0/V_n)$ from 5°
to 85°. The figure draws $-V'_c/V_c$ and $\omega'_1/\omega_0$ against
$\psi = 3.5\mu(1+e)/\tan\theta$, the rigid body sliding throughout for $\psi \le 1$.

Why it reproduces test 6. The pair's rigid-body limits are test 6's: $j^* = j$ for any masses
(`rigid_pair`). And its compliant contact is test 6's contact scaled: the big sphere deforms
too ($E^*$ and $G^*$ halve, their ratio unchanged, for one material) and $R^* = 5R_1/6$, but
Hertz–Mindlin–Tsuji has no length of its own, so with the same $G^*/E^*$, $e$, $\mu$, $j^*$ and
$R_1\omega_0/V_n$ the dimensionless impact is test 6's: $V'_c/V_c$ is the same to the solver's
tolerance, the contact lasts $t_c/t_{c,6} = ((m^*/m_1)(E^*_6/E^*_8)(R_1/R^*)^{1/2})^{2/5}$
times longer (1.369), and sphere 1 keeps $m^*/m_1 = 1 - 8.0\times10^{-6}$ of test 6's change of
spin: the one difference the big sphere's finite mass makes.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import jax
import numpy as np

from ..studies import oblique_impact_pair
from . import _chung_ooi as co
from ._chung_ooi_runs import (
    SLIDING,
    TOL_MOMENTUM,
    TOL_SLIDING,
    BenchmarkRun,
    Line,
    Panel,
    Settings,
    _add,
    _dense,
    _table_mask,
    in_lanes,
    spin_verdicts,
)

#: Test 8 beside test 6 (the same dimensionless impact): $V'_c/V_c$ and $t_c/t_{c,6}$.
TOL_SAME = 1e-9
#: The spin lost, $1 - \omega'_1/\omega_0$, beside test 6's: smaller by the relative
#: $m_1/(m_1 + m_2) = 1/(1 + 125\,000) = 8.0\times10^{-6}$, within this bound.
TOL_FINITE_MASS = 1e-5


def _pair(c: dict, solver: str) -> Any:
    """One lane chunk through `oblique_impact_pair`: sphere 1 at (V_n, 0) with spin ω0 on
    sphere 2 at rest; `flat` lanes (R2 = E2 = ∞) are test 6's sphere on a rigid plane."""
    n = len(c["vn"])
    flat = c["flat"] > 0
    return oblique_impact_pair(
        np.stack([c["vn"], np.zeros(n)], -1),
        np.zeros((n, 2)),
        c["mu"],
        radius_1=c["r1"],
        radius_2=np.where(flat, math.inf, c["r2"]),
        density_1=c["rho1"],
        density_2=c["rho2"],
        youngs_modulus_1=c["e"],
        youngs_modulus_2=np.where(flat, math.inf, c["e"]),
        poisson_ratio_1=c["nu"],
        poisson_ratio_2=c["nu"],
        omega_1=c["w0"],
        restitution=c["restitution"],
        solver=solver,
    )


def _run(spec: dict, w0: np.ndarray, solver: str) -> dict:
    """Every material's pair and, in the same lanes, its test 6 (a flat) for the spins `w0`
    (one batch of `LANES` in the smoke run): material -> (pair, test 6) outcomes
    (`ObliquePairOutcome`s of numpy arrays)."""
    names, n, r1 = spec["materials"], len(w0), spec["radius"]
    cols: dict = {
        "w0": np.tile(w0, 2 * len(names)),
        "flat": np.tile(np.repeat([0.0, 1.0], n), len(names)),
    }
    per_case = {
        "vn": spec["normal_velocity"], "mu": spec["friction"], "r1": r1,
        "r2": spec["radius_ratio"] * r1, "restitution": spec["restitution"],
    }  # fmt: skip
    for k, v in per_case.items():
        cols[k] = np.full(2 * n * len(names), float(v))
    for k, field in (("rho1", "density"), ("e", "youngs_modulus"), ("nu", "poisson_ratio")):
        cols[k] = np.repeat([co.material(name)[field] for name in names], 2 * n)
    cols["rho2"] = spec["density_ratio"] * cols["rho1"]
    out = in_lanes(functools.partial(_pair, solver=solver), cols)
    return {
        name: tuple(_lanes(out, (2 * i + k) * n, n) for k in (0, 1)) for i, name in enumerate(names)
    }


def _lanes(out: Any, start: int, n: int) -> Any:
    """The outcome's lanes `start` to `start + n`."""
    return jax.tree.map(lambda a: a[start : start + n], out)


def _quantities(pair: Any, six: Any, rigid: Any, spin: tuple, masses: tuple, tc_ratio: Any):
    """Test 8's table quantities (label, jaxdem, reference, tolerance): the two drawn, against
    the rigid body (`rigid`, a `RigidPair`); beside test 6 (`six`, run in the same lanes); the
    momenta. `spin` = (V_n, R1, omega0), `masses` = (m1, m2)."""
    (vn, r1, w0), (m1, m2), j = spin, masses, 0.4
    ones = np.ones(len(w0))
    got_c = -pair.relative.contact_point_velocity_ratio
    got_w = pair.angular_velocity_1 / w0
    p_n = m1 * pair.normal_velocity_1 + m2 * pair.normal_velocity_2 - m1 * vn
    p_t = m1 * pair.tangential_velocity_1 + m2 * pair.tangential_velocity_2
    lever = pair.tangential_velocity_1 + j * r1 * pair.angular_velocity_1
    return (
        ("−V'_c/V_c", got_c, np.asarray(rigid.contact_velocity) / (r1 * w0), TOL_SLIDING),
        ("ω'₁/ω₀", got_w, np.asarray(rigid.rolling_velocity_1) / (r1 * w0), TOL_SLIDING),
        ("−V'_c/V_c, test 6", got_c, -six.relative.contact_point_velocity_ratio, TOL_SAME),
        ("1 − ω'₁/ω₀, test 6", 1.0 - got_w, 1.0 - six.angular_velocity_1 / w0, TOL_FINITE_MASS),
        (
            "t_c/t_c,6",
            pair.relative.contact_time / six.relative.contact_time,
            tc_ratio * ones,
            TOL_SAME,
        ),
        ("L'₁/L₁, L₁ = v₁t + jR₁ω₁", lever / (j * r1 * w0), ones, TOL_MOMENTUM),
        ("‖Δp‖/(m₁V_n)", np.hypot(p_n, p_t) / (m1 * vn), 0.0 * ones, TOL_MOMENTUM),
    )


def _pair_large_sphere_test(s: Settings) -> BenchmarkRun:
    r"""Test 8: test 6's spinning sphere against a sphere 5 times larger and 1000 times denser:
    $-V'_c/V_c$ and $\omega'_1/\omega_0$ against $3.5\mu(1+e)/\tan\theta$, beside the pair's
    rigid body and test 6 (module docstring)."""
    spec = co.TESTS[8]
    mu, e, r1, vn = spec["friction"], spec["restitution"], spec["radius"], spec["normal_velocity"]
    r2 = spec["radius_ratio"] * r1
    ratio = spec["density_ratio"] * spec["radius_ratio"] ** 3  # m2/m1
    curve, table = (np.asarray(a, float) for a in s.angles)
    lo, hi = spec["angle_range"]
    curve = curve[(curve >= lo) & (curve <= hi)]
    w0 = vn * np.tan(np.radians(curve)) / r1
    threshold = float(co.sliding_threshold(mu, e))
    psi = threshold * vn / (r1 * w0)
    fine_psi = _dense(psi, log=True)
    fine_w0 = threshold * vn / (r1 * fine_psi)
    panels = [
        Panel("−V'_c/V_c", [], logx=True, vlines=(1.0,), vlabel=SLIDING),
        Panel("ω'₁/ω₀", [], logx=True, vlines=(1.0,), vlabel=SLIDING),
    ]
    rows: list = []
    runs = _run(spec, w0, s.solver)
    for name in spec["materials"]:
        pair, six = runs[name]
        m = co.material(name)
        m1 = (4.0 / 3.0) * math.pi * m["density"] * r1**3
        m2 = m1 * ratio
        m_star, _ = co.reduced_pair(m1, m2)
        # The rigid body depends on the mass ratio alone: the same for every material.
        rigid, fine = (co.rigid_pair(vn, r1 * w, mu, e, ratio) for w in (w0, fine_w0))
        e6 = m["youngs_modulus"] / (1.0 - m["poisson_ratio"] ** 2)  # on a rigid plane
        tc_ratio = co.hertz_contact_time(m_star, r1 * r2 / (r1 + r2), e6 / 2.0, vn) / (
            co.hertz_contact_time(m1, r1, e6, vn)
        )
        quantities = _quantities(pair, six, rigid, (vn, r1, w0), (m1, m2), float(tc_ratio))
        explained = spin_verdicts(
            pair.tangential_velocity_1, rigid.tangential_velocity_1, rigid.sliding
        )
        _add(
            panels,
            rows,
            name,
            psi,
            _table_mask(curve, table),
            quantities,
            explained,
            pair.relative.converged & six.relative.converged,
            fine_psi,
            tuple(
                np.asarray(f) / (r1 * fine_w0)
                for f in (fine.contact_velocity, fine.rolling_velocity_1)
            ),
        )
        beside = (-six.relative.contact_point_velocity_ratio, six.angular_velocity_1 / w0)
        for panel, y in zip(panels, beside, strict=True):
            panel.lines.append(Line(psi, y, f"test 6 (jaxdem), {name}", "beside", name))
    setup = (
        f"test 6's sphere (R = {r1:g} m, V_n = {vn:g} m/s, V_t = 0, Rω₀ = V_n tan θ, θ from "
        f"{curve.min():g}° to {curve.max():g}°, μ = {mu:g}, e = {e:g}) against a sphere at rest "
        f"{spec['radius_ratio']:g} times larger and {spec['density_ratio']:g} times denser, of "
        "the same material (PySPH's `chung_test_8`; the two cases are test 6's two materials), "
        "through `oblique_impact_pair`; test 6 run in the same lanes as a flat (R₂ = E₂ = ∞). "
        "The pair's rigid body (`rigid_pair`: m*, j* = j) slides throughout for "
        "3.5μ(1+e)/tan θ ≤ 1, as test 6's. Where test 8 differs from test 6 is the contact's "
        "compliance: the big sphere deforms (E*, G* halve) and R* = 5R/6, so the contact lasts "
        f"{float(tc_ratio):.4g} times longer; Hertz–Mindlin–Tsuji has no length of its own, so "
        "the ratios are test 6's (−V'_c/V_c to the solver's tolerance) and sphere 1 keeps "
        f"m*/m₁ = 1 − {m1 / (m1 + m2):.1e} of test 6's change of spin"
    )
    return BenchmarkRun(
        8,
        "Impact of a spinning sphere on a much larger sphere",
        setup,
        "3.5μ(1+e)/tan θ",
        "3.5μ(1+e)/tan θ, θ = atan(R₁ω₀/V_n)",
        panels,
        rows,
        4 * len(curve),
    )
