"""The Gear integrator on its own: a smooth hybrid system with an exact answer."""

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxdem.integrate import GEAR_CORRECTOR, GearOptions, gear_solve

FLIGHT, CONTACT, APART = 0, 1, 2


@dataclasses.dataclass(frozen=True)
class SpringDashpot:
    """A linear spring-dashpot contact, x'' = -(k x + c x') for x > 0, free flight otherwise.

    Smooth inside each phase (the force jumps by c v at x = 0), with the exact restitution
    e = exp(-zeta pi / sqrt(1 - zeta^2)), zeta = c / (2 sqrt(k)).
    """

    n_guards: int = 1
    n_integrands: int = 1
    n_phases: int = 3  # its methods take a Python int phase too (a lane alone: `lax.switch`)

    def acceleration(self, phase, x, v, memory, args):
        k, c, dt = args
        return jnp.where(phase == CONTACT, -(k * x + c * v), 0.0 * x)

    def guards(self, phase, x, v, memory, args):
        return jnp.stack([jnp.where(phase == FLIGHT, -x, x)])

    def jump(self, phase, index, x, v, memory, args):
        new = jnp.where(phase == FLIGHT, CONTACT, APART).astype(jnp.int32)
        return new, jnp.zeros_like(x), v, memory

    def status(self, phase, x, v, memory, args):
        return jnp.where(phase == APART, 1, 0).astype(jnp.int32)

    def step_size(self, phase, x, v, memory, args):
        return args[2] * jnp.ones_like(x)

    def singular_time(self, phase, x, v, memory, args):
        return jnp.full_like(x, jnp.inf)

    def integrands(self, phase, x, v, memory, args):
        k, c, dt = args
        return jnp.stack([jnp.where(phase == CONTACT, c * v * v, 0.0 * v)])

    def observe(self, phase, x, v, memory, args):
        return x


K, C = 1.0, 0.4
ZETA = C / (2 * math.sqrt(K))
EXACT_E = math.exp(-ZETA * math.pi / math.sqrt(1 - ZETA**2))
T_CONTACT = math.pi / math.sqrt(K * (1 - ZETA**2))


@jax.jit
def _restitution(dt):
    sol = gear_solve(SpringDashpot(), jnp.asarray(-0.3), jnp.asarray(1.0), FLIGHT, (), (K, C, dt))
    return -sol.v, sol.integrals[0], sol.status


@jax.jit
def _restitution_plain(dt):
    opts = GearOptions(locate_events=False)
    sol = gear_solve(
        SpringDashpot(), jnp.asarray(-0.3), jnp.asarray(1.0), FLIGHT, (), (K, C, dt), opts
    )
    return -sol.v, sol.status


def fitted_order(steps, errors):
    return -np.polyfit(np.log(steps), np.log(errors), 1)[0]


def test_gear_corrector_coefficients():
    assert GEAR_CORRECTOR == pytest.approx((3 / 16, 251 / 360, 1, 11 / 18, 1 / 6, 1 / 60))


def test_gear_converges_at_order_at_least_4_on_a_smooth_case():
    steps = np.array([20, 40, 80, 160])
    dts = jnp.asarray(T_CONTACT / steps)
    e, work, status = jax.vmap(_restitution)(dts)
    assert bool(jnp.all(status == 1))
    err = np.abs(np.asarray(e) - EXACT_E)
    print("gear error in e:", err, "order", fitted_order(steps, err))
    assert fitted_order(steps, err) >= 4.0, err
    assert err[-1] < 1e-9
    # The damping work integrated along the path closes the energy balance.
    closure = np.abs(np.asarray(work) / (0.5 * (1 - np.asarray(e) ** 2)) - 1)
    assert closure[-1] < 1e-8 and fitted_order(steps, closure) >= 4.0, closure


def test_without_event_landing_the_order_collapses():
    """docs/model.md §4: stepping through the non-smooth contact onset costs the scheme its order."""
    steps = np.array([20, 40, 80, 160])
    e, status = jax.vmap(_restitution_plain)(jnp.asarray(T_CONTACT / steps))
    err = np.abs(np.asarray(e) - EXACT_E)
    located, _, _ = jax.vmap(_restitution)(jnp.asarray(T_CONTACT / steps))
    assert fitted_order(steps, err) < 2.5
    assert np.all(err > 100 * np.abs(np.asarray(located) - EXACT_E))


# ----------------------------------------------------------------------------------------------
# The named pieces of a step, on their own.


def _along(g):
    """A guard along a step as `locate_crossing` wants it: theta -> (g, dg/dtheta)."""
    return lambda theta: jax.jvp(g, (theta,), (jnp.ones_like(theta),))


@pytest.mark.parametrize(
    "g, crossed, theta",
    [
        (lambda t: 0.3 - t, True, 0.3),  # an ordinary crossing
        (lambda t: (t - 0.5) ** 2 - 0.01, True, 0.4),  # dips below zero and returns: first root
        (lambda t: (t - 0.5) ** 2 + 0.01, False, 1.0),  # comes close, never crosses
        (lambda t: 1.0 + t, False, 1.0),
        (lambda t: -0.2 - t, False, 1.0),  # already below zero at the start: no new crossing
    ],
)
def test_locate_crossing_finds_the_first_root_dips_included(g, crossed, theta):
    from jaxdem.integrate._events import locate_crossing

    one = jnp.ones(())
    hit, where = locate_crossing(_along(g), g(0.0 * one), g(one))
    assert bool(hit) is crossed
    assert float(where) == pytest.approx(theta, abs=1e-12)


def test_locate_crossing_carries_the_implicit_derivative():
    """For g = p - theta^2 the crossing is theta* = sqrt(p), d theta*/dp = 1/(2 sqrt(p)); a dip
    g = (theta - 1/2)^2 - p has theta* = 1/2 - sqrt(p), d theta*/dp = -1/(2 sqrt(p))."""
    from jaxdem.integrate._events import locate_crossing

    def first(p, g):
        one = jnp.ones(())
        guard = lambda t: g(t, p)  # noqa: E731
        return locate_crossing(_along(guard), guard(0.0 * one), guard(one))[1]

    p = 0.3
    d = jax.grad(lambda p: first(p, lambda t, p: p - t**2))(p)
    assert float(d) == pytest.approx(0.5 / math.sqrt(p), rel=1e-9)
    p = 0.01
    d = jax.grad(lambda p: first(p, lambda t, p: (t - 0.5) ** 2 - p))(p)
    assert float(d) == pytest.approx(-0.5 / math.sqrt(p), rel=1e-9)


def test_quadrature_is_exact_for_degree_five():
    """3-point Gauss-Legendre on a step: exact for a polynomial integrand of degree <= 5."""
    from jaxdem.integrate._scheme import _GL_NODES, quadrature

    class Poly:
        def integrands(self, phase, x, v, memory, args):
            return jnp.stack([x**5 - 2 * x**3 + v])

    h = 0.7
    nodes = ([h * s for s in _GL_NODES], [jnp.asarray(1.0)] * 3)
    q = quadrature(Poly(), 0, None, nodes, h, None)
    exact = h**6 / 6 / h - 2 * h**4 / 4 / h + 1.0  # mean over [0, h] ...
    assert float(q[0]) == pytest.approx(exact * h, rel=1e-14)  # ... times h


def test_record_writes_one_entry():
    from jaxdem.integrate._scheme import _record

    class Observed:
        def observe(self, phase, x, v, memory, args):
            return jnp.stack([x, 2 * v])

    buffers = (jnp.zeros(4), jnp.zeros(4), jnp.zeros(4), jnp.zeros((4, 2)))
    ts, xs, vs, os_ = _record(Observed(), buffers, 2, 0.5, 1.5, -3.0, 0, None, None)
    assert float(ts[2]) == 0.5 and float(xs[2]) == 1.5 and float(vs[2]) == -3.0
    np.testing.assert_array_equal(np.asarray(os_[2]), [1.5, -6.0])
    assert float(jnp.sum(jnp.abs(ts))) == 0.5  # nothing else written


@pytest.mark.parametrize(
    "landing_lanes, lanes", [(1, None), (3, None), (8, None), (1, 3), (None, 1)]
)
def test_batched_solve_lands_the_same_steps_whatever_its_buffer(landing_lanes, lanes):
    """`gear_solve_batch` (cheap screen for every lane, landing for the flagged ones, a flagged
    lane that finds the buffer full retries next iteration) gives, lane for lane, what
    `gear_solve` under `vmap` gives: the same steps, the same crossing, the exact e; also as a
    work queue of 3 lanes through the 8 inputs (a lane that ends takes the next input), and of
    one lane: a lane alone runs unbatched, its cheap step and status a `lax.switch` on its phase."""
    from jaxdem.integrate import gear_solve_batch

    n = 8
    dt = jnp.geomspace(0.002, 0.03, n)
    x0, v0 = jnp.full((n,), -0.3), jnp.linspace(0.5, 2.0, n)
    args = (jnp.full((n,), K), jnp.full((n,), C), dt)
    one = jax.vmap(lambda x, v, a: gear_solve(SpringDashpot(), x, v, FLIGHT, (), a))(x0, v0, args)
    batch = jax.jit(
        lambda x, v, a: gear_solve_batch(
            SpringDashpot(),
            x,
            v,
            FLIGHT,
            jnp.zeros((n, 0)),
            a,
            landing_lanes=landing_lanes,
            lanes=lanes,
        )
    )(x0, v0, args)
    np.testing.assert_array_equal(np.asarray(batch.n_steps), np.asarray(one.n_steps))
    np.testing.assert_allclose(np.asarray(batch.v), np.asarray(one.v), rtol=1e-13, atol=0)
    np.testing.assert_allclose(np.asarray(batch.integrals), np.asarray(one.integrals), rtol=1e-12)
    np.testing.assert_allclose(-np.asarray(batch.v) / np.asarray(v0), EXACT_E, rtol=1e-6)
