"""One impact end to end, against exact results, conservation laws and the paper."""

import json
import math
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import (
    ALPHAS,
    DIFFERENTIATED,
    PAPER_TABLE,
    V_MM_PER_MIN,
    antypov_elliott_restitution,
    np_detachment,
    np_h_a,
    np_jump_in,
    np_loading_force,
    si_constants,
)

import jaxdem
from jaxdem.cli._main import main

V_GRID = np.array([1e-3, 1e-2, 0.1, 1.0, 10.0])
RADII = np.array([0.1e-6, 0.3e-6, 1e-6])


def _grid(*axes):
    mesh = np.meshgrid(*axes, indexing="ij")
    return [m.ravel() for m in mesh]


# ---------------------------------------------------------------------------------------------
# Shared batched runs (one compiled function per model/dtype/shape).


def run_no_adhesion(dtype):
    alpha, v0 = _grid(ALPHAS, V_GRID)
    p = jaxdem.limestone(adhesion_force=0.0, alpha_d=alpha.astype(dtype))
    p = jaxdem.Params(*(jnp.asarray(x, dtype) for x in p))
    return alpha, v0, jaxdem.impact(p, jnp.asarray(v0, dtype), "elastic")


def run_adhesive_undamped(dtype):
    r, v0 = _grid(RADII, np.array([2 * V_MM_PER_MIN, 1e-3, 1e-2, 0.1, 1.0, 10.0]))
    p = jaxdem.limestone(alpha_d=0.0, r_eff=r)
    p = jaxdem.Params(*(jnp.asarray(x, dtype) for x in p))
    return r, v0, jaxdem.impact(p, jnp.asarray(v0, dtype), "elastic")


def run_limestone(dtype, model):
    # (20 impacts: the lane count of the grids above, so the elastic runs share their program)
    v0 = np.array([2 * V_MM_PER_MIN, 2 / 60, 1.0, 3.0, 10.0])
    alpha, v0 = _grid(np.array([0.2, 0.3, 0.4, 0.5]), v0)
    p = jaxdem.limestone(alpha_d=alpha)
    p = jaxdem.Params(*(jnp.asarray(x, dtype) for x in p))
    return alpha, v0, jaxdem.impact(p, jnp.asarray(v0, dtype), model)


@pytest.fixture(scope="module")
def no_adhesion():
    return run_no_adhesion(np.float64)


@pytest.fixture(scope="module")
def adhesive_undamped():
    return run_adhesive_undamped(np.float64)


@pytest.fixture(scope="module", params=["elastic", "elastic-plastic"])
def limestone_runs(request):
    return request.param, run_limestone(np.float64, request.param)


# ---------------------------------------------------------------------------------------------


def test_restitution_without_adhesion_is_antypov_elliott(no_adhesion):
    alpha, v0, out = no_adhesion
    assert bool(jnp.all(out.status == jaxdem.DETACHED))
    exact = antypov_elliott_restitution(alpha)
    err = np.abs(np.asarray(out.restitution) - exact)
    assert err.max() < 2e-4, err.max()
    # ... independent of v0 from 1e-3 to 10 m/s.
    e = np.asarray(out.restitution).reshape(len(ALPHAS), len(V_GRID))
    assert np.ptp(e, axis=1).max() < 2e-4
    # The paper's table (xi = 0.76 / 0.65 / 0.56 / 0.48 for alpha_d = 0.2 ... 0.5).
    for a, xi in PAPER_TABLE.items():
        i = int(np.argmin(np.abs(ALPHAS - a)))
        assert abs(e[i].mean() - xi) < 0.011


def test_undamped_impact_without_adhesion_is_conservative():
    p = jaxdem.limestone(adhesion_force=0.0, alpha_d=0.0, yield_strength=1e12)
    v0 = 1.0
    out = jaxdem.impact(p, v0, "elastic-plastic", trajectory=True)
    assert int(out.status) == jaxdem.DETACHED and not bool(out.yielded)
    assert abs(float(out.restitution) - 1.0) < 1e-6
    c = si_constants(p)
    traj = out.trajectory.trimmed()
    h = np.clip(traj.h, 0.0, None)
    energy = 0.5 * c["m"] * traj.hdot**2 + 0.4 * c["K"] * h**2.5
    e0 = 0.5 * c["m"] * v0**2
    assert np.max(np.abs(energy / e0 - 1)) < 1e-6
    # Hertz: h_max = (5 m v0^2 / 4K)^(2/5) and t_c = 2 (h_max / v0) int_0^1 dx / sqrt(1 - x^(5/2)).
    from scipy.integrate import quad

    h_max = (5 * c["m"] * v0**2 / (4 * c["K"])) ** 0.4
    t_c = 2 * h_max / v0 * quad(lambda x: 1 / math.sqrt(1 - x**2.5), 0, 1, limit=200)[0]
    assert float(out.max_overlap) == pytest.approx(h_max, rel=1e-8)
    assert float(out.contact_time) == pytest.approx(t_c, rel=1e-6)


def test_undamped_elastic_adhesive_impact_always_detaches_with_e_1(adhesive_undamped):
    r, v0, out = adhesive_undamped
    assert bool(jnp.all(out.status == jaxdem.DETACHED))
    # Far below the speed of the jump-in well, e is ill-conditioned: e^2 = 1 - 2 W / (m v0^2)
    # amplifies an energy error W by (v_c / v0)^2 (2e7 for 0.1 um at 2 mm/min). Where that factor
    # is below 1e5 the default step count holds e = 1 to 1e-5; everywhere, 800 steps do.
    p = jaxdem.limestone(alpha_d=0.0, r_eff=r)
    amplification = (np.asarray(jaxdem.contact_velocity(p, v0)) / v0) ** 2
    # Everywhere: e > 0 (a detached particle moves apart) and |e - 1| within the amplified
    # energy error (measured: 7.4e-12 of the amplification at 400 steps).
    e = np.asarray(out.restitution)
    assert np.all(e > 0)
    assert np.all(np.abs(e - 1) <= 2e-11 * amplification), np.abs(e - 1) / amplification
    ok = amplification < 1e5
    assert ok.sum() >= 15
    np.testing.assert_allclose(np.asarray(out.restitution)[ok], 1.0, atol=1e-5)
    # The step count is a traced input of the compiled solve: 800 steps run in the fixture's
    # program (compiled for 400), no new one.
    from jaxdem.studies._impact import _impact_lanes

    compiled = _impact_lanes._cache_size()
    fine = jaxdem.impact(p, v0, "elastic", steps_per_contact=800)
    assert _impact_lanes._cache_size() == compiled
    assert bool(jnp.all(fine.status == jaxdem.DETACHED))
    np.testing.assert_allclose(fine.restitution, 1.0, atol=1e-5)
    # ... and the finer steps halve the energy error or better where it is above round-off
    # (Gear's order is 2 or more; measured: 7.4e-12 of the amplification at 400 steps).
    err400, err800 = np.abs(e - 1) / amplification, np.abs(np.asarray(fine.restitution) - 1)
    err800 = err800 / amplification
    above = err400 > 1e-13
    assert above.sum() >= 5 and np.all(err800[above] <= 0.5 * err400[above])


def test_limestone_sticks_at_2_mm_per_min_and_detaches_at_1_m_per_s(limestone_runs):
    model, (alpha, v0, out) = limestone_runs
    status = np.asarray(out.status)
    slow = v0 == 2 * V_MM_PER_MIN
    fast = v0 == 1.0
    assert np.all(status[slow] == jaxdem.STUCK), (model, status)
    assert np.all(np.asarray(out.restitution)[slow] == 0.0)
    assert np.all(status[fast] == jaxdem.DETACHED), (model, status)
    assert np.all(np.asarray(out.restitution)[fast] > 0.0)


def test_energy_bookkeeping_splits_the_loss(limestone_runs):
    """The kinetic energy lost goes to damping and around the hysteresis loop. Gear takes the
    integrals exactly from the potentials (`ImpactSystem.antiderivatives`), so the balance
    1/2 m v0^2 = E_final + W_d + W_p holds by construction; what is tested is the split: the
    damping work is positive, the elastic model (conservative on its curves) loses nothing
    around a loop, and the elastic-plastic loop loses, never gains. (The damping work against
    an independent solver: `tests/test_reference.py`.)"""
    model, (alpha, v0, out) = limestone_runs
    p = jaxdem.limestone(alpha_d=alpha)
    m = np.asarray(jaxdem.effective_mass(p))
    w_d, w_p = np.asarray(out.energy_damping), np.asarray(out.energy_plastic)
    ke_contact = 0.5 * m * np.asarray(jaxdem.contact_velocity(p, v0)) ** 2
    exchanged = np.abs(w_d) + np.abs(w_p) + np.abs(np.asarray(out.energy_final)) + ke_contact
    assert np.all(w_d > 0)
    if model == "elastic":
        assert np.all(np.abs(w_p) <= 1e-12 * exchanged), np.max(np.abs(w_p) / exchanged)
    else:
        assert np.all(w_p >= -1e-12 * exchanged) and np.any(w_p > 1e-3 * exchanged)


def test_classic_scheme_without_landing_agrees():
    """`locate_events=False` (the jump at the end of the step that crossed, as a plain DEM code
    does it) loses the scheme's order at the phase boundaries but not the physics: at 1 m/s,
    elastic-plastic, e and the energies within 5e-3 of the landed solve. (It once kept the
    pre-jump state in the re-anchored coordinates of the new phase and gave e = 2.17.)"""
    p = jaxdem.limestone(alpha_d=jnp.asarray([0.0, 0.3]))
    landed = jaxdem.impact(p, 1.0, "elastic-plastic")
    classic = jaxdem.impact(p, 1.0, "elastic-plastic", locate_events=False)
    assert np.all(np.asarray(classic.status) == jaxdem.DETACHED)
    np.testing.assert_allclose(classic.restitution, landed.restitution, rtol=5e-3)
    ke0 = 0.5 * float(jaxdem.effective_mass(jaxdem.limestone())) * 1.0**2
    for name in ("energy_damping", "energy_plastic", "energy_final"):
        diff = np.abs(np.asarray(getattr(classic, name)) - np.asarray(getattr(landed, name)))
        assert np.all(diff <= 5e-3 * ke0), (name, diff / ke0)
    np.testing.assert_allclose(classic.contact_time, landed.contact_time, rtol=5e-3)


def test_one_impact_alone_is_its_lane_of_a_batch():
    """An impact alone runs unbatched in one compiled call (`_impact_one`), its cheap Gear step
    and status a `lax.switch` on its phase and the loading bound's h_A a `lax.cond`; in a batch every
    phase is evaluated and selected. Same outcome either way, scalar or of shape (1,), for
    elastic-plastic impacts that yield and detach (the programs of the tests around it)."""
    alphas = [0.0, 0.3]
    batch = jaxdem.impact(jaxdem.limestone(alpha_d=jnp.asarray(alphas)), 1.0, "elastic-plastic")
    for i, alpha in enumerate(alphas):
        one = jaxdem.impact(jaxdem.limestone(alpha_d=alpha), 1.0, "elastic-plastic")
        assert one.restitution.shape == () and bool(one.yielded)
        assert int(one.status) == int(batch.status[i]) == jaxdem.DETACHED
        assert int(one.n_steps) == int(batch.n_steps[i])
        for name in ("restitution", "max_overlap", "detachment_overlap", "energy_damping",
                     "energy_plastic", "contact_time"):  # fmt: skip
            assert float(getattr(one, name)) == pytest.approx(
                float(getattr(batch, name)[i]), rel=1e-12, abs=1e-30
            ), name
    shaped = jaxdem.impact(jaxdem.limestone(alpha_d=jnp.asarray([0.3])), 1.0, "elastic-plastic")
    assert shaped.restitution.shape == (1,)
    assert float(shaped.restitution[0]) == float(one.restitution)


@pytest.mark.parametrize("v0", [0.1, 1.0, 10.0])
def test_hysteresis_loss_is_the_area_of_the_loop(v0):
    """alpha_d = 0, elastic-plastic: all the kinetic energy lost is the area between the
    first-loading curve and the unloading/detachment curve (eqs. 8-13, integrated by quad)."""
    from scipy.integrate import quad

    p = jaxdem.limestone(alpha_d=0.0)
    out = jaxdem.impact(p, v0, "elastic-plastic")
    c = si_constants(p)
    h_u, h_a = float(out.max_overlap), float(out.detachment_overlap)
    assert bool(out.yielded) and h_a == pytest.approx(np_h_a(h_u, c), rel=1e-8)
    a = c["a"]
    q = dict(epsabs=0, epsrel=1e-12, limit=200)
    load = quad(lambda h: np_jump_in(h, c), a, 0, **q)[0]
    load += quad(lambda h: np_loading_force(h, c), 0, c["h_y"], **q)[0]
    load += quad(lambda h: np_loading_force(h, c), c["h_y"], h_u, **q)[0]
    f_a = c["f_h0"] - c["c"] * h_a
    unload = quad(lambda s: np_detachment(s, h_a, c), a, 0, **q)[0]
    unload += f_a * (h_u - h_a) + 0.4 * c["K"] * (h_u - h_a) ** 2.5
    area = load - unload
    ke_lost = 0.5 * c["m"] * v0**2 * (1 - float(out.restitution) ** 2)
    assert float(out.energy_plastic) == pytest.approx(area, rel=1e-6)
    assert ke_lost == pytest.approx(area, rel=1e-6)
    # Undamped, the damping work is the integrator's energy error alone.
    assert abs(float(out.energy_damping)) <= 1e-9 * 0.5 * c["m"] * v0**2


def test_jit_and_vmap_over_v0_and_over_parameters(no_adhesion):
    alpha, v0, out = no_adhesion
    p = jaxdem.limestone(adhesion_force=0.0)
    f = lambda a, v: jaxdem.impact(p._replace(alpha_d=a), v, "elastic").restitution
    batched = np.asarray(out.restitution)
    via_vmap = jax.vmap(f)(jnp.asarray(alpha), jnp.asarray(v0))
    np.testing.assert_allclose(via_vmap, batched, rtol=1e-12)
    via_jit = jax.jit(f)(jnp.asarray(alpha[3]), jnp.asarray(v0[3]))
    assert float(via_jit) == pytest.approx(batched[3], rel=1e-12)
    # vmap over a whole parameter pytree (here the radius and the density).
    params = jaxdem.limestone(
        adhesion_force=0.0, r_eff=jnp.array([0.1e-6, 1e-6]), density=jnp.array([1000.0, 5000.0])
    )
    params = jax.tree.map(lambda x: jnp.broadcast_to(x, (2,)), params)
    e = jax.vmap(lambda q: jaxdem.impact(q, 1.0, "elastic").restitution)(params)
    np.testing.assert_allclose(e, antypov_elliott_restitution(0.2), atol=2e-4)


def test_batches_of_similar_size_share_one_compiled_solve(no_adhesion):
    """A batch runs padded to its lane bucket (here the next power of four): 33 impacts run in the
    64-lane program of the fixture's 40, compiled once, and the padding lanes (copies of a
    real one) change nothing — bit for bit the same as the 40-lane batch, which the test above
    compares with the one-lane solve under vmap."""
    from jaxdem._runtime.threads import lane_bucket
    from jaxdem.studies._impact import _impact_lanes

    alpha, v0, out = no_adhesion
    assert [lane_bucket(n) for n in (1, 2, 3, 5, 16, 17, 33, 40, 64, 65, 600, 1024, 1025)] == [
        1, 4, 4, 16, 16, 64, 64, 64, 64, 128, 640, 1024, 1025
    ]  # fmt: skip
    assert lane_bucket(5, multiple=3) == 18 and lane_bucket(65, multiple=3) == 129
    assert lane_bucket(0) == 0
    # An empty batch stays empty (nothing to copy into padding lanes).
    from jaxdem.studies._impact import _to_lanes

    empty, v_empty = _to_lanes(0, jaxdem.limestone(), jnp.zeros((0,)))
    assert v_empty.shape == (0,) and all(x.shape == (0,) for x in empty)
    assert len(v0) == 40
    p = jaxdem.limestone(adhesion_force=0.0, alpha_d=jnp.asarray(alpha[:33]))
    compiled = _impact_lanes._cache_size()
    part = jaxdem.impact(p, jnp.asarray(v0[:33]), "elastic")
    assert _impact_lanes._cache_size() == compiled  # no new program
    # Nor does a weakly typed input (`jnp.asarray(0.0)`, a Python scalar made an array).
    weak = p._replace(adhesion_force=jnp.asarray(0.0))
    assert weak.adhesion_force.aval.weak_type
    jaxdem.impact(weak, jnp.asarray(v0[:33]), "elastic")
    assert _impact_lanes._cache_size() == compiled
    for name in ("restitution", "n_steps", "energy_damping", "contact_time", "max_overlap"):
        np.testing.assert_array_equal(getattr(part, name), getattr(out, name)[:33], err_msg=name)


@pytest.mark.skipif(
    jax.default_backend() != "cpu" or jax.device_count() != 1,
    reason="batches are split over host threads on a CPU that is one device only",
)
def test_a_batch_split_over_host_threads_is_the_same_batch(limestone_runs, monkeypatch):
    """On the CPU a large concrete batch runs in interleaved parts, one compiled call each,
    from host threads (`jaxdem._runtime.threads.run_parts`). Here the fixture's 20 impacts twice: 40
    lanes in two parts of 20, each run in the fixture's compiled 64-lane program (no new one)
    in a thread of its own, and every outcome bit for bit the fixture's, lane for lane (each
    lane's solve is independent of the others in its batch: sticking, bouncing, yielding)."""
    import threading

    from jaxdem._runtime import threads as _chunks
    from jaxdem.studies import _impact
    from jaxdem.studies._impact import _impact_lanes

    model, (alpha, v0, out) = limestone_runs
    monkeypatch.setattr(_chunks, "THREAD_MIN_LANES", 8)
    monkeypatch.setenv("JAXDEM_THREADS", "2")
    split, where = [], []

    def spy(fun, parts):
        split.append(len(parts))
        return _chunks.run_parts(
            lambda part: (where.append(threading.current_thread()), fun(part))[1], parts
        )

    monkeypatch.setattr(_impact, "run_parts", spy)
    twice = jaxdem.limestone(alpha_d=jnp.asarray(np.concatenate([alpha, alpha])))
    compiled = _impact_lanes._cache_size()
    both = jaxdem.impact(twice, jnp.asarray(np.concatenate([v0, v0])), model)
    assert split == [2] and len(where) == 2
    assert not any(t is threading.main_thread() for t in where)
    assert _impact_lanes._cache_size() == compiled
    for name in both._fields:
        if name == "trajectory":
            continue
        whole = np.asarray(getattr(both, name))
        one = np.asarray(getattr(out, name))
        np.testing.assert_array_equal(whole, np.concatenate([one, one]), err_msg=name)
    # One thread, or a batch started from another thread than the main one: one call.
    monkeypatch.setenv("JAXDEM_THREADS", "1")
    assert _chunks.threads_for(10_000) == 1
    monkeypatch.setenv("JAXDEM_THREADS", "3")
    assert _chunks.threads_for(24) == 3 and _chunks.threads_for(23) == 2
    assert _chunks.threads_for(7) == 1
    elsewhere = []
    worker = threading.Thread(target=lambda: elsewhere.append(_chunks.threads_for(10_000)))
    worker.start()
    worker.join()
    assert elsewhere == [1]
    # A JAX setting changed in this thread only would not reach the parts' threads: one call.
    with jax.default_device(jax.devices("cpu")[0]):
        assert _chunks.threads_for(10_000) == 1
    for bad in ("0", "-2", "two", "1.5"):
        monkeypatch.setenv("JAXDEM_THREADS", bad)
        with pytest.raises(ValueError, match="JAXDEM_THREADS"):
            _chunks.host_threads()


def test_parts_are_dealt_and_gathered_back_in_order(monkeypatch):
    """The deal and the gather of a split batch on their own, on lane numbers: 41 lanes in
    3 parts (14, 14, 13 lanes, each padded to 16 with copies of its last lane), an output
    with a trailing axis (a trajectory's) among them; and `run_blocks` with a block shorter
    than its parts (2 lanes, 3 parts: no part may be empty)."""
    from jaxdem._runtime import threads as _chunks
    from jaxdem.studies._impact import _from_parts, _to_parts

    ids = np.arange(41.0)
    params = jaxdem.Params(*([ids] * len(jaxdem.Params._fields)))
    parts = _to_parts(3, 16, params, ids)
    for i, (p, v) in enumerate(parts):
        real = ids[i::3]
        expected = np.concatenate([real, np.full(16 - len(real), real[-1])])
        np.testing.assert_array_equal(v, expected)
        np.testing.assert_array_equal(p.r_eff, expected)
    names = ("status", "restitution", "max_overlap", "detachment_overlap", "yielded")
    names += ("contact_time", "energy_damping", "energy_plastic", "energy_final", "n_steps")
    names += ("escape_energy", "energy_residual", "invalid", "h", "hdot", "force")
    outs = tuple(
        {**{k: v for k in names}, "t": v[:, None] * jnp.arange(1.0, 4.0)} for _, v in parts
    )
    out = _from_parts((41,), outs)
    np.testing.assert_array_equal(out.restitution, ids)
    np.testing.assert_array_equal(out.n_steps, ids.astype(int))
    np.testing.assert_array_equal(out.trajectory.t, ids[:, None] * np.arange(1.0, 4.0))
    # run_blocks: blocks of 41 and 2 lanes in 3 parts each (at most), a kernel that returns
    # its inputs (one output with a trailing axis): every lane back where it was.
    monkeypatch.setattr(_chunks, "THREAD_MIN_LANES", 8)
    monkeypatch.setenv("JAXDEM_THREADS", "3")
    lanes = np.arange(43.0)
    blocks = _chunks.run_blocks(
        lambda x: {"x": x, "pair": jnp.stack([x, -x], axis=1)},
        lambda c: [lanes[:41] if c == 0 else lanes[41:]],
        [41, 2],
    )
    np.testing.assert_array_equal(np.concatenate([b["x"] for b in blocks]), lanes)
    np.testing.assert_array_equal(blocks[1]["pair"], np.stack([lanes[41:], -lanes[41:]], 1))


def test_grad_of_restitution_matches_central_difference():
    """`jax.grad` w.r.t. every differentiated parameter and v0, against central differences, on
    the elastic-plastic model (the elastic model's derivative is checked against its closed form
    and a central difference in `test_transforms.py`)."""
    model = "elastic-plastic"
    p = jaxdem.limestone(alpha_d=0.3)
    v0 = 1.0

    def e_of(q, v):
        return jaxdem.impact(q, v, model).restitution

    grads, dv = jax.grad(e_of, argnums=(0, 1))(p, v0)
    for name in DIFFERENTIATED:
        x = float(getattr(p, name))
        d = 1e-5 * abs(x)
        plus = float(e_of(p._replace(**{name: x + d}), v0))
        minus = float(e_of(p._replace(**{name: x - d}), v0))
        fd = (plus - minus) / (2 * d)
        g = float(getattr(grads, name))
        assert math.isfinite(g)
        assert g == pytest.approx(fd, rel=1e-4), name
    assert all(bool(jnp.isfinite(x)) for x in jax.tree.leaves(grads))
    assert math.isfinite(float(dv))


def test_float32_agrees_with_float64(no_adhesion, adhesive_undamped):
    for run, ref in [(run_no_adhesion, no_adhesion), (run_adhesive_undamped, adhesive_undamped)]:
        *_, out32 = run(np.float32)
        *_, out64 = ref
        assert out32.restitution.dtype == jnp.float32
        # e^2 = 1 - 2 W / (m v0^2) amplifies the integration's energy error by (v_c / v0)^2; with
        # float32 (energy to ~1e-6 over a whole impact) that leaves 1e-3 on e only where the
        # amplification is below ~1e2
        # (undamped adhesive impacts far below the well speed are left out, and counted).
        v0 = np.asarray(ref[1])
        r = np.asarray(ref[0]) if run is run_adhesive_undamped else np.full(v0.shape, 0.3e-6)
        adhesive = run is run_adhesive_undamped
        p = jaxdem.limestone(r_eff=r, adhesion_force=-2.64e-9 if adhesive else 0.0)
        amplification = (np.asarray(jaxdem.contact_velocity(p, v0)) / v0) ** 2
        ok = amplification < 1e2
        assert ok.sum() >= len(ok) - 6
        np.testing.assert_array_equal(np.asarray(out32.status)[ok], np.asarray(out64.status)[ok])
        np.testing.assert_allclose(
            np.asarray(out32.restitution)[ok], np.asarray(out64.restitution)[ok], atol=1e-3
        )
    for model in ["elastic", "elastic-plastic"]:
        *_, out32 = run_limestone(np.float32, model)
        *_, out64 = run_limestone(np.float64, model)
        np.testing.assert_array_equal(out32.status, out64.status)
        np.testing.assert_allclose(out32.restitution, out64.restitution, atol=1e-3)
        np.testing.assert_allclose(out32.max_overlap, out64.max_overlap, rtol=1e-3)


def test_sphere_pair_and_wall_geometry():
    p = jaxdem.limestone()
    pair = jaxdem.sphere_pair(p, 1.2e-6, 1.2e-6)
    assert float(pair.r_eff) == pytest.approx(0.6e-6) and float(pair.mass_factor) == pytest.approx(
        4.0
    )
    m1, m2 = (4 / 3 * math.pi * 2710 * r**3 for r in (1e-6, 3e-6))
    unequal = jaxdem.sphere_pair(p, 1e-6, 3e-6)
    assert float(unequal.r_eff) == pytest.approx(0.75e-6)
    assert float(jaxdem.effective_mass(unequal)) == pytest.approx(m1 * m2 / (m1 + m2), rel=1e-12)
    wall = jaxdem.sphere_on_wall(p, 1e-6)
    assert float(jaxdem.effective_mass(wall)) == pytest.approx(m1, rel=1e-12)


# ---------------------------------------------------------------------------------------------
# Bad input: the API and the CLI.

BAD = [
    ("youngs_modulus", -1.0, "youngs_modulus"),
    ("youngs_modulus", 0.0, "youngs_modulus"),
    ("density", 0.0, "density"),
    ("r_eff", -1e-6, "r_eff"),
    ("yield_strength", 0.0, "yield_strength"),
    ("separation", 0.0, "separation"),
    ("poisson_ratio", 0.5, "poisson_ratio"),
    ("poisson_ratio", -0.1, "poisson_ratio"),
    ("adhesion_force", 1e-9, "adhesion_force"),
    ("kappa_p", -0.1, "kappa_p"),
    ("kappa_p", 0.9, "kappa_p"),
    ("alpha_d", -0.1, "alpha_d"),
    ("density", float("nan"), "density"),
    ("youngs_modulus", float("inf"), "youngs_modulus"),
]


@pytest.mark.parametrize("name,value,word", BAD)
def test_bad_parameters_are_refused_by_the_api(name, value, word):
    with pytest.raises(ValueError, match=word):
        jaxdem.limestone(**{name: value})
    good = jaxdem.limestone()
    with pytest.raises(ValueError, match=word):
        jaxdem.impact(good._replace(**{name: jnp.asarray(value)}), 1.0)


@pytest.mark.parametrize("v0", [0.0, -1.0, float("nan"), float("inf")])
def test_bad_velocity_is_refused_by_the_api(v0):
    with pytest.raises(ValueError, match="v0"):
        jaxdem.impact(jaxdem.limestone(), v0)


@pytest.mark.parametrize("steps", [9, 400.0, True, np.array([100, 200]), jnp.asarray(1e3)])
def test_bad_step_counts_are_refused(steps):
    with pytest.raises(ValueError, match="steps_per_contact"):
        jaxdem.impact(jaxdem.limestone(), 1.0, steps_per_contact=steps)


def test_the_old_impact_system_signature_is_refused():
    """`ImpactSystem(model, steps)` was the signature while the step count was static: its second
    argument would now be read as `decide_stuck`, so it is refused."""
    from jaxdem.integrate import ImpactSystem

    with pytest.raises(TypeError):
        ImpactSystem(jaxdem.ContactModel.named("elastic"), 400)


def test_a_traced_step_count_needs_max_steps_for_a_trajectory():
    """The trajectory's buffers are sized when the solve is compiled."""

    def path(steps):
        return jaxdem.impact(jaxdem.limestone(), 1.0, steps_per_contact=steps, trajectory=True)

    with pytest.raises(ValueError, match="max_steps"):
        jax.jit(path)(400)


def test_bad_model_is_refused():
    with pytest.raises(ValueError, match="model"):
        jaxdem.impact(jaxdem.limestone(), 1.0, "plastic")


def _cli(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("name,value,word", BAD)
def test_bad_parameters_are_refused_by_the_cli(capsys, name, value, word):
    flag = "--" + name.replace("_", "-")
    try:
        code, out, err = _cli(capsys, "impact", "--v0", "1", flag, str(value), "--json")
    except SystemExit as exit_:  # refused by argparse (a number that is not finite)
        code, (out, err) = exit_.code, capsys.readouterr()
    assert code == 2 and out == ""
    # one line naming the parameter (after argparse's usage line, for a number it refuses)
    lines = err.strip().splitlines()
    assert len(lines) <= 2 and "Traceback" not in err
    assert word in lines[-1] or word.replace("_", "-") in lines[-1]


@pytest.mark.parametrize(
    "argv",
    [
        ["--v0", "0"],
        ["--v0", "-2"],
        ["--v0", "nan"],
        ["--v0", "fast"],
        ["--v0", "1", "--alpha-d", "x"],
    ],
)
def test_bad_numbers_are_refused_by_the_cli(capsys, argv):
    with pytest.raises(SystemExit) as exc:
        code, out, err = _cli(capsys, "impact", *argv)
        raise SystemExit(code)
    out, err = capsys.readouterr()
    assert exc.value.code == 2
    assert "Traceback" not in err


def test_cli_json_and_plot(capsys, tmp_path):
    png = tmp_path / "loop.png"
    code, out, err = _cli(
        capsys,
        "impact",
        "--v0",
        "1",
        "--alpha-d",
        "0",
        "--adhesion-force",
        "0",
        "--yield-strength",
        "1e12",
        "--json",
        "--plot",
        str(png),
    )
    assert code == 0, err
    result = json.loads(out)
    for key in [
        "stuck",
        "restitution",
        "max_overlap",
        "detachment_overlap",
        "yielded",
        "contact_time",
        "energy_damping",
        "energy_plastic",
        "params",
        "model",
        "v0",
    ]:
        assert key in result
    assert result["params"]["alpha_d"] == 0.0 and result["status"] == "detached"
    assert abs(result["restitution"] - 1.0) < 1e-6
    assert png.stat().st_size > 10_000


def test_console_script_is_installed():
    exe = subprocess.run(
        [sys.executable, "-m", "jaxdem.cli", "--version"], capture_output=True, text=True
    )
    assert exe.returncode == 0 and "jaxdem" in exe.stdout


def test_range_exit_guard_vanishes_at_the_edge_and_stays_negative_beyond():
    """The guard ending the range phase outwards (`TomasModel.leaving_range`) along the
    conservative path of a slow exit: positive in the well, zero at the edge s = a_F0, negative
    beyond it (where the continued eq. 10 would pull the particle back) and once moving inward
    again, so a step that overshoots the edge and returns cannot hide the crossing."""
    from jaxdem.contact import range_potential, scaled_law

    law, _ = scaled_law(jaxdem.contact_law(jaxdem.limestone(alpha_d=0.0)))
    model = jaxdem.ContactModel.named("elastic")
    sep = float(law.separation)
    turned = jaxdem.ContactHistory(jnp.asarray(5.0), jnp.asarray(0.0), jnp.asarray(False))
    energy = 1e-6  # internal units: an exit speed 1e-3 of the well's
    inside = np.linspace(-0.999, -0.001, 7) * sep
    beyond = -sep * (1 + np.array([1e-9, 1e-6, 1e-4]))  # the turning point: 3e-4
    s = jnp.asarray(np.concatenate([inside, beyond]))
    u = range_potential(s, turned, law)
    speed = jnp.sqrt(2 * (energy - u) / law.mass)
    assert bool(jnp.all(energy - u > 0))

    def guard(s_, v_, memory):
        return model.leaving_range(s_, v_, memory, law)

    out, back = guard(s, -speed, turned), guard(s, speed, turned)
    n = len(inside)
    assert bool(jnp.all(out[:n] > 0)) and bool(jnp.all(out[n:] < 0))
    assert bool(jnp.all(back < 0))
    edge = guard(jnp.asarray(-sep), -jnp.sqrt(2 * energy / law.mass), turned)
    assert abs(float(edge)) < 1e-12 * sep
    # Before the first turning point (approach) it is the plain distance to the edge.
    fresh = jaxdem.ContactHistory.fresh(s)
    np.testing.assert_allclose(guard(s, speed, fresh), s + sep, rtol=1e-14, atol=1e-15 * sep)


# ---------------------------------------------------------------------------------------------
# Every impact decided, and marked where it leaves the laws' small-strain range (issue 10).


def test_soft_yielding_contacts_are_decided_and_marked():
    """p_f = 0.3 MPa, 30 m/s: the elastic-plastic spring is so soft that the contact lasts
    hundreds of Hertz contact times. The step follows k_pl (ImpactSystem.step_size), so every
    damping level is decided well inside the step budget, with a closed energy balance, and
    the overlap, several radii deep, is marked outside the small-strain range."""
    p = jaxdem.limestone(r_eff=1e-5, yield_strength=3e5, alpha_d=np.array([0.0, 0.2, 1.0]))
    out = jaxdem.impact(p, 30.0, "elastic-plastic")
    status = np.asarray(out.status)
    assert np.all(status > 0) and status[0] == jaxdem.DETACHED, status
    assert np.all(np.asarray(out.n_steps) < 10_000)
    m = np.asarray(jaxdem.effective_mass(p))
    # Accurate: undamped, the energy the path loses outside the loop (the integrator's error,
    # booked as damping work) is 1e-7 of the impact's; with damping, both losses are real.
    w_d, w_p = np.asarray(out.energy_damping), np.asarray(out.energy_plastic)
    assert abs(w_d[0]) <= 1e-7 * 0.5 * np.ravel(m)[0] * 30.0**2, w_d[0]
    assert np.all(w_d[1:] > 0) and np.all(w_p > 0)
    ratio = np.asarray(out.max_overlap) / 1e-5
    assert np.array_equal(np.asarray(out.valid), ratio <= jaxdem.contact.SMALL_STRAIN_LIMIT)
    assert not bool(out.valid[0]) and ratio[0] > 1


def test_cli_warns_when_an_impact_leaves_the_small_strain_range(capsys):
    """At 1000 m/s the elastic overlap approaches R_eff (Hertz is a small-strain law): the
    result is still printed, marked valid = false, and stderr says so."""
    code, out, err = _cli(capsys, "impact", "--v0", "1000", "--model", "elastic", "--json")
    result = json.loads(out)
    assert code == 0 and result["valid"] is False and result["status"] == "detached"
    assert result["max_overlap"] / result["params"]["r_eff"] > 0.5
    assert "warning" in err and "small-strain" in err and len(err.strip().splitlines()) == 1
    code, out, err = _cli(capsys, "impact", "--v0", "1", "--model", "elastic")
    assert code == 0 and "small strain       yes" in out and err == ""
