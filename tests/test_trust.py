"""Nothing silently wrong: strong damping, very slow adhesive impacts, impacts that stick before
they turn, and invalid inputs under `jit` — each decided as the diffrax reference decides it, or
marked (`Outcome.valid`, `Outcome.invalid`)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import si_constants

import jaxdem
from jaxdem import Invalid

ALPHAS = np.array([0.2, 2.0, 40.0])
SPEEDS = np.array([2 / 60, 1.0])


@pytest.fixture(scope="module")
def strongly_damped():
    """Limestone (adhesive, elastic law) from light to strong damping: Gear and diffrax."""
    a, v = (m.ravel() for m in np.meshgrid(ALPHAS, SPEEDS, indexing="ij"))
    p = jaxdem.limestone(alpha_d=a)
    gear = jaxdem.impact(p, v, "elastic")
    ref = jaxdem.impact(p, v, "elastic", solver="diffrax")
    return a, v, gear, ref


def test_strong_damping_is_decided_as_the_reference_decides(strongly_damped):
    a, v, gear, ref = strongly_damped
    np.testing.assert_array_equal(gear.status, ref.status)
    assert bool(jnp.all(gear.status != jaxdem.UNDECIDED))
    np.testing.assert_allclose(gear.restitution, ref.restitution, atol=1e-4)
    # Damping only removes energy, and the balance closes (docs/model.md §3).
    assert bool(jnp.all(gear.energy_damping >= 0))
    assert float(jnp.max(jnp.abs(gear.energy_residual))) < 1e-6
    assert bool(jnp.all(gear.valid))
    # Strongly damped, even 1 m/s sticks (the paper's limestone detaches at alpha_d = 0.2).
    stuck = np.asarray(gear.stuck)
    assert not stuck[(a == 0.2) & (v == 1.0)].any() and stuck[a == 40.0].all()


def test_an_impact_stuck_before_it_turns_reports_its_largest_overlap(strongly_damped):
    """An impact stuck before it turned reports as `max_overlap` the turning point it goes on
    to, or the equilibrium a creeping one approaches (`jaxdem.integrate.turning_point`), on both
    solvers: against scipy's Radau integrating the whole impact in time, from the range's
    edge (the jump-in ramp of eq. 10, then F_h0 + K h^(3/2) + Tsuji), to its turn; a particle
    that has not turned by then creeps to K h^(3/2) = |F_h0| (the law's bound was up to 39 %
    above)."""
    from scipy.integrate import solve_ivp

    a, v, gear, ref = strongly_damped
    stuck = np.asarray(gear.stuck)
    assert stuck.sum() >= 4
    for i in np.flatnonzero(stuck):
        c = si_constants(jaxdem.limestone(alpha_d=a[i]))
        m, k, f_h0, sep = c["m"], c["K"], c["f_h0"], abs(c["a"])
        damping = a[i] * np.sqrt(m * k)

        def rhs(t, y, m=m, k=k, f_h0=f_h0, sep=sep, damping=damping):
            h, hdot = y
            if h < 0:  # the range: the attraction rises linearly to F_h0 at contact
                return [hdot, -f_h0 * (1.0 + h / sep) / m]
            return [hdot, -(f_h0 + k * h**1.5 + damping * h**0.25 * hdot) / m]

        turned = lambda t, y: y[1]  # noqa: E731
        turned.terminal, turned.direction = True, -1
        t_scale = (m / k) ** 0.4 * v[i] ** -0.2
        sol = solve_ivp(rhs, (0, 10 * t_scale), [-sep, v[i]], "Radau", events=turned,
                        rtol=1e-11, atol=1e-30)  # fmt: skip
        equilibrium = (abs(f_h0) / k) ** (2.0 / 3.0)
        if len(sol.t_events[0]):
            truth = sol.y_events[0][0][0]
        else:
            assert sol.y[0].max() <= equilibrium
            truth = equilibrium
        for out in (gear, ref):
            assert float(out.max_overlap[i]) == pytest.approx(truth, rel=1e-7), (a[i], v[i])
        # float32 (the continuation's tolerance no tighter than its rounding): within 1e-4.
        with jax.enable_x64(False):
            single = jaxdem.impact(
                jaxdem.limestone(alpha_d=jnp.float32(a[i])), jnp.float32(v[i]), "elastic"
            )
        assert single.max_overlap.dtype == jnp.float32 and bool(single.stuck)
        assert float(single.max_overlap) == pytest.approx(truth, rel=1e-4), (a[i], v[i])


def test_a_very_slow_adhesive_impact_is_marked_ill_conditioned():
    """e^2 = 1 - W / (m v0^2 / 2) amplifies the integration's energy error by (v_c/v0)^2
    (docs/model.md §4): at 1e-6 m/s on limestone that is ~1e9, and undamped the whole
    damping work is the error — marked, with both reasons."""
    p = jaxdem.limestone(alpha_d=0.0)
    out = jaxdem.impact(p, np.array([1e-6, 1.0]), "elastic")
    slow, fast = (jax.tree.map(lambda x, i=i: x[i], out) for i in range(2))
    amplification = float((jaxdem.contact_velocity(p, 1e-6) / 1e-6) ** 2)
    assert amplification > 1e6
    assert not bool(slow.valid)
    assert jaxdem.invalid_reasons(slow.invalid) == ("energy", "conditioning")
    assert bool(fast.valid) and abs(float(fast.energy_residual)) < 1e-9
    # Undamped, the residual is the whole (signed) change of the mechanical energy.
    assert float(slow.energy_residual) == pytest.approx(1 - float(slow.restitution) ** 2)


def test_invalid_inputs_under_jit_give_nan_and_nan_derivatives():
    p = jaxdem.limestone()

    @jax.jit
    def outcome(alpha, v0):
        return jaxdem.impact(p._replace(alpha_d=alpha), v0, "elastic")

    def e(alpha, v0):
        return outcome(alpha, v0).restitution

    grads = jax.jit(jax.grad(e, (0, 1)))  # one program for every input below

    for alpha, v0 in [(-1.0, 1.0), (0.2, -1.0), (np.nan, 1.0), (0.2, np.inf)]:
        out = outcome(alpha, v0)
        assert np.isnan(float(out.restitution)) and np.isnan(float(out.max_overlap))
        assert not bool(out.valid) and int(out.invalid) & Invalid.INPUT
        assert int(out.status) == jaxdem.UNDECIDED
        assert all(np.isnan(g) for g in grads(alpha, v0))
    # ... and the lanes in range keep their values and derivatives.
    good = grads(0.2, 1.0)[0]
    assert np.isfinite(float(good)) and float(good) < 0
    batch = jax.vmap(outcome)(jnp.array([0.2, -1.0]), jnp.array([1.0, 1.0]))
    assert float(batch.restitution[0]) == pytest.approx(float(e(0.2, 1.0)), rel=1e-12)
    assert np.isnan(float(batch.restitution[1]))
