"""Sweeps and the critical sticking velocity (paper Fig. 5): the physics it must show.

Expected values come from physics: the scaling $v_{cs} \\propto R^{-3/2}$ (fixed $F_{h0}$) and
$R^{-1}$ ($F_{h0} \\propto R$), the energy estimate of docs/model.md §5, the exact Hertz–Tsuji
restitution, and an independent scipy solve of the elastic law. Expensive results are shared
through module-scoped fixtures; every `critical_sticking_velocity` call on the 20-lane grid
reuses one compiled function per model.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import jaxdem
from jaxdem._params import R_REF, scale_adhesion
from jaxdem.cli import _main as _cli
from jaxdem.cli._sweep import add_sweep
from jaxdem.cli._vcs import add_vcs
from jaxdem.io._grids import grid, parse_range
from jaxdem.studies._sweep import sweep
from jaxdem.studies._vcs import (
    VCS_ABOVE_RANGE,
    VCS_BELOW_RANGE,
    VCS_NON_MONOTONE,
    VCS_OK,
    critical_sticking_velocity,
    lockstep_bisection,
)

RTOL = 1e-3
RADII = np.geomspace(0.1e-6, 1e-6, 5)
ALPHAS = np.array([0.2, 0.3, 0.4, 0.5])


def grid_params(**overrides):
    """The limestone preset on the (alpha_d, R_eff) grid: shape (4, 5)."""
    return jaxdem.limestone(r_eff=RADII[None, :], alpha_d=ALPHAS[:, None], **overrides)


def energy_estimate(r_eff, alpha_d, adhesion_force=-2.64e-9):
    """docs/model.md §5 from the numbers: v = sqrt((2W/m)(1 - e^2)/e^2), W = |F_h0||a_F0|/2."""
    m = 4.0 * 4.0 / 3.0 * math.pi * 2710.0 * r_eff**3  # two identical spheres, m_eff = m/2
    e = np.asarray(jaxdem.restitution_from_damping(alpha_d))
    w = 0.5 * abs(adhesion_force) * 0.4e-9
    return np.sqrt(2.0 * w / m * (1.0 - e**2) / e**2)


def slope(x, y):
    return np.polyfit(np.log(x), np.log(y), 1)[0]


@pytest.fixture(scope="module")
def elastic():
    return critical_sticking_velocity(grid_params(), model="elastic", rtol=RTOL)


@pytest.fixture(scope="module")
def plastic():
    return critical_sticking_velocity(grid_params(), model="elastic-plastic", rtol=RTOL)


@pytest.fixture(scope="module")
def elastic_proportional():
    return critical_sticking_velocity(
        grid_params(), model="elastic", rtol=RTOL, adhesion_scaling="proportional"
    )


# ----------------------------------------------------------------------------------------------
# The bisection itself.


@pytest.mark.parametrize("name", ["elastic", "plastic", "elastic_proportional"])
def test_bracket_within_tolerance(name, request):
    res = request.getfixturevalue(name)
    assert res.v_cs.shape == (len(ALPHAS), len(RADII))
    assert np.all(res.status == VCS_OK)
    assert np.all(res.transitions == 1)
    assert np.all((res.lower < res.v_cs) & (res.v_cs < res.upper))
    assert np.all(np.sqrt(res.upper / res.lower) - 1 <= RTOL * (1 + 1e-9))


def _synthetic(threshold):
    def is_stuck(v):
        return v < threshold, jnp.zeros(v.shape, bool)

    return is_stuck


def test_lockstep_bisection_finds_threshold():
    threshold = jnp.array([0.013, 1.0, 7.7, 99.0])
    lo, hi = threshold / 3.0, threshold * 40.0
    f = jax.jit(lambda a, b: lockstep_bisection(_synthetic(threshold), a, b, 5, 12))
    lower, upper, status, transitions = f(lo, hi)
    assert np.all(status == VCS_OK) and np.all(transitions == 1)
    assert np.all((lower < threshold) & (threshold <= upper))
    assert np.all(upper / lower - 1 < 2e-3)


def test_lockstep_bisection_reports_non_monotone_and_range():
    def is_stuck(v):
        # lane 0: stuck, detached, stuck again, detached (two windows); lane 1: inverted
        # (detached below stuck); lane 2 stuck everywhere; lane 3 detached everywhere.
        lane = jnp.arange(v.shape[0])
        windows = (v < 1.0) | ((v > 3.0) & (v < 6.0))
        stuck = jnp.select([lane == 0, lane == 1, lane == 2], [windows, v > 2.0, v > 0.0], v < 0)
        return stuck, jnp.zeros(v.shape, bool)

    v_min, v_max = jnp.full(4, 0.5), jnp.full(4, 20.0)
    _, _, status, transitions = lockstep_bisection(is_stuck, v_min, v_max, 9, 4)
    assert list(np.asarray(status)) == [
        VCS_NON_MONOTONE,
        VCS_NON_MONOTONE,
        VCS_ABOVE_RANGE,
        VCS_BELOW_RANGE,
    ]
    assert int(transitions[0]) == 3


def test_out_of_range_is_reported_not_hidden(elastic):
    # The same grid with the search range below v_cs everywhere (ratio 256, the default's, so
    # the compiled function of the `elastic` fixture is reused): stuck at every velocity.
    est = energy_estimate(RADII[None, :], ALPHAS[:, None])
    res = critical_sticking_velocity(
        grid_params(), model="elastic", rtol=RTOL, v_min=est / 256.0, v_max=est
    )
    assert np.all(res.status == VCS_ABOVE_RANGE)
    assert np.all(np.isnan(res.v_cs))
    # ... and above it: detached everywhere.
    res = critical_sticking_velocity(
        grid_params(), model="elastic", rtol=RTOL, v_min=2 * est, v_max=512 * est
    )
    assert np.all(res.status == VCS_BELOW_RANGE)
    assert np.all(np.isnan(res.v_cs))


# ----------------------------------------------------------------------------------------------
# Physics of Fig. 5.


def test_elastic_scaling_fixed_adhesion(elastic):
    for i, a in enumerate(ALPHAS):
        assert abs(slope(RADII, elastic.v_cs[i]) + 1.5) <= 0.05, a


def test_elastic_scaling_proportional_adhesion(elastic_proportional):
    for i, a in enumerate(ALPHAS):
        assert abs(slope(RADII, elastic_proportional.v_cs[i]) + 1.0) <= 0.05, a


def test_proportional_adhesion_is_fixed_at_reference_radius():
    p = scale_adhesion(jaxdem.limestone(r_eff=np.array([R_REF, 2 * R_REF])), "proportional")
    np.testing.assert_allclose(p.adhesion_force, [-2.64e-9, -5.28e-9], rtol=1e-12)


def test_elastic_above_energy_estimate(elastic):
    ratio = elastic.v_cs / energy_estimate(RADII[None, :], ALPHAS[:, None])
    assert np.all(ratio > 1.0)
    assert np.all(ratio < 1.25)


def test_elastic_plastic_at_least_elastic(elastic, plastic):
    ratio = plastic.v_cs / elastic.v_cs
    # Both within RTOL of the truth: equal models may differ by up to 2 RTOL.
    assert np.all(ratio >= 1 - 2 * RTOL)
    # The gap widens as the particles get smaller: the ratio never falls as R_eff falls ...
    assert np.all(np.diff(ratio, axis=1) <= 2 * RTOL)
    # ... and the smallest particles stick well above the elastic value.
    assert np.all(ratio[:, 0] > 2.0 * ratio[:, -1])


@pytest.mark.parametrize("name", ["elastic", "plastic"])
def test_more_damping_higher_vcs(name, request):
    res = request.getfixturevalue(name)
    assert np.all(np.diff(res.v_cs, axis=0) > 0)


def _scipy_stuck(r_eff, alpha_d, v0):
    """Independent elastic impact (eqs. 2-8) with solve_ivp in units |a_F0| = K = m_eff = 1:
    the range is conservative, so it sticks iff the energy on parting is below the well."""
    e_eff = 70e9 / (2 * (1 - 0.3**2))
    k = 4 / 3 * e_eff * math.sqrt(r_eff)
    m = 4 * 4 / 3 * math.pi * 2710.0 * r_eff**3
    a = 0.4e-9
    f = -2.64e-9 / (k * a**1.5)
    v_unit = a / math.sqrt(m * a / (k * a**1.5))
    v_contact = math.sqrt((v0 / v_unit) ** 2 - f)  # jump-in well: v_c^2 = v0^2 + |F_h0||a|/m

    def rhs(_t, y):
        h = max(y[0], 0.0)
        return [y[1], -(f + h**1.5 + alpha_d * h**0.25 * y[1])]

    def part(_t, y):
        return y[0]

    part.terminal, part.direction = True, -1
    s = solve_ivp(rhs, (0, 1e4), [0.0, v_contact], events=part, rtol=1e-11, atol=1e-14)
    v_out = s.y_events[0][0][1]
    return 0.5 * v_out**2 + 0.5 * f < 0


@pytest.mark.parametrize(("i", "j"), [(0, 0), (3, 4)])
def test_vcs_against_scipy(elastic, i, j):
    v = float(elastic.v_cs[i, j])
    assert _scipy_stuck(RADII[j], ALPHAS[i], v * (1 - 3 * RTOL))
    assert not _scipy_stuck(RADII[j], ALPHAS[i], v * (1 + 3 * RTOL))


def test_another_step_count_reuses_the_compiled_search(elastic):
    """The step count is a traced input of the v_cs kernel: twice the steps run in the
    fixture's program, and v_cs is converged in the step count (within the bisection's
    tolerance of the fixture's)."""
    from jaxdem.studies._vcs import VCS_STEPS_PER_CONTACT, _vcs_jit

    compiled = _vcs_jit._cache_size()
    fine = critical_sticking_velocity(
        grid_params(), model="elastic", rtol=RTOL, steps_per_contact=2 * VCS_STEPS_PER_CONTACT
    )
    assert _vcs_jit._cache_size() == compiled
    assert np.all(np.asarray(fine.status) == VCS_OK)
    np.testing.assert_allclose(fine.v_cs, elastic.v_cs, rtol=2 * RTOL)


def test_another_tolerance_reuses_the_compiled_search_and_refines_its_bracket(elastic):
    """The number of bisections is a traced input of the v_cs kernel too: a 4 times tighter
    rtol runs in the fixture's program. Its scan and first bisections are the fixture's, so its
    bracket lies inside the fixture's, and is as narrow as the tighter rtol asks."""
    from jaxdem._runtime.traces import trace_folder
    from jaxdem.studies._vcs import _vcs_jit

    compiled = _vcs_jit._cache_size()
    fine = critical_sticking_velocity(grid_params(), model="elastic", rtol=RTOL / 4)
    assert _vcs_jit._cache_size() == compiled
    if trace_folder() is not None:  # and its traced program is kept on disk, as before
        assert any(p is not None for p in _vcs_jit._programs.values())
    assert np.all(np.asarray(fine.status) == VCS_OK)
    lower, upper = np.asarray(fine.lower), np.asarray(fine.upper)
    assert np.all(lower >= np.asarray(elastic.lower)) and np.all(upper <= np.asarray(elastic.upper))
    assert np.all(np.sqrt(upper / lower) - 1 <= RTOL / 4)


@pytest.mark.skipif(
    jax.default_backend() != "cpu" or jax.device_count() != 1,
    reason="batches are split over host threads on a CPU that is one device only",
)
def test_a_search_split_over_host_threads_is_the_same_search(elastic, monkeypatch):
    """On the CPU a block of lanes runs in interleaved parts from host threads
    (`jaxdem._runtime.threads.run_blocks`). Here the fixture's grid twice: 40 lanes in two parts of 20,
    each in the fixture's compiled 64-lane search (no new one): the same v_cs, brackets and
    statuses as the fixture's, lane for lane."""
    from jaxdem._runtime import threads as _chunks
    from jaxdem.studies._vcs import _vcs_jit

    monkeypatch.setattr(_chunks, "THREAD_MIN_LANES", 8)
    monkeypatch.setenv("JAXDEM_THREADS", "2")
    split = []

    def spy(fun, parts):
        split.append(len(parts))
        return run_parts(fun, parts)

    run_parts = _chunks.run_parts
    monkeypatch.setattr(_chunks, "run_parts", spy)
    twice = jaxdem.limestone(r_eff=RADII[None, :], alpha_d=np.tile(ALPHAS, 2)[:, None])
    compiled = _vcs_jit._cache_size()
    both = critical_sticking_velocity(twice, model="elastic", rtol=RTOL)
    assert split == [2]
    assert _vcs_jit._cache_size() == compiled
    for name in ("v_cs", "lower", "upper", "status"):
        one = np.asarray(getattr(elastic, name))
        np.testing.assert_array_equal(
            np.asarray(getattr(both, name)), np.concatenate([one, one]), err_msg=name
        )


def test_trajectories_are_refused_by_the_searches_and_sweeps():
    """Neither records a path: asked to, each says so (before anything is compiled)."""
    with pytest.raises(ValueError, match="trajectories"):
        critical_sticking_velocity(grid_params(), model="elastic", trajectory=True)
    with pytest.raises(ValueError, match="trajectories"):
        sweep(grid_params(), 1.0, "elastic", trajectory=True)


def test_jit_vmap_over_parameters(elastic):
    def vcs(alpha):
        p = jaxdem.limestone(r_eff=RADII[2], alpha_d=alpha)
        return critical_sticking_velocity(p, model="elastic", rtol=RTOL).v_cs

    out = jax.jit(jax.vmap(vcs))(jnp.asarray(ALPHAS))
    assert out.shape == ALPHAS.shape
    np.testing.assert_allclose(out, elastic.v_cs[:, 2], rtol=2 * RTOL)


# ----------------------------------------------------------------------------------------------
# Sweeps: tidy tables of every impact.


def table_axes(elastic) -> dict:
    """Around v_cs of R = 0.1 um, alpha_d = 0.2, 0.5, and without adhesion for the exact e."""
    v = np.concatenate([elastic.v_cs[[0, 3], 0] * f for f in (0.99, 1.01)])
    return dict(v0=v.tolist(), alpha_d=ALPHAS[[0, 3]].tolist(), adhesion_force=[-2.64e-9, 0.0])


@pytest.fixture(scope="module")
def table(elastic):
    axes = grid(**table_axes(elastic))
    v0 = axes.pop("v0")
    params = jaxdem.limestone(r_eff=RADII[0])._replace(**axes)
    return sweep(params, v0, "elastic", steps_per_contact=100, chunk_size=7)


def test_sweep_rows_carry_their_parameters(table):
    assert len(table) == 16
    for name in jaxdem.Params._fields:
        assert table[name].shape == (16,)
    np.testing.assert_allclose(table["r_eff"], RADII[0])
    assert set(np.round(table["alpha_d"], 6)) == {0.2, 0.5}
    assert table.meta["model"] == "elastic"


def test_sweep_without_adhesion_gives_exact_restitution(table):
    free = table["adhesion_force"] == 0
    assert np.all(table["status"][free] == jaxdem.DETACHED)
    exact = np.asarray(jaxdem.restitution_from_damping(table["alpha_d"][free]))
    np.testing.assert_allclose(table["restitution"][free], exact, atol=1e-6)


def test_sweep_sticks_below_vcs_only(table, elastic):
    adhesive = table["adhesion_force"] < 0
    for k in np.flatnonzero(adhesive):
        i = 0 if abs(table["alpha_d"][k] - 0.2) < 1e-9 else 3
        below = table["v0"][k] < elastic.v_cs[i, 0]
        same_alpha = np.isclose(table["v0"][k] / elastic.v_cs[i, 0], [0.99, 1.01], rtol=1e-9)
        if not same_alpha.any():
            continue  # a v0 taken from the other alpha_d's v_cs
        assert bool(table["stuck"][k]) == below


def test_sweep_table_files(table, tmp_path):
    for ext in ("csv", "npz", "json"):
        table.write(str(tmp_path / f"t.{ext}"))
    csv = np.genfromtxt(tmp_path / "t.csv", delimiter=",", names=True, dtype=None, encoding=None)
    np.testing.assert_allclose(csv["v0"], table["v0"], rtol=1e-15)
    np.testing.assert_allclose(csv["restitution"], table["restitution"], rtol=1e-15)
    npz = np.load(tmp_path / "t.npz")
    np.testing.assert_array_equal(npz["status"], table["status"])
    data = json.loads((tmp_path / "t.json").read_text())
    assert data["n_rows"] == 16 and data["columns"]["stuck"] == [bool(x) for x in table["stuck"]]


def test_parse_range():
    np.testing.assert_allclose(parse_range("1e-3:10:5"), np.geomspace(1e-3, 10, 5))
    np.testing.assert_allclose(parse_range("0:1:3:lin"), [0, 0.5, 1])
    np.testing.assert_allclose(parse_range("0.2,0.3"), [0.2, 0.3])
    for bad in ("1:2", "0:1:3", "1:2:x", "1:2:0", "a,b", "1:-2:3", "1:2:3:cubic"):
        with pytest.raises(ValueError):
            parse_range(bad)


# ----------------------------------------------------------------------------------------------
# The command line.


@pytest.fixture
def cli():
    saved = list(_cli.COMMANDS)
    for add in (add_sweep, add_vcs):
        if add not in _cli.COMMANDS:
            _cli.COMMANDS.append(add)
    yield _cli.main
    _cli.COMMANDS[:] = saved


def test_cli_vcs_json(cli, capsys, elastic):
    # The fixture's grid (20 lanes, same settings): the compiled function is reused.
    alphas = ",".join(str(a) for a in ALPHAS)
    rc = cli(
        ["vcs", "--model", "elastic", "--alpha-d-range", alphas]
        + ["--r-eff-range", "0.1e-6:1e-6:5", "--json", "--no-progress"]
    )
    out = json.loads(capsys.readouterr().out)
    assert rc == 0
    assert out["model"] == "elastic" and out["status"] == ["ok"] * 20
    # The grid's axes are in the order of Params (r_eff before alpha_d), the first slowest.
    v = np.array(out["v_cs"]).reshape(len(RADII), len(ALPHAS)).T
    np.testing.assert_allclose(np.array(out["r_eff"]).reshape(5, 4)[:, 0], RADII)
    np.testing.assert_allclose(np.array(out["alpha_d"]).reshape(5, 4)[0], ALPHAS)
    np.testing.assert_allclose(v, elastic.v_cs, rtol=1e-12)
    assert out["params"]["adhesion_force"] == pytest.approx(-2.64e-9)


@pytest.mark.parametrize(
    "argv",
    [
        ["vcs", "--r-eff-range", "1:2:x"],
        ["vcs", "--r-eff", "1e-7", "--r-eff-range", "1e-7:1e-6:3"],
        ["vcs", "--rtol", "2"],
        ["vcs", "--alpha-d", "-1"],
        ["sweep", "--v0", "1"],
        ["sweep", "--v0", "1", "--out", "table.txt"],
        ["sweep", "--out", "t.csv"],
    ],
)
def test_cli_bad_input_one_line_exit_2(cli, capsys, argv):
    with pytest.raises(SystemExit) as exc:
        raise SystemExit(cli(argv))
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "error" in err


def test_cli_sweep_writes_table(cli, capsys, tmp_path, table):
    path = tmp_path / "sweep.csv"
    rc = cli(
        ["sweep", "--model", "elastic", "--v0-range", "0.05:0.5:7", "--alpha-d", "0.4"]
        + ["--adhesion-force", "0", "--steps-per-contact", "100", "--chunk-size", "7"]
        + ["--out", str(path), "--json", "--no-progress"]
    )
    summary = json.loads(capsys.readouterr().out)
    assert rc == 0 and summary["n_impacts"] == 7 and summary["detached"] == 7
    rows = np.genfromtxt(path, delimiter=",", names=True, dtype=None, encoding=None)
    exact = np.asarray(jaxdem.restitution_from_damping(rows["alpha_d"]))
    np.testing.assert_allclose(rows["restitution"], exact, atol=1e-6)


# ----------------------------------------------------------------------------------------------
# Sharding over several devices gives the results of one.

_SHARDED = textwrap.dedent(
    """
    import json, sys, jax, numpy as np
    jax.config.update("jax_enable_x64", True)
    import jaxdem
    from jaxdem._runtime.threads import batch_sharding, shard_batch
    from jaxdem.io._grids import grid
    assert len(jax.devices()) == 4, jax.devices()
    x = shard_batch(np.arange(8.0), batch_sharding())
    assert len(x.addressable_shards) == 4
    a = json.loads(sys.argv[1])
    r_eff, alpha_d = np.asarray(a["r_eff"]), np.asarray(a["alpha_d"])
    p = jaxdem.limestone(r_eff=r_eff[None, :], alpha_d=alpha_d[:, None])
    r = jaxdem.critical_sticking_velocity(p, model="elastic", rtol=a["rtol"])
    axes = grid(**a["table_axes"])
    v0 = axes.pop("v0")
    t = jaxdem.sweep(jaxdem.limestone(r_eff=r_eff[0])._replace(**axes), v0, "elastic",
                     steps_per_contact=100, chunk_size=7)
    print(json.dumps(dict(v_cs=r.v_cs.tolist(), status=r.status.tolist(),
                          e=t["restitution"].tolist())))
    """
)


def test_sharded_over_four_devices_matches_one(elastic, table):
    """The module's v_cs grid and sweep (`elastic`, `table`: one device), computed again over
    four host devices in a subprocess: the same numbers."""
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=4")
    env["JAX_PLATFORMS"] = "cpu"
    args = dict(
        r_eff=RADII.tolist(),
        alpha_d=ALPHAS.tolist(),
        rtol=RTOL,
        table_axes=table_axes(elastic),
    )
    proc = subprocess.run(
        [sys.executable, "-c", _SHARDED, json.dumps(args)],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    four = json.loads(proc.stdout.strip().splitlines()[-1])
    assert np.all(np.asarray(four["status"]) == VCS_OK)
    np.testing.assert_allclose(four["v_cs"], elastic.v_cs, rtol=1e-12)
    np.testing.assert_allclose(four["e"], table["restitution"], rtol=1e-12)


# ----------------------------------------------------------------------------------------------
# An interrupted sweep loses nothing: killed mid-run, the same command resumes and writes the
# file an uninterrupted run writes.


def _jaxdem(*argv, **kw):
    return subprocess.Popen(
        [sys.executable, "-m", "jaxdem.cli", *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kw,
    )


@pytest.mark.parametrize("command", ["sweep", "vcs"])
def test_killed_run_resumes_from_its_chunks(tmp_path, command, cli):
    import signal
    import time

    if command == "sweep":
        argv = ["sweep", "--model", "elastic", "--v0-range", "1e-3:3:96", "--alpha-d", "0.3"]
        argv += ["--steps-per-contact", "100", "--chunk-size", "2", "--no-progress"]
    else:
        argv = ["vcs", "--model", "elastic", "--r-eff-range", "0.1e-6:1e-6:48"]
        argv += ["--steps-per-contact", "30", "--chunk-size", "2", "--no-progress"]
    suffix = ".csv"
    killed, whole = tmp_path / f"killed{suffix}", tmp_path / f"whole{suffix}"
    partial = tmp_path / f"killed{suffix}.partial"

    proc = _jaxdem(*argv, "--out", str(killed))
    deadline = time.monotonic() + 300
    while not list(partial.glob("chunk_*.npz")) and time.monotonic() < deadline:
        if proc.poll() is not None:
            break
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done = len(list(partial.glob("chunk_*.npz")))
    assert not killed.exists() and 1 <= done < (48 if command == "sweep" else 24), done

    resumed = _jaxdem(*argv, "--out", str(killed))
    _, err = resumed.communicate(timeout=600)
    assert resumed.returncode == 0, err
    assert "resuming" in err and f"{done} of" in err
    assert not partial.exists()

    # Uninterrupted, in a process configured as the killed one was (the CLI's own XLA options
    # and caches: this process's may differ in the last bit)
    uninterrupted = _jaxdem(*argv, "--out", str(whole))
    _, err = uninterrupted.communicate(timeout=600)
    assert uninterrupted.returncode == 0, err
    assert killed.read_bytes() == whole.read_bytes()
