"""The oblique impact (issue 33, first slice) against the closed forms of the Chung & Ooi suite.

Cheap by construction: every batched case runs through one compiled program of `LANES` lanes
(inputs padded by repeating the last case), the gradient and the property test through the
scalar one.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jaxdem.contact import (
    TangentialLaw,
    adhesive_limit,
    dmt_pull_off,
    effective_shear_modulus,
    jkr_pull_off,
    mindlin_stiffness,
    tangential_force_rate,
)
from jaxdem.paper import _chung_ooi as co
from jaxdem.studies import oblique_impact, oblique_impact_components

LANES = 16


def batch(vn, vt, mu, *, law=None, **kw):
    """Solve up to LANES impacts in one call of the shared compiled program; numpy outcome."""
    cols = {"vn": vn, "vt": vt, "mu": mu, **{k: v for k, v in kw.items() if np.ndim(v)}}
    n = max(np.size(v) for v in cols.values())
    assert n <= LANES

    def pad(x):
        x = np.broadcast_to(np.asarray(x, float), (n,))
        return np.concatenate([x, np.full(LANES - n, x[-1])])

    arrays = {k: pad(v) for k, v in cols.items()}
    scalars = {k: v for k, v in kw.items() if not np.ndim(v)}
    out = oblique_impact_components(
        arrays.pop("vn"),
        arrays.pop("vt"),
        arrays.pop("mu"),
        tangential=law,
        **arrays,
        **scalars,
    )
    return type(out)(*(np.asarray(x)[:n] for x in out))


def wall(name, radius, **kw):
    return {**co.material(name), "radius": radius, **kw}


@pytest.mark.parametrize(
    ("solver", "program"),
    [("diffrax", "_oblique._solve_batch_jit"), ("gear", "_oblique_gear._solve_gear_jit")],
)
def test_a_batch_runs_in_its_lane_bucket(monkeypatch, solver, program):
    """5 impacts reach the compiled solve padded to their lane bucket, 16 lanes, with copies of
    the last lane, discarded afterwards (`in_lane_bucket`: batches of 5 to 16 share one
    compiled program): their outcome has 5 lanes, bit for bit the same impacts' lanes of a
    batch of 16."""
    import importlib

    module, name = program.split(".")
    module = importlib.import_module(f"jaxdem.integrate.{module}")
    real, lanes = getattr(module, name), []

    def spy(p, *rest):
        lanes.append(np.shape(p.u0))
        return real(p, *rest)

    monkeypatch.setattr(module, name, spy)
    theta = np.radians([10.0, 25.0, 40.0, 55.0, 70.0])
    kw = dict(restitution=0.9, solver=solver, **wall("steel", 1e-3))
    five = oblique_impact_components(np.cos(theta), np.sin(theta), 0.3, **kw)
    sixteen = oblique_impact_components(
        np.resize(np.cos(theta), 16), np.resize(np.sin(theta), 16), 0.3, **kw
    )
    assert lanes == [(16,), (16,)]
    for name, a, b in zip(five._fields, five, sixteen, strict=True):
        assert np.shape(a) == (5,), name
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b)[:5], err_msg=name)


# ----------------------------------------------------------------------------------------------
# Tests 1-3: the normal impact.


@pytest.fixture(scope="module")
def hertz_cases():
    """Test 1 (two spheres as one on a wall of the same material: R/2, 4 rho) and test 2."""
    cases = []
    for name in co.TESTS[1]["materials"]:
        m = co.material(name)
        r, rho = co.pair_as_wall(0.01, m["density"])
        cases.append(
            (20.0, dict(m, radius=r, density=rho, target_youngs_modulus=m["youngs_modulus"]))
        )
    for name in co.TESTS[2]["materials"]:
        cases.append((0.2, wall(name, 0.1)))
    keys = ("youngs_modulus", "poisson_ratio", "density", "radius", "target_youngs_modulus")
    cols = {k: [c[1].get(k, math.inf) for c in cases] for k in keys}
    out = batch([c[0] for c in cases], 0.0, 0.3, **cols)
    return cases, out


def test_hertz_closed_forms(hertz_cases):
    """Tests 1-2: max overlap, peak force and contact time of the elastic Hertz impact."""
    cases, out = hertz_cases
    for i, (v, c) in enumerate(cases):
        mass = 4.0 / 3.0 * math.pi * c["density"] * c["radius"] ** 3
        e2 = c.get("target_youngs_modulus", math.inf)
        nu = c["poisson_ratio"]
        e_eff = 1.0 / (
            (1 - nu**2) / c["youngs_modulus"] + (0.0 if math.isinf(e2) else (1 - nu**2) / e2)
        )
        args = (mass, c["radius"], e_eff, v)
        assert out.max_overlap[i] == pytest.approx(co.hertz_max_overlap(*args), rel=1e-8)
        assert out.max_elastic_force[i] == pytest.approx(co.hertz_max_force(*args), rel=1e-8)
        assert out.contact_time[i] == pytest.approx(co.hertz_contact_time(*args), rel=1e-8)
        assert out.normal_restitution[i] == pytest.approx(1.0, abs=1e-8)


def test_restitution_reproduced():
    """Test 3: the restitution set (alpha_d by the exact inverse) is what comes out."""
    es = np.array(co.TESTS[3]["restitution"])
    out = batch(3.9, 0.0, 0.0, restitution=es, **wall("aluminium-oxide", 2.5e-3))
    np.testing.assert_allclose(out.normal_restitution, es, rtol=1e-7)
    assert np.all(out.converged)


def test_head_on_matches_jaxdem_impact():
    """theta = 0, no spin: e as jaxdem.impact's elastic Hertz-Tsuji law gives for the same
    set-up (sphere on a wall of its own material, no adhesion), to Gear's tolerance."""
    import jaxdem

    m = co.material("aluminium-oxide")
    alpha = float(jaxdem.damping_from_restitution(0.7))
    p = jaxdem.sphere_on_wall(jaxdem.limestone(adhesion_force=0.0, alpha_d=alpha, **m), 2.5e-3)
    ref = jaxdem.impact(p, 3.9, "elastic")
    out = batch(3.9, 0.0, 0.3, alpha_d=alpha, target_youngs_modulus=m["youngs_modulus"],
                **wall("aluminium-oxide", 2.5e-3))  # fmt: skip
    assert out.normal_restitution[0] == pytest.approx(float(ref.restitution), rel=1e-6)
    assert out.max_overlap[0] == pytest.approx(float(ref.max_overlap), rel=1e-6)
    assert out.tangential_velocity[0] == 0.0 and out.angular_velocity[0] == 0.0


# ----------------------------------------------------------------------------------------------
# Tests 4-7: oblique.


@pytest.fixture(scope="module")
def test4():
    """Test 4 at the angles above the rigid-body sliding threshold (32.5 deg), both materials."""
    angles = np.array([40.0, 50.0, 60.0, 70.0, 80.0, 85.0])
    th = np.radians(np.concatenate([angles, angles]))
    cols = {k: np.repeat([co.material(n)[k] for n in co.TESTS[4]["materials"]], len(angles))
            for k in ("youngs_modulus", "poisson_ratio", "density")}  # fmt: skip
    out = batch(3.9 * np.cos(th), 3.9 * np.sin(th), 0.092, restitution=0.98, radius=2.5e-3, **cols)
    return th, out


def test_gross_sliding_limits(test4):
    """Test 4: e_t = 1 - mu(1+e)/tan(theta), R omega' = 2.5 mu(1+e) V_n above the threshold.

    Within 2e-4 relative: a compliant contact sticks for an instant at first contact (the
    Tsuji term makes the cap grow as delta^(1/4)) and its force tracks the cap with the elastic
    lag of k_t; both shrink as the angle leaves the threshold. (Near and below the threshold
    the compliance changes the answer at order one: not a rigid-body comparison.)"""
    th, out = test4
    vn = 3.9 * np.cos(th)
    rigid = co.rigid_oblique(vn, 3.9 * np.sin(th), 0.0, 0.092, 0.98)
    assert np.all(rigid.sliding) and np.all(out.sliding)
    np.testing.assert_allclose(out.tangential_restitution, 1 - 0.092 * 1.98 / np.tan(th), rtol=2e-4)
    np.testing.assert_allclose(out.angular_velocity * 2.5e-3, rigid.rolling_velocity, rtol=2e-4)
    np.testing.assert_allclose(out.normal_restitution, 0.98, rtol=1e-7)


def test_sliding_regime_normalised(test4):
    """Test 5 (V_n = 5 m/s, mu = 0.3, e = 1): V'_c/(mu V_n) = V_t/(mu V_n) - 7 and
    R omega'/(mu V_n) = 5 in gross sliding; and test 6 (V_t = 0, spin R omega0 = V_n tan
    theta): V'_c/V_c = 1 - 3.5 mu (1+e)/tan(theta) when that is >= 0."""
    vt5 = np.array([15.0, 30.0, 70.0])
    x6 = np.array([0.2, 0.5, 0.8])  # 3.5 mu (1+e) / tan(theta)
    tan6 = 3.5 * 0.4 * 1.5 / x6
    mats = co.TESTS[5]["materials"] * 3 + co.TESTS[6]["materials"] * 3
    cols = {
        k: [co.material(n)[k] for n in mats] for k in ("youngs_modulus", "poisson_ratio", "density")
    }
    vn = np.r_[np.full(6, 5.0), np.full(6, 0.2)]
    vt = np.r_[np.repeat(vt5, 2), np.zeros(6)]
    w0 = np.r_[np.zeros(6), np.repeat(0.2 * tan6 / 0.1, 2)]
    out = batch(vn, vt, np.r_[np.full(6, 0.3), np.full(6, 0.4)], omega0=w0,
                restitution=np.r_[np.ones(6), np.full(6, 0.5)],
                radius=np.r_[np.full(6, 1e-5), np.full(6, 0.1)], **cols)  # fmt: skip
    vc5 = out.tangential_velocity[:6] - 1e-5 * out.angular_velocity[:6]
    np.testing.assert_allclose(vc5 / (0.3 * 5), np.repeat(vt5, 2) / 1.5 - 7, rtol=1e-4)
    np.testing.assert_allclose(1e-5 * out.angular_velocity[:6] / 1.5, 5.0, rtol=1e-4)
    # Test 6 (e = 0.5): the friction impulse is mu times the compressive normal impulse, and
    # jaxdem's Hertz-Tsuji force (unclipped, as the head-on law) ends with a tensile tail, so
    # int F_n+ dt exceeds m(1+e)V_n (by 3.3 % at e = 0.5); the rigid-body Delta V_c is a
    # lower bound, reached to that excess.
    ratio = (1 - out.contact_point_velocity_ratio[6:]) / np.repeat(x6, 2)
    assert np.all((ratio > 1.0) & (ratio < 1.04)), ratio
    assert np.all(out.sliding)


def test_no_slip_exact():
    """Test 7: contact points moving together (V_c = 0) stay so: V'_t = V_t, omega' = omega0,
    exactly (the two spheres' relative problem is this one: no tangential force ever acts)."""
    w0 = np.array([2.0, -3.0])
    out = batch(0.2, 0.1 * w0, 0.4, omega0=w0, restitution=0.5,
                **wall("aluminium-alloy", 0.1))  # fmt: skip
    vt, w = co.no_slip_answer(0.1 * w0, w0)
    assert np.array_equal(out.tangential_velocity, vt)
    assert np.array_equal(out.angular_velocity, w)
    np.testing.assert_allclose(out.normal_restitution, 0.5, rtol=1e-7)


# ----------------------------------------------------------------------------------------------
# The tangential stiffness ratio s (k_t = s 8G*a).


def test_stiffness_ratio_changes_the_stick_regime_only():
    """Test 4's alumina, e = 1, mu = 0.092, at s = 0.5, 1, 2: in gross sliding (60, 80 deg) e_t
    is the rigid-body 1 - 2 mu/tan(theta) whatever s (the force is the cap there); at 5 and
    10 deg, where the contact sticks and micro-slips, s changes e_t at order one. And the
    problem depends on k_t only through s G*/E* (the dimensionless stiffness 7.5 s G*/E*): on a
    rigid plane G*/E* = (1-nu)/(2(2-nu)), 1/4 at nu = 0 and 3/16 at nu = 0.4, so s = 0.75 at
    nu = 0 is s = 1 at nu = 0.4, to rounding."""
    angles, ratios = np.array([5.0, 10.0, 60.0, 80.0]), np.array([0.5, 1.0, 2.0])
    th = np.r_[np.repeat(angles, 3), 10.0, 10.0, 20.0, 20.0]
    s = np.r_[np.tile(ratios, 4), 0.75, 1.0, 0.75, 1.0]
    nu = np.r_[np.full(12, 0.23), 0.0, 0.4, 0.0, 0.4]
    rad = np.radians(th)
    out = batch(3.9 * np.cos(rad), 3.9 * np.sin(rad), 0.092, stiffness_ratio=s, poisson_ratio=nu,
                radius=2.5e-3, density=4000.0, youngs_modulus=3.8e11)  # fmt: skip
    assert np.all(out.converged)
    e_t = out.tangential_restitution[:12].reshape(4, 3)
    sliding = out.sliding[:12].reshape(4, 3)
    assert np.all(sliding[2:]) and not np.any(sliding[:2])
    closed = 1 - 2 * 0.092 / np.tan(np.radians(angles[2:]))
    np.testing.assert_allclose(e_t[2:], np.repeat(closed[:, None], 3, 1), rtol=1e-8)
    assert np.all(np.abs(np.diff(e_t[:2], axis=1)) > 0.05), e_t[:2]
    np.testing.assert_allclose(out.tangential_restitution[[12, 14]],
                               out.tangential_restitution[[13, 15]], rtol=1e-10)  # fmt: skip


def test_stiffness_ratio_matched_no_slip_reverses_the_contact_point():
    r"""No slip (mu = 1e3), e = 1, the total-displacement law $F_t = -k_t\xi$: then
    $\ddot\xi = -(1+1/j)k_t\xi/m$, and the normal motion's sensitivity to its speed,
    $w = \partial\delta/\partial V_n$, obeys $m\ddot w = -k_n'w$ with $k_n' = dF_n/d\delta
    = 2E^*a$ and the same start ($w = 0$, $\dot w = 1$). So where $(1+1/j)\,s\,8G^*a = 2E^*a$,
    i.e. $s = E^*/(14G^*)$ (0.328 for alumina on a rigid plane), $V_c(t) = V_{c0}\dot w$, and by
    Hertz's scaling ($\delta = V_n^{4/5}f(tV_n^{1/5})$) $\dot w = -1$ at the end: the contact
    point leaves with $V'_c = -V_c$ exactly (Maw, Barber & Fawcett 1976's no-slip limit, their
    stiffness ratio matched); at twice that s it does not."""
    nu = 0.23
    matched = 2 * (2 - nu) / (14 * (1 - nu))  # E*/(14 G*), rigid plane
    th = np.radians(np.tile([5.0, 10.0, 30.0], 2))
    s = np.repeat([matched, 2 * matched], 3)
    out = batch(3.9 * np.cos(th), 3.9 * np.sin(th), 1e3, stiffness_ratio=s, law="mindlin-total",
                poisson_ratio=nu, radius=2.5e-3, density=4000.0, youngs_modulus=3.8e11)  # fmt: skip
    assert np.all(out.converged) and np.all(out.n_phases == 3)  # stick, turn, end: no slip
    np.testing.assert_allclose(out.contact_point_velocity_ratio[:3], -1.0, rtol=1e-6)
    assert np.all(np.abs(out.contact_point_velocity_ratio[3:] + 1) > 0.1)


def test_stiffness_ratio_refused():
    with pytest.raises(ValueError, match="stiffness_ratio"):
        oblique_impact(1.0, 30.0, 0.3, stiffness_ratio=0.0, **wall("steel", 1e-3))


# ----------------------------------------------------------------------------------------------
# Energy, derivatives, refusals.


def energy_grid(law):
    th = np.radians(np.tile([2.0, 10.0, 25.0, 45.0, 70.0, 80.0, 86.0, 89.5], 2))
    nu = np.repeat([0.0, 0.45], 8)
    out = batch(np.cos(th), np.sin(th), 0.3, radius=1e-3, density=2500.0,
                youngs_modulus=7e10, poisson_ratio=nu, law=law)  # fmt: skip
    assert np.all(out.converged)
    assert np.all(np.abs(out.energy_residual) < 1e-7)  # closes to the tolerance (1e-10 a step)
    return out


@pytest.mark.parametrize("law", ["mindlin-rescaled", "linear-history"])
def test_no_energy_gain(law):
    """e = 1, no damping: at no angle (2-89.5 deg) and Poisson ratio (0, 0.45) does an impact
    end with more kinetic energy (translation + rotation) than it started with."""
    out = energy_grid(law)
    assert np.all(out.energy_final <= out.energy_initial * (1 + 1e-9))
    assert np.all(out.energy_friction >= -1e-9 * out.energy_initial)


def test_total_mindlin_creates_energy():
    """The total-displacement law F_t = -k_t(a) xi is no potential's force: while it sticks
    on loading the stiffening spring does the work F_t^2 (da/dt)/(2 a k_t) that no normal force
    pays for, so near-normal impacts end with more kinetic energy than they started with
    (the failure the issue names; the rescaled law was introduced against it)."""
    out = energy_grid("mindlin-total")
    gain = out.energy_final / out.energy_initial - 1
    assert np.max(gain) > 1e-4
    assert np.all(gain[np.r_[4:8, 12:16]] <= 1e-9)  # gross sliding (70-89.5 deg): no gain


#: The derivatives' lanes: (theta deg, mu, e). Lane 0 has stick, slip and re-stick phases;
#: 1-4 slide grossly with e = 1, 5-7 with e = 0.98. (A rolling impact of 7 phases, 45 deg and
#: mu = 0.3, has noise of 1e-9 in e_t: central differences agree with its derivative to 5e-5
#: at best, at h = 1e-4.)
LANES_D = np.array(
    [(20, 0.092, 0.98)]
    + [(a, 0.092, 1.0) for a in (50, 60, 70, 80)]
    + [(a, 0.092, 0.98) for a in (60, 70, 80)]
)


@pytest.fixture(scope="module")
def derivatives():
    """Per lane, the Jacobian of (e_t, omega', e) w.r.t. (theta, mu, the set restitution), test
    4's alumina at 3.9 m/s, twice from one `jax.linearize` (one program): forward (the jvp along
    each input) and reverse (its transpose, as `jax.grad`/`jax.vjp` use it, for the cotangent
    of each output); and central differences along theta and mu (the batch program). Each
    (lanes, output, input)."""
    th, mu, e = (np.concatenate([c, np.full(LANES - len(c), c[-1])]) for c in LANES_D.T)
    n = len(LANES_D)
    material = wall("aluminium-oxide", 2.5e-3)

    def f(th, mu, e):
        o = oblique_impact(3.9, th, mu, restitution=e, **material)
        return o.tangential_restitution, o.angular_velocity, o.normal_restitution

    @jax.jit
    def jacobians(th, mu, e):
        out, lin = jax.linearize(f, th, mu, e)
        one, zero = jnp.ones_like(th), jnp.zeros_like(th)
        units = [(one, zero, zero), (zero, one, zero), (zero, zero, one)]
        fwd = jnp.stack([jnp.stack(lin(*u)) for u in units], -1)
        transpose = jax.linear_transpose(lin, th, mu, e)
        rev = jnp.stack([jnp.stack(transpose(u)) for u in units])
        # (output, lanes), (output, lanes, input), (output, input, lanes)
        return jnp.stack(out), fwd, rev

    # The last lane (padding) has a negative friction, which the traced checks cannot refuse:
    # it must come out NaN, derivatives too, and leave the other lanes as they are.
    out, fwd, rev = jacobians(jnp.asarray(th), jnp.asarray(mu).at[-1].set(-0.1), jnp.asarray(e))
    fwd, rev = np.moveaxis(np.asarray(fwd), 1, 0), np.moveaxis(np.asarray(rev), 2, 0)
    fd = []
    for dth, dmu in ((1e-4, 0.0), (0.0, 1e-6)):
        hi = np.asarray(f(th[:n] + dth, mu[:n] + dmu, e[:n]))
        lo = np.asarray(f(th[:n] - dth, mu[:n] - dmu, e[:n]))
        fd.append((hi - lo).T / (2 * (dth + dmu)))
    bad = (np.asarray(out)[:, -1], fwd[-1], rev[-1])
    return fwd[:n], rev[:n], np.stack(fd, -1), bad


def test_derivatives_against_central_differences(derivatives):
    """d(e_t, omega')/d(theta, mu), forward and reverse mode, against central differences; the
    reverse mode (the transpose of the derivative rule's Jacobian columns) equals the forward."""
    fwd, rev, fd, _ = derivatives
    np.testing.assert_allclose(fwd[:, :2, :2], fd[:, :2], rtol=1e-5)
    np.testing.assert_allclose(rev, fwd, rtol=1e-12, atol=0)


def test_the_restitution_follows_the_set_one(derivatives):
    """The normal restitution is the set one (Antypov & Elliott's exact inverse), so its
    derivative along it is 1 and along theta and mu 0, both modes. The damping's sensitivity
    concentrates at the contact's ends, where the Tsuji term's derivative is singular: the
    chain's tangents, integrated beside the flow under its step control, resolve it (before,
    differentiated along the primal's steps, it came out about 900)."""
    fwd, rev, _, _ = derivatives
    for jac in (fwd, rev):
        np.testing.assert_allclose(jac[:, 2, 2], 1.0, rtol=1e-6)
        np.testing.assert_allclose(jac[:, 2, :2], 0.0, atol=1e-6)


def test_reverse_mode_gross_sliding_closed_form(derivatives):
    """Gross sliding, rigid-body closed form: e_t = 1 - mu(1+e)/tan(theta) and
    R omega' = 2.5 mu (1+e) V cos(theta), so d e_t/d mu = -(1+e)/tan(theta) and
    d omega'/d theta = -2.5 mu (1+e) V sin(theta)/R (times pi/180: theta in degrees). Exact
    for e = 1 (to 1e-7: the solve's tolerance, 1e-10 on the state, carried through the located
    events); with Tsuji damping (e = 0.98) the friction impulse is mu int F_n+ dt, larger than
    mu m(1+e)V_n by the normal force's tensile tail (docs/model.md §9.2): 3.5e-5 to 4e-5 here."""
    _, rev, _, _ = derivatives
    d_mu, d_th = rev[:, 0, 1], rev[:, 1, 0]
    th, mu, e = LANES_D[1:].T
    rad = np.radians(th)
    closed_mu = -(1 + e) / np.tan(rad)
    closed_th = -2.5 * mu * (1 + e) * 3.9 * np.sin(rad) / 2.5e-3 * np.pi / 180
    np.testing.assert_allclose(d_mu[1:5], closed_mu[:4], rtol=2e-7)
    np.testing.assert_allclose(d_th[1:5], closed_th[:4], rtol=2e-7)
    for got, want in ((d_mu[5:], closed_mu[4:]), (d_th[5:], closed_th[4:])):
        excess = got / want - 1
        assert np.all((excess > 0) & (excess < 5e-5)), excess


def test_an_input_out_of_range_under_jit_is_nan(derivatives):
    """Under `jit` the checks see no values: a lane with a negative friction comes out NaN, and
    so do its derivatives in both modes (the head-on `impact`'s `input` mark), never a plausible
    number (it gave e_t = 1.35 and 28 % more kinetic energy than it started with)."""
    out, fwd, rev = derivatives[3]
    assert np.all(np.isnan(out)) and np.all(np.isnan(fwd)) and np.all(np.isnan(rev))


def test_refusals():
    kw = wall("steel", 1e-3)
    with pytest.raises(ValueError, match="friction"):
        oblique_impact(1.0, 30.0, -0.1, **kw)
    for bad in (90.0, -1.0, 120.0):
        with pytest.raises(ValueError, match="angle"):
            oblique_impact(1.0, bad, 0.3, **kw)
    with pytest.raises(ValueError, match="restitution"):
        oblique_impact(1.0, 30.0, 0.3, restitution=1.5, **kw)
    with pytest.raises(ValueError, match="speed"):
        oblique_impact(0.0, 30.0, 0.3, **kw)
    with pytest.raises(ValueError, match="kinetic energy m V_n\\^2 of normal_velocity"):
        oblique_impact(1e-150, 30.0, 0.3, **kw)  # m V_n^2 ~ 1e-305 J: the energies underflow
    with pytest.raises(ValueError, match="tangential law"):
        TangentialLaw(name="coulomb")
    with pytest.raises(ValueError, match="reference_radius is a parameter of 'linear-history'"):
        TangentialLaw(reference_radius=1e-4)  # the Mindlin laws follow a, not a_ref
    with pytest.raises(ValueError, match="not both"):
        oblique_impact(1.0, 30.0, 0.3, restitution=0.9, alpha_d=0.1, **kw)


def test_tangential_pieces():
    """k_t = 8 G* a with 1/G* = (2-nu1)/G1 + (2-nu2)/G2 (rigid: 0); the caps and pull-offs."""
    g = 70e9 / (2 * 1.3)
    assert float(effective_shear_modulus(70e9, 0.3, math.inf, 0.3)) == pytest.approx(g / 1.7)
    assert float(effective_shear_modulus(70e9, 0.3, 70e9, 0.3)) == pytest.approx(g / 3.4)
    assert float(mindlin_stiffness(2.0, 3.0)) == 48.0
    # At JKR pull-off (F_ne = -F_po) Thornton's cap is mu F_po: 1.5 pi w R*.
    f_po = float(jkr_pull_off(0.1, 1e-6))
    assert f_po == pytest.approx(1.5 * math.pi * 0.1e-6)
    assert float(adhesive_limit(0.3, -f_po, f_po)) == pytest.approx(0.3 * f_po)
    assert float(dmt_pull_off(0.1, 1e-6)) == pytest.approx(2 * math.pi * 0.1e-6)
    # Total law in rate form: d(-k xi)/dt with k proportional to a.
    assert float(tangential_force_rate(2.0, 5.0, 1.0, 0.5, 1.0, 1.0)) == pytest.approx(-5.0 + 1.0)
    assert float(tangential_force_rate(2.0, 5.0, 1.0, 0.5, 0.0, 1.0)) == -5.0


@settings(max_examples=4, deadline=None, derandomize=True)
@given(
    theta=st.floats(0.0, 89.0),
    mu=st.floats(0.0, 1.0),
    speed=st.floats(0.01, 20.0),
)
def test_property_physical_range(theta, mu, speed):
    """Any (theta, mu, V), e = 1, no spin: no kinetic energy is created, the angular momentum
    about the contact point is conserved (V_t + j R omega, the tangential force acts there),
    and so e_t lies in its physical range [(1-j)/(1+j), 1] = [3/7, 1]: with u + jw = V_t fixed,
    a passive tangential contact (u^2 + j w^2 <= V_t^2) leaves 0 <= w <= 2V_t/(1+j)."""
    th = math.radians(theta)
    vt = speed * math.sin(th)
    out = batch(speed * math.cos(th), vt, mu, **wall("glass", 1e-3))
    assert out.converged[0]
    assert out.energy_final[0] <= out.energy_initial[0] * (1 + 1e-9)
    assert out.energy_friction[0] >= -1e-9 * out.energy_initial[0]
    momentum = out.tangential_velocity[0] + 0.4 * 1e-3 * out.angular_velocity[0]
    assert momentum == pytest.approx(vt, rel=1e-9, abs=1e-12 * speed)
    if theta > 0:
        assert 3.0 / 7.0 - 1e-9 <= out.tangential_restitution[0] <= 1.0 + 1e-9


@pytest.mark.parametrize("solver", ["diffrax", "gear"])
def test_float32_decides_what_float64_decides(solver):
    """With JAX's x64 mode off the solve runs in float32 (its dimensionless form keeps the numbers
    of order one; the guards arm at `ARM_32`, above their rounding). On test 4's angles, above and
    below the sliding threshold, every impact it calls converged decides sliding and capture as
    float64 does, with e_t, omega' and e within 3e-4 of it (diffrax; measured: up to 1.1e-4, at
    10 deg) and 1e-4 (Gear). An impact whose stick-slip sequence float32 cannot follow is marked
    unconverged, never returned as converged (the diffrax chain, docs/model.md §9.8); Gear's
    fixed steps converge on every lane here, as on all of a random box of 384 impacts (§9.11)."""
    angles = np.array([10.0, 25.0, 40.0, 60.0, 85.0])
    th = np.radians(angles)
    m = co.material(co.TESTS[4]["materials"][0])
    kw = dict(restitution=0.98, radius=2.5e-3, solver=solver)
    kw |= {k: m[k] for k in ("youngs_modulus", "poisson_ratio", "density")}
    tol = 1e-4 if solver == "gear" else 3e-4
    out64 = oblique_impact_components(3.9 * np.cos(th), 3.9 * np.sin(th), 0.092, **kw)
    with jax.enable_x64(False):
        vn, vt = (jnp.asarray(3.9 * f(th), jnp.float32) for f in (np.cos, np.sin))
        out32 = oblique_impact_components(vn, vt, 0.092, **kw)
    assert out32.tangential_restitution.dtype == jnp.float32
    assert bool(np.all(out64.converged))
    assert not out64.sliding[0] and out64.sliding[-1]  # both regimes are in the test
    ok = np.asarray(out32.converged)
    assert ok.all() if solver == "gear" else ok.sum() >= 4, ok
    np.testing.assert_array_equal(np.asarray(out32.sliding)[ok], np.asarray(out64.sliding)[ok])
    for field, rtol in (("tangential_restitution", tol), ("angular_velocity", tol),
                        ("normal_restitution", 1e-4)):  # fmt: skip
        a, b = np.asarray(getattr(out32, field))[ok], np.asarray(getattr(out64, field))[ok]
        np.testing.assert_allclose(a, b, rtol=rtol, err_msg=field)
    # The adhesive laws (the same compiled solves: the normal law is traced): at 0.2 m/s, w =
    # 5 J/m^2, the pull-off force is ~1 % of the peak normal force; one captured lane (JKR at
    # 2 mm/s, 10 deg: this sphere's JKR sticking velocity is 2-5 mm/s); DMT with the van der
    # Waals tail at 3 mm/s, where the lane of 85 deg (V_n 0.26 mm/s) is captured (closer to its
    # v_cs, the climb out of the tail amplifies the error of the contact's rebound).
    kw = kw | dict(restitution=None, alpha_d=0.0144, surface_energy=5.0)
    captured = {
        "dmt": [False] * 5,
        "jkr": [True] + [False] * 4,
        "dmt-tail": [False] * 4 + [True],
    }
    for name, speed in (("dmt", 0.2), ("jkr", 0.2), ("dmt-tail", 3e-3)):
        model, tail = name[:3], {"separation": 4e-10} if name == "dmt-tail" else {}
        v = np.where(angles == 10.0, 0.01 * speed, speed) if model == "jkr" else speed
        out64 = oblique_impact_components(v * np.cos(th), v * np.sin(th), 0.092, model=model,
                                          **kw, **tail)  # fmt: skip
        with jax.enable_x64(False):
            vn, vt = (jnp.asarray(v * f(th), jnp.float32) for f in (np.cos, np.sin))
            out32 = oblique_impact_components(vn, vt, 0.092, model=model, **kw, **tail)
        assert bool(np.all(out64.converged)), model
        assert np.asarray(out64.stuck).tolist() == captured[name], name
        ok = np.asarray(out32.converged)
        assert ok.all() if solver == "gear" else ok.sum() >= 4, (name, ok)
        for flag in ("sliding", "stuck"):
            a, b = np.asarray(getattr(out32, flag))[ok], np.asarray(getattr(out64, flag))[ok]
            np.testing.assert_array_equal(a, b, err_msg=f"{name} {flag}")
        rebound = ok & ~np.asarray(out64.stuck)
        for field in ("tangential_restitution", "angular_velocity", "normal_restitution"):
            a, b = (np.asarray(getattr(o, field))[rebound] for o in (out32, out64))
            np.testing.assert_allclose(a, b, rtol=tol, err_msg=f"{name} {field}")
