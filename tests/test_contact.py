"""The force law (eqs. 3-13) against the paper's formulas: continuity, steps, limits, finiteness."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import (
    np_detachment,
    np_h_a,
    np_jump_in,
    np_loading_force,
    np_turning_energy,
    si_constants,
)
from hypothesis import given, settings
from hypothesis import strategies as st

import jaxdem
from jaxdem import contact


def random_params(seed: int, n: int = 64) -> jaxdem.Params:
    """n random but physical parameter sets (log-uniform over about a decade each)."""
    rng = np.random.default_rng(seed)

    def lu(lo, hi):
        return np.exp(rng.uniform(np.log(lo), np.log(hi), n))

    kappa_a = rng.uniform(0.5, 0.95, n)
    return jaxdem.limestone(
        youngs_modulus=lu(5e9, 2e11),
        poisson_ratio=rng.uniform(0.0, 0.45, n),
        density=lu(1000, 8000),
        r_eff=lu(5e-8, 5e-6),
        adhesion_force=-lu(1e-10, 1e-7),
        separation=lu(0.2e-9, 1e-9),
        yield_strength=lu(5e7, 2e9),
        kappa_p=kappa_a * rng.uniform(0.05, 0.6, n),
        kappa_a=kappa_a,
        alpha_d=rng.uniform(0.0, 0.8, n),
    )


EP = jaxdem.ContactModel.named("elastic-plastic")
EL = jaxdem.ContactModel.named("elastic")
EP_PRINTED = jaxdem.ContactModel.named("elastic-plastic", yield_law="printed")


def test_hertz_stiffness_and_yield_overlap_match_eqs_4_5_11():
    p = jaxdem.limestone()
    c = si_constants(p)
    assert float(jaxdem.hertz_stiffness(p)) == pytest.approx(c["K"], rel=1e-12)
    assert float(jaxdem.yield_overlap(p)) == pytest.approx(c["h_y"], rel=1e-12)
    assert float(jaxdem.effective_mass(p)) == pytest.approx(c["m"], rel=1e-12)


def test_printed_yield_law_halves_the_force_at_yield():
    """docs/model.md §2: with eq. 11, eq. 13's k_pl h_Y is exactly half the Hertz force at h_Y."""
    p = random_params(0)
    law = jaxdem.contact_law(p)
    h_y = law.yield_overlap
    hertz = contact.hertz_force(h_y, law.stiffness)
    printed = contact.elastic_plastic_force(h_y, law.plastic_stiffness)
    np.testing.assert_allclose(printed / hertz, 0.5, rtol=1e-12)


@pytest.mark.parametrize("seed", [1, 2])
def test_force_continuous_at_yield_turning_point_and_h_a(seed):
    p = random_params(seed)
    law = jaxdem.contact_law(p)
    h_y = law.yield_overlap
    eps = 1e-9
    # At yield (default law): both sides agree.
    below = contact.loading_spring(h_y * (1 - eps), law, EP)
    above = contact.loading_spring(h_y * (1 + eps), law, EP)
    np.testing.assert_allclose(below, above, rtol=1e-6)
    # At the turning point h_U (beyond yield): loading curve = unloading curve, and h_A solves it.
    h_u = h_y * jnp.linspace(1.5, 40.0, h_y.shape[0])
    h_a = contact.detachment_overlap(h_u, law, EP)
    assert bool(jnp.all((h_a > 0) & (h_a < h_u)))
    f_load = law.adhesion_force + contact.loading_spring(h_u, law, EP)
    f_unload = contact.unloading_force(h_u, h_a, law)
    np.testing.assert_allclose(
        f_unload, f_load, rtol=1e-10, atol=1e-14 * float(jnp.max(jnp.abs(f_load)))
    )
    # ... and matches an independent bisection of the same equation.
    for i in range(0, h_y.shape[0], 8):
        c = si_constants(jaxdem.Params(*(np.broadcast_to(x, h_y.shape)[i] for x in p)))
        assert float(h_a[i]) == pytest.approx(np_h_a(float(h_u[i]), c), rel=1e-9)
    # At h_A: the unloading curve meets the adhesion limit (eq. 9), which eq. 10 continues.
    at_h_a = contact.unloading_force(h_a, h_a, law)
    limit = contact.adhesion_limit(h_a, law.adhesion_force, law.limit_slope)
    detach = contact.detachment_adhesion(
        h_a, h_a, law.adhesion_force, law.separation, law.limit_slope
    )
    np.testing.assert_allclose(at_h_a, limit, rtol=1e-12)
    np.testing.assert_allclose(detach, limit, rtol=1e-12)


def test_force_steps_by_quarter_f_h0_at_range_edge():
    p = random_params(3)
    law = jaxdem.contact_law(p)
    a = -law.separation
    inside = contact.jump_in_adhesion(a, law.adhesion_force, law.separation)
    outside = contact.jump_in_adhesion(a * (1 + 1e-12), law.adhesion_force, law.separation)
    np.testing.assert_allclose(inside, law.adhesion_force / 4, rtol=1e-12)
    np.testing.assert_array_equal(outside, 0.0)
    # The detachment range has the same step at its edge s = a (the eq. 10 plastic term adds
    # -P/8 with P = pi R p_f kappa_p h_A).
    h_a = law.yield_overlap
    h_edge = h_a + a * (1 - 1e-9)  # just inside: h_a + a - h_a rounds either way
    edge = contact.detachment_adhesion(
        h_edge, h_a, law.adhesion_force, law.separation, law.limit_slope
    )
    np.testing.assert_allclose(edge, law.adhesion_force / 4 - law.limit_slope * h_a / 8, rtol=1e-6)
    beyond = contact.detachment_adhesion(
        h_a + a * 1.001, h_a, law.adhesion_force, law.separation, law.limit_slope
    )
    np.testing.assert_array_equal(beyond, 0.0)


def test_range_phase_continues_eq_10_past_the_range_ends():
    """Inside the range *phase* the law is eq. 10 continued analytically (no step of F_h0/4 at
    the edge, no cut-off at contact), so an integration step that overshoots the phase's event
    sees a smooth right-hand side; the phase read off h still cuts off at the edge."""
    p = jaxdem.limestone()
    c = si_constants(p)
    law = jaxdem.contact_law(p)
    h_a, a = 2e-10, c["a"]
    hist = jaxdem.ContactHistory(jnp.asarray(3e-10), jnp.asarray(h_a), jnp.asarray(True))
    s = np.array([a * 1.05, a * 1.001, a, 0.5 * a, 0.0, -0.001 * a, -0.05 * a])
    h = jnp.asarray(s + h_a)
    f_phase, d_phase = contact.phase_forces(contact.RANGE, h, 1.0, hist, law, EP)
    np.testing.assert_allclose(f_phase, np_detachment(s, h_a, c), rtol=1e-12)
    np.testing.assert_array_equal(d_phase, 0.0)  # no damping out of contact (default model)
    # Read off h, the state beyond the edge is apart: no force there.
    f_read, _ = contact.normal_force(h[:2], jnp.zeros(2), hist, law, EP)
    np.testing.assert_array_equal(f_read, 0.0)


def test_eq_8_and_10_match_independent_formulas():
    p = jaxdem.limestone()
    c = si_constants(p)
    law = jaxdem.contact_law(p)
    h = np.linspace(c["a"], 0.0, 7)
    np.testing.assert_allclose(
        contact.jump_in_adhesion(jnp.asarray(h), law.adhesion_force, law.separation),
        np_jump_in(h, c),
        rtol=1e-12,
    )
    h_a = 2e-10
    np.testing.assert_allclose(
        contact.detachment_adhesion(
            jnp.asarray(h + h_a), h_a, law.adhesion_force, law.separation, law.limit_slope
        ),
        np_detachment(h, h_a, c),
        rtol=1e-12,
    )
    # With h_A = 0 eq. 10 is eq. 8.
    np.testing.assert_allclose(
        contact.detachment_adhesion(
            jnp.asarray(h), 0.0, law.adhesion_force, law.separation, law.limit_slope
        ),
        np_jump_in(h, c),
        rtol=1e-12,
    )
    hl = np.linspace(0, 5 * c["h_y"], 9)
    np.testing.assert_allclose(
        law.adhesion_force + contact.loading_spring(jnp.asarray(hl), law, EP),
        np_loading_force(hl, c),
        rtol=1e-12,
    )


def test_elastic_model_has_no_yield_and_h_a_zero():
    p = random_params(4)
    law = jaxdem.contact_law(p)
    h = 100 * law.yield_overlap
    np.testing.assert_array_equal(contact.detachment_overlap(h, law, EL), 0.0)
    np.testing.assert_allclose(
        contact.loading_spring(h, law, EL), law.stiffness * h**1.5, rtol=1e-12
    )
    # Below yield the elastic-plastic model also keeps h_A = 0 exactly.
    np.testing.assert_array_equal(contact.detachment_overlap(0.5 * law.yield_overlap, law, EP), 0.0)
    # One overlap (`lax.cond`: the Newton solve past yield only, as in a lone impact) and a
    # batch of them (`where`) against eq. 9 solved by bisection; also a Python int, and a
    # float32 law under x64 (branches that promote differently).
    p = jaxdem.limestone()
    one, c = jaxdem.contact_law(p), si_constants(p)
    h_u = 3.0 * float(one.yield_overlap)
    lanes = contact.detachment_overlap(jnp.asarray([0.5, 3.0]) * one.yield_overlap, one, EP)
    np.testing.assert_allclose(lanes, [0.0, np_h_a(h_u, c)], rtol=1e-10)
    assert float(contact.detachment_overlap(0, one, EP)) == 0.0
    h_a = contact.detachment_overlap(h_u, one, EP)
    assert float(h_a) == pytest.approx(np_h_a(h_u, c), rel=1e-10)
    h_a32 = contact.detachment_overlap(h_u, jax.tree.map(lambda x: x.astype("float32"), one), EP)
    assert h_a32.dtype == jnp.float32 and float(h_a32) == pytest.approx(float(h_a), rel=1e-5)


def test_potential_is_the_integral_of_the_conservative_force():
    """U(h) on the current branch integrates F along it (so -U is the work to climb out)."""
    from scipy.integrate import quad

    p = jaxdem.limestone()
    law = jaxdem.contact_law(p)
    h_u = 8 * float(law.yield_overlap)
    h_a = float(contact.detachment_overlap(jnp.asarray(h_u), law, EP))
    hist = jaxdem.ContactHistory(jnp.asarray(h_u), jnp.asarray(h_a), jnp.asarray(True))
    sep = float(law.separation)

    def force(h):
        hh = jnp.asarray(h)
        phase = contact.contact_phase(hh, hist, law, EP)
        return float(contact.phase_forces(phase, hh, jnp.asarray(0.0), hist, law, EP)[0])

    edge = h_a - sep
    for h in [edge + 0.3 * sep, h_a - 1e-3 * sep, h_a + 0.2 * (h_u - h_a), h_u]:
        pieces = [edge, min(h, h_a), h] if h > h_a else [edge, h]
        work = sum(
            quad(force, lo, hi, epsabs=0, epsrel=1e-12, limit=200)[0]
            for lo, hi in zip(pieces[:-1], pieces[1:], strict=False)
            if hi > lo
        )
        u = float(contact.potential_energy(jnp.asarray(h), hist, law))
        assert u == pytest.approx(work, rel=1e-8)


@pytest.mark.parametrize(
    "model",
    [EL, EP, EP_PRINTED, jaxdem.ContactModel.named("elastic-plastic", damping_overlap="total")],
)
def test_every_branch_is_finite_with_finite_gradients(model):
    """Every phase formula at every overlap, including the awkward points 0, h_A, h_Y, the edge."""
    p = jaxdem.limestone()
    law = jaxdem.contact_law(p)
    h_y, sep = float(law.yield_overlap), float(law.separation)
    h_u = 3 * h_y
    h_a = float(contact.detachment_overlap(jnp.asarray(h_u), law, model))
    special = [0.0, -sep, h_a, h_a - sep, h_y, h_u, -2 * sep, 1e3 * h_y, -1e3 * sep, sep]
    hs = jnp.asarray(special + list(np.linspace(-3 * sep, 2 * h_u, 41)))
    hist = jaxdem.ContactHistory(jnp.asarray(h_u), jnp.asarray(h_a), jnp.asarray(True))

    def total(h, hdot, phase, law):
        f_cons, f_diss = contact.phase_forces(phase, h, hdot, hist, law, model)
        return f_cons + f_diss

    for phase in range(5):
        for hdot in (-1.0, 0.0, 1.0):
            f = jax.vmap(lambda h, hd=hdot, ph=phase: total(h, hd, ph, law))(hs)
            assert bool(jnp.all(jnp.isfinite(f)))
            dh = jax.vmap(jax.grad(lambda h, hd=hdot, ph=phase: total(h, hd, ph, law)))(hs)
            assert bool(jnp.all(jnp.isfinite(dh)))
            dlaw = jax.vmap(
                jax.grad(lambda lw, h, hd=hdot, ph=phase: total(h, hd, ph, lw)), in_axes=(None, 0)
            )(law, hs)
            assert all(bool(jnp.all(jnp.isfinite(x))) for x in jax.tree.leaves(dlaw))
    # The h_A solve too, from h_U = 0 (no contact) up.
    d = jax.vmap(jax.grad(lambda h: contact.detachment_overlap(h, law, model)))(jnp.abs(hs))
    assert bool(jnp.all(jnp.isfinite(d)))


def test_normal_force_history_and_damping_sign():
    """normal_force advances h_U on loading and damping opposes the motion (eqs. 6-7)."""
    p = jaxdem.limestone(alpha_d=0.3)
    law = jaxdem.contact_law(p)
    hist = jaxdem.ContactHistory.fresh(jnp.asarray(0.0))
    h = 2 * law.yield_overlap
    f_in, new = jaxdem.normal_force(h, jnp.asarray(1.0), hist, law, EP)
    f_static, _ = jaxdem.normal_force(h, jnp.asarray(0.0), hist, law, EP)
    assert float(new.h_u) == pytest.approx(float(h))
    assert bool(new.yielded) and float(new.h_a) > 0
    assert float(f_in) > float(f_static)  # approaching: damping adds to the repulsion
    expected = 0.3 * math.sqrt(float(law.mass * law.stiffness)) * float(h) ** 0.25
    assert float(f_in - f_static) == pytest.approx(expected, rel=1e-12)


# ----------------------------------------------------------------------------------------------
# The stuck criterion before the turning point (docs/model.md §3), against an independent
# integration of the loading curve.

_BOUND = jax.jit(contact.loading_escape_bound, static_argnums=3)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(
    log_r=st.floats(-8.0, -5.0),
    log_pf=st.floats(7.0, 9.5),
    alpha=st.sampled_from([0.0, 0.2, 0.5, 1.0]),
    start=st.floats(0.0, 30.0),
    log_speed=st.floats(-3.0, 1.0),
)
def test_loading_escape_bound_holds_along_the_path(log_r, log_pf, alpha, start, log_speed):
    """From any loading state (h, hdot > 0), the energy G(x) of a turn at any overlap x the
    particle passes on its way to its turning point never exceeds `loading_escape_bound(h,
    hdot)`: scipy integrates m h'' = -(F_load + Tsuji) (the numpy law of helpers.py) to the turn,
    and G is evaluated along the whole path with the numpy h_A. So a negative bound means stuck."""
    from scipy.integrate import solve_ivp

    p = jaxdem.limestone(r_eff=10**log_r, yield_strength=10**log_pf, alpha_d=alpha)
    c = si_constants(p)
    law = jaxdem.contact_law(p)
    m, k, h_y = c["m"], c["K"], c["h_y"]
    h0 = start * h_y
    well = abs(c["f_h0"]) * abs(c["a"])  # energy scale of the well (J)
    v0 = 10**log_speed * math.sqrt(well / m)
    damping = alpha * math.sqrt(m * k)

    def rhs(t, y):
        h, v = y
        f = np_loading_force(h, c) + damping * max(h, 0.0) ** 0.25 * v
        return [v, -f / m]

    turn = lambda t, y: y[1]  # noqa: E731
    turn.terminal, turn.direction = True, -1
    t_scale = (m / k) ** 0.4 * v0**-0.2
    sol = solve_ivp(
        rhs,
        (0, 200 * t_scale),
        [h0, v0],
        events=turn,
        rtol=1e-10,
        atol=1e-30,
        dense_output=True,
        method="LSODA",
    )
    ts = np.linspace(0, sol.t[-1], 400)
    path = np.maximum(sol.sol(ts)[0], h0)
    g_max = max(np_turning_energy(x, c) for x in path)
    bound = float(_BOUND(jnp.asarray(h0), jnp.asarray(v0), law, EP))
    assert g_max <= bound + 1e-7 * (well + 0.5 * m * v0**2), (g_max, bound)


_DAMPED_REACH = jax.jit(contact.damped_reach, static_argnums=3)


@pytest.mark.parametrize("alpha", [0.2, 1.0, 5.0, 40.0])
def test_damped_reach_bounds_the_turning_point(alpha):
    """From a loading state (h, hdot > 0), the particle turns (or creeps, if it never turns)
    no deeper than `damped_reach(h, hdot)`: scipy integrates m h'' = -(F_load + Tsuji) (the
    numpy law of helpers.py) to the turn, on limestone at 0.1 um and the preset's p_f, from
    0.5 and 5 h_Y, at 1e-3 to 10 times the well's speed. Strongly
    damped ($\\alpha_d = 40$), the bound is within 10 % of a turn (where the energy bound,
    `reachable_overlap`, ignores the damping: that is its point)."""
    from scipy.integrate import solve_ivp

    p = jaxdem.limestone(r_eff=1e-7, alpha_d=alpha)
    c = si_constants(p)
    law = jaxdem.contact_law(p)
    m, k, h_y = c["m"], c["K"], c["h_y"]
    well = abs(c["f_h0"]) * abs(c["a"])
    damping = alpha * math.sqrt(m * k)

    def rhs(t, y):
        h, v = y
        return [v, -(np_loading_force(h, c) + damping * max(h, 0.0) ** 0.25 * v) / m]

    turn = lambda t, y: y[1]  # noqa: E731
    turn.terminal, turn.direction = True, -1
    for start in (0.5, 5.0):  # (from h = 0 the Tsuji term's h^(-3/4) stalls scipy's steps)
        for speed in (1e-3, 1e-1, 10.0):
            h0, v0 = start * h_y, speed * math.sqrt(well / m)
            t_scale = (m / k) ** 0.4 * v0**-0.2
            sol = solve_ivp(
                rhs, (0, 200 * t_scale), [h0, v0], events=turn, rtol=1e-10, atol=1e-30,
                method="LSODA",
            )  # fmt: skip
            deepest = float(np.max(sol.y[0]))  # (a creeping particle: as deep as it got)
            bound = float(_DAMPED_REACH(jnp.asarray(h0), jnp.asarray(v0), law, EP))
            assert deepest <= bound * (1 + 1e-7), (start, speed, deepest, bound)
            if alpha >= 40 and len(sol.t_events[0]):
                assert bound <= 1.1 * deepest, (start, speed, bound, deepest)
