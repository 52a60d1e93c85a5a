"""Adhesion in the oblique impact (issue 33, second slice): the DMT and JKR normal laws of the
oblique solve against the head-on `jaxdem.impact`, Thornton & Ning's undamped JKR rebound, the
energy balance, the gross-sliding limit with Thornton's adhesive cap, and the critical sticking
velocity against angle.

Cheap by construction: every oblique solve runs through the one compiled program of `LANES`
lanes that tests/test_oblique.py uses (the normal law is a traced number), the head-on
references through one Gear batch per law.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import jaxdem
from jaxdem.studies import oblique_impact

LANES = 16


def pad(x, n=LANES):
    x = np.atleast_1d(np.asarray(x, float))
    return np.concatenate([x, np.full(n - x.size, x[-1])])


def wall_of(params) -> dict:
    """A preset's binary contact as the oblique solve's sphere on a flat: radius R_eff, mass
    m_eff (density times mass_factor), the preset's target (the head-on impact's set-up)."""
    return dict(
        radius=float(params.r_eff),
        density=float(params.density) * float(params.mass_factor),
        youngs_modulus=float(params.youngs_modulus),
        poisson_ratio=float(params.poisson_ratio),
        target_youngs_modulus=float(params.target_youngs_modulus),
        target_poisson_ratio=float(params.target_poisson_ratio),
        surface_energy=float(params.surface_energy),
        alpha_d=float(params.alpha_d),
    )


def solve(speed, angle, mu, model, params, **kw):
    """Up to LANES impacts of one call; numpy outcome of the first len(speed) lanes."""
    n = np.size(speed)
    mat = {**wall_of(params), **kw}
    out = oblique_impact(pad(speed), pad(angle), pad(mu), model=model, **mat)
    return type(out)(*(np.asarray(x)[:n] for x in out))


def mass_of(params) -> float:
    """The mass of `wall_of`'s sphere (kg)."""
    return 4.0 / 3.0 * math.pi * wall_of(params)["density"] * float(params.r_eff) ** 3


def tail_depth(params, extra: dict) -> float:
    r"""The depth of DMT's van der Waals tail, $\int_0^{cz_0}2\pi wRz_0^2/(z_0 + g)^2dg$ (J), or 0
    without `separation` in `extra`."""
    if "separation" not in extra:
        return 0.0
    c = extra["cutoff"]
    w, r = float(params.surface_energy), float(params.r_eff)
    return 2.0 * math.pi * w * r * extra["separation"] * c / (1.0 + c)


LIMESTONE = jaxdem.limestone()
FLUORESCEIN = jaxdem.material("ammonium-fluorescein-silicon")


def snap_off_speed(params, detachment: str = "displacement") -> float:
    r"""Thornton & Ning's $V_s = (2W/m)^{1/2}$, $W = 7.09(w^5R^4/E^{*2})^{1/3}$ (their eq. 57 for
    a sphere on a wall), with the coefficient in closed form, $4\pi(2\pi)^{2/3}(\tfrac3{20} +
    \tfrac1{40}4^{-1/3})$: the JKR potential $U = \tfrac4{15}u^{10} - \tfrac23u^7 + \tfrac14u^4 +
    \tfrac3{20}$ at the instability $u^3 = \tfrac14$. With the force criterion the contact breaks
    at the force minimum $u^3 = \tfrac34$ instead: $U = \tfrac3{20} - \tfrac3{40}(\tfrac34)^{1/3}$,
    a coefficient 3.50."""
    u = {"displacement": 0.25, "force": 0.75}[detachment] ** (1.0 / 3.0)
    c = 4.0 * math.pi * (2.0 * math.pi) ** (2.0 / 3.0)
    c *= 4 / 15 * u**10 - 2 / 3 * u**7 + 0.25 * u**4 + 0.15
    if detachment == "displacement":
        assert round(c, 2) == 7.09
    w, r = float(params.surface_energy), float(params.r_eff)
    e_star = float(jaxdem.effective_modulus(params))
    work = c * (w**5 * r**4 / e_star**2) ** (1.0 / 3.0)
    mass = float(jaxdem.effective_mass(params))
    return math.sqrt(2.0 * work / mass)


@pytest.mark.parametrize(("model", "detachment"), [("jkr", "displacement"), ("jkr", "force"),
                                                   ("dmt", None), ("dmt-tail", None)])  # fmt: skip
def test_normal_incidence_is_the_head_on_impact(model, detachment):
    """theta = 0: capture and e as `jaxdem.impact` with the same law and material (limestone,
    alpha_d = 0.2: both captured and rebounding speeds), to Gear's tolerance; JKR with either
    detachment criterion; DMT with the van der Waals tail too, which the oblique solve crosses
    in closed form and the head-on one integrates (its v_cs, 38 mm/s against 9.1 without the
    tail, between 0.036 and 0.04)."""
    v = np.array([0.004, 0.008, 0.0095, 0.0115, 0.0135, 0.02, 0.036, 0.04, 0.1, 1.0, 5.0])
    law = jaxdem.JKRModel(detachment) if detachment else model
    extra = {"detachment": detachment} if detachment else {}
    if model == "dmt-tail":
        law, model = jaxdem.contact.DMTModel(tail=True), "dmt"
        extra = {"separation": float(LIMESTONE.separation), "cutoff": law.cutoff}
    ref = jaxdem.impact(LIMESTONE, v, law)
    out = solve(v, 0.0, 0.4, model, LIMESTONE, **extra)
    head_stuck = np.asarray(ref.status) == int(jaxdem.STUCK)
    assert np.all(out.converged)
    assert 0 < head_stuck.sum() < v.size  # the speeds straddle v_cs
    np.testing.assert_array_equal(out.stuck, head_stuck)
    e = np.asarray(ref.restitution)
    np.testing.assert_allclose(out.normal_restitution[~head_stuck], e[~head_stuck], rtol=2e-6)
    assert np.all(np.isnan(out.normal_restitution[head_stuck]))
    assert np.all(out.tangential_velocity == 0) and np.all(out.angular_velocity == 0)
    # The residual is relative to the kinetic energy in; the tail multiplies it by the energy
    # at contact over that (v_c^2/v^2, ~90 at 4 mm/s), as the solve's error is the contact's.
    amplified = 1.0 + 2.0 * tail_depth(LIMESTONE, extra) / (mass_of(LIMESTONE) * v**2)
    assert np.all(np.abs(out.energy_residual) < 1e-8 * amplified)
    if detachment == "force" or "separation" in extra:  # Gear's oblique solve does so too
        gear = solve(v, 0.0, 0.4, model, LIMESTONE, solver="gear", **extra)
        np.testing.assert_array_equal(gear.stuck, head_stuck)
        np.testing.assert_allclose(gear.normal_restitution[~head_stuck], e[~head_stuck], rtol=2e-6)
    if "separation" in extra:
        # At 30 deg the normal motion is the head-on one at V_n = |V| cos 30 (the tail acts on
        # it alone); the energies count from the range's edge: E_in the kinetic energy there.
        tilted = solve(v, 30.0, 0.4, model, LIMESTONE, **extra)
        head = jaxdem.impact(LIMESTONE, v * math.cos(math.radians(30.0)), law)
        stuck = np.asarray(head.status) == int(jaxdem.STUCK)
        np.testing.assert_array_equal(tilted.stuck, stuck)
        e30 = np.asarray(head.restitution)[~stuck]
        np.testing.assert_allclose(tilted.normal_restitution[~stuck], e30, rtol=2e-6)
        kinetic = 0.5 * mass_of(LIMESTONE) * v**2
        np.testing.assert_allclose(tilted.energy_initial, kinetic, rtol=1e-12)
        amplified = 1.0 + tail_depth(LIMESTONE, extra) / kinetic
        assert np.all(np.abs(tilted.energy_residual) < 1e-8 * amplified)
        assert np.all(tilted.converged)


@pytest.mark.parametrize("detachment", ["displacement", "force"])
def test_undamped_jkr_rebound_of_thornton_ning(detachment):
    """Ammonium fluorescein on silicon, undamped JKR at normal incidence: captured below V_s,
    else e = (1 - V_s^2/V^2)^{1/2} (Thornton & Ning 1998, eqs. 54 and 57; with the force
    criterion the same balance with the snap-off work at the force minimum, `snap_off_speed`);
    the snap-off work is the energy lost."""
    vs = snap_off_speed(FLUORESCEIN, detachment)
    ratio = np.array([0.5, 0.9, 0.99, 1.01, 1.1, 1.5, 3.0, 10.0])
    out = solve(ratio * vs, 0.0, 0.0, "jkr", FLUORESCEIN, detachment=detachment)
    assert np.all(out.converged)
    np.testing.assert_array_equal(out.stuck, ratio < 1)
    free = ratio > 1
    e = np.sqrt(1.0 - 1.0 / ratio[free] ** 2)
    np.testing.assert_allclose(out.normal_restitution[free], e, rtol=1e-7, atol=1e-8)
    work = 0.5 * float(jaxdem.effective_mass(FLUORESCEIN)) * vs**2
    np.testing.assert_allclose(out.energy_adhesion[free], work, rtol=1e-7)


@pytest.mark.parametrize("model", ["jkr", "dmt"])
def test_no_energy_gain_undamped(model):
    """Undamped, any mu, angle and spin: no impact ends with more kinetic energy (translation +
    rotation) than it came with: the adhesive work returns (DMT) or is lost at the snap-off
    (JKR), and the tangential work is a loss."""
    rng = np.random.default_rng(7)
    vs = snap_off_speed(FLUORESCEIN)
    angle = rng.uniform(2.0, 88.0, LANES)
    vn = vs * np.exp(rng.uniform(np.log(1.05), np.log(20.0), LANES))  # all rebound
    speed = vn / np.cos(np.radians(angle))
    mu = rng.uniform(0.0, 1.0, LANES)
    omega0 = rng.uniform(-1.0, 1.0, LANES) * speed / float(FLUORESCEIN.r_eff)
    out = solve(speed, angle, mu, model, FLUORESCEIN, omega0=omega0)
    assert np.all(out.converged) and not np.any(out.stuck)
    assert np.all(out.energy_final <= out.energy_initial * (1.0 + 1e-10))
    assert np.all(out.energy_friction >= -1e-10 * out.energy_initial)
    assert np.all(np.abs(out.energy_residual) < 1e-8)
    if model == "dmt":  # conservative normal law: e = 1 exactly
        np.testing.assert_allclose(out.normal_restitution, 1.0, rtol=1e-7)


def test_gross_sliding_with_the_adhesive_cap():
    r"""Large angles, undamped JKR: the contact slides through the impact, so the tangential
    impulse is $\mu\int(F_{ne} + 2F_{po})\,dt = \mu[m(1+e)V_n + 2F_{po}t_c]$ (the elastic force's
    impulse is the normal one; $F_{po} = \tfrac32\pi wR$), the rigid-body limit with Thornton's
    cap; the spin follows from $I\Delta\omega = -R\,\Delta(mV_t)$."""
    vs = snap_off_speed(FLUORESCEIN)
    angle = np.array([80.0, 84.0, 87.0, 89.0])
    speed = 3.0 * vs / np.cos(np.radians(angle))  # V_n = 3 V_s
    mu = 0.3
    out = solve(speed, angle, mu, "jkr", FLUORESCEIN)
    assert np.all(out.converged) and np.all(out.sliding) and not np.any(out.stuck)
    m = float(jaxdem.effective_mass(FLUORESCEIN))
    r = float(FLUORESCEIN.r_eff)
    pull_off = 1.5 * math.pi * float(FLUORESCEIN.surface_energy) * r
    vn, vt = speed * np.cos(np.radians(angle)), speed * np.sin(np.radians(angle))
    impulse = mu * (m * (1.0 + out.normal_restitution) * vn + 2.0 * pull_off * out.contact_time)
    np.testing.assert_allclose(vt - out.tangential_velocity, impulse / m, rtol=2e-3)
    np.testing.assert_allclose(out.angular_velocity, impulse / (0.4 * m * r), rtol=2e-3)
    # The adhesive term is a real part of it (a Hertz cap would miss it).
    assert np.all(
        2.0 * pull_off * out.contact_time > 0.05 * m * (1.0 + out.normal_restitution) * vn
    )


def test_capture_rolls_and_refusals():
    """A captured particle keeps u + jw (the angular momentum about the contact point); the
    inputs that make no sense are refused naming the parameter (a van der Waals tail but for
    DMT's, a range or cut-off not > 0)."""
    vs = snap_off_speed(FLUORESCEIN)
    out = solve([0.5 * vs, 0.8 * vs], [40.0, 70.0], 0.5, "jkr", FLUORESCEIN)
    assert np.all(out.stuck) and np.all(out.converged)
    assert np.all(np.isnan(out.tangential_restitution))
    vt = np.array([0.5, 0.8]) * vs * np.sin(np.radians([40.0, 70.0]))
    r = float(FLUORESCEIN.r_eff)
    np.testing.assert_allclose(out.tangential_velocity + 0.4 * r * out.angular_velocity, vt,
                               rtol=1e-9)  # fmt: skip
    mat = wall_of(FLUORESCEIN)
    with pytest.raises(ValueError, match="model"):
        oblique_impact(1.0, 30.0, 0.3, model="tomas", **mat)
    with pytest.raises(ValueError, match="surface_energy"):
        oblique_impact(1.0, 30.0, 0.3, model="jkr", **{**mat, "surface_energy": 0.0})
    with pytest.raises(ValueError, match="surface_energy"):
        oblique_impact(1.0, 30.0, 0.3, **mat)  # Hertz-Tsuji takes no w
    for model, bad in (("jkr", {"separation": 4e-10}), ("dmt", {"separation": 0.0}),
                       ("dmt", {"separation": 4e-10, "cutoff": -1.0})):  # fmt: skip
        with pytest.raises(ValueError, match=next(iter(bad)) if model == "jkr" else list(bad)[-1]):
            oblique_impact(1.0, 30.0, 0.3, model=model, **{**mat, **bad})
    mat.pop("alpha_d")
    with pytest.raises(ValueError, match="restitution"):
        oblique_impact(1.0, 30.0, 0.3, model="dmt", restitution=0.9, **mat)


def test_critical_sticking_velocity_against_angle():
    """v_cs(theta) by bisection: at theta = 0 the head-on `jaxdem.critical_sticking_velocity`
    (limestone, JKR) within the tolerances; at every angle v_cs(0)/cos(theta), since the normal
    motion does not feel the tangential one. (mu = 0 keeps the 18 solves cheap; that the capture
    does not depend on mu is the first test's, at mu = 0.4.)"""
    rtol = 1e-3
    angles = np.linspace(0.0, 75.0, LANES)
    mat = wall_of(LIMESTONE)
    w = mat.pop("surface_energy")
    res = jaxdem.oblique_critical_sticking_velocity(
        angles, 0.0, model="jkr", surface_energy=w, rtol=rtol, **mat
    )
    ref = jaxdem.critical_sticking_velocity(LIMESTONE, "jkr", rtol=rtol)
    assert np.all(np.asarray(res.valid))
    v = np.asarray(res.v_cs)
    assert np.all(np.asarray(res.upper) / np.asarray(res.lower) <= 1.0 + rtol)
    assert v[0] == pytest.approx(float(ref.v_cs), rel=2 * rtol)
    np.testing.assert_allclose(v * np.cos(np.radians(angles)), v[0], rtol=2 * rtol)
