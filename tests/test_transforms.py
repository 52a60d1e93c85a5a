"""Every JAX transformation composes with `jaxdem.impact`: nested `vmap` reaches one batched
loop, and `jvp`, `jacfwd`, `grad`, `jacrev`, `vmap(grad)` and `hessian` agree with the closed
forms of Antypov & Elliott (2011) and with central differences, in float64 and float32."""

import math

import jax
import jax.extend
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import antypov_elliott_restitution

import jaxdem

ALPHA = 0.3
V0 = 1.0


def no_adhesion(dtype=jnp.float64, **kw):
    p = jaxdem.limestone(adhesion_force=0.0, **kw)
    return jaxdem.Params(*(jnp.asarray(x, dtype) for x in p))


def de_dalpha(a):
    r"""$e = \exp(-\pi\alpha/\sqrt{5-\alpha^2})$ (Antypov & Elliott 2011), so
    $e' = -5\pi e\,(5-\alpha^2)^{-3/2}$."""
    return -5 * math.pi * antypov_elliott_restitution(a) * (5 - a**2) ** -1.5


def d2e_dalpha2(a):
    r"""$e'' = -5\pi\,[e'(5-\alpha^2)^{-3/2} + 3\alpha e\,(5-\alpha^2)^{-5/2}]$."""
    e = antypov_elliott_restitution(a)
    return -5 * math.pi * (de_dalpha(a) * (5 - a**2) ** -1.5 + 3 * a * e * (5 - a**2) ** -2.5)


def e_of_alpha(a, dtype=jnp.float64, v0=V0):
    return jaxdem.impact(
        no_adhesion(dtype)._replace(alpha_d=a), jnp.asarray(v0, dtype), "elastic"
    ).restitution


def custom_vmap_calls(jaxpr):
    """The `custom_vmap_call`s of a jaxpr, sub-jaxprs included."""
    found = [eqn for eqn in jaxpr.eqns if eqn.primitive.name == "custom_vmap_call"]
    for sub in jax.extend.core.subjaxprs(jaxpr):
        found.extend(custom_vmap_calls(sub))
    return found


def test_nested_vmap_is_one_batch_and_the_direct_call_lane_for_lane():
    v0 = jnp.array([0.1, 1.0, 3.0])
    alpha = jnp.array([0.1, 0.4])
    r_eff = jnp.array([0.3e-6, 1e-6])

    def e(v, a, r):
        return jaxdem.impact(jaxdem.limestone(alpha_d=a, r_eff=r), v).restitution

    nested = jax.vmap(jax.vmap(jax.vmap(e, (None, None, 0)), (None, 0, None)), (0, None, None))
    via_vmap = jax.jit(nested)(v0, alpha, r_eff)
    V, A, R = np.meshgrid(v0, alpha, r_eff, indexing="ij")
    direct = jaxdem.impact(jaxdem.limestone(alpha_d=A, r_eff=R), V).restitution
    np.testing.assert_allclose(via_vmap, direct, rtol=1e-12)
    # The three axes are one batch of 12 lanes through one batched loop.
    calls = custom_vmap_calls(jax.make_jaxpr(nested)(v0, alpha, r_eff).jaxpr)
    assert len(calls) == 1
    assert {np.shape(x.aval)[0] for x in calls[0].outvars} == {12}


def test_vmap_of_the_critical_sticking_velocity_is_the_loop_over_it():
    radii = jnp.array([0.3e-6, 1e-6])
    kw = dict(search_range=(1e-4, 10.0), rtol=1e-3)

    def vcs(r):
        return jaxdem.critical_sticking_velocity(jaxdem.limestone(r_eff=r), **kw).v_cs

    batched = jax.jit(jax.vmap(vcs))(radii)
    one_by_one = [float(jax.jit(vcs)(r)) for r in radii]
    np.testing.assert_allclose(batched, one_by_one, rtol=1e-12)
    # Smaller particles stick up to higher speeds (Fig. 5).
    assert batched[0] > batched[1]


def test_grad_of_the_critical_sticking_velocity_is_its_central_difference():
    """`jax.grad` of `critical_sticking_velocity` (a bisection has no derivative of its own:
    the implicit-function theorem at the bracket's detached end, `_vcs_tangent`) against a
    central difference of bisections to 1e-8, in R_eff (limestone, elastic-plastic) and in
    alpha_d (JKR, where the derivative through the bisection's range was 2.1 times too low)."""
    r = 0.3e-6

    def vcs(x, name="r_eff", model="elastic-plastic", rtol=1e-3):
        params = jaxdem.limestone(**{name: x})
        return jaxdem.critical_sticking_velocity(params, model, rtol=rtol).v_cs

    def fd(x, name, model):
        plus, minus = (float(vcs(x * f, name, model, 1e-8)) for f in (1.001, 0.999))
        return (plus - minus) / (0.002 * x)

    assert float(jax.grad(vcs)(r)) == pytest.approx(fd(r, "r_eff", "elastic-plastic"), rel=2e-3)
    grad = float(jax.grad(lambda a: vcs(a, "alpha_d", "jkr"))(0.2))
    assert grad == pytest.approx(fd(0.2, "alpha_d", "jkr"), rel=2e-3)


@pytest.fixture(scope="module")
def alphas():
    return jnp.array([0.1, 0.3, 0.5])


def test_forward_and_reverse_derivatives_are_antypov_elliott(alphas):
    exact = de_dalpha(np.asarray(alphas))
    f = jax.jit(jax.vmap(e_of_alpha))
    _, jvp = jax.jvp(f, (alphas,), (jnp.ones_like(alphas),))
    np.testing.assert_allclose(jvp, exact, rtol=2e-3)
    np.testing.assert_allclose(jax.grad(lambda a: f(a).sum())(alphas), exact, rtol=2e-3)
    np.testing.assert_allclose(jax.vmap(jax.grad(e_of_alpha))(alphas), exact, rtol=2e-3)
    # The scheme's own derivative: its central difference, to the difference's accuracy (the
    # values from the jvp's program, which returns them beside the tangents: no compile more).
    d = 1e-5
    plus, minus = (jax.jvp(f, (alphas + s,), (jnp.ones_like(alphas),))[0] for s in (d, -d))
    fd = (plus - minus) / (2 * d)
    np.testing.assert_allclose(jvp, fd, rtol=1e-6)


def test_second_derivatives_are_antypov_elliott(alphas):
    exact = d2e_dalpha2(np.asarray(alphas))
    # jax.hessian is jacfwd of jacrev: forward over reverse, one loop with nested tangents
    # (so it is also the test of `jacfwd` and `jacrev`, which it composes; `jvp`, `grad` and
    # `vmap(grad)` are the test above).
    # (one program, called per alpha: a vmap around it would trace its batching rules as well,
    # most of the cost; `vmap(grad)` is the test above)
    hessian = jax.jit(jax.hessian(e_of_alpha))
    hess = [float(hessian(a)) for a in alphas]
    np.testing.assert_allclose(hess, exact, rtol=1e-2)


def test_derivatives_in_float32(alphas):
    a32 = alphas.astype(jnp.float32)
    grad = jax.jit(
        jax.grad(lambda a: e_of_alpha(a, jnp.float32))
    )  # (one program, called per alpha)
    g = np.array([grad(a) for a in a32])
    assert g.dtype == np.float32
    np.testing.assert_allclose(g, de_dalpha(np.asarray(alphas)), rtol=5e-3)


def test_gradient_of_every_parameter_is_only_what_the_outcome_depends_on():
    """Without adhesion e depends on alpha_d alone (the Hertz-Tsuji restitution is independent
    of speed, size, stiffness and mass): every other partial is zero to rounding."""
    p = no_adhesion()._replace(alpha_d=jnp.asarray(ALPHA))
    grads, dv = jax.grad(lambda q, v: jaxdem.impact(q, v, "elastic").restitution, (0, 1))(p, V0)
    assert float(grads.alpha_d) == pytest.approx(de_dalpha(ALPHA), rel=2e-3)
    for name in ["youngs_modulus", "density", "r_eff", "poisson_ratio"]:
        x = float(getattr(p, name))
        assert abs(float(getattr(grads, name)) * x) < 1e-6, name
    assert abs(float(dv) * V0) < 1e-6


def test_a_parameter_computed_without_the_differentiated_one_carries_no_column():
    """Symbolic zeros: differentiating w.r.t. alpha_d builds one tangent column, not one per
    parameter (the jaxpr of the derivative holds a loop state of primal + 1 tangent)."""
    one = jax.make_jaxpr(jax.grad(e_of_alpha))(ALPHA)
    every = jax.make_jaxpr(jax.grad(lambda q: jaxdem.impact(q, V0, "elastic").restitution))(
        no_adhesion()._replace(alpha_d=jnp.asarray(ALPHA))
    )

    def widest(jaxpr):
        return max(np.prod(np.shape(v.aval)) for c in custom_vmap_calls(jaxpr) for v in c.outvars)

    # its outputs carry one column per perturbed scalar: 1 for alpha_d, one per float input
    assert widest(one.jaxpr) < widest(every.jaxpr)


def test_a_derivative_with_respect_to_the_step_count_is_refused():
    """The step count is a numerical setting: its "derivative" would be the scheme's
    discretisation error, not physics. Refused with what to do instead."""
    p = no_adhesion()

    def e_of_steps(steps):
        return jaxdem.impact(p, V0, "elastic", steps_per_contact=steps).restitution

    with pytest.raises(ValueError, match="steps_per_contact.*no derivative"):
        jax.grad(e_of_steps)(400.0)
