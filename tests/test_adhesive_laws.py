r"""The JKR and DMT laws and two-material contacts, against closed forms.

- JKR statics (Johnson, Kendall & Roberts 1971): the closed-form contact radius against the
  roots of the quartic (numpy) and against LAMMPS' own inversion formula (written out here
  independently); $-\tfrac89P_c$ at $\delta = 0$, $-P_c$ at LAMMPS' pull-off distance
  $-3^{1/3}S/4 = -0.3606\,S$, $-\tfrac59P_c$ at $\delta = -\tfrac34S$
  ($S = (\pi^2w^2R/E^{*2})^{1/3}$).
- JKR impacts: undamped, $e = (1 - V_s^2/V^2)^{1/2}$ (Thornton & Ning 1998, eq. 57) with $V_s$
  from the work of separation (their eq. 52/54, and its exact integral) for both detachment
  criteria; stuck below $V_s$; $v_{cs} = V_s$; $\partial e/\partial w$ by `jax.grad` against the
  closed form; damped, the energy balance.
- DMT: undamped it is conservative ($e = 1$, with and without the van der Waals tail); without
  adhesion it is Hertz + Tsuji (the exact restitution of Antypov & Elliott); the diffrax
  reference agrees with Gear.
- Two materials: $E^*$, the presets' rule for the target, the mass of two densities, Tabor.
"""

from __future__ import annotations

import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxdem
from jaxdem.cli._main import main
from jaxdem.contact._jkr import U_END, contact_radius, jkr_force, jkr_overlap, jkr_units
from jaxdem.contact._thornton_ning import max_surface_energy

AF = "ammonium-fluorescein-silicon"


@pytest.fixture(scope="module")
def af():
    """Thornton & Ning's ammonium fluorescein sphere on silicon, undamped."""
    return jaxdem.material(AF)


def jkr_numbers(p):
    """E*, R, w, m, S and the JKR length unit D = 2^{2/3} S (SI), computed here directly."""
    e1, n1 = float(p.youngs_modulus), float(p.poisson_ratio)
    e2, n2 = float(p.target_youngs_modulus), float(p.target_poisson_ratio)
    e_star = 1.0 / ((1 - n1**2) / e1 + (1 - n2**2) / e2)
    r, w = float(p.r_eff), float(p.surface_energy)
    m = float(p.mass_factor) * 4.0 / 3.0 * math.pi * float(p.density) * r**3
    s = (math.pi**2 * w**2 * r / e_star**2) ** (1.0 / 3.0)
    return e_star, r, w, m, s, 2.0 ** (2.0 / 3.0) * s


def separation_work(detachment, p):
    r"""$W = \int_{\delta_{end}}^0 |F|\,d\delta$ (J), by the exact polynomial integral in
    $u = (a/A)^{1/2}$: $\int_{u_e}^1 (u^3 - \tfrac23u^6)(4u^3 - 1)\,du$, times $4\pi wR\,D$."""
    e_star, r, w, m, s, d = jkr_numbers(p)
    u = U_END[detachment]
    poly = np.polynomial.Polynomial([0, 0, 0, -1, 0, 0, 14 / 3, 0, 0, -8 / 3]).integ()
    return 4 * math.pi * w * r * d * (poly(1.0) - poly(u))


def test_jkr_statics():
    # The contact radius: the largest real root of u^4 - u - Delta = 0 (numpy's roots).
    deltas = np.array([-0.47, -0.3, -0.1, 0.0, 0.2, 1.0, 10.0, 1e3, 1e5])
    u = np.asarray(contact_radius(jnp.asarray(deltas)))
    for d, ui in zip(deltas, u, strict=True):
        roots = np.roots([1, 0, 0, -1, -d])
        largest = max(r.real for r in roots if abs(r.imag) < 1e-9 * max(1, abs(r)))
        assert ui == pytest.approx(largest, rel=1e-12)
    np.testing.assert_allclose(np.asarray(jkr_overlap(u)), deltas, rtol=1e-12, atol=1e-13)
    # LAMMPS' closed form (gran_sub_mod_normal.cpp, JKR), in SI, with its cohesion gamma = w/2.
    p = jaxdem.material(AF)
    e_star, r, w, m, s, d = jkr_numbers(p)
    coh = w / 2
    for delta in np.array([-0.3, 0.0, 0.5, 5.0]) * s:
        dr = delta * r
        t0 = coh**2 * r**4 * e_star
        t1 = 27 * math.pi**2 * t0
        t2 = 8 * dr**3 * e_star**3
        t3 = 4 * dr**2 * e_star
        t4 = np.cbrt(t1 + t2 + 3 * math.sqrt(3) * math.pi * math.sqrt(max(0, t0 * (t1 + 2 * t2))))
        t5 = t3 / t4 + t4 / e_star
        t6 = math.sqrt(max(0, 2 * dr + t5))
        a = (t6 + math.sqrt(max(0, 4 * dr - t5 + 6 * math.sqrt(6) * coh * math.pi * r**2 / (e_star * t6)))) / math.sqrt(6)  # fmt: skip
        big_a = (2 * math.pi * w * r**2 / e_star) ** (1 / 3)
        ours = float(contact_radius(jnp.asarray(delta / d))) ** 2 * big_a
        assert ours == pytest.approx(a, rel=1e-9)
    # The forces of the statics, in SI through jaxdem's units.
    scales = jkr_units(p)
    p_c = 1.5 * math.pi * w * r
    assert float(scales.length) == pytest.approx(d, rel=1e-12)
    f = lambda u_: float(jkr_force(jnp.asarray(u_))) * float(scales.force)  # noqa: E731
    assert f(float(contact_radius(jnp.asarray(0.0)))) == pytest.approx(-8 / 9 * p_c, rel=1e-12)
    # LAMMPS' pull-off distance (3 pi^2 / 16)^{1/3} (R coh^2 / E*^2)^{1/3} = -(3^{1/3}/4) S.
    lammps = -((3 * math.pi**2 / 16) ** (1 / 3)) * (r * coh**2 / e_star**2) ** (1 / 3)
    for det, force, delta in [("force", -p_c, lammps), ("displacement", -5 / 9 * p_c, -0.75 * s)]:
        model = jaxdem.JKRModel(det)
        assert f(U_END[det]) == pytest.approx(force, rel=1e-12)
        assert model.delta_end * d == pytest.approx(delta, rel=1e-12)
    # The instability is the end of the stable branch: d(delta)/da = 0 there.
    assert 4 * U_END["displacement"] ** 3 - 1 == pytest.approx(0, abs=1e-15)


@pytest.fixture(scope="module")
def jkr_impacts(af):
    """Undamped JKR impacts of the AF sphere at multiples of V_s, both detachment criteria."""
    m = jkr_numbers(af)[3]
    v_s = math.sqrt(2 * separation_work("displacement", af) / m)
    v0 = v_s * np.array([0.95, 1.02, 1.5, 3.0, 10.0, 30.0])
    return v_s, v0, {det: jaxdem.impact(af, jnp.asarray(v0), jaxdem.JKRModel(det)) for det in U_END}


def test_jkr_undamped_restitution_is_thornton_ning(af, jkr_impacts):
    v_s, v0, outs = jkr_impacts
    e_star, r, w, m, s, d = jkr_numbers(af)
    # Their eq. 54 (three printed digits): V_s = 1.84 (w^5 / (rho^3 E*^2 R^5))^{1/6}.
    rho = float(af.density)
    assert v_s == pytest.approx(1.84 * (w**5 / (rho**3 * e_star**2 * r**5)) ** (1 / 6), rel=1e-3)
    # ... and eq. 52: W_s = 7.09 (w^5 R^4 / E*^2)^{1/3}.
    w_s = separation_work("displacement", af)
    assert w_s == pytest.approx(7.09 * (w**5 * r**4 / e_star**2) ** (1 / 3), rel=1e-3)
    for det, out in outs.items():
        v_end = math.sqrt(2 * separation_work(det, af) / m)
        stuck = v0 < v_end
        assert np.array_equal(np.asarray(out.stuck), stuck), det
        e = np.sqrt(np.clip(1 - (v_end / v0) ** 2, 0, None))
        np.testing.assert_allclose(np.asarray(out.restitution)[~stuck], e[~stuck], rtol=1e-7)
        # The snap-off work is the hysteresis loss; the balance closes.
        np.testing.assert_allclose(
            np.asarray(out.energy_plastic)[~stuck], separation_work(det, af), rtol=1e-6
        )
    # The force criterion (LAMMPS') breaks earlier, so loses less: V_s(force) < V_s.
    assert separation_work("force", af) < separation_work("displacement", af)


def test_jkr_sticking_velocity_and_its_gradient(af):
    m = jkr_numbers(af)[3]
    v_s = math.sqrt(2 * separation_work("displacement", af) / m)
    vcs = jaxdem.critical_sticking_velocity(
        af, "jkr", v_min=0.3 * v_s, v_max=3 * v_s, rtol=1e-4, steps_per_contact=400
    )
    assert float(vcs.v_cs) == pytest.approx(v_s, rel=2e-4)
    # de/dw by reverse mode through the solve (jit), against e = (1 - 2W/(m V^2))^{1/2} with
    # W proportional to w^{5/3}: de/dw = -(5/3) W / (m V^2 e w).
    v = 2.0 * v_s

    @jax.jit
    def e_of_w(w):
        return jaxdem.impact(af._replace(surface_energy=w), v, "jkr").restitution

    w = float(af.surface_energy)
    grad = float(jax.grad(e_of_w)(w))
    work = separation_work("displacement", af)
    e = math.sqrt(1 - 2 * work / (m * v**2))
    assert float(e_of_w(w)) == pytest.approx(e, rel=1e-7)
    assert grad == pytest.approx(-(5 / 3) * work / (m * v**2 * e * w), rel=1e-5)


def test_jkr_damped_energy_balance(af):
    p = af._replace(alpha_d=jnp.asarray([0.1, 0.5, 1.0]))
    v0 = 3.0
    m = jkr_numbers(af)[3]
    gear = jaxdem.impact(p, v0, "jkr")
    out = jaxdem.impact(p, v0, "jkr", solver="diffrax")
    # The reference integrates the damping and conservative work along its path: its balance
    # closes; Gear's energies (exact from the potentials) agree with its.
    total = out.energy_final + out.energy_damping + out.energy_plastic
    np.testing.assert_allclose(np.asarray(total), 0.5 * m * v0**2, rtol=1e-7)
    for name in ("energy_damping", "energy_plastic", "energy_final"):
        np.testing.assert_allclose(
            np.asarray(getattr(gear, name)),
            np.asarray(getattr(out, name)),
            rtol=1e-5,
            atol=1e-9 * 0.5 * m * v0**2,
        )
    assert np.all(np.asarray(gear.energy_damping) > 0)
    np.testing.assert_allclose(np.asarray(out.restitution), np.asarray(gear.restitution), rtol=1e-5)
    assert np.all(np.diff(np.asarray(gear.restitution)) < 0)  # more damping, less rebound


@pytest.mark.parametrize("tail", [False, True])
def test_dmt_undamped_is_conservative(tail):
    p = jaxdem.limestone(alpha_d=0.0)
    v0 = jnp.asarray([0.05, 0.3, 1.0, 10.0])
    out = jaxdem.impact(p, v0, jaxdem.DMTModel(tail))
    assert np.all(np.asarray(out.status) == jaxdem.DETACHED)
    np.testing.assert_allclose(np.asarray(out.restitution), 1.0, rtol=1e-8)
    m = float(jaxdem.effective_mass(p))
    # Undamped: the energy the path loses (booked as damping work) is the integrator's error.
    ke0 = 0.5 * m * np.asarray(v0) ** 2
    assert np.all(np.abs(np.asarray(out.energy_damping)) < 1e-8 * ke0)
    assert np.all(np.abs(np.asarray(out.energy_plastic)) < 1e-8 * ke0)


def test_dmt_without_adhesion_is_hertz_tsuji_and_the_reference_agrees():
    alphas = jnp.asarray([0.1, 0.5, 1.0])
    p = jaxdem.limestone(alpha_d=alphas, surface_energy=0.0)
    out = jaxdem.impact(p, 0.5, "dmt")
    exact = np.asarray(jaxdem.restitution_from_damping(alphas))
    np.testing.assert_allclose(np.asarray(out.restitution), exact, rtol=1e-8)
    # With adhesion and the tail, Gear against the diffrax reference.
    p = jaxdem.limestone(alpha_d=alphas)
    model = jaxdem.DMTModel(tail=True)
    gear = jaxdem.impact(p, 0.5, model)
    ref = jaxdem.impact(p, 0.5, model, solver="diffrax")
    np.testing.assert_allclose(np.asarray(gear.restitution), np.asarray(ref.restitution), rtol=1e-6)
    assert np.all(np.asarray(gear.restitution) < exact)  # adhesion takes energy too


def test_two_materials_and_presets():
    p = jaxdem.limestone(target_youngs_modulus=200e9, target_poisson_ratio=0.25)
    # Python numbers become strongly typed arrays of JAX's float: float64 under x64, else
    # float32 (put on the device from the host, with no conversion program).
    for x64, dtype in ((True, jnp.float64), (False, jnp.float32)):
        with jax.enable_x64(x64):
            leaves = jaxdem.limestone(alpha_d=1)
        assert all(x.dtype == dtype and not x.aval.weak_type for x in leaves), x64
    # ... and a list holding a traced value is JAX's to convert: differentiable through it.
    grad = jax.grad(lambda a: jaxdem.limestone(alpha_d=[a, 0.1]).alpha_d.sum())(0.2)
    assert float(grad) == 1.0
    e_star = 1 / ((1 - 0.3**2) / 70e9 + (1 - 0.25**2) / 200e9)
    assert float(jaxdem.effective_modulus(p)) == pytest.approx(e_star, rel=1e-14)
    # One material: the paper's E / (2 (1 - nu^2)), and the target follows the particle.
    one = jaxdem.limestone(youngs_modulus=10e9)
    assert float(one.target_youngs_modulus) == 10e9
    assert float(jaxdem.effective_modulus(one)) == pytest.approx(10e9 / (2 * 0.91), rel=1e-14)
    # A preset with its own target keeps it unless the user gives one.
    af = jaxdem.material(AF, youngs_modulus=2e9)
    assert float(af.target_youngs_modulus) == 182e9
    # Two densities: m_eff = m1 m2 / (m1 + m2).
    pair = jaxdem.sphere_pair(jaxdem.limestone(), 1e-6, 2e-6, density_2=1000.0)
    m1 = 4 / 3 * math.pi * 2710 * 1e-6**3
    m2 = 4 / 3 * math.pi * 1000 * 2e-6**3
    assert float(jaxdem.effective_mass(pair)) == pytest.approx(m1 * m2 / (m1 + m2), rel=1e-13)
    # Tabor's parameter (R w^2 / (E*^2 z0^3))^{1/3}: the limestone preset is deep in DMT.
    lime = jaxdem.limestone()
    w = 2.64e-9 / (2 * math.pi * 0.3e-6)
    mu = (0.3e-6 * w**2 / ((70e9 / 1.82) ** 2 * 0.4e-9**3)) ** (1 / 3)
    assert float(jaxdem.tabor_parameter(lime)) == pytest.approx(mu, rel=1e-12)
    assert 0.015 < mu < 0.025
    with pytest.raises(ValueError, match="surface_energy"):
        jaxdem.limestone(surface_energy=-1.0)
    with pytest.raises(ValueError, match="target_poisson_ratio"):
        jaxdem.limestone(target_poisson_ratio=0.6)
    with pytest.raises(ValueError, match="material must be one of"):
        jaxdem.material("cheese")


def test_cli_jkr_and_tabor_note(af, capsys):
    assert main(["impact", "--model", "jkr", "--material", AF, "--v0", "1", "--json"]) == 0
    captured = capsys.readouterr()
    result = json.loads(captured.out)
    m = jkr_numbers(af)[3]
    e = math.sqrt(1 - 2 * separation_work("displacement", af) / m)
    assert result["restitution"] == pytest.approx(e, rel=1e-7)
    assert result["model"] == "jkr" and result["detachment"] == "displacement"
    assert "Tabor" not in captured.err  # mu = 9.6: JKR's regime
    assert main(["impact", "--model", "jkr", "--v0", "1"]) == 0  # limestone: mu = 0.018
    assert "note: Tabor's parameter is 0.0184" in capsys.readouterr().err
    assert main(["impact", "--model", "jkr", "--vdw-tail", "--v0", "1"]) == 2
    assert "takes no option tail (--vdw-tail given)" in capsys.readouterr().err


# ----------------------------------------------------------------------------------------------
# Thornton & Ning (1998)


def thornton_ning_restitution(p, v):
    r"""Undamped, non-adhesive Thornton–Ning restitution (sphere on wall), from the energies of
    their model (eqs. 9, 19, 28, 29), computed here with numpy: the loading work
    $\tfrac25F_y\delta_y + F_y x + \tfrac12 k x^2 = \tfrac12mV^2$ ($x = \delta_{max} - \delta_y$)
    and the elastic energy released along the $R_p$ curve, $\tfrac25F_{max}\delta_e$."""
    e_star, r, w, m, s, d = jkr_numbers(p)
    p_y = float(p.yield_strength)
    delta_y = (math.pi * p_y / (2 * e_star)) ** 2 * r
    f_y = 4 / 3 * e_star * math.sqrt(r) * delta_y**1.5
    k = math.pi * p_y * r
    kinetic = 0.5 * m * np.asarray(v) ** 2
    w_y = 0.4 * f_y * delta_y
    x = (-f_y + np.sqrt(f_y**2 + 2 * k * np.clip(kinetic - w_y, 0, None))) / k
    f_max = f_y + k * x
    r_p = 4 * e_star / (3 * f_max) * ((2 * f_max + f_y) / (2 * math.pi * p_y)) ** 1.5
    delta_e = (3 * f_max / (4 * e_star * np.sqrt(r_p))) ** (2 / 3)
    e = np.sqrt(0.4 * f_max * delta_e / kinetic)
    v_y = math.sqrt(2 * w_y / m)
    return np.where(kinetic > w_y, e, 1.0), v_y


@pytest.fixture(scope="module")
def tn_plain(af):
    """The AF sphere without adhesion, undamped, from below to far above yield."""
    p = af._replace(surface_energy=jnp.asarray(0.0))
    v_y = thornton_ning_restitution(p, 1.0)[1]
    ratios = np.array([0.5, 1.5, 3.0, 10.0, 30.0])
    return p, v_y, ratios, jaxdem.impact(p, jnp.asarray(ratios * v_y), "thornton-ning")


def test_thornton_ning_yield_velocity_and_restitution_without_adhesion(tn_plain):
    p, v_y, ratios, out = tn_plain
    e_star = jkr_numbers(p)[0]
    p_y, rho = float(p.yield_strength), float(p.density)
    # Their eq. 11: V_y = 1.56 (p_y^5 / (E*^4 rho))^{1/2} (three printed digits).
    assert v_y == pytest.approx(1.56 * math.sqrt(p_y**5 / (e_star**4 * rho)), rel=3e-3)
    exact, _ = thornton_ning_restitution(p, ratios * v_y)
    np.testing.assert_allclose(np.asarray(out.restitution), exact, rtol=1e-7)
    assert np.asarray(out.yielded).tolist() == [False, True, True, True, True]
    # Their eq. 44, the closed form of the same energies in V_y / V.
    q = 1 / ratios[1:]
    eq44 = (
        math.sqrt(6 * math.sqrt(3) / 5)
        * np.sqrt(1 - q**2 / 6)
        * (q / (q + 2 * np.sqrt(6 / 5 - q**2 / 5))) ** 0.25
    )
    np.testing.assert_allclose(exact[1:], eq44, rtol=1e-12)
    m = jkr_numbers(p)[3]
    # Undamped, the damping work is the integrator's energy error alone.
    ke0 = 0.5 * m * (ratios * v_y) ** 2
    assert np.all(np.abs(np.asarray(out.energy_damping)) < 1e-8 * ke0)


def test_thornton_ning_adhesive_limits(af):
    m = jkr_numbers(af)[3]
    v_s = math.sqrt(2 * separation_work("displacement", af) / m)
    # (five impacts, as `tn_plain`'s: the lane count of its compiled solve)
    v0 = jnp.asarray(v_s * np.array([0.9, 1.5, 2.5, 4.0, 8.0]))
    # Without yield (p_y far above any contact pressure) it is JKR: e = (1 - V_s^2/V^2)^{1/2}.
    hard = af._replace(yield_strength=jnp.asarray(1e12))
    out = jaxdem.impact(hard, v0, "thornton-ning")
    e = np.sqrt(np.clip(1 - (v_s / np.asarray(v0)) ** 2, 0, None))
    np.testing.assert_allclose(np.asarray(out.restitution), e, rtol=1e-7)
    assert not np.any(np.asarray(out.yielded))
    # With yield and adhesion (the preset: p_y = 35.3 MPa), both losses: e below either alone.
    both = jaxdem.impact(af, v0, "thornton-ning")
    plain = jaxdem.impact(af._replace(surface_energy=jnp.asarray(0.0)), v0, "thornton-ning")
    detached = np.asarray(both.status) == jaxdem.DETACHED
    assert np.all(np.asarray(both.restitution)[detached] < e[detached])
    assert np.all(np.asarray(both.restitution) < np.asarray(plain.restitution))
    assert np.all(np.asarray(both.yielded))
    ke0 = 0.5 * m * np.asarray(v0) ** 2
    assert np.all(np.abs(np.asarray(both.energy_damping)) < 1e-8 * ke0)  # undamped
    # (Gear against the diffrax reference for this law: tests/test_thornton_ning.py, at the
    # sticking threshold by both criteria and strongly damped.)


def test_compare_cli(af, tmp_path, capsys):
    png = tmp_path / "compare.png"
    argv = ["compare", "--v0-range", "0.2:5:5", "--material", AF, "--models", "jkr,dmt"]
    assert main([*argv, "--json", "--plot", str(png)]) == 0
    result = json.loads(capsys.readouterr().out)
    m = jkr_numbers(af)[3]
    v_s = math.sqrt(2 * separation_work("displacement", af) / m)
    jkr = result["laws"]["jkr"]
    assert jkr["vcs_status"] == "ok" and jkr["v_cs"] == pytest.approx(v_s, rel=2e-3)
    v0 = np.asarray(result["v0"])
    e = np.sqrt(np.clip(1 - (v_s / v0) ** 2, 0, None))
    np.testing.assert_allclose(jkr["restitution"], e, rtol=1e-6)
    # Undamped DMT is conservative: it never sticks, e = 1 over the whole range.
    dmt = result["laws"]["dmt"]
    assert dmt["v_cs"] is None and dmt["vcs_status"] == "below-range"
    np.testing.assert_allclose(dmt["restitution"], 1.0, rtol=1e-7)
    assert result["tabor_parameter"] == pytest.approx(float(jaxdem.tabor_parameter(af)))
    assert png.stat().st_size > 10_000
    assert main([*argv[:-2], "--models", "jkr,nope"]) == 2
    assert "unknown law" in capsys.readouterr().err
    # The step count reaches the laws (a bad one is refused, naming it), and a model flag,
    # which `compare` has no use for (every law runs with its defaults), is refused.
    assert main([*argv, "--steps-per-contact", "5"]) == 2
    assert "steps_per_contact must be an integer >= 10" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_:
        main([*argv, "--yield-law", "printed"])
    assert exit_.value.code == 2 and "--yield-law" in capsys.readouterr().err


def test_surface_energy_from_a_sticking_velocity(af):
    """JKR, undamped: V_s = (2 W / m)^{1/2} with W proportional to w^{5/3}, so V_s ~ w^{5/6}: the
    w of a target V_s is w0 (V*/V_s0)^{6/5}, and dV_s/dw = (5/6) V_s / w."""
    m = jkr_numbers(af)[3]
    v_s0 = math.sqrt(2 * separation_work("displacement", af) / m)
    # The default search range is centred on the law's own estimate (here V_s itself).
    vcs = jaxdem.critical_sticking_velocity(af, "jkr", rtol=1e-3, steps_per_contact=400)
    assert float(vcs.estimate) == pytest.approx(v_s0, rel=1e-12)
    assert float(vcs.v_cs) == pytest.approx(v_s0, rel=2e-3)
    target = 1.0
    fit = jaxdem.calibrate_surface_energy(target, af, "jkr")
    w0 = float(af.surface_energy)
    w = w0 * (target / v_s0) ** 1.2
    assert fit.converged and fit.iterations <= 3
    assert float(fit.surface_energy) == pytest.approx(w, rel=3e-4)
    assert float(fit.d_vcs_d_w) == pytest.approx(5 / 6 * target / w, rel=1e-3)


@pytest.mark.parametrize(
    "model",
    [jaxdem.JKRModel("force"), jaxdem.DMTModel(tail=True), jaxdem.ThorntonNingModel()],
    ids=lambda m: m.name + ("-tail" if getattr(m, "tail", False) else ""),
)
def test_every_impact_of_a_box_is_decided(model):
    """R_eff 30 nm-10 um, v0 0.01-30 m/s, w 0.01-1 J/m^2, alpha_d 0-1, p_y 10 MPa-3 GPa (72
    impacts): every impact decided, no NaN, 0 <= e <= 1 + 1e-6 (the integration error, amplified
    by (v_well/v0)^2 far below the well speed: 5e-8 measured, DMT's tail at 0.01 m/s), and the
    integrator's energy error (undamped, the damping work) is below 1e-6 of the energy
    exchanged: the kinetic energy, the losses and the work of the adhesion force over the
    contact, 2 pi w R (h_max + z0)."""
    grid = np.meshgrid(
        np.geomspace(3e-8, 1e-5, 3), np.geomspace(0.01, 30, 4), [0.01, 1.0], [0.0, 1.0],
        [1e7, 3e9], indexing="ij",
    )  # fmt: skip
    r, v, w, a, p_y = (x.ravel()[::2] for x in grid)
    p = jaxdem.limestone(r_eff=r, surface_energy=w, alpha_d=a, yield_strength=p_y)
    if model.name == "thornton-ning":  # its range, w < pi^2 R p_y^3 / (2 E*^2): the rest refused
        inside = w < np.asarray(max_surface_energy(p))
        with pytest.raises(ValueError, match="surface_energy must be <"):
            jaxdem.impact(p, jnp.asarray(v), model)
        r, v, w, a, p_y = (x[inside] for x in (r, v, w, a, p_y))
        p = jaxdem.limestone(r_eff=r, surface_energy=w, alpha_d=a, yield_strength=p_y)
    out = jaxdem.impact(p, jnp.asarray(v), model)
    assert np.all(np.asarray(out.status) != jaxdem.UNDECIDED)
    for name in ("restitution", "max_overlap", "energy_damping", "energy_plastic", "contact_time"):
        assert np.all(np.isfinite(np.asarray(getattr(out, name)))), name
    e = np.asarray(out.restitution)
    assert np.all((e >= 0) & (e <= 1 + 1e-6))
    m = np.asarray(jaxdem.effective_mass(p))
    kinetic = 0.5 * m * v**2
    adhesion = 2 * np.pi * w * r * (np.asarray(out.max_overlap) + float(p.separation))
    exchanged = kinetic + np.abs(out.energy_damping) + np.abs(out.energy_plastic) + adhesion
    # Undamped, the damping work is the integrator's energy error; no loss is ever a gain
    # inside the law's range.
    w_d, w_p, ok = (np.asarray(x) for x in (out.energy_damping, out.energy_plastic, out.valid))
    exchanged = np.asarray(exchanged)
    assert np.all(np.abs(w_d[a == 0]) <= 1e-6 * exchanged[a == 0])
    assert np.all(w_d >= -1e-6 * exchanged) and np.all((w_p >= -1e-6 * exchanged)[ok])
