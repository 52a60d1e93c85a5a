r"""Property-based tests (hypothesis) over the realistic parameter box of both models, float64.

The box: $R^{eff}$ 10 nm … 10 µm, $v_0$ 1 mm/s … 30 m/s, $p_f$ 10 MPa … 3 GPa, $\alpha_d$ in
$\{0, 0.2, 0.5, 1\}$, the limestone preset otherwise. Each example is a batch of `LANES`
impacts drawn from it (one compiled shape per model and setting, reused by every example), and
every impact of it must satisfy physics:

- it is decided (stuck or detached), and its outputs hold no NaN;
- $0 \le e \le 1$, up to the conditioning of $e$ far below the well speed: a relative energy
  error $\epsilon$ of $\tfrac12 m v_c^2$ moves $e$ by $\epsilon\kappa/2$, $\kappa = (v_c/v_0)^2$
  (up to $10^7$ in the box), so $e \le 1 + 10^{-11}\kappa$;
- neither loss is a gain, and undamped the damping work (the mechanical energy the path loses
  inside its phases: the integrator's error) is within $10^{-7}$ of the energy exchanged,
  $\tfrac12 m v_c^2 + E_{damping} + |E_{plastic}|$;
- stuck exactly when the escape energy is negative, and a detached impact's escape energy is
  its exit kinetic energy $\tfrac12 m (e v_0)^2$;
- $\partial e/\partial\alpha_d$ (forward mode through the solve) is finite everywhere;
- doubling the steps per contact time changes no outcome away from the stick/detach
  boundary (where $e < 0.05$ at either step count), and $e$ by less than $10^{-6}$ (plus the
  conditioning).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

import jaxdem

LANES = 16
MODELS = ("elastic", "elastic-plastic")
ALPHAS = (0.0, 0.2, 0.5, 1.0)
EXAMPLES = 4

lane = st.tuples(
    st.floats(-8.0, -5.0),  # log10 R_eff (m)
    st.floats(-3.0, np.log10(30.0)),  # log10 v0 (m/s)
    st.floats(7.0, np.log10(3e9)),  # log10 p_f (Pa)
    st.sampled_from(ALPHAS),
)
batch = st.lists(lane, min_size=LANES, max_size=LANES)

#: The cases of issue 10 that were left undecided before the loading-phase stuck criterion:
#: a soft (p_f = 10 MPa), strongly damped contact creeping towards equilibrium.
CREEPING = [(np.log10(3.16e-7), -3.0, 7.0, 1.0), (np.log10(0.3e-6), np.log10(0.08), 7.0, 0.5)]
CREEPING += [(-8.0, -3.0 + 0.5 * i, 7.0, ALPHAS[i % 4]) for i in range(LANES - 2)]


def _params(cases):
    r, v, pf, a = (np.array(x, dtype=float) for x in zip(*cases, strict=True))
    return jaxdem.limestone(r_eff=10**r, yield_strength=10**pf, alpha_d=a), 10**v


@functools.cache
def _solver(model: str):
    """The batched impact and its tangent in alpha_d, one jitted function per model, for every
    step count (a traced input)."""

    def solve(params, v0, steps):
        def e_of(alpha):
            out = jaxdem.impact(
                params._replace(alpha_d=alpha),
                v0,
                model,
                steps_per_contact=steps,
            )
            return out.restitution, out

        de, out = jax.jvp(e_of, (params.alpha_d,), (jnp.ones_like(params.alpha_d),), has_aux=True)[
            1:
        ]
        return out, de

    return jax.jit(solve)


def _solve(model, cases, steps=jaxdem.DEFAULT_STEPS_PER_CONTACT):
    params, v0 = _params(cases)
    return params, v0, *_solver(model)(params, jnp.asarray(v0), jnp.asarray(steps))


@pytest.mark.parametrize("model", MODELS)
@settings(max_examples=EXAMPLES, deadline=None, derandomize=True)
@given(cases=batch)
@example(cases=CREEPING)
def test_every_impact_decided_and_physical(model, cases):
    params, v0, out, de = _solve(model, cases)
    status = np.asarray(out.status)
    assert np.all((status == jaxdem.STUCK) | (status == jaxdem.DETACHED)), status
    for name in (
        "restitution",
        "max_overlap",
        "detachment_overlap",
        "contact_time",
        "energy_damping",
        "energy_plastic",
        "energy_final",
        "escape_energy",
    ):
        assert np.all(np.isfinite(np.asarray(getattr(out, name)))), name
    assert np.all(np.isfinite(np.asarray(de))), "d e / d alpha_d"

    m = np.asarray(jaxdem.effective_mass(params))
    vc = np.asarray(jaxdem.contact_velocity(params, v0))
    kappa = (vc / v0) ** 2
    e = np.asarray(out.restitution)
    assert np.all(e >= 0) and np.all(e <= 1 + 1e-11 * kappa), e
    stuck = status == jaxdem.STUCK
    assert np.all(e[stuck] == 0)

    # Neither loss is a gain, and undamped the damping work is only the integrator's energy
    # error, 1e-7 of the energy exchanged.
    w_d, w_p = np.asarray(out.energy_damping), np.asarray(out.energy_plastic)
    exchanged = 0.5 * m * vc**2 + np.abs(w_d) + np.abs(w_p)
    assert np.all(w_d >= -1e-7 * exchanged) and np.all(w_p >= -1e-7 * exchanged)
    undamped = np.broadcast_to(np.asarray(params.alpha_d), w_d.shape) == 0
    assert np.all(np.abs(w_d[undamped]) <= 1e-7 * exchanged[undamped])

    # The energy residual is its definition (Outcome.energy_residual) and as small as the
    # integrator's error; validity is the absence of every reason, the conditioning marked.
    kinetic_in = 0.5 * m * v0**2
    admitted = np.where(undamped, 0.0, np.maximum(w_d, 0.0)) + np.maximum(w_p, 0.0)
    residual = np.asarray(out.energy_residual)
    expected = (kinetic_in - np.asarray(out.energy_final) - admitted) / kinetic_in
    assert np.all(np.abs(residual - expected) <= 1e-9 * np.abs(expected) + 1e-12 * kappa)
    assert np.all(np.abs(residual) * kinetic_in <= 1e-7 * exchanged)
    invalid = np.asarray(out.invalid)
    assert np.array_equal(np.asarray(out.valid), invalid == 0)
    conditioned = (invalid & jaxdem.Invalid.CONDITIONING) != 0
    assert np.array_equal(conditioned, (status == jaxdem.DETACHED) & (kappa > 1e6))

    escape = np.asarray(out.escape_energy)
    # Stuck where the escape energy is negative: the stop lands on its root, so to rounding
    # of the energy exchanged there.
    assert np.all(escape[stuck] <= 1e-12 * exchanged[stuck]) and np.all(escape[~stuck] > 0)
    exit_ke = 0.5 * m * (e * v0) ** 2
    np.testing.assert_allclose(escape[~stuck], exit_ke[~stuck], rtol=1e-9)


@pytest.mark.parametrize("model", MODELS)
@settings(max_examples=EXAMPLES, deadline=None, derandomize=True)
@given(cases=batch)
def test_outcome_unchanged_with_twice_the_steps(model, cases):
    steps = jaxdem.DEFAULT_STEPS_PER_CONTACT
    params, v0, coarse, _ = _solve(model, cases, steps)
    *_, fine, _ = _solve(model, cases, 2 * steps)
    e1, e2 = np.asarray(coarse.restitution), np.asarray(fine.restitution)
    near_boundary = (np.minimum(e1, e2) < 0.05) & (np.maximum(e1, e2) > 0)
    same = ~near_boundary
    np.testing.assert_array_equal(np.asarray(coarse.status)[same], np.asarray(fine.status)[same])
    kappa = (np.asarray(jaxdem.contact_velocity(params, v0)) / v0) ** 2
    assert np.all(np.abs(e1 - e2)[same] <= 1e-6 + 1e-11 * kappa[same])


@pytest.mark.parametrize("model", MODELS)
@settings(max_examples=2, deadline=None, derandomize=True)
@given(cases=batch)
def test_float32_decides_what_float64_decides(model, cases):
    """float32 (JAX's default) over the same box: every impact decided, 0 <= e <= 1 up to the
    conditioning, and the same status and e (to 1e-3) as float64 wherever the problem is well
    conditioned for float32 ((v_c/v0)^2 < 1e2, docs/model.md §5) and away from the boundary;
    where it is not, the outcome is marked (`conditioning`) if it detached."""
    params, v0, out64, _ = _solve(model, cases)
    p32 = jaxdem.Params(*(jnp.asarray(x, jnp.float32) for x in params))
    out32 = jax.jit(lambda p, v: jaxdem.impact(p, v, model))(p32, jnp.asarray(v0, jnp.float32))
    s32, s64 = np.asarray(out32.status), np.asarray(out64.status)
    assert np.all((s32 == jaxdem.STUCK) | (s32 == jaxdem.DETACHED)), s32
    kappa = (np.asarray(jaxdem.contact_velocity(params, v0)) / v0) ** 2
    e32, e64 = np.asarray(out32.restitution), np.asarray(out64.restitution)
    assert np.all(e32 >= 0) and np.all(e32 <= 1 + 1e-5 * kappa)
    well = (kappa < 1e2) & ~((np.minimum(e32, e64) < 0.05) & (np.maximum(e32, e64) > 0))
    np.testing.assert_array_equal(s32[well], s64[well])
    np.testing.assert_allclose(e32[well], e64[well], atol=1e-3)
    marked = (np.asarray(out32.invalid) & jaxdem.Invalid.CONDITIONING) != 0
    assert np.array_equal(marked, (s32 == jaxdem.DETACHED) & (kappa > 1e2))
