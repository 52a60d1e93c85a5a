"""Gradients of the outcome, and the inverse problems: alpha_d from e, and a curve fit."""

import math

import jax
import numpy as np
import pytest
from helpers import DIFFERENTIATED, PAPER_TABLE

import jaxdem
from jaxdem.cli._main import main
from jaxdem.studies._calibrate import ALPHA_MAX, CALIBRATION_STEPS

FITTED = DIFFERENTIATED


def central_difference(f, p, name, rel=1e-5):
    x = float(getattr(p, name))
    d = rel * abs(x)
    return (f(p._replace(**{name: x + d})) - f(p._replace(**{name: x - d}))) / (2 * d)


def test_gradients_of_restitution_and_max_overlap_match_central_differences():
    """`sensitivities` of e and h_max w.r.t. every fitted parameter against central differences,
    on the elastic-plastic model (at 1 m/s it yields: every branch of the law is differentiated)."""
    model = "elastic-plastic"
    p = jaxdem.limestone(alpha_d=0.3)
    v0 = 1.0
    for quantity in ["restitution", "max_overlap"]:
        sens = jaxdem.sensitivities(p, v0, model, quantity)
        assert bool(sens.smooth) and int(sens.status) == jaxdem.DETACHED

        def f(q, quantity=quantity):
            return float(getattr(jaxdem.impact(q, v0, model), quantity))

        value = f(p)
        assert float(sens.value) == pytest.approx(value, rel=1e-12)
        for name in FITTED:
            g = float(getattr(sens.gradient, name))
            fd = central_difference(f, p, name)
            assert math.isfinite(g), (quantity, name)
            # Relative to the size of the effect: |dq/dlog p| compared with q itself.
            x = abs(float(getattr(p, name)))
            assert abs(g - fd) * x <= 1e-4 * max(abs(fd) * x, 1e-6 * abs(value)), (
                quantity,
                name,
                g,
                fd,
            )


def _barely(model_value, lo, hi, target, steps=30):
    """Bisection in log v0 on a monotone function, to where it crosses `target`."""
    for _ in range(steps):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if model_value(mid) < target else (lo, mid)
    return math.sqrt(lo * hi)


def test_gradients_are_finite_in_grazing_cases_and_flagged_where_the_outcome_jumps():
    p = jaxdem.limestone(alpha_d=0.3)
    h_y = float(jaxdem.yield_overlap(p))
    # Barely yielding / barely not yielding: h_max = h_Y (1 +- 1e-6).
    v_y = _barely(lambda v: float(jaxdem.impact(p, v, "elastic").max_overlap), 0.01, 10.0, h_y)
    # Barely detaching: just above the critical sticking velocity.
    v_cs = float(jaxdem.critical_sticking_velocity(p, model="elastic-plastic").v_cs)
    for v0 in [v_y * (1 + 1e-6), v_y * (1 - 1e-6), v_cs * 1.01]:
        sens = jaxdem.sensitivities(p, v0, "elastic-plastic")
        assert bool(sens.smooth)
        assert all(math.isfinite(float(x)) for x in jax.tree.leaves(sens.gradient))
        assert math.isfinite(float(sens.d_v0))
    # Just above v_cs the restitution rises steeply with v0 (e ~ sqrt(v0 - v_cs)).
    assert float(jaxdem.sensitivities(p, v_cs * 1.01, "elastic-plastic").d_v0) > 1.0 / v_cs
    # Stuck: e jumps at v_cs, so its gradient is reported as meaningless, not as a number.
    stuck = jaxdem.sensitivities(p, v_cs * 0.5, "elastic-plastic")
    assert not bool(stuck.smooth) and int(stuck.status) == jaxdem.STUCK
    assert all(math.isnan(float(x)) for x in jax.tree.leaves(stuck.gradient))


def test_gradient_of_the_critical_sticking_velocity_matches_central_differences():
    """v_cs is the root of the exit energy (v0 e)^2; its gradient by the implicit-function
    theorem against central differences of high-precision bisections."""
    p = jaxdem.limestone(alpha_d=0.3)
    sens = jaxdem.critical_velocity_sensitivity(p, "elastic-plastic")
    assert bool(sens.smooth)

    def v_cs(q):
        return float(
            jaxdem.critical_sticking_velocity(
                q, "elastic-plastic", rtol=1e-8, steps_per_contact=400
            ).v_cs
        )

    assert float(sens.value) == pytest.approx(v_cs(p), rel=1e-5)
    for name in ["alpha_d", "adhesion_force"]:
        fd = central_difference(v_cs, p, name, rel=1e-3)
        assert float(getattr(sens.gradient, name)) == pytest.approx(fd, rel=1e-3), name


TARGETS = np.array(
    [0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.99, *PAPER_TABLE.values()]
)


def test_calibrated_damping_is_the_exact_inverse_without_adhesion():
    p = jaxdem.limestone(adhesion_force=0.0)
    fit = jaxdem.calibrate_damping(TARGETS, p, v0=1.0, model="elastic")
    assert fit.alpha_d.shape == TARGETS.shape
    assert bool(np.all(fit.converged))
    exact = np.asarray(jaxdem.damping_from_restitution(TARGETS))
    np.testing.assert_allclose(fit.alpha_d, exact, atol=1e-4)
    # The paper's alpha_d = 0.2 / 0.3 / 0.4 / 0.5 back from xi = 0.76 / 0.65 / 0.56 / 0.48
    # (rounded to two digits in the paper, hence 0.01).
    np.testing.assert_allclose(fit.alpha_d[-4:], list(PAPER_TABLE), atol=0.011)


def test_calibrated_damping_with_adhesion_reproduces_the_target():
    """With adhesion there is no formula: an independent impact at the fitted alpha_d must give
    the target."""
    p = jaxdem.limestone(r_eff=1e-6)
    targets = np.linspace(0.2, 0.95, TARGETS.size)
    fit = jaxdem.calibrate_damping(targets, p, v0=0.5, model="elastic")
    assert bool(np.all(fit.converged))
    e = np.asarray(
        jaxdem.impact(p._replace(alpha_d=np.asarray(fit.alpha_d)), 0.5, "elastic").restitution
    )
    np.testing.assert_allclose(e, targets, atol=1e-6)


@pytest.fixture(scope="module")
def curve():
    truth = jaxdem.limestone(alpha_d=0.3)
    v0 = np.geomspace(0.06, 5.0, 10)
    e = np.asarray(jaxdem.impact(truth, v0, "elastic-plastic").restitution)
    start = jaxdem.limestone(alpha_d=0.2, adhesion_force=-2.0e-9, yield_strength=400e6)
    return v0, e, start, np.array([0.3, -2.64e-9, 300e6])


def test_curve_fit_recovers_alpha_adhesion_and_yield_strength(curve):
    v0, e, start, truth = curve
    fit = jaxdem.fit_restitution_curve(v0, e, start, "elastic-plastic")
    assert fit.names == ("alpha_d", "adhesion_force", "yield_strength")
    np.testing.assert_allclose(fit.values, truth, rtol=1e-2)
    assert np.all(fit.status == jaxdem.DETACHED)
    # Noiseless data: the fitted curve is the data (to the 100-step discretisation, ~1e-8), and
    # Levenberg-Marquardt accepts only steps that lower the loss.
    np.testing.assert_allclose(fit.restitution, e, rtol=0, atol=1e-6)
    assert fit.loss == pytest.approx(0.5 * np.sum((fit.restitution - e) ** 2), rel=1e-9, abs=1e-30)
    assert fit.history[0] > fit.history[-1] and np.all(np.diff(fit.history) <= 0)
    assert fit.converged and fit.history.size == fit.iterations + 1


def test_curve_fit_in_float32(curve):
    """With JAX's x64 mode off the fit runs in float32 and still recovers the truth from a
    noiseless curve (float32 leaves ~1e-6 on e). On this one the L-BFGS fit before stopped 31 %
    off in F_h0 and said it had converged (`scripts/benchmarks/bench_fit.py --float32`)."""
    _, _, start, truth = curve
    # The curve's program (its lane count), on 0.3-3 m/s: a fit where L-BFGS stopped early.
    v0 = np.geomspace(0.3, 3.0, 10)
    e = np.asarray(jaxdem.impact(jaxdem.limestone(alpha_d=0.3), v0, "elastic-plastic").restitution)
    with jax.enable_x64(False):
        fit = jaxdem.fit_restitution_curve(v0, e, start, "elastic-plastic")
    assert fit.restitution.dtype == np.float32
    np.testing.assert_allclose(fit.values, truth, rtol=1e-2)
    assert fit.converged and np.all(fit.status == jaxdem.DETACHED)


def test_curve_fit_refuses_bad_input():
    """Refused before anything is compiled, with the parameter named."""
    v0, e = np.array([0.5, 1.0, 2.0, 4.0]), np.array([0.6, 0.5, 0.45, 0.4])
    cases = {
        "fit must name": dict(fit=("colour",)),
        "max_iter": dict(max_iter=0),
        "sigma": dict(sigma=0.0),
        "non-zero": dict(params=jaxdem.limestone(adhesion_force=0.0)),
        "more than once": dict(fit=("alpha_d", "alpha_d")),
        # Tomas' laws read no surface energy; JKR reads no jump-in force.
        "does not use \\['surface_energy'\\]": dict(fit=("surface_energy",)),
        "does not use \\['adhesion_force'\\]": dict(model="jkr", fit=("adhesion_force",)),
    }
    for message, kw in cases.items():
        with pytest.raises(ValueError, match=message):
            jaxdem.fit_restitution_curve(v0, e, **kw)
    with pytest.raises(ValueError, match="same length"):
        jaxdem.fit_restitution_curve(v0, e[:3])
    with pytest.raises(ValueError, match="restitution data"):
        jaxdem.fit_restitution_curve(v0, e + 0.5)


def test_curve_fit_uncertainty_covers_the_truth_with_1_percent_noise(curve):
    v0, e, start, truth = curve
    noisy = e * (1 + 0.01 * np.random.default_rng(0).standard_normal(e.shape))
    fit = jaxdem.fit_restitution_curve(v0, noisy, start, "elastic-plastic", relative=True)
    z = (fit.values - truth) / fit.std
    assert np.all(np.abs(z) < 3), z
    # ... and is an honest size: a 1 % error per point gives per-mille to per-cent parameters.
    rel = fit.std / np.abs(fit.values)
    assert np.all((rel > 1e-4) & (rel < 0.1)), rel


def test_calibrate_cli(capsys):
    # Elastic-plastic at 5 m/s: plastic work caps e near 0.3 even without damping, so 0.9 is
    # out of reach. The command refuses it before optimising (exit status 2, one line on stderr)
    # with the reachable range and what would reach the target.
    code = main(["calibrate", "--target-restitution", "0.9", "--v0", "5", "--json"])
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert "not reachable" in err and "--model elastic" in err and "e in [" in err
    # e at alpha_d = 0 (and ALPHA_MAX: the two impacts of the command's range check, whose
    # compiled solve this is).
    ends = jaxdem.limestone(alpha_d=np.array([0.0, ALPHA_MAX]))
    e_max = float(jaxdem.impact(ends, 5.0, steps_per_contact=CALIBRATION_STEPS).restitution[0])
    assert f"{e_max:.4g}]" in err
    code = main(["calibrate", "--target-restitution", "1.5"])
    out, err = capsys.readouterr()
    assert code == 2 and "target-restitution" in err and len(err.strip().splitlines()) == 1
    # --alpha-d is the unknown here: refused, not silently ignored.
    code = main(["calibrate", "--target-restitution", "0.5", "--alpha-d", "0.3"])
    out, err = capsys.readouterr()
    assert code == 2 and "--alpha-d0" in err and len(err.strip().splitlines()) == 1


def test_unreachable_target_is_refused_with_the_reachable_range():
    """Without adhesion e(alpha_d) is Antypov & Elliott's, so the reachable range over
    [0, ALPHA_MAX] is [e(ALPHA_MAX), 1]: a target below it is refused without optimising (the
    closest the model comes is reported), and the other targets of the same call are fitted.
    (Same shape and settings as the exact-inverse test: the compiled fit is reused.)"""
    p = jaxdem.limestone(adhesion_force=0.0)
    e_min = float(jaxdem.restitution_from_damping(ALPHA_MAX))
    targets = TARGETS.copy()
    targets[0] = 0.5 * e_min
    fit = jaxdem.calibrate_damping(targets, p, v0=1.0, model="elastic")
    reachable, converged = np.asarray(fit.reachable), np.asarray(fit.converged)
    assert not reachable[0] and np.all(reachable[1:])
    assert not converged[0] and np.all(converged[1:])
    # (e to ~1e-8 at the calibration's 100 steps per contact time, CALIBRATION_STEPS)
    np.testing.assert_allclose(np.asarray(fit.restitution_min), e_min, rtol=0, atol=1e-8)
    np.testing.assert_allclose(np.asarray(fit.restitution_max), 1.0, rtol=0, atol=1e-8)
    assert int(fit.iterations[0]) == 0 and float(fit.alpha_d[0]) == ALPHA_MAX
    assert float(fit.restitution[0]) == pytest.approx(e_min, abs=1e-8)
    exact = np.asarray(jaxdem.damping_from_restitution(targets[1:]))
    np.testing.assert_allclose(np.asarray(fit.alpha_d)[1:], exact, atol=1e-4)
