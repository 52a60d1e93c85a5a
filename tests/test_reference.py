r"""The diffrax reference (`solver="diffrax"`) against physics and against Gear.

A small version of the cross-check of `scripts/gear_vs_diffrax.py`: both models on a grid of
$\alpha_d$, $v_0$, $R^{eff}$ and adhesion on/off, one batched (vmapped) solve per solver and step
count, shared by a module fixture. Expected values come from physics (e = 1 for a conservative
impact, Antypov & Elliott's restitution and its derivative, the energy balance) or from the
other, independent integrator.

**Conditioning.** For a detached impact $e^2 = 1 - 2W_{lost}/(m v_0^2)$: a relative energy error
$\epsilon$ (relative to $\tfrac12 m v_c^2$ at contact) gives $\delta e/e = \epsilon\kappa_e/2$,
$\kappa_e = v_c^2/(e v_0)^2$, up to $10^6$ far below the jump-in well speed. Restitutions are
compared within $\max(\mathrm{tol}, \epsilon_{ref}\kappa_e)$, with $\epsilon_{ref}$ = `EPS_ENERGY`,
a bound on the reference's relative energy error (measured: a few 1e-11 at its default
tolerance 1e-13; Gear at 1600 steps per contact time is better still).
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxdem

MODELS = ("elastic", "elastic-plastic")
ALPHAS = (0.0, 0.2, 0.5)
V0S = (1e-3, 0.1, 3.0)
RADII = (0.1e-6, 1.0e-6)
ADHESION = (-2.64e-9, 0.0)
HIGH_STEPS = 1600  # the higher Gear step count (docs: 1e-6 agreement)
EPS_ENERGY = 2e-10  # bound on the reference's relative energy error (see module docstring)


def _grid():
    a = jnp.asarray(ALPHAS).reshape(-1, 1, 1, 1)
    v = jnp.asarray(V0S).reshape(1, -1, 1, 1)
    r = jnp.asarray(RADII).reshape(1, 1, -1, 1)
    f = jnp.asarray(ADHESION).reshape(1, 1, 1, -1)
    params = jaxdem.limestone(alpha_d=a, r_eff=r, adhesion_force=f)
    shape = jnp.broadcast_shapes(a.shape, v.shape, r.shape, f.shape)
    return params, jnp.broadcast_to(v, shape)


def _antypov_restitution(alpha):
    r"""Invert $\alpha_d = -\sqrt5\ln e/\sqrt{\ln^2e + \pi^2}$: $\ln e = -\pi\alpha_d/\sqrt{5-\alpha_d^2}$."""
    return np.exp(-np.pi * alpha / np.sqrt(5.0 - alpha**2))


def _kappa(params, v0, e):
    r"""$\kappa_e = v_c^2/(e v_0)^2$ (1 where e = 0: a stuck impact's e is exact)."""
    vc2 = np.asarray(jaxdem.contact_velocity(params, v0)) ** 2
    e = np.broadcast_to(np.abs(np.asarray(e)), np.shape(v0))
    kappa = vc2 / (np.where(e > 0, e, 1.0) * np.asarray(v0)) ** 2
    return np.where(e > 0, kappa, 1.0)


@pytest.fixture(scope="module")
def grid():
    params, v0 = _grid()
    runs = {}
    for model in MODELS:
        runs[model] = dict(
            ref=jaxdem.impact(params, v0, model=model, solver="diffrax"),
            default=jaxdem.impact(params, v0, model=model),
            high=jaxdem.impact(params, v0, model=model, steps_per_contact=HIGH_STEPS),
        )
    return params, v0, runs


def _near_critical(params, v0, model, mask):
    """Cases whose reference status flips within ±2 % of v0 (too close to v_cs to judge)."""
    lo = jaxdem.impact(params, v0 * 0.98, model=model, solver="diffrax")
    hi = jaxdem.impact(params, v0 * 1.02, model=model, solver="diffrax")
    return mask & (np.asarray(lo.status) != np.asarray(hi.status))


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("run", ["default", "high"])
def test_stuck_or_detached_agree(grid, model, run):
    params, v0, runs = grid
    ref, gear = runs[model]["ref"], runs[model][run]
    assert np.all(np.asarray(ref.status) > 0), "the reference left a case undecided"
    assert np.all(np.asarray(gear.status) > 0), "Gear left a case undecided"
    # The grid holds both outcomes, so the comparison means something.
    assert np.any(np.asarray(ref.stuck)) and np.any(np.asarray(ref.detached))
    differ = np.asarray(ref.status) != np.asarray(gear.status)
    if np.any(differ):
        excused = _near_critical(params, v0, model, differ)
        assert np.all(excused == differ), "status differs away from v_cs"


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("run, tol", [("default", 1e-4), ("high", 1e-6)])
def test_outcomes_agree(grid, model, run, tol):
    params, v0, runs = grid
    ref, gear = runs[model]["ref"], runs[model][run]
    same = np.asarray(ref.status) == np.asarray(gear.status)
    e_ref, e_gear = np.asarray(ref.restitution), np.asarray(gear.restitution)
    detached = same & np.asarray(ref.detached)
    stuck = same & np.asarray(ref.stuck)
    # Restitution: relative, within the condition-aware tolerance; 1e-9 absolute where e ~ 0.
    kappa = _kappa(params, v0, e_ref)
    allowed = np.maximum(tol, EPS_ENERGY * kappa) * np.abs(e_ref) + 1e-9
    assert np.all(np.abs(e_gear - e_ref)[detached] <= allowed[detached])
    assert np.all(e_gear[stuck] == 0) and np.all(e_ref[stuck] == 0)
    # Largest overlap and detachment overlap, relative (h_A = 0 exactly where not yielded).
    for field in ("max_overlap", "detachment_overlap"):
        a, b = np.asarray(getattr(gear, field))[same], np.asarray(getattr(ref, field))[same]
        assert np.all(np.abs(a - b) <= tol * np.abs(b)), field
    assert np.array_equal(np.asarray(gear.yielded), np.asarray(ref.yielded))


def test_well_conditioned_cases_are_most_of_the_grid(grid):
    # The condition-aware tolerance must not swallow the comparison: at the high step count
    # it exceeds the plain 1e-6 only on the slow adhesive impacts, v0 = 1 mm/s << v_well.
    params, v0, runs = grid
    ref = runs["elastic"]["ref"]
    kappa = _kappa(params, v0, ref.restitution)
    loose = np.asarray(ref.detached) & (EPS_ENERGY * kappa > 1e-6)
    assert np.all(np.asarray(v0)[loose] <= 1e-3)
    assert np.all(np.asarray(params.adhesion_force * jnp.ones_like(v0))[loose] < 0)


def test_reference_physics(grid):
    params, v0, runs = grid
    alpha = np.asarray(params.alpha_d * jnp.ones_like(v0))
    f_h0 = np.asarray(params.adhesion_force * jnp.ones_like(v0))
    ref = runs["elastic"]["ref"]
    e = np.asarray(ref.restitution)
    # Hertz + Tsuji without adhesion: e(alpha_d) exactly (Antypov & Elliott 2011), any v0.
    no_adh = f_h0 == 0
    np.testing.assert_allclose(e[no_adh], _antypov_restitution(alpha[no_adh]), rtol=1e-8)
    # Conservative (alpha_d = 0, elastic) impacts detach with e = 1, within the conditioning.
    conservative = alpha == 0
    assert np.all(np.asarray(ref.detached)[conservative])
    kappa = _kappa(params, v0, 1.0)
    bound = 5e-9 + EPS_ENERGY * kappa / 2  # 5e-9: the reference's floor without adhesion
    assert np.all(np.abs(e - 1)[conservative] <= bound[conservative])
    # The ill-conditioning is real: the slow adhesive conservative impacts lose more digits.
    slow = conservative & (np.asarray(v0) == 1e-3) & (f_h0 < 0)
    fast = conservative & (np.asarray(v0) == 3.0)
    assert np.max(np.abs(e - 1)[slow]) > 10 * np.max(np.abs(e - 1)[fast])
    # Energy balance, both models: 1/2 m v0^2 = E_final + W_damping + W_plastic.
    for model in MODELS:
        out = runs[model]["ref"]
        m = np.asarray(jaxdem.effective_mass(params))
        kinetic = 0.5 * m * np.asarray(v0) ** 2
        total = np.asarray(out.energy_final + out.energy_damping + out.energy_plastic)
        well = np.abs(np.asarray(params.adhesion_force)) * np.asarray(params.separation)
        scale = kinetic + well + np.abs(np.asarray(out.energy_damping + out.energy_plastic))
        # 5e-9: the reference's measured floor (1.1e-9, alpha_d = 0 without adhesion).
        assert np.all(np.abs(total - kinetic) <= 5e-9 * scale), model


def test_gradient_in_alpha_under_jit_and_vmap():
    r"""$\partial e/\partial\alpha_d$ of the reference (jit of vmap of grad, via the custom VJP's
    forward-mode Jacobian of the diffrax solve) against Antypov & Elliott's
    $de/d\alpha_d = -5\pi e/(5-\alpha_d^2)^{3/2}$ without adhesion, and against Gear's."""
    alphas = jnp.asarray([0.2, 0.5, 0.2])
    forces = jnp.asarray([0.0, 0.0, -2.64e-9])
    v0s = jnp.asarray([1.0, 1.0, 0.1])

    def de_dalpha(solver):
        def e(a, f, v):
            params = jaxdem.limestone(alpha_d=a, adhesion_force=f)
            return jaxdem.impact(params, v, model="elastic", solver=solver).restitution

        return jax.jit(jax.vmap(jax.grad(e)))(alphas, forces, v0s)

    g_ref = np.asarray(de_dalpha("diffrax"))
    g_gear = np.asarray(de_dalpha("gear"))
    a = np.asarray(alphas[:2])
    exact = -5 * np.pi * _antypov_restitution(a) / (5 - a**2) ** 1.5
    # Gear's forward-mode derivative is exact to its discretisation; diffrax's goes through the
    # event location on its dense interpolant and is good to ~1e-3 only (diffrax issue #729).
    np.testing.assert_allclose(g_gear[:2], exact, rtol=1e-5)
    np.testing.assert_allclose(g_ref[:2], exact, rtol=3e-3)
    np.testing.assert_allclose(g_ref, g_gear, rtol=3e-3)


def test_jvp_of_solve_is_forward_differentiable():
    from jaxdem._contact import ContactModel
    from jaxdem._impact import ImpactConfig, _solve

    config = ImpactConfig(model=ContactModel(plastic=True), solver="diffrax")
    params = jaxdem.limestone()
    tangent = jaxdem.Params(*(jnp.zeros_like(x) for x in params))._replace(
        alpha_d=jnp.ones_like(params.alpha_d)
    )
    v0 = jnp.asarray(1.0)
    out, d_out = jax.jvp(lambda p: _solve(config, p, v0), (params,), (tangent,))
    # Central difference of the reference itself (its error ~ tol/h); the jvp through diffrax's
    # event location is good to ~1e-2 only (measured 9e-3 in e; diffrax issue #729, see jaxdem._reference).
    h = 1e-4
    plus = _solve(config, params._replace(alpha_d=params.alpha_d + h), v0)
    minus = _solve(config, params._replace(alpha_d=params.alpha_d - h), v0)
    for key in ("restitution", "max_overlap", "detachment_overlap"):
        fd = (plus[key] - minus[key]) / (2 * h)
        np.testing.assert_allclose(d_out[key], fd, rtol=2e-2, err_msg=key)
    assert float(out["status"]) == jaxdem.DETACHED


def test_trajectory():
    params = jaxdem.limestone()
    out = jaxdem.impact(params, 1.0, solver="diffrax", trajectory=True)
    full = out.trajectory
    traj = full.trimmed()
    n = int(full.n)
    assert n == int(out.n_steps) and n > 10
    assert np.all(np.diff(traj.t) >= 0)
    np.testing.assert_allclose(traj.h[0], -float(params.separation), rtol=1e-12)
    np.testing.assert_allclose(traj.hdot[0], 1.0, rtol=1e-14)
    # The turning point is an event, so the path reaches h_max exactly; it ends leaving the
    # range (s = h - h_A = a_F0) at -e v0.
    np.testing.assert_allclose(traj.h.max(), float(out.max_overlap), rtol=1e-12)
    np.testing.assert_allclose(
        traj.h[-1] - float(out.detachment_overlap), -float(params.separation), rtol=1e-9
    )
    np.testing.assert_allclose(traj.hdot[-1], -float(out.restitution), rtol=1e-12)
    # Padding: entries past n repeat the last state.
    assert np.all(np.asarray(full.h)[n:] == traj.h[-1])
    assert np.all(np.asarray(full.t)[n:] == traj.t[-1])
