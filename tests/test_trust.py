"""Nothing silently wrong: strong damping, very slow adhesive impacts, impacts that stick before
they turn, and invalid inputs under `jit` — each decided as the diffrax reference decides it, or
marked (`Outcome.valid`, `Outcome.invalid`)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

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


def test_an_impact_stuck_before_it_turns_reports_a_bound_on_its_largest_overlap(strongly_damped):
    """Both solvers decide where the stuck criterion crosses zero, so they report the same
    `max_overlap`: for an impact stuck before it turned, the energy bound on its turning point
    (`reachable_overlap`; the escape bound behind it is checked against an independent
    integration in `test_contact.py`)."""
    a, v, gear, ref = strongly_damped
    stuck = np.asarray(gear.stuck)
    assert stuck.sum() >= 4
    np.testing.assert_allclose(
        np.asarray(gear.max_overlap)[stuck], np.asarray(ref.max_overlap)[stuck], rtol=1e-6
    )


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
