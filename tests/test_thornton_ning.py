r"""Thornton & Ning's (1998) adhesive elastic-plastic law (`jaxdem.contact._thornton_ning`).

- The curves in SI against their equations: the plastic loading stiffness is their eq. 69,
  $dF/d\delta = (3\pi Rp_yP_1^{1/2} - 2a_yE^*P_c^{1/2})/(3P_1^{1/2} - P_c^{1/2})$ with
  $P_1 = 4E^*a^3/(3R)$ and $a$ from the JKR relation $\delta = a^2/R - (2\pi wa/E^*)^{1/2}$;
  the unloading JKR curve of $R_p$ passes through the turning point with its contact radius,
  $4E^*a^3/(3R_p) = F_{max} + (8\pi wE^*a^3)^{1/2}$, so its pull-off force is
  $\tfrac32\pi wR_p$ (eq. 77); `plastic_loading="eq19"` is eq. 19, $dF/d\delta = \pi p_yR$,
  $a^2 = a_y^2 + R(\delta - \delta_y)$: a smaller contact radius, a smaller $R_p$.
- Ammonium fluorescein on silicon, undamped: $v_{cs}$ from the energy balance of the curves
  alone (no integrator: the turning point whose unloading curve gives back no work up to its
  break) against the published ~1.6 m/s (Thornton & Ning 1998; Pasha et al. 2014, Figs.
  13–14, read from a figure: 15 %); Gear and diffrax at 0.997–1.003 × that $v_{cs}$, both
  criteria: stuck below, detached above, the same $e$.
- The range: $w < \pi^2Rp_y^3/(2E^{*2})$ (yield past first contact) at its edge, refused
  beyond naming `surface_energy` (issue 31, case 12: w = 1 J/m² at 1 m/s); $\alpha_d < \sqrt5$.
- Strong damping near that bound: Gear agrees with diffrax.
- float32 decides what float64 decides on every preset.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxdem
from jaxdem.cli._main import main
from jaxdem.contact._thornton_ning import ALPHA_D_MAX, ThorntonNingModel, max_surface_energy

AF = "ammonium-fluorescein-silicon"
#: Published sticking velocity of the AF-on-silicon case (m/s), read from Pasha et al. (2014)
#: Figs. 13-14 (Thornton & Ning's and their simulations): "about 1.6 m/s".
V_CS_PUBLISHED = 1.6
#: Near v_cs (issue 31, case 13): 1.0001-1.003 x v_cs detach, below sticks.
NEAR = np.array([0.997, 0.9999, 1.0001, 1.001, 1.003])


@pytest.fixture(scope="module")
def af():
    return jaxdem.material(AF)


def si(p):
    e_star = float(jaxdem.effective_modulus(p))
    return e_star, float(p.r_eff), float(p.surface_energy), float(p.yield_strength)


def jkr_radius(delta, e_star, r, w):
    """The largest root a of delta = a^2/R - (2 pi w a / E*)^{1/2} (numpy, in s = a^{1/2})."""
    c = math.sqrt(2 * math.pi * w / e_star)
    return max(np.roots([1.0 / r, 0.0, 0.0, -c, -delta]).real) ** 2


def energy_vcs(model, p):
    """v_cs (m/s) from the curves alone, undamped: the turning point whose unloading curve gives
    back no work up to its break (below it the particle cannot reach the break), and the impact
    speed that loads to it, 1/2 m v^2 = U(delta_t). Bisection in log delta (numpy)."""
    c, scales = model.coefficients(p)
    give_back = jax.jit(lambda x: model._loading(x, c)[2] - model._break_potential(x, c))
    lo, hi = float(c.x_y) * 1.001, float(c.x_y) * 1e4
    assert give_back(lo) < 0 < give_back(hi)
    for _ in range(60):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if give_back(mid) < 0 else (lo, mid)
    u = float(model._loading(jnp.asarray(lo), c)[2] * scales.energy)
    return math.sqrt(2 * u / float(scales.mass))


@pytest.fixture(scope="module")
def vcs(af):
    return {
        (opt, det): energy_vcs(ThorntonNingModel(det, opt), af)
        for opt in ("thornton-ning", "eq19")
        for det in ("displacement", "force")
    }


@pytest.mark.parametrize("option", ["thornton-ning", "eq19"])
def test_plastic_loading_and_unloading_radius_are_their_equations(af, option):
    model = ThorntonNingModel(plastic_loading=option)
    c, scales = model.coefficients(af)
    e_star, r, w, p_y = si(af)
    length, force = float(scales.length), float(scales.force)
    p_c = 1.5 * math.pi * w * r
    a_y = float(c.a_y) * math.sqrt(r * length)
    # Eq. 65: the central JKR pressure at a_y is p_y.
    assert 2 * e_star * a_y / (math.pi * r) - math.sqrt(2 * w * e_star / (math.pi * a_y)) == (
        pytest.approx(p_y, rel=1e-10)
    )
    for factor in (1.5, 10.0, 200.0):
        x = float(c.x_y) * factor
        delta = x * length
        h = 1e-6 * x
        f_hi, f_lo = (float(model._loading(jnp.asarray(x + s), c)[0]) for s in (h, -h))
        stiffness = (f_hi - f_lo) / (2 * h) * force / length
        f_max, a_max, _ = (float(q) for q in model._loading(jnp.asarray(x), c))
        f_max, a_max = f_max * force, a_max * math.sqrt(r * length)
        if option == "thornton-ning":
            a = jkr_radius(delta, e_star, r, w)
            p1 = 4 * e_star * a**3 / (3 * r)
            eq69 = (3 * math.pi * r * p_y * math.sqrt(p1) - 2 * a_y * e_star * math.sqrt(p_c)) / (
                3 * math.sqrt(p1) - math.sqrt(p_c)
            )
            assert stiffness == pytest.approx(eq69, rel=1e-6)
        else:
            delta_y = float(c.x_y) * length
            a = math.sqrt(a_y**2 + r * (delta - delta_y))
            assert stiffness == pytest.approx(math.pi * p_y * r, rel=1e-6)
        assert a_max == pytest.approx(a, rel=1e-9)
        # The unloading JKR curve of R_p through the turning point, same contact radius.
        turned = model.turn(jnp.asarray(x), c)
        r_p = float(turned.rho) * r
        assert 4 * e_star * a**3 / (3 * r_p) - math.sqrt(8 * math.pi * w * e_star * a**3) == (
            pytest.approx(f_max, rel=1e-9)
        )
        f_u, a_u, _ = model._unloading(
            jnp.asarray(x) - turned.x_o, turned._replace(x_max=jnp.asarray(x)), c
        )
        assert float(f_u) * force == pytest.approx(f_max, rel=1e-9)
        assert float(a_u) * math.sqrt(r * length) == pytest.approx(a, rel=1e-9)
    # The two options: T&N's contact radius is the JKR one, larger than eq. 19's, so is R_p.
    other = ThorntonNingModel(plastic_loading="eq19" if option == "thornton-ning" else option)
    x = jnp.asarray(float(c.x_y) * 50)
    rho, rho_19 = model.turn(x, c).rho, other.turn(x, other.coefficients(af)[0]).rho
    assert (float(rho) > 1.1 * float(rho_19)) == (option == "thornton-ning")


def test_without_adhesion_the_unloading_radius_is_their_eq_28(af):
    plain = af._replace(surface_energy=jnp.asarray(0.0))
    for option in ("thornton-ning", "eq19"):
        model = ThorntonNingModel(plastic_loading=option)
        c, scales = model.coefficients(plain)
        e_star, r, _, p_y = si(plain)
        f_y = float(c.f_y * scales.force)
        x = jnp.asarray(float(c.x_y) * 30)
        f_max = float(model._loading(x, c)[0] * scales.force)
        r_p = 4 * e_star / (3 * f_max) * ((2 * f_max + f_y) / (2 * math.pi * p_y)) ** 1.5
        assert float(model.turn(x, c).rho) * r == pytest.approx(r_p, rel=1e-9)


def test_af_sticking_velocity_is_theirs(vcs):
    """T&N's plastic loading (eqs. 66-69) and its R_p: v_cs within the 15 % the published
    figure can be read to; the earlier decision (eq. 19's contact radius) is a third lower,
    force detachment lower still (less work of separation)."""
    v = vcs[("thornton-ning", "displacement")]
    assert v == pytest.approx(V_CS_PUBLISHED, rel=0.15)
    assert vcs[("eq19", "displacement")] < 0.8 * v
    assert vcs[("thornton-ning", "force")] < vcs[("thornton-ning", "displacement")]
    assert vcs[("eq19", "force")] < vcs[("eq19", "displacement")]


@pytest.mark.parametrize("detachment", ["displacement", "force"])
def test_gear_and_diffrax_agree_at_the_threshold(af, vcs, detachment):
    """0.997 and 0.9999 x v_cs stick, 1.0001-1.003 x detach (e ~ 0.01-0.04), both solvers."""
    model = ThorntonNingModel(detachment)
    v0 = jnp.asarray(NEAR * vcs[("thornton-ning", detachment)])
    gear = jaxdem.impact(af, v0, model)
    ref = jaxdem.impact(af, v0, model, solver="diffrax")
    expected = [jaxdem.STUCK] * 2 + [jaxdem.DETACHED] * 3
    np.testing.assert_array_equal(gear.status, expected)
    np.testing.assert_array_equal(ref.status, expected)
    np.testing.assert_allclose(gear.restitution, ref.restitution, rtol=1e-5, atol=1e-9)
    assert np.all(np.asarray(gear.restitution)[2:] > 0.005)
    assert np.all(np.asarray(gear.yielded)) and np.all(np.asarray(gear.valid))


def test_the_range_is_yield_past_first_contact_and_case_12_is_refused(af, capsys):
    model = ThorntonNingModel()
    w_max = float(max_surface_energy(af))
    assert 0.2 < w_max < 1.0  # the preset's 0.2 J/m^2 inside, case 12's 1 J/m^2 outside
    # At the edge the yield point moves to first contact: delta_y changes sign there.
    for factor, sign in ((0.999, 1), (1.001, -1)):
        c, _ = model.coefficients(af._replace(surface_energy=jnp.asarray(factor * w_max)))
        assert np.sign(float(c.x_y)) == sign and abs(float(c.x_y)) < 0.01
        assert bool(model.in_range(c)) == (sign > 0)
    for w in (1.0, 3.0):
        with pytest.raises(ValueError, match=r"surface_energy must be < .*thornton-ning"):
            jaxdem.impact(af._replace(surface_energy=jnp.asarray(w)), 1.0, "thornton-ning")
    args = ["impact", "--model", "thornton-ning", "--material", AF, "--v0", "1"]
    assert main([*args, "--surface-energy", "1"]) == 2
    err = capsys.readouterr().err
    assert "surface_energy must be <" in err and "yield_strength" in err
    with pytest.raises(ValueError, match=r"alpha_d must be < sqrt\(5\)"):
        jaxdem.impact(af._replace(alpha_d=jnp.asarray(2.3)), 1.0, "thornton-ning")


def test_strong_damping_gear_agrees_with_diffrax(af, vcs):
    """alpha_d = 2.2, just below the bound sqrt(5) (e = 0.0018 for Hertz-Tsuji): the steps
    follow the damping time (plastic loading too); the reference says the same."""
    assert 2.2 < ALPHA_D_MAX
    damped = af._replace(alpha_d=jnp.asarray(2.2))
    v0 = jnp.asarray([1.0, 3.0, 10.0, 30.0, 100.0])
    gear = jaxdem.impact(damped, v0, "thornton-ning")
    ref = jaxdem.impact(damped, v0, "thornton-ning", solver="diffrax")
    assert np.all(np.asarray(gear.status) != jaxdem.UNDECIDED)  # (creeping: `CREEP`)
    np.testing.assert_array_equal(gear.status, ref.status)
    np.testing.assert_allclose(gear.restitution, ref.restitution, rtol=1e-4, atol=1e-7)
    np.testing.assert_allclose(gear.max_overlap, ref.max_overlap, rtol=2e-3)
    np.testing.assert_allclose(gear.energy_damping, ref.energy_damping, rtol=1e-4)
    assert np.all(np.asarray(gear.restitution) <= float(jaxdem.restitution_from_damping(2.2)))


@pytest.mark.parametrize("w", [0.05, 0.2, 0.3])
def test_the_lowest_break_potential_bounds_every_turning_point_ahead(af, w):
    """`x_star`, `u_break_min` (the stuck bound while loading plastically): U_break on a grid of
    turning points from yield to 1000 x_y is never below the minimum, and rises past x_star."""
    model = ThorntonNingModel()
    c, _ = model.coefficients(af._replace(surface_energy=jnp.asarray(w)))
    x = jnp.asarray(np.geomspace(float(c.x_y) * (1 + 1e-9), float(c.x_y) * 1e3, 400))
    u = np.asarray(model._break_potential(x, c))
    scale = np.max(np.abs(u))
    assert np.all(u >= float(c.u_break_min) - 1e-12 * scale)
    assert np.all(np.diff(u[np.asarray(x) > float(c.x_star)]) > 0)


def test_float32_decides_what_float64_decides_on_the_presets():
    """Every preset, 0.075-20 m/s (and 1 m/s, issue 31 case 2): the same statuses, e to 1e-4,
    and no more steps (the state is measured from the break point: `_thornton_ning`)."""
    v = np.sort(np.append(np.geomspace(0.075, 20.0, 15), 1.0))
    for name in jaxdem.preset_names():
        out64 = jaxdem.impact(jaxdem.material(name), jnp.asarray(v), "thornton-ning")
        with jax.enable_x64(False):
            out32 = jaxdem.impact(
                jaxdem.material(name), jnp.asarray(v, jnp.float32), "thornton-ning"
            )
            assert out32.restitution.dtype == jnp.float32
        np.testing.assert_array_equal(out32.status, out64.status, err_msg=name)
        assert np.all(np.asarray(out64.status) != jaxdem.UNDECIDED), name
        np.testing.assert_allclose(out32.restitution, out64.restitution, atol=1e-4, err_msg=name)
        assert np.max(out32.n_steps) <= np.max(out64.n_steps) + 5, name
