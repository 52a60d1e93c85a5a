"""The friction coefficient fitted to a tangential restitution curve e_t(theta) (issue 33, item 2):
`jaxdem.fit_friction` and `jaxdem fit DATA.csv` with the columns `angle, e_t`.

Cheap by construction: every fit has 8 points (one lane bucket, 16 lanes), the default
tangential law and `max_iter`, so the Python fits and the command line's share one compiled
program; the synthetic data come from one batched oblique solve; the refusals reach no solver.
"""

from __future__ import annotations

import json

import jax.numpy as jnp
import numpy as np
import pytest

from jaxdem.cli._main import main
from jaxdem.studies import fit_friction, oblique_impact

#: Chung & Ooi's test 4 (docs/model.md §9.6): an aluminium-oxide sphere (R = 2.5 mm) on a rigid
#: plane at |V| = 3.9 m/s, e = 0.98, mu = 0.092.
SPEED, MU, E = 3.9, 0.092, 0.98
AL2O3 = dict(radius=2.5e-3, density=4000.0, youngs_modulus=3.8e11, poisson_ratio=0.23)
FLAGS = [
    "--youngs-modulus", "380e9", "--poisson-ratio", "0.23", "--density", "4000",
    "--r-eff", "2.5e-3", "--mass-factor", "1", "--adhesion-force", "0",
    "--target-youngs-modulus", "inf", "--v0", str(SPEED),
]  # fmt: skip
#: Angles (deg) on both sides of the rigid-body sliding threshold tan(theta) = 3.5 mu (1 + e)
#: (32.5 deg): rolling (10, 20) and gross sliding (>= 40).
ANGLES = np.array([10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0])


@pytest.fixture(scope="module")
def data():
    """e_t(theta) made by the oblique solve with mu = 0.092 (noise-free)."""
    out = oblique_impact(SPEED, jnp.asarray(ANGLES), MU, restitution=E, **AL2O3)
    assert np.all(np.asarray(out.converged))
    return np.asarray(out.tangential_restitution)


@pytest.fixture(scope="module")
def fitted(data):
    return fit_friction(ANGLES, data, speed=SPEED, restitution=E, start=0.3, **AL2O3)


def test_recovers_the_friction_of_the_data(fitted):
    """Noise-free data of a known mu, across the rolling and the gross-sliding range, give mu
    back from a start three times too large, to the solve's tolerance (1e-10)."""
    assert fitted.converged
    assert fitted.names == ("friction",)
    assert abs(fitted.friction / MU - 1) < 1e-6
    assert fitted.residual_norm < 1e-8
    assert fitted.friction_std < 1e-6 * MU
    assert fitted.history[0] > 1e3 * fitted.history[-1]
    # Both regimes are in the data: gross sliding well above the threshold, none far below it.
    assert np.all(fitted.sliding[ANGLES >= 40]) and not np.any(fitted.sliding[ANGLES <= 20])
    # The Jacobian is the curve's derivative: d e_t/d mu = -(1 + e)/tan(theta) in gross sliding
    # (rigid body; here to the damped tail's share of the normal impulse, ~1e-4).
    slide = ANGLES >= 40
    expected = -(1 + E) / np.tan(np.radians(ANGLES[slide]))
    np.testing.assert_allclose(fitted.jacobian[slide, 0], expected, rtol=1e-3)


def test_gear_fit_is_the_diffrax_fit(tmp_path, capsys, data, fitted):
    """`solver="gear"`: the same data fitted through Gear's oblique solve (forward-mode
    Jacobian through its loop) give the chain's fit, to Gear's accuracy at 400 steps per
    contact time (its e_t within 1e-6 of the chain's: tests/test_oblique_gear.py): mu within
    1e-5 of the diffrax fit's (|de_t/dmu| ~ 1-10 here), the curve within 1e-6; and `jaxdem fit
    --solver gear` is the same fit (its compiled program)."""
    gear = fit_friction(ANGLES, data, speed=SPEED, restitution=E, start=0.3, solver="gear",
                        **AL2O3)  # fmt: skip
    path = tmp_path / "et.csv"
    path.write_text("angle,e_t\n" + "".join(f"{a!r},{e!r}\n" for a, e in zip(
        ANGLES.tolist(), data.tolist(), strict=True)))  # fmt: skip
    argv = ["fit", str(path), "--restitution", str(E), "--friction", "0.3", *FLAGS,
            "--solver", "gear", "--steps-per-contact", "400", "--json"]  # fmt: skip
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["solver"] == "gear"
    assert out["parameters"]["friction"]["value"] == pytest.approx(gear.friction, rel=1e-12)
    assert gear.converged
    assert abs(gear.friction / fitted.friction - 1) < 1e-5
    np.testing.assert_allclose(gear.tangential_restitution, fitted.tangential_restitution,
                               rtol=0, atol=1e-6)  # fmt: skip
    np.testing.assert_allclose(gear.jacobian, fitted.jacobian, rtol=1e-4, atol=1e-6)
    assert np.array_equal(gear.sliding, fitted.sliding)


def test_gross_sliding_fit_is_the_closed_form():
    r"""In gross sliding the tangential impulse is mu times the normal one, so for e = 1 (no
    damping, no tensile tail) $e_t = 1 - \mu c_i$, $c_i = 2/\tan\theta_i$, exactly. The
    weighted least squares $\min\sum_i (1 - \mu c_i - e_{t,i})^2/\sigma_i^2$ is then solved by
    $\mu = \sum_i c_i(1 - e_{t,i})/\sigma_i^2 / \sum_i c_i^2/\sigma_i^2$, with the standard error
    $(\sum_i c_i^2/\sigma_i^2)^{-1/2}$: the fit of perturbed data must equal both."""
    angles = np.array([40.0, 46.0, 52.0, 58.0, 64.0, 70.0, 76.0, 82.0])
    c = 2.0 / np.tan(np.radians(angles))
    noise = 2e-3 * np.array([1, -1, 0.5, -0.5, 1, 0.3, -0.8, 0.2])
    e_t = 1 - MU * c + noise
    sigma = 1e-3 * (1 + np.arange(8) / 8)
    w2 = 1 / sigma**2
    mu = np.sum(w2 * c * (1 - e_t)) / np.sum(w2 * c**2)
    fit = fit_friction(angles, e_t, speed=SPEED, restitution=1.0, sigma=sigma, **AL2O3)
    assert fit.converged and np.all(fit.sliding)
    assert abs(fit.start / mu - 1) < 1e-12  # (the default start is this least squares)
    assert abs(fit.friction / mu - 1) < 1e-8
    assert abs(fit.friction_std / np.sum(w2 * c**2) ** -0.5 - 1) < 1e-6
    np.testing.assert_allclose(fit.tangential_restitution, 1 - mu * c, rtol=0, atol=1e-9)


def test_command_line_round_trip(tmp_path, capsys, data, fitted):
    """`jaxdem fit DATA.csv --fit friction --v0 ... --json` on the data written as angle,e_t
    (rows shuffled) gives the Python fit's mu and curve, from the default start: the
    gross-sliding estimate, below mu since the rolling impacts lose less tangential velocity
    than sliding would (1 - e_t < mu (1 + e)/tan(theta))."""
    path = tmp_path / "et.csv"
    order = [3, 0, 7, 1, 6, 2, 5, 4]
    rows = "".join(f"{float(ANGLES[i])!r},{float(data[i])!r}\n" for i in order)
    path.write_text("angle,e_t\n" + rows)
    argv = ["fit", str(path), "--fit", "friction", "--restitution", str(E), *FLAGS, "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["fit"] == "oblique" and out["converged"] is True
    assert abs(out["parameters"]["friction"]["value"] / MU - 1) < 1e-6
    assert 0 < out["start"] < MU
    assert out["angle"] == sorted(ANGLES.tolist())
    np.testing.assert_allclose(out["fitted"], fitted.tangential_restitution, rtol=1e-9)
    assert out["restitution_set"] == E and out["tangential_model"] == "mindlin-rescaled"


#: An adhesive curve (DMT, w = 5 J/m^2) at 0.2 m/s, where the pull-off force 2 pi w R is ~0.7 %
#: of the peak normal force (~12 N), so Thornton's cap mu|F_ne + 2F_po| moves e_t visibly; and
#: alpha_d for e ~ 0.98 (a restitution is refused with adhesion).
SLOW, W, ALPHA = 0.2, 5.0, 0.0144


def test_command_line_fits_an_adhesive_law(tmp_path, capsys):
    """`jaxdem fit --model dmt --surface-energy W`: DMT data of a known mu give it back; fitted
    with Hertz-Tsuji instead, the same data give a different mu, since the adhesive cap adds
    2 mu F_po to the sliding impulse, so the Hertz fit takes a larger mu. And d e_t/d mu of the
    adhesive law, forward mode, is its central difference."""
    out = oblique_impact(SLOW, jnp.asarray(ANGLES), MU, model="dmt", surface_energy=W,
                         alpha_d=ALPHA, **AL2O3)  # fmt: skip
    assert np.all(np.asarray(out.converged)) and not np.any(np.asarray(out.stuck))
    path = tmp_path / "et.csv"
    rows = zip(ANGLES.tolist(), np.asarray(out.tangential_restitution).tolist(), strict=True)
    path.write_text("angle,e_t\n" + "".join(f"{a!r},{e!r}\n" for a, e in rows))
    base = ["fit", str(path), "--fit", "friction", *FLAGS, "--v0", str(SLOW), "--json"]
    adhesive = ["--model", "dmt", "--surface-energy", str(W), "--alpha-d", str(ALPHA)]
    assert main([*base, *adhesive]) == 0
    fit = json.loads(capsys.readouterr().out)
    assert fit["converged"] is True and fit["model"] == "dmt"
    assert abs(fit["parameters"]["friction"]["value"] / MU - 1) < 1e-6
    main([*base, "--alpha-d", str(ALPHA)])
    hertz = json.loads(capsys.readouterr().out)
    assert hertz["parameters"]["friction"]["value"] > MU * (1 + 1e-3)
    # The forward derivative through the adhesive law (the fit's Jacobian, jax.jacfwd of the
    # solve) against central differences of the solve itself.
    data = np.asarray(out.tangential_restitution)
    kw = dict(model="dmt", surface_energy=W, alpha_d=ALPHA, **AL2O3)
    fit = fit_friction(ANGLES, data, speed=SLOW, **kw)

    # The solve's own noise (~1e-8 in e_t) amplified by a difference, ~1e-8/h, against the
    # truncation (~h^2; e_t(mu) curves near the sliding threshold, 3.4e-4 at 30 deg for
    # h = 2e-4): Richardson's extrapolation of h = 2e-4 and 1e-4 removes the h^2 term, and
    # leaves at most 4e-5 (measured, at 10 deg: the noise), so 1e-4 bounds it absolutely.
    def central(h):
        hi, lo = (oblique_impact(SLOW, jnp.asarray(ANGLES), fit.friction + d, **kw)
                  for d in (h, -h))  # fmt: skip
        return (np.asarray(hi.tangential_restitution) - np.asarray(lo.tangential_restitution)) / (
            2 * h
        )

    fd = (4 * central(1e-4) - central(2e-4)) / 3
    np.testing.assert_allclose(fit.jacobian[:, 0], fd, rtol=0, atol=1e-4)


def test_jkr_derivative_is_its_central_difference():
    """d e_t/d mu through JKR (on its own state and clock, the contact radius collapsing at the
    break): the fit's forward-mode Jacobian against central differences of the solve, and the
    fit gives back the mu of JKR data (the same compiled programs as DMT's: the law is traced).
    At 0.2 m/s and w = 5 J/m^2 the pull-off force 1.5 pi w R is ~0.5 % of the peak force; every
    angle rebounds (this sphere's JKR sticking velocity is 2-5 mm/s)."""
    kw = dict(model="jkr", surface_energy=W, alpha_d=ALPHA, **AL2O3)
    out = oblique_impact(SLOW, jnp.asarray(ANGLES), MU, **kw)
    assert np.all(np.asarray(out.converged)) and not np.any(np.asarray(out.stuck))
    data = np.asarray(out.tangential_restitution)
    fit = fit_friction(ANGLES, data, speed=SLOW, **kw)
    assert fit.converged and abs(fit.friction / MU - 1) < 1e-6
    # The solve's own noise, ~1e-8 in e_t, is amplified in a difference (~1e-8/h), its
    # truncation grows as h^2 (near the sliding threshold, 20-30 deg, e_t(mu) curves): h = 2e-4
    # keeps both below 2e-5 on every angle (measured, against derivatives up to 3.3 in size),
    # so 1e-4 bounds the difference absolutely.
    h = 2e-4
    hi, lo = (oblique_impact(SLOW, jnp.asarray(ANGLES), fit.friction + d, **kw) for d in (h, -h))
    fd = (np.asarray(hi.tangential_restitution) - np.asarray(lo.tangential_restitution)) / (2 * h)
    np.testing.assert_allclose(fit.jacobian[:, 0], fd, rtol=0, atol=1e-4)
    # At 80 deg it slides: e_t = 1 - mu J/(m V_t) falls with mu, beyond the rigid-body
    # -(1 + e)/tan(theta) (the adhesive cap adds 2 mu F_po to the impulse); at 10 deg it
    # micro-slips, and more friction returns more of the stored tangential energy.
    e = float(np.asarray(out.normal_restitution)[-1])
    assert fit.jacobian[-1, 0] < -(1 + e) / np.tan(np.radians(80.0)) < 0 < fit.jacobian[0, 0]


#: (mu, s) of the two-parameter fit's data, and its angles: s moves e_t where the contact sticks
#: or micro-slips (5-30 deg here), mu everywhere.
MU_S, RATIO = 0.15, 0.6
ANGLES_S = np.array([5.0, 10.0, 15.0, 20.0, 30.0, 45.0, 60.0, 75.0])


@pytest.fixture(scope="module")
def fitted_pair():
    """e_t made with (mu, s) = (0.15, 0.6), fitted from the default start (the gross-sliding
    estimate of mu, s = 1)."""
    out = oblique_impact(SPEED, jnp.asarray(ANGLES_S), MU_S, restitution=E,
                         stiffness_ratio=RATIO, **AL2O3)  # fmt: skip
    data = np.asarray(out.tangential_restitution)
    fit = ("friction", "stiffness_ratio")
    return data, fit_friction(ANGLES_S, data, speed=SPEED, restitution=E, fit=fit, **AL2O3)


def test_recovers_friction_and_stiffness_ratio(tmp_path, capsys, fitted_pair):
    """Noise-free data of known (mu, s), from a start at s = 1 and mu below the data's: both
    back to 1e-6, by Python and by `jaxdem fit --fit friction,stiffness_ratio` (the same fit).
    (e_t is not monotone in s at small angles, so the problem has other local minima: from
    (0.3, 1.5) Levenberg-Marquardt stops at (0.23, 3.7) with a residual of 0.26.)"""
    data, fit = fitted_pair
    assert fit.converged and fit.names == ("friction", "stiffness_ratio")
    assert fit.start < MU_S
    assert abs(fit.friction / MU_S - 1) < 1e-6 and abs(fit.stiffness_ratio / RATIO - 1) < 1e-6
    assert fit.residual_norm < 1e-8 and np.all(fit.std < 1e-6)
    assert fit.jacobian.shape == (8, 2)
    # s moves e_t only where the impact does not slide grossly.
    assert np.all(
        np.abs(fit.jacobian[fit.sliding, 1]) < 1e-3 * np.abs(fit.jacobian[fit.sliding, 0])
    )
    assert np.max(np.abs(fit.jacobian[~fit.sliding, 1])) > 0.1
    path = tmp_path / "et.csv"
    path.write_text(
        "angle,e_t\n"
        + "".join(f"{float(a)!r},{float(e)!r}\n" for a, e in zip(ANGLES_S, data, strict=True))
    )
    argv = ["fit", str(path), "--fit", "friction,stiffness_ratio", "--restitution", str(E),
            *FLAGS, "--json"]  # fmt: skip
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    got = out["parameters"]
    assert abs(got["friction"]["value"] / MU_S - 1) < 1e-6
    assert abs(got["stiffness_ratio"]["value"] / RATIO - 1) < 1e-6
    assert out["tangential_stiffness_ratio"] == pytest.approx(got["stiffness_ratio"]["value"])


@pytest.fixture
def no_work(monkeypatch):
    """Any solve a refused command reaches fails the test."""
    import jaxdem.studies

    def forbidden(*args, **kwargs):
        raise AssertionError("the command did work before refusing its input")

    for name in ("fit_friction", "oblique_impact", "fit_restitution_curve", "impact"):
        monkeypatch.setattr(jaxdem.studies, name, forbidden)


GOOD = "angle,e_t\n30,0.7\n60,0.9\n"
REFUSED = [
    ("angle,e_t,colour\n30,0.7,red\n60,0.9,red\n", [], "unknown column"),
    ("angle,e\n30,0.7\n60,0.9\n", [], "unknown column"),
    ("angle,e_t\n30,0.7\n90,0.9\n", [], "column 'angle'"),
    ("angle,e_t\n-5,0.7\n60,0.9\n", [], "column 'angle'"),
    ("angle,e_t\n0,0.7\n60,0.9\n", [], "e_t is undefined"),
    ("angle,e_t\n30,x\n60,0.9\n", [], "column 'e_t'"),
    (GOOD, ["--fit", "alpha_d"], "friction, or friction and"),
    (GOOD, ["--fit", "stiffness_ratio"], "friction, or friction and"),
    (GOOD, ["--fit", "friction,stiffness_ratio"], "2 parameter(s)"),
    (GOOD, ["--tangential-stiffness-ratio", "0"], "--tangential-stiffness-ratio"),
    (GOOD, ["--angle", "30"], "--angle"),
    (GOOD, ["--friction", "0"], "--friction"),
    (GOOD, ["--adhesion-force", "-1e-7"], "--adhesion-force"),
    (GOOD, ["--model", "dmt", "--surface-energy", "0.1", "--restitution", "0.9"], "adhesive"),
    (GOOD, ["--model", "elastic-plastic"], "plastic"),
    (GOOD, ["--plot", "x.png"], "--plot"),
    (GOOD, ["--steps-per-contact", "400"], "--solver gear"),
]


@pytest.mark.parametrize(("text", "extra", "named"), REFUSED)
def test_command_line_refusals(tmp_path, capsys, no_work, text, extra, named):
    """Bad input: one line naming the column or flag, exit status 2, before any solve."""
    path = tmp_path / "bad.csv"
    path.write_text(text)
    flags = FLAGS
    if "--model" in extra:  # F_h0 = 0 is the elastic law's; another law does not read it
        i = FLAGS.index("--adhesion-force")
        flags = FLAGS[:i] + FLAGS[i + 2 :]
    assert main(["fit", str(path), *flags, *extra]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and named in err, err


def test_command_line_needs_v0_and_keeps_the_oblique_flags_off_v0_e(tmp_path, capsys, no_work):
    path = tmp_path / "et.csv"
    path.write_text(GOOD)
    assert main(["fit", str(path), *FLAGS[:-2]]) == 2
    assert "--v0" in capsys.readouterr().err
    curve = tmp_path / "e.csv"
    curve.write_text("v0,e\n1,0.5\n2,0.6\n3,0.7\n")
    assert main(["fit", str(curve), "--friction", "0.3"]) == 2
    assert "angle,e_t curve only" in capsys.readouterr().err
    assert main(["fit", str(curve), "--solver", "diffrax"]) == 2
    assert "--solver are taken by a fit of an angle,e_t curve only" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("change", "named"),
    [
        (dict(fit=("stiffness_ratio",)), "stiffness_ratio"),
        (dict(stiffness_ratio=-1.0), "stiffness_ratio"),
        (dict(fit=("friction", "friction")), "fit"),
        (dict(angle_deg=np.array([0.0, 30.0, 60.0])), "angle_deg"),
        (dict(angle_deg=np.array([30.0, 60.0, 95.0])), "angle_deg"),
        (dict(e_t=np.array([0.7, 0.8])), "angle_deg and e_t"),
        (dict(start=0.0), "start"),
        (dict(speed=-1.0), "speed"),
        (dict(restitution=0.9, alpha_d=0.1), "restitution or alpha_d"),
        (dict(sigma=0.0), "sigma"),
        (dict(solver="euler"), "solver"),
        (dict(solver="gear", steps_per_contact=5), "steps_per_contact"),
    ],
)
def test_python_refusals(change, named):
    """Bad input to `fit_friction`: a ValueError naming the parameter, before any solve."""
    angles, e_t = np.array([20.0, 40.0, 60.0]), np.array([0.7, 0.8, 0.9])
    kwargs = {"angle_deg": angles, "e_t": e_t, "speed": SPEED, **AL2O3, **change}
    with pytest.raises(ValueError, match=named):
        fit_friction(**kwargs)


def test_command_line_refuses_data_the_law_captures(tmp_path, capsys):
    """An adhesive law that captures an impact of the data leaves it no e_t: refused before the
    fit, naming the angles (it gave NaN standard errors, and a JSON error, after the fit)."""
    path = tmp_path / "slow.csv"
    path.write_text("angle,e_t\n45,0.7\n55,0.7\n65,0.7\n75,0.7\n85,0.7\n")
    flags = [f for f in FLAGS if f not in ("--adhesion-force", "0")][:-1] + ["0.01"]
    argv = ["fit", str(path), *flags, "--model", "jkr", "--surface-energy", "5", "--alpha-d", "0.1"]
    assert main([*argv, "--json"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "captures the impact at 75, 85 deg" in err, err
