r"""The diffrax reference (`solver="diffrax"`) against physics and against Gear.

A small version of the cross-check of `scripts/examples/gear_vs_diffrax.py`: both models on a grid of
$\alpha_d$, $v_0$, $R^{eff}$ and adhesion on/off, one batched solve per solver and step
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

import functools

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


def _axes():
    """The grid's axes, broadcast to the full shape (alpha_d, v0, R_eff, F_h0)."""
    a = jnp.asarray(ALPHAS).reshape(-1, 1, 1, 1)
    v = jnp.asarray(V0S).reshape(1, -1, 1, 1)
    r = jnp.asarray(RADII).reshape(1, 1, -1, 1)
    f = jnp.asarray(ADHESION).reshape(1, 1, 1, -1)
    shape = jnp.broadcast_shapes(a.shape, v.shape, r.shape, f.shape)
    return tuple(jnp.broadcast_to(x, shape) for x in (a, v, r, f))


def _grid():
    a, v, r, f = _axes()
    return jaxdem.limestone(alpha_d=a, r_eff=r, adhesion_force=f), v


def _antypov_restitution(alpha):
    r"""Invert $\alpha_d = -\sqrt5\ln e/\sqrt{\ln^2e + \pi^2}$: $\ln e = -\pi\alpha_d/\sqrt{5-\alpha_d^2}$."""
    return np.exp(-np.pi * alpha / np.sqrt(5.0 - alpha**2))


def _kappa(params, v0, e):
    r"""$\kappa_e = v_c^2/(e v_0)^2$ (1 where e = 0: a stuck impact's e is exact)."""
    vc2 = np.asarray(jaxdem.contact_velocity(params, v0)) ** 2
    e = np.broadcast_to(np.abs(np.asarray(e)), np.shape(v0))
    kappa = vc2 / (np.where(e > 0, e, 1.0) * np.asarray(v0)) ** 2
    return np.where(e > 0, kappa, 1.0)


@functools.cache
def _solver(model, solver="gear", tangent=False):
    r"""The grid's batched solve as a jitted function of $\alpha_d$ and the step count (one
    compilation per setting, shared by the tests, for every step count: it is a traced input);
    with `tangent`, it also returns the forward-mode derivative with respect to $\alpha_d$ (a
    jvp of the batched solve)."""
    _, v, r, f = _axes()

    def solve(alpha, steps):
        params = jaxdem.limestone(alpha_d=alpha, r_eff=r, adhesion_force=f)
        return jaxdem.impact(params, v, model=model, solver=solver, steps_per_contact=steps)

    if not tangent:
        jitted = jax.jit(solve)
    else:
        jitted = jax.jit(lambda x, n: jax.jvp(lambda a: solve(a, n), (x,), (jnp.ones_like(x),)))

    def run(alpha, steps=jaxdem.DEFAULT_STEPS_PER_CONTACT):
        return jitted(alpha, jnp.asarray(steps))

    return run


@pytest.fixture(scope="module")
def grid():
    params, v0 = _grid()
    runs = {}
    for model in MODELS:
        # The reference's own derivative is the slow tier's (`test_reference_derivative_is_gears`:
        # its jvp compiles for ~20 s, the plain solve for ~4 s); Gear's is checked here against
        # the exact one and a central difference of the reference.
        default, d_default = _solver(model, tangent=True)(params.alpha_d)
        runs[model] = dict(
            ref=_solver(model, "diffrax")(params.alpha_d),
            default=default,
            # The higher step count on the elastic-plastic model only: its grid holds yielding
            # and non-yielding impacts alike (the same compiled solve as `default`'s, whose
            # step count is a traced input; its tangent is not used).
            high=(
                _solver(model, tangent=True)(params.alpha_d, HIGH_STEPS)[0]
                if model == MODELS[1]
                else None
            ),
            d_default=d_default,
        )
    return params, v0, runs


def _near_critical(params, v0, model, mask):
    """Cases whose reference status flips within ±2 % of v0 (too close to v_cs to judge)."""
    lo = jaxdem.impact(params, v0 * 0.98, model=model, solver="diffrax")
    hi = jaxdem.impact(params, v0 * 1.02, model=model, solver="diffrax")
    return mask & (np.asarray(lo.status) != np.asarray(hi.status))


RUNS = [(model, "default") for model in MODELS] + [(MODELS[1], "high")]


@pytest.mark.parametrize("model, run", RUNS)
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


@pytest.mark.parametrize("model, run", RUNS)
def test_outcomes_agree(grid, model, run):
    tol = 1e-4 if run == "default" else 1e-6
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


@pytest.mark.parametrize("model", MODELS)
def test_gear_energies_agree_with_the_reference(grid, model):
    r"""Gear takes the damping and hysteresis work exactly from the potentials
    (`ImpactSystem.antiderivatives`: the damping work is the mechanical energy the path loses
    inside the phases); the reference integrates $F_{diss}\dot h$ and $F_{cons}\dot h$ along
    its own path. They agree to 1e-7 of the energy exchanged (the kinetic energy, the well's
    depth and the losses) wherever both decide the same way, over the whole grid."""
    params, v0, runs = grid
    ref, gear = runs[model]["ref"], runs[model]["default"]
    same = np.asarray(ref.status) == np.asarray(gear.status)
    assert np.mean(same) > 0.9
    m = np.asarray(jaxdem.effective_mass(params))
    kinetic = 0.5 * m * np.asarray(v0) ** 2
    well = np.abs(np.asarray(params.adhesion_force)) * np.asarray(params.separation)
    scale = kinetic + well + np.abs(np.asarray(ref.energy_damping + ref.energy_plastic))
    for name in ("energy_damping", "energy_plastic", "energy_final"):
        diff = np.abs(np.asarray(getattr(gear, name)) - np.asarray(getattr(ref, name)))
        assert np.all((diff / scale)[same] <= 1e-7), (name, np.max((diff / scale)[same]))


def test_slow_exits_are_not_missed():
    r"""A conservative adhesive impact leaves the range as slowly as it came (e = 1). Far below
    the well speed the exit is slow, and the attraction continued past the edge (the smooth law
    of the range phase) would pull the particle back within one Runge–Kutta step; the exit guard
    still sees the crossing (`TomasModel.leaving_range`), so every case detaches, with e = 1
    within the conditioning ($\kappa_e$ up to 1e8 here)."""
    v0 = jnp.asarray([1e-3 / 60, 1e-4])[:, None]
    params = jaxdem.limestone(alpha_d=0.0, r_eff=jnp.asarray(RADII)[None, :])
    out = jaxdem.impact(params, v0, model="elastic", solver="diffrax")
    assert np.all(np.asarray(out.status) == jaxdem.DETACHED), np.asarray(out.status)
    kappa = _kappa(params, jnp.broadcast_to(v0, out.restitution.shape), 1.0)
    bound = 5e-9 + EPS_ENERGY * kappa / 2
    assert np.all(np.abs(np.asarray(out.restitution) - 1) <= bound), (out.restitution, bound)


def test_derivative_in_alpha(grid):
    r"""$\partial e/\partial\alpha_d$ (forward mode, under `jit` of the batched solve) against
    Antypov & Elliott's $de/d\alpha_d = -5\pi e/(5-\alpha_d^2)^{3/2}$ (no adhesion, no yield),
    for both models; the stuck impacts' derivative is 0."""
    params, v0, runs = grid
    alpha = np.asarray(params.alpha_d * jnp.ones_like(v0))
    f_h0 = np.asarray(params.adhesion_force * jnp.ones_like(v0))
    e = _antypov_restitution(alpha)
    exact = -5 * np.pi * e / (5 - alpha**2) ** 1.5
    for model in MODELS:
        ref, gear = runs[model]["ref"], runs[model]["default"]
        d_gear = np.asarray(runs[model]["d_default"].restitution)
        detached = np.asarray(ref.detached) & np.asarray(gear.detached)
        # Hertz + Tsuji: no adhesion, and (elastic-plastic) no yield.
        plain = detached & (f_h0 == 0) & ~np.asarray(ref.yielded)
        assert np.any(plain), model
        np.testing.assert_allclose(d_gear[plain], exact[plain], rtol=1e-5)
        stuck = np.asarray(ref.stuck) & np.asarray(gear.stuck)
        # The stuck impacts keep e = 0 under a change of alpha_d: their derivative is 0.
        assert np.all(d_gear[stuck] == 0)


def test_reference_derivative_is_gears(grid):
    r"""The reference's own $\partial e/\partial\alpha_d$ on the elastic-plastic model (its
    forward sensitivity there is the elaborate one, with the yield event): the variational
    equations integrated with the state, plus the event-time corrections
    (`jaxdem.integrate._reference`), an independent derivative rather than diffrax's
    differentiated event location. Against the exact one without adhesion or yield, and
    against Gear's on every detached impact (slow tier: the reference's jvp compiles for
    ~20 s; the default run checks Gear's against the exact derivative and a central difference
    of the reference)."""
    params, v0, runs = grid
    model = MODELS[1]
    ref, d_ref = _solver(model, "diffrax", tangent=True)(params.alpha_d)
    gear = runs[model]["default"]
    d_gear = np.asarray(runs[model]["d_default"].restitution)
    d_ref = np.asarray(d_ref.restitution)
    alpha = np.asarray(params.alpha_d * jnp.ones_like(v0))
    f_h0 = np.asarray(params.adhesion_force * jnp.ones_like(v0))
    e = _antypov_restitution(alpha)
    exact = -5 * np.pi * e / (5 - alpha**2) ** 1.5
    detached = np.asarray(ref.detached) & np.asarray(gear.detached)
    plain = detached & (f_h0 == 0) & ~np.asarray(ref.yielded)
    np.testing.assert_allclose(d_ref[plain], exact[plain], rtol=1e-6)
    stuck = np.asarray(ref.stuck) & np.asarray(gear.stuck)
    assert np.all(d_ref[stuck] == 0)
    # Every detached impact, adhesive or not, yielded or not, slow or fast: the two
    # derivatives are computed independently (Gear's loop differentiated; the reference's
    # variational equations and event-time corrections), and agree to 1e-6 (measured: 2e-8,
    # 1.4e-7 on the slow adhesive impacts whose e is ill-conditioned).
    adhesive = detached & (f_h0 < 0)
    assert np.any(adhesive) and np.any(adhesive & (np.asarray(v0) < 0.1))
    assert np.any(detached & np.asarray(ref.yielded))
    err = np.abs(d_ref - d_gear) / np.where(d_gear != 0, np.abs(d_gear), 1.0)
    assert np.all(err[detached] <= 1e-6), err[detached]


def test_gear_derivative_against_reference_difference(grid):
    r"""Gear's $\partial e/\partial\alpha_d$ against a central difference of the reference's e
    on the adhesive elastic impacts with $v_0 \ge 0.1$ m/s (well conditioned: the reference's e
    is good to ~1e-11 there, so with $h = 10^{-3}$ the difference is good to its $h^2$ term,
    ~1e-6)."""
    params, v0, runs = grid
    h = 1e-3
    solve = _solver("elastic", "diffrax")
    plus, minus = solve(params.alpha_d + h), solve(params.alpha_d - h)
    fd = (np.asarray(plus.restitution) - np.asarray(minus.restitution)) / (2 * h)
    d_gear = np.asarray(runs["elastic"]["d_default"].restitution)
    alpha = np.asarray(params.alpha_d)
    f_h0 = np.asarray(params.adhesion_force * jnp.ones_like(v0))
    cases = (alpha > 0) & (f_h0 < 0) & (np.asarray(v0) >= 0.1)
    cases &= np.asarray(plus.detached) & np.asarray(minus.detached)
    assert np.sum(cases) >= 4
    np.testing.assert_allclose(d_gear[cases], fd[cases], rtol=1e-4)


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
