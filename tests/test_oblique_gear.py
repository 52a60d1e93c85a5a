"""The oblique impact on Gear's scheme (`solver="gear"`, issue 33 item 6) against the diffrax chain.

One module fixture, one batch shape (`LANES`, the lanes of tests/test_oblique.py, so that the
diffrax program is the one that module compiles), one compiled Gear program (the normal law and
the step count are traced: the Hertz, DMT and JKR batches and both step counts run through it).

The tolerance: Gear's global error falls as $h^4$ (the 5-value corrector on the state, docs/model.md
§9.11); at 100 steps per contact time it is below 1e-6 on these lanes (velocities in units of
$V_n$), so at the default 400 it is $4^{-4}$ of that, and what is left is the reference's own
error (rtol = atol = 1e-10 over a few hundred steps, ~1e-8). `TOL` = 1e-6 bounds the 400-step
difference with two orders of magnitude to spare; the convergence test checks the order itself.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from jaxdem import restitution_from_damping
from jaxdem.studies import oblique_impact_components

LANES = 16
TOL = 1e-6
MATERIAL = dict(radius=1e-3, density=2500.0, youngs_modulus=7e10, poisson_ratio=0.3)
ANGLES = np.array([0, 20, 45, 80, 10, 30, 60, 80, 0, 20, 45, 70, 20, 60, 5, 85.0])
ALPHA = np.array([0, 0, 0, 0, 0.4, 0.4, 0.4, 0.4, 0.4, 0.4, 0.4, 0.4, 0, 0, 0.2, 0.2])
MU = np.array([0.3, 0.3, 0.3, 0.3, 0.1, 0.1, 0.1, 0.1, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.5, 0.5])
OMEGA0 = np.array([0, 0, 0, 0, 0, 0, 0, 0, 0, -300, 200, 500, 300, -200, 0, 0.0])  # rad/s
#: DMT's and JKR's work of adhesion (J/m^2): strong enough to capture the slowest normal
#: approaches.
SURFACE_ENERGY = 50.0
MODELS = ("elastic", "dmt", "jkr")
#: Fast, weakly adhesive JKR impacts (3 m/s, 0.5 J/m^2): JKR's clock dt/ds = (4u^3 - 1)/3 runs
#: ~100 times faster at the turn than at first contact, so a step that follows only the contact
#: time (before `clock_rate_at_turn`) left e_t 0.07 off here, marked converged.
FAST = dict(speed=3.0, surface_energy=0.5)


def solve(solver: str, model: str = "elastic", steps: int = 400, speed: float = 1.0,
          surface_energy: float = SURFACE_ENERGY):  # fmt: skip
    theta = np.radians(ANGLES)
    extra = {"surface_energy": np.full(LANES, surface_energy)} if model != "elastic" else {}
    out = oblique_impact_components(
        speed * np.cos(theta), speed * np.sin(theta), MU, alpha_d=ALPHA, omega0=speed * OMEGA0,
        model=model, solver=solver, steps_per_contact=steps, **extra, **MATERIAL,
    )  # fmt: skip
    return type(out)(*(np.asarray(x) for x in out))


@pytest.fixture(scope="module")
def runs():
    return (
        {
            (solver, model): solve(solver, model)
            for solver in ("diffrax", "gear")
            for model in MODELS
        }
        | {(solver, "jkr-fast"): solve(solver, "jkr", **FAST) for solver in ("diffrax", "gear")}
        | {("gear", "elastic", 100): solve("gear", steps=100)}
    )


def _spin(out, speed: float = 1.0):
    """$R\\omega'/V_n$ (dimensionless, as the restitutions)."""
    return out.angular_velocity * MATERIAL["radius"] / (speed * np.cos(np.radians(ANGLES)))


def _errors(a, b, speed: float = 1.0) -> dict[str, float]:
    return {
        "e": np.nanmax(np.abs(a.normal_restitution - b.normal_restitution)),
        "e_t": np.nanmax(np.abs(a.tangential_restitution - b.tangential_restitution)),
        "spin": np.nanmax(np.abs(_spin(a, speed) - _spin(b, speed))),
    }


@pytest.mark.parametrize("model", [*MODELS, "jkr-fast"])
def test_gear_agrees_with_diffrax(runs, model):
    """Normal and tangential restitution, spin, the sliding and capture decisions, the number
    of events and the energy balance of every lane, Hertz–Tsuji, DMT and JKR (on its own state
    and clock, the contact radius collapsing at the instability: `_oblique_normal`; slow and
    strongly adhesive, fast and weakly: `FAST`), all at 400 steps per contact time."""
    ref, gear = runs["diffrax", model], runs["gear", model]
    assert gear.converged.all() and ref.converged.all()
    errors = _errors(gear, ref, FAST["speed"] if model == "jkr-fast" else 1.0)
    assert all(err < TOL for err in errors.values()), errors
    np.testing.assert_array_equal(gear.sliding, ref.sliding)
    np.testing.assert_array_equal(gear.stuck, ref.stuck)
    np.testing.assert_array_equal(gear.n_phases, ref.n_phases)
    # The balance E_in = E_out + U_end + W_d + W_f, each term integrated in the state.
    assert np.abs(gear.energy_residual).max() < 0.1 * TOL
    np.testing.assert_allclose(gear.energy_friction, ref.energy_friction, rtol=0, atol=TOL *
                               ref.energy_initial.max())  # fmt: skip
    if model in ("elastic", "jkr-fast"):  # both regimes are in the batch: rolling and sliding
        assert gear.sliding.any() and not gear.sliding.all()
    else:
        assert gear.stuck.any() and not gear.stuck.all()


def test_head_on(runs):
    """theta = 0, no spin: the head-on Hertz–Tsuji answer. Damped, Antypov & Elliott's exact
    restitution; undamped, e = 1, the Hertz contact time $\\tfrac45B(\\tfrac25, \\tfrac12)\\,
    \\delta^*/V_n$ and the maximum overlap $\\delta^* = (5mV_n^2/4K)^{2/5}$; no tangential
    motion arises."""
    gear = runs["gear", "elastic"]
    head = ANGLES == 0
    e = restitution_from_damping(ALPHA[head])
    np.testing.assert_allclose(gear.normal_restitution[head], e, rtol=0, atol=TOL)
    assert np.all(gear.tangential_velocity[head] == 0) and np.all(gear.angular_velocity[head] == 0)
    r, rho, e_mod, nu = (
        MATERIAL[k] for k in ("radius", "density", "youngs_modulus", "poisson_ratio")
    )
    mass = 4.0 / 3.0 * math.pi * rho * r**3
    k = 4.0 / 3.0 * e_mod / (1.0 - nu**2) * math.sqrt(r)  # rigid target
    d_star = (1.25 * mass / k) ** 0.4  # V_n = 1 m/s
    beta = math.gamma(0.4) * math.gamma(0.5) / math.gamma(0.9)
    undamped = head & (ALPHA == 0)
    np.testing.assert_allclose(gear.contact_time[undamped], 0.8 * beta * d_star, rtol=TOL)
    np.testing.assert_allclose(gear.max_overlap[undamped], d_star, rtol=TOL)


def test_error_falls_with_the_scheme_order(runs):
    """A quarter of the steps: the errors of the tangential motion grow by at least 8 (4^4 =
    256 for Gear's h^4, less the reference's own share of the 400-step difference; that of e
    at 400 steps is the reference's: `test_head_on`), and stay below ten times the tolerance:
    the agreement is the scheme's convergence, not a coincidence of one step count."""
    ref = runs["diffrax", "elastic"]
    fine, coarse = _errors(runs["gear", "elastic"], ref), _errors(runs["gear", "elastic", 100], ref)
    for name in ("e_t", "spin"):
        assert coarse[name] > 8 * fine[name], (name, coarse[name], fine[name])
        assert coarse[name] < 10 * TOL


def test_the_step_is_differentiable_at_zero_adhesion():
    """Gear's base step follows the contact time at the speed the DMT well adds, whose depth
    grows as f_a^(5/3) (`contact_time`): its derivative at f_a = 0 (DMT without adhesion, the
    Hertz-Tsuji law) is 0, not the NaN of 0 times the infinite slope of f_a^(2/3), which made
    every derivative of a w = 0 DMT impact on Gear NaN; above it, the slope of
    2.9432 (1 + 2 c f^(5/3))^(-1/10), c = 0.6 * 0.8^(2/3)."""
    import jax
    import jax.numpy as jnp

    from jaxdem.integrate import ObliqueCoefficients
    from jaxdem.integrate._oblique_gear import HERTZ_CONTACT_TIME, contact_time
    from jaxdem.integrate._oblique_normal import DMT

    ones = ObliqueCoefficients(*(jnp.ones(()) for _ in ObliqueCoefficients._fields))

    def t_c(f):
        return contact_time(ones._replace(law=jnp.asarray(float(DMT)), adhesion=f))

    assert float(jax.grad(t_c)(0.0)) == 0.0
    c, f = 0.6 * 0.8 ** (2 / 3), 0.5
    slope = (
        HERTZ_CONTACT_TIME
        * -0.1
        * (1 + 2 * c * f ** (5 / 3)) ** -1.1
        * 2
        * c
        * 5
        / 3
        * f ** (2 / 3)
    )
    assert float(jax.grad(t_c)(f)) == pytest.approx(slope, rel=1e-12)


def test_unknown_solver_refused():
    with pytest.raises(ValueError, match="solver"):
        oblique_impact_components(1.0, 0.5, 0.3, solver="euler", **MATERIAL)


def test_command_line_sweep_on_gear(tmp_path, capsys):
    """`jaxdem sweep ... --solver gear` (16 impacts: this module's lanes, so its compiled
    programs) gives the diffrax sweep's rows within `TOL`, and says which solver ran;
    `--steps-per-contact` is Gear's alone."""
    import csv
    import json

    from jaxdem.cli._main import main

    flags = ["sweep", "--model", "elastic", "--adhesion-force", "0", "--mass-factor", "1",
             "--r-eff", "1e-3", "--density", "2500", "--youngs-modulus", "7e10",
             "--poisson-ratio", "0.3", "--target-youngs-modulus", "inf", "--v0", "1",
             "--restitution", "0.9", "--friction", "0.3", "--angle-range", "0:75:16"]  # fmt: skip
    rows = {}
    for solver in ("diffrax", "gear"):
        path = str(tmp_path / f"{solver}.csv")
        extra = ["--solver", "gear", "--steps-per-contact", "400"] if solver == "gear" else []
        assert main([*flags, *extra, "--out", path, "--json"]) == 0
        summary = json.loads(capsys.readouterr().out)
        assert summary["solver"] == solver
        assert summary["steps_per_contact"] == (400 if solver == "gear" else None)
        with open(path, encoding="utf-8") as f:
            rows[solver] = list(csv.DictReader(f))
    assert len(rows["gear"]) == LANES
    for key in ("normal_restitution", "tangential_restitution", "angular_velocity"):
        a, b = (np.array([float(r[key] or "nan") for r in rows[s]]) for s in ("gear", "diffrax"))
        scale = 1.0 if key != "angular_velocity" else 1e3  # R omega' / V_n, R = 1 mm, V = 1 m/s
        np.testing.assert_allclose(a / scale, b / scale, rtol=0, atol=TOL, err_msg=key)
    assert [r["sliding"] for r in rows["gear"]] == [r["sliding"] for r in rows["diffrax"]]
    assert main([*flags, "--steps-per-contact", "400", "--out", str(tmp_path / "x.csv")]) == 2
    assert "--solver gear" in capsys.readouterr().err


def test_gear_reverse_mode_is_the_chains():
    """`jax.grad` through Gear's oblique solve (the transpose of its Jacobian columns,
    `jaxdem.integrate._columns.transposable`): d(sum e_t)/d mu and d(sum omega')/d theta on
    test 4's alumina at 3.9 m/s, 5-85 deg, equal the forward tangents (`jax.jvp`) summed, to
    rounding, and the diffrax chain's gradients within 1e-6 (Gear's error at 400 steps)."""
    import jax
    import jax.numpy as jnp

    from jaxdem.studies import oblique_impact

    kw = dict(radius=2.5e-3, density=4000.0, youngs_modulus=3.8e11, poisson_ratio=0.23,
              restitution=0.98)  # fmt: skip
    angles = jnp.asarray(np.linspace(5.0, 85.0, LANES))

    def e_t(mu, solver):
        return oblique_impact(3.9, angles, mu, solver=solver, **kw).tangential_restitution

    def spin(theta, solver):
        return oblique_impact(3.9, theta, 0.092, solver=solver, **kw).angular_velocity

    grads = {
        s: (
            jax.grad(lambda m, s=s: jnp.sum(e_t(m, s)))(0.092),
            jax.grad(lambda a, s=s: jnp.sum(spin(a, s)))(angles),
        )
        for s in ("gear", "diffrax")
    }
    _, forward = jax.jvp(lambda m: e_t(m, "gear"), (0.092,), (1.0,))
    assert float(grads["gear"][0]) == pytest.approx(float(jnp.sum(forward)), rel=1e-12)
    assert float(grads["gear"][0]) == pytest.approx(float(grads["diffrax"][0]), rel=1e-6)
    scale = float(jnp.max(jnp.abs(grads["diffrax"][1])))
    np.testing.assert_allclose(grads["gear"][1], grads["diffrax"][1], rtol=0, atol=1e-6 * scale)


def test_hessian_of_a_batch_on_both_solvers():
    """`jax.hessian` of a batch's summed e_t in mu (20 and 60 deg, test 4's alumina): forward
    over reverse through the batch's transposed columns on Gear, and through the diffrax
    chain's batch (whose rule sits inside the vmap over lanes), which is the sum of its
    impacts' Hessians, one at a time. The chain's against a central difference of its own
    first derivative (jax.jvp), Gear's against the chain's within 1e-5 (Gear's error at 400
    steps, differentiated twice)."""
    import jax
    import jax.numpy as jnp

    from jaxdem.studies import oblique_impact

    kw = dict(radius=2.5e-3, density=4000.0, youngs_modulus=3.8e11, poisson_ratio=0.23,
              restitution=0.98)  # fmt: skip
    angles = jnp.asarray([20.0, 60.0])

    def total(mu, solver, theta=angles):
        out = oblique_impact(3.9, theta, mu, solver=solver, **kw)
        return jnp.sum(out.tangential_restitution)

    def one(a):
        return lambda m: total(m, "diffrax", a)

    hess = {
        "gear": float(jax.hessian(lambda m: total(m, "gear"))(0.092)),
        "diffrax": sum(float(jax.hessian(one(a))(0.092)) for a in angles),
    }
    batch = float(jax.hessian(lambda m: total(m, "diffrax"))(0.092))
    assert batch == pytest.approx(hess["diffrax"], rel=1e-10)
    h = 1e-4
    slope = [sum(float(jax.jvp(one(a), (0.092 + d,), (1.0,))[1]) for a in angles) for d in (h, -h)]
    assert hess["diffrax"] == pytest.approx((slope[0] - slope[1]) / (2 * h), rel=1e-4)
    assert hess["gear"] == pytest.approx(hess["diffrax"], rel=1e-5)
