r"""JKR and DMT off the easy paths (issue 31, cases 1, 2 and 13): strong damping, float32, the
thresholds, and the whole box.

- **Strong damping** (case 1: `--model jkr --v0 1 --alpha-d 40` detached with e = 20 403). Tsuji
  damping on Hertz has $e = 0$ from $\alpha_d = \sqrt5$ on (Antypov & Elliott 2011: $e \to 0$
  as $\alpha_d \to \sqrt5$), and adhesion only holds the particle harder, so every JKR and DMT
  impact at $\alpha_d \ge \sqrt5$ sticks; just below, with $w = 0$, DMT is Hertz–Tsuji with
  $e = \exp(-\pi\alpha_d/(5 - \alpha_d^2)^{1/2})$. The escape-speed bound behind the stuck
  criterion (`jaxdem.contact._jkr.overdamped_factor`, `damping_path`) is checked against an
  independent scipy integration of the law, and Gear against the diffrax reference.
- **float32** (case 2: JKR on the ammonium fluorescein preset undecided in float32): float32
  decides what float64 decides on every preset, for every law and criterion, and its $e$
  agrees to the float32 energy accuracy. The problem is ill conditioned only within
  $|v_0/v_{cs} - 1| \lesssim 10^{-6}$ of the sticking velocity (float32 against float64 $v_{cs}$:
  $\le 1.6\cdot10^{-7}$ relative on the three presets, $\alpha_d \in \{0, 0.3, 2\}$) and, for
  $e$ itself, far below the well speed, where an energy error $\epsilon$ of the energy
  exchanged moves $e^2$ by $\epsilon\kappa$, $\kappa$ = exchanged / $\tfrac12mv_0^2$.
- **Thresholds** (case 13: the reference stuck or undecided at 1.0001-1.003 $v_{cs}$ with
  `detachment="force"`): undamped JKR against $e = (1 - V_s^2/V^2)^{1/2}$ (Thornton & Ning
  1998, eq. 57) with both solvers and both criteria; damped JKR and DMT, Gear against the
  reference, on both sides of $v_{cs}$.
- **The box** (hypothesis): every impact decided, $0 \le e \le 1$, the reference's energy balance
  closed, Gear against the reference, float32 against float64.

Every solve here runs a batch of `LANES` impacts, so each model, solver and dtype compiles once.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

import jaxdem
from jaxdem.contact._dmt import DMTCoefficients
from jaxdem.contact._jkr import (
    DAMPING_RATIO,
    U_END,
    JKRCoefficients,
    contact_radius,
    damping_path,
    jkr_units,
    overdamped_factor,
)
from jaxdem.integrate import turning_point

LANES = 16
AF = "ammonium-fluorescein-silicon"
PRESETS = ("limestone", AF, "psl-quartz")
MODELS = {
    "jkr": jaxdem.JKRModel("displacement"),
    "jkr-force": jaxdem.JKRModel("force"),
    "dmt": jaxdem.DMTModel(),
    "dmt-tail": jaxdem.DMTModel(tail=True),
}
CRITICAL = math.sqrt(5.0)  # Hertz-Tsuji critical damping: e = 0 from here on


def run(model, params, v0, solver="gear", dtype=np.float64):
    """`jaxdem.impact` on 1-d inputs in batches of `LANES` (the last padded by repeating its
    last impact): one compiled program per model, solver and dtype. Returns numpy arrays."""
    n = len(v0)
    size = -(-n // LANES) * LANES
    pad = np.minimum(np.arange(size), n - 1)
    fields = [np.asarray(np.broadcast_to(x, (n,)), dtype)[pad] for x in params]
    v = np.asarray(v0, dtype)[pad]
    names = ("status", "restitution", "energy_damping", "energy_plastic", "energy_final")
    parts = []
    for k in range(0, size, LANES):
        p = jaxdem.Params(*(f[k : k + LANES] for f in fields))
        o = jaxdem.impact(p, v[k : k + LANES], model, solver=solver)
        parts.append({name: np.asarray(getattr(o, name), np.float64) for name in names})
    out = {name: np.concatenate([q[name] for q in parts])[:n] for name in names}
    out["status"] = out["status"].astype(int)
    return out


def kinetic(params, v0):
    return 0.5 * np.asarray(jaxdem.effective_mass(params), np.float64) * np.asarray(v0) ** 2


def well(model, params):
    """The adhesion energy an impact exchanges (J): JKR's work of separation plus the depth of
    its well ($U_{min}$ at $u^3 = 3/2$, where $f = 0$); DMT's well depth."""
    coeffs, scales = model.coefficients(params)
    if isinstance(model, jaxdem.JKRModel):
        u = 1.5 ** (1 / 3)
        depth = -(4 / 15 * u**10 - 2 / 3 * u**7 + u**4 / 4 + 0.15)
        return np.asarray((model.snap_off_work() + depth) * scales.energy, np.float64)
    return np.asarray(model.well_depth(coeffs) * scales.energy, np.float64)


# ---- strong damping (case 1)


def test_escape_speed_bound_against_an_independent_integration():
    r"""The stuck criterion's escape speed $s = cH$: a JKR particle (internal units:
    $\ddot\Delta = -f(u) - \alpha_d(2/3)^{1/2}u\dot\Delta$, $\Delta = u^4 - u$) that moves out
    slower than $s$ never reaches the break point, integrated by scipy's Radau from there
    until it has turned back or come to rest; and the bound is not vacuous: from the same
    overlaps, at $4s$, some reach it at $\alpha_d$ just above $\sqrt5$."""
    reached_fast = 0
    for detachment, u_end in U_END.items():
        delta_end = u_end**4 - u_end
        for alpha in (2.3, 4.0, 40.0):
            c = float(overdamped_factor(alpha, DAMPING_RATIO))
            assert c * (alpha - c) == pytest.approx(DAMPING_RATIO, rel=1e-12)
            for delta in (-0.2, 0.3, 2.0, 30.0):
                u = float(contact_radius(jnp.asarray(delta)))
                s = c * float(damping_path(jnp.asarray(u), u_end))
                for factor in (0.999, 4.0):
                    y = _outward_flight(delta, -factor * s, alpha, delta_end)
                    if factor < 1:
                        assert not y, (detachment, alpha, delta)
                    reached_fast += bool(y) and alpha == 2.3
    assert reached_fast > 0


def _outward_flight(delta, speed, alpha, delta_end):
    """Whether a JKR particle at overlap `delta` moving with `speed` (< 0: outward) reaches the
    break point moving out (scipy Radau, rtol 1e-10; the contact radius by numpy's roots)."""

    def u_of(d):
        return np.roots([1.0, 0.0, 0.0, -1.0, -d]).real.max()  # the stable branch

    def rhs(t, y):
        u = u_of(max(y[0], delta_end))
        force = (2 / 3) * u**6 - u**3
        return [y[1], -force - alpha * math.sqrt(2 / 3) * u * y[1]]

    def broke(t, y):
        return y[0] - delta_end

    def turned(t, y):
        return y[1]

    broke.terminal = turned.terminal = True
    broke.direction, turned.direction = -1, 1
    sol = solve_ivp(rhs, (0, 1e3), [delta, speed], "Radau", events=(broke, turned), rtol=1e-10)
    return len(sol.t_events[0]) > 0


def _turning_point(force, damping, speed):
    """Where a particle entering contact (overlap 0, moving in at `speed`) first turns, or the
    deepest it has crept to by t = 1e4 if it has not turned, by scipy's Radau (internal units,
    m = 1); and whether it turned."""

    def rhs(t, y):
        return [y[1], -force(y[0]) - damping(y[0]) * y[1]]

    def turned(t, y):
        return y[1]

    turned.terminal, turned.direction = True, -1
    sol = solve_ivp(rhs, (0, 1e4), [0.0, speed], "Radau", events=turned, rtol=1e-11, atol=1e-13)
    turned = len(sol.t_events[0]) > 0
    return (sol.y_events[0][0][0] if turned else sol.y[0].max()), turned


def test_stuck_before_turning_the_turning_point_is_found_within_the_bound():
    r"""Stuck while loading, the impact's largest overlap lies ahead: `turning_point` finds it,
    within the law's bound `extent`. For JKR and DMT (internal units, from contact at
    $\dot\delta = v$), against an independent integration in time (scipy's Radau): the turn
    within 2e-6 (measured: 4e-7), and a particle that never turns creeps to the equilibrium
    $F = 0$ ($u^3 = 3/2$, $\delta^{3/2} = f_a$), which the integration approaches from below.
    The bound lies above the truth, at most at the undamped energy bound, and within twice the
    truth at $\alpha_d \ge 40$ (measured: 1.6 at 40, 1.06 at 1e3, where the energy bound
    alone is up to 34 times the truth)."""
    dmt, jkr = MODELS["dmt"], MODELS["jkr"]
    f_a = 3.0  # DMT adhesion in units of K z0^{3/2}

    def jkr_u(d):
        return np.roots([1.0, 0.0, 0.0, -1.0, -d]).real.max()

    u_eq = 1.5 ** (1.0 / 3.0)
    laws = {
        "jkr": (
            jkr,
            lambda d: (2 / 3) * jkr_u(d) ** 6 - jkr_u(d) ** 3,
            lambda d: math.sqrt(2 / 3) * jkr_u(d),
            u_eq**4 - u_eq,
        ),
        "dmt": (
            dmt, lambda d: max(d, 0) ** 1.5 - f_a, lambda d: max(d, 0) ** 0.25, f_a ** (2 / 3)
        ),
    }  # fmt: skip
    for name, (model, force, g, equilibrium) in laws.items():
        extent = jax.jit(model.extent)  # one program for the 24 calls (op by op is slow)

        @jax.jit
        def turn(phase, x, v, memory, coeffs, bound, model=model):
            return turning_point(model, phase, x, v, memory, coeffs, bound)

        for alpha in (0.5, 2.3, 40.0, 1e3):
            for speed in (0.3, 3.0, 30.0):
                if name == "jkr":
                    coeffs = JKRCoefficients(jnp.asarray(alpha))
                    phase = 0
                else:
                    coeffs = DMTCoefficients(jnp.asarray(f_a), jnp.asarray(alpha))
                    phase = 1
                zero = jnp.zeros(())
                args = (phase, zero, jnp.asarray(speed), zero, coeffs, jnp.asarray(True))
                bound = float(extent(*args))
                undamped = float(extent(*args[:4], coeffs._replace(alpha_d=zero), args[5]))
                truth, turned = _turning_point(force, lambda d, a=alpha, g=g: a * g(d), speed)
                assert truth * (1 - 1e-7) <= bound <= undamped * (1 + 1e-12), (name, alpha, speed)
                if alpha >= 40:
                    assert bound <= 2 * truth + 1e-9, (name, alpha, speed, bound, truth)
                found = float(turn(*args[:4], coeffs, jnp.asarray(bound)))
                if turned:
                    assert found == pytest.approx(truth, rel=2e-6), (name, alpha, speed)
                else:
                    assert truth <= equilibrium * (1 + 1e-9), (name, alpha, speed)
                    assert found == pytest.approx(equilibrium, rel=1e-9), (name, alpha, speed)


@pytest.fixture(scope="module")
def strong_grid():
    """Limestone (case 1's material) and the AF preset, alpha_d 2 ... 1e6, v0 0.1 ... 30 m/s."""
    alphas = np.array([2.0, 2.3, 5.0, 40.0, 1e3, 1e6])
    a, v, preset = (x.ravel() for x in np.meshgrid(alphas, [0.1, 1.0, 30.0], [0, 1], indexing="ij"))
    fields = [
        np.where(preset == 0, x, y) for x, y in zip(*map(jaxdem.material, PRESETS[:2]), strict=True)
    ]
    return jaxdem.Params(*fields)._replace(alpha_d=a), v


@pytest.mark.parametrize("name", list(MODELS))
def test_strong_damping_sticks_as_the_reference_says(name, strong_grid):
    params, v0 = strong_grid
    model = MODELS[name]
    gear, ref = run(model, params, v0), run(model, params, v0, "diffrax")
    single = run(model, params, v0, dtype=np.float32)
    overdamped = np.asarray(params.alpha_d) >= CRITICAL
    assert np.all(gear["status"][overdamped] == jaxdem.STUCK)
    np.testing.assert_array_equal(ref["status"], gear["status"])
    np.testing.assert_array_equal(single["status"], gear["status"])
    assert np.all((gear["restitution"] >= 0) & (gear["restitution"] <= 1))
    # The reference integrates the losses along its own path: its balance closes, no loss is a
    # gain (case 1 had a negative damping energy), and Gear's energies agree with its.
    ke = kinetic(params, v0)
    balance = ref["energy_final"] + ref["energy_damping"] + ref["energy_plastic"]
    np.testing.assert_allclose(balance, ke, rtol=1e-7)
    assert np.all(gear["energy_damping"] >= 0) and np.all(ref["energy_damping"] >= 0)
    for key in ("energy_damping", "energy_final"):
        np.testing.assert_allclose(gear[key], ref[key], rtol=0, atol=1e-6 * ke.max())


def test_dmt_without_adhesion_below_critical_damping_is_antypov_elliott():
    """w = 0: DMT is Hertz-Tsuji, e = exp(-pi a / (5 - a^2)^{1/2}) up to sqrt 5 (e = 1.9e-3 at
    a = 2, 1.9e-4 at 2.1), stuck from there on; both solvers. (Between about 2.2, e = 3e-8, and
    sqrt 5 the rebound creeps out for longer than Gear's step budget: undecided, NaN; with any
    adhesion, 1e-7 J/m^2 tried, those impacts stick.)"""
    alphas = np.array([1.0, 1.5, 2.0, 2.1, CRITICAL * 1.0001, 3.0, 10.0, 1e3])
    params = jaxdem.limestone(alpha_d=alphas, surface_energy=0.0)
    v0 = np.full(alphas.shape, 0.5)
    below = alphas < CRITICAL
    exact = np.where(below, np.exp(-math.pi * alphas / np.sqrt(np.abs(5 - alphas**2))), 0.0)
    for solver in ("gear", "diffrax"):
        out = run(MODELS["dmt"], params, v0, solver)
        assert np.all(out["status"][~below] == jaxdem.STUCK), solver
        np.testing.assert_allclose(out["restitution"], exact, rtol=1e-6, atol=1e-12)


# ---- float32 (case 2)


@pytest.mark.parametrize("name", list(MODELS))
def test_float32_decides_what_float64_decides_on_every_preset(name):
    """Each preset (its own alpha_d) and, on the AF preset, alpha_d = 0.3 and 1, at 8 speeds
    1-5 m/s (the AF run of case 2 had 1034 of 8192 JKR impacts undecided in float32); e^2
    agrees to 2e-5 (the energy accuracy of float32 over an impact: 1e-6 of the energy
    exchanged, amplified by kappa <= 6 here)."""
    presets = [jaxdem.material(p) for p in PRESETS]
    presets += [presets[1]._replace(alpha_d=0.3), presets[1]._replace(alpha_d=1.0)]
    v = np.linspace(1.0, 5.0, 8)
    fields = [
        np.repeat(np.array([float(getattr(p, f)) for p in presets]), v.size)
        for f in presets[0]._fields
    ]
    params, v0 = jaxdem.Params(*fields), np.tile(v, len(presets))
    model = MODELS[name]
    double = run(model, params, v0)
    single = run(model, params, v0, dtype=np.float32)
    assert np.all(double["status"] != jaxdem.UNDECIDED)
    np.testing.assert_array_equal(single["status"], double["status"])
    np.testing.assert_allclose(single["restitution"] ** 2, double["restitution"] ** 2, atol=2e-5)


# ---- the thresholds (case 13)

THRESHOLD = np.concatenate([[0.997, 0.9999], np.geomspace(1.0001, 1.003, 14)])


@pytest.mark.parametrize("detachment", list(U_END))
def test_undamped_jkr_just_above_the_sticking_velocity_both_solvers(detachment):
    """V_s = (2W/m)^{1/2}, W the work of separation: e = (1 - V_s^2/V^2)^{1/2} (TN eq. 57), 0.014
    to 0.077 at 1.0001-1.003 V_s, stuck below, with Gear and with the reference."""
    af = jaxdem.material(AF)
    model = jaxdem.JKRModel(detachment)
    scales = jkr_units(af)
    v_s = float(jnp.sqrt(2 * model.snap_off_work() * scales.energy / scales.mass))
    exact = np.sqrt(np.clip(1 - THRESHOLD**-2, 0, None))
    params = jaxdem.Params(*(np.full(THRESHOLD.shape, float(x)) for x in af))
    for solver in ("gear", "diffrax"):
        out = run(model, params, v_s * THRESHOLD, solver)
        np.testing.assert_array_equal(out["status"] == jaxdem.STUCK, THRESHOLD < 1, solver)
        np.testing.assert_allclose(out["restitution"], exact, rtol=0, atol=1e-7, err_msg=solver)


def _sticking_velocity(model, params, lo, hi, rtol=1e-10):
    """v_cs by Gear, bracketed with `LANES` speeds per round (one compiled program)."""
    while hi / lo - 1 > rtol:
        v = np.geomspace(lo, hi, LANES)
        stuck = run(model, jaxdem.Params(*(np.full(LANES, float(x)) for x in params)), v)
        stuck = stuck["status"] == jaxdem.STUCK
        assert stuck[0] and not stuck[-1]
        k = int(np.argmin(stuck))
        lo, hi = v[k - 1], v[k]
    return math.sqrt(lo * hi)


@pytest.mark.parametrize("name", list(MODELS))
def test_damped_threshold_exits_gear_against_the_reference(name):
    """alpha_d = 0.3 on the AF preset: at 0.997-1.003 v_cs both solvers stick below and
    detach above, with the same e (0.006 to 0.04) to 1e-7."""
    model = MODELS[name]
    af = jaxdem.material(AF, alpha_d=0.3)
    estimate = float(model.sticking_velocity_estimate(af))
    v_cs = _sticking_velocity(model, af, 0.3 * estimate, 3 * estimate)
    params = jaxdem.Params(*(np.full(THRESHOLD.shape, float(x)) for x in af))
    gear = run(model, params, v_cs * THRESHOLD)
    ref = run(model, params, v_cs * THRESHOLD, "diffrax")
    for out in (gear, ref):
        np.testing.assert_array_equal(out["status"] == jaxdem.STUCK, THRESHOLD < 1)
    np.testing.assert_allclose(ref["restitution"], gear["restitution"], rtol=0, atol=1e-7)


# ---- the box (hypothesis)

lane = st.tuples(
    st.floats(math.log10(3e-8), -5.0),  # log10 R_eff (m)
    st.floats(-2.0, math.log10(30.0)),  # log10 v0 (m/s)
    st.floats(-2.0, 0.0),  # log10 w (J/m^2)
    st.one_of(st.just(0.0), st.floats(-3.0, 6.0).map(lambda x: 10.0**x)),  # alpha_d
)


@pytest.mark.parametrize("name", list(MODELS))
@settings(max_examples=12, deadline=None, derandomize=True)
@given(cases=st.lists(lane, min_size=LANES, max_size=LANES))
def test_every_impact_of_the_box_decided_and_agreed(name, cases):
    r"""$R^{eff}$ 30 nm-10 µm, $v_0$ 0.01-30 m/s, $w$ 0.01-1 J/m², $\alpha_d$ 0 or 1e-3 ... 1e6
    (the limestone preset otherwise), with $\kappa = 1 +$ (the adhesion energy, `well`)
    $/\tfrac12mv_0^2$:

    - decided in float64 and float32, $0 \le e \le 1 + 10^{-6} + 3\cdot10^{-11}\kappa$ (undamped
      DMT is conservative, $e = 1$, up to the conditioning of docs/model.md §5);
    - the reference's balance closed to $10^{-7}\kappa$ of the kinetic energy;
    - Gear's $e$ within $10^{-6} + 3\cdot10^{-11}\kappa$ of the reference's, its damping work
      within $10^{-6}\kappa$ of the kinetic energy;
    - where $\kappa \le 10^4$, float32 decides as float64 and its $e^2$ is within
      $10^{-4}\kappa$ of float64's.

    Measured on 160 draws ($\kappa$ up to 6e5): $e - 1 \le 1.1\cdot10^{-8}$, balance
    $2\cdot10^{-10}\kappa$, $|\Delta e| \le 10^{-7}$, damping work $2\cdot10^{-8}\kappa$,
    float32 $e^2$ $2.7\cdot10^{-5}\kappa$."""
    r, v, w, a = (np.array(x) for x in zip(*cases, strict=True))
    params = jaxdem.limestone(r_eff=10**r, surface_energy=10**w, alpha_d=a)
    v0 = 10**v
    model = MODELS[name]
    gear, ref = run(model, params, v0), run(model, params, v0, "diffrax")
    single = run(model, params, v0, dtype=np.float32)
    ke = kinetic(params, v0)
    kappa = 1 + well(model, params) / ke  # the energy exchanged over the kinetic energy
    for out in (gear, ref, single):
        assert np.all(out["status"] != jaxdem.UNDECIDED)
        assert np.all(out["restitution"] >= 0)
        assert np.all(
            out["restitution"] <= 1 + 1e-6 + (3e-11 if out is not single else 1e-5) * kappa
        )
    np.testing.assert_array_equal(ref["status"], gear["status"])
    balance = ref["energy_final"] + ref["energy_damping"] + ref["energy_plastic"] - ke
    np.testing.assert_array_less(np.abs(balance), 1e-7 * ke * kappa)
    np.testing.assert_array_less(
        np.abs(gear["restitution"] - ref["restitution"]), 1e-6 + 3e-11 * kappa
    )
    np.testing.assert_array_less(
        np.abs(gear["energy_damping"] - ref["energy_damping"]), 1e-6 * ke * kappa
    )
    # float32 where it is well conditioned: it decides as float64 up to kappa ~ 1.2e5
    # (undamped DMT at w = 1 J/m^2, 30 nm - 10 um: from 1.6e5 on it may stick).
    fine = kappa <= 1e4
    np.testing.assert_array_equal(single["status"][fine], gear["status"][fine])
    e32, e64 = single["restitution"], gear["restitution"]
    np.testing.assert_array_less(np.abs(e32**2 - e64**2)[fine], 1e-4 * kappa[fine])
