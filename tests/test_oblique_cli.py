"""The command-line contract of the oblique impact (issue 33, item 3): `jaxdem impact --angle
DEG --friction MU ...` and `jaxdem sweep --angle-range A:B:N --friction MU ...`.

Cheap by construction: every impact runs through one compiled oblique program (a scalar
impact), every sweep through another (`ANGLES` lanes), and the head-on comparison through one
Gear program; the refusals never reach a solver (`no_work`).
"""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from jaxdem.cli._main import main

#: Test 4 of Chung & Ooi (2011): an aluminium-oxide sphere (R = 2.5 mm) on a rigid plane, at
#: 3.9 m/s, e = 0.98, mu = 0.092 (docs/model.md §9.6), as the command line's flags say it.
AL2O3 = [
    "--youngs-modulus", "380e9", "--poisson-ratio", "0.23", "--density", "4000",
    "--r-eff", "2.5e-3", "--mass-factor", "1", "--adhesion-force", "0",
    "--target-youngs-modulus", "inf",
]  # fmt: skip
V0, MU, E = 3.9, 0.092, 0.98
OBLIQUE = ["impact", "--v0", str(V0), "--friction", str(MU), "--restitution", str(E), *AL2O3]
#: The sweep's angles (degrees, linear: 40, 55, 70, 85), all above the rigid-body sliding
#: threshold tan(theta) = 3.5 mu (1 + e) (32.5 deg).
ANGLES = "40:85:4"
RADIUS, DENSITY = 2.5e-3, 4000.0


def run(capsys, argv: list[str]) -> tuple[int, dict, str]:
    """Run `argv` with `--json`: (exit status, the JSON printed, stderr)."""
    code = main([*argv, "--json"])
    captured = capsys.readouterr()
    return code, json.loads(captured.out), captured.err


@pytest.fixture(scope="module")
def oblique_30():
    """`jaxdem impact --angle 30 ...` (test 4's set-up, below the sliding threshold)."""
    import contextlib
    import io

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main([*OBLIQUE, "--angle", "30", "--json"]) == 0
    return json.loads(out.getvalue())


def test_impact_json_contract(oblique_30):
    """The JSON holds the oblique outcome beside the normal one, in SI and degrees, and its
    numbers are those of the sphere the flags describe: the restitution set (the exact
    Hertz-Tsuji inverse), the angular momentum about the contact point m(V_t + j R omega)
    conserved (j = 0.4), the kinetic energy in of m = 4/3 pi rho R^3 at V0, and the ratios and
    angles as their definitions give them from the velocities."""
    r = oblique_30
    fields = (
        "normal_restitution", "tangential_restitution", "angular_velocity",
        "contact_point_velocity_ratio", "rebound_angle", "sliding", "contact_time",
        "max_overlap", "energy_damping", "energy_friction", "energy_residual", "converged",
    )  # fmt: skip
    assert all(name in r for name in fields)
    assert r["valid"] is True and r["invalid"] == [] and r["converged"] is True
    assert r["angle"] == 30.0 and r["friction"] == MU and r["rigid_target"] is True
    assert r["params"]["target_youngs_modulus"] is None  # inf: JSON has none
    assert isinstance(r["sliding"], bool)
    th = math.radians(30.0)
    vn, vt = V0 * math.cos(th), V0 * math.sin(th)
    assert r["normal_restitution"] == pytest.approx(E, rel=1e-7)
    assert r["normal_velocity"] == pytest.approx(E * vn, rel=1e-7)
    u, w = r["tangential_velocity"], r["angular_velocity"]
    assert u + 0.4 * RADIUS * w == pytest.approx(vt, rel=1e-9)
    assert r["tangential_restitution"] == pytest.approx(u / vt, rel=1e-12)
    assert r["contact_point_velocity_ratio"] == pytest.approx((u - RADIUS * w) / vt, rel=1e-12)
    assert r["rebound_angle"] == pytest.approx(math.degrees(math.atan2(u, E * vn)), rel=1e-6)
    mass = 4.0 / 3.0 * math.pi * DENSITY * RADIUS**3
    assert r["energy_initial"] == pytest.approx(0.5 * mass * V0**2, rel=1e-12)
    assert abs(r["energy_residual"]) < 1e-7
    # The bound of a passive contact (no energy gain, friction work >= 0): (1-j)/(1+j) = 3/7.
    assert 3 / 7 <= r["tangential_restitution"] <= 1


def test_impact_plain_output_and_angle_quantity(capsys, oblique_30):
    """`impact` prints the oblique outcome; `--angle "0.5236 rad"` is read through the
    quantity parsing (pi/6 rad = 30 deg) and gives the same impact."""
    assert main([*OBLIQUE, "--angle", f"{math.pi / 6!r} rad"]) == 0
    text = capsys.readouterr().out
    for label in ("tangential e_t", "angular velocity", "V'c/V_c", "rebound angle", "sliding"):
        assert label in text
    assert f"{oblique_30['tangential_restitution']:.6f}" in text
    code, r, _ = run(capsys, [*OBLIQUE, "--angle", f"{math.pi / 6!r} rad"])
    assert code == 0 and r["angle"] == pytest.approx(30.0, rel=1e-14)
    assert r["tangential_restitution"] == pytest.approx(oblique_30["tangential_restitution"])


def test_tangential_stiffness_ratio_flag(capsys):
    """`--tangential-stiffness-ratio S` scales k_t = S 8G*a: the impact depends on it only
    through S G*/E*, which on a rigid plane is S (1-nu)/(2(2-nu)), so S = 0.75 at nu = 0 is
    S = 1 at nu = 0.4 (20 deg, where the contact sticks and k_t matters); the JSON
    reports the ratio."""
    a = run(capsys, [*OBLIQUE, "--angle", "20", "--poisson-ratio", "0",
                     "--tangential-stiffness-ratio", "0.75"])  # fmt: skip
    b = run(capsys, [*OBLIQUE, "--angle", "20", "--poisson-ratio", "0.4"])
    assert a[0] == b[0] == 0
    assert a[1]["tangential_stiffness_ratio"] == 0.75 and b[1]["tangential_stiffness_ratio"] == 1
    assert not a[1]["sliding"]
    assert a[1]["tangential_restitution"] == pytest.approx(
        b[1]["tangential_restitution"], rel=1e-10
    )


def test_head_on_limit(capsys):
    """theta = 0, no spin: `impact --angle 0 --friction MU` gives the restitution (and the
    maximum overlap, contact time) of the head-on `impact` for the same elastic,
    non-adhesive flags, to the Gear solver's tolerance; the limestone pair (mass_factor 4)
    also checks the mapping of the mass. No tangential motion arises."""
    flags = ["--v0", "1", "--adhesion-force", "0", "--alpha-d", "0.3"]
    code, head, _ = run(capsys, ["impact", "--model", "elastic", *flags])
    assert code == 0 and head["valid"]
    code, ob, err = run(capsys, ["impact", "--angle", "0", "--friction", "0.3", *flags])
    assert code == 0 and ob["valid"] and "mass_factor = 4 (a pair)" in err
    assert ob["normal_restitution"] == pytest.approx(head["restitution"], rel=1e-6)
    assert ob["max_overlap"] == pytest.approx(head["max_overlap"], rel=1e-6)
    assert ob["contact_time"] == pytest.approx(head["contact_time"], rel=1e-6)
    assert ob["tangential_velocity"] == 0.0 and ob["angular_velocity"] == 0.0
    assert ob["tangential_restitution"] is None  # V_t = 0: undefined
    # --restitution sets alpha_d for the head-on law too (the exact inverse): e comes out.
    code, head, _ = run(
        capsys, ["impact", "--model", "elastic", *flags[:4], "--restitution", "0.7"]
    )
    assert code == 0 and head["restitution"] == pytest.approx(0.7, rel=1e-6)


@pytest.fixture(scope="module")
def sweep_files(tmp_path_factory):
    """`jaxdem sweep --angle-range 40:85:4 ...` to a CSV and a JSON table."""
    folder = tmp_path_factory.mktemp("oblique_sweep")
    csv_path, json_path = str(folder / "t.csv"), str(folder / "t.json")
    argv = ["sweep", *OBLIQUE[1:], "--angle-range", ANGLES, "--out", csv_path, "--out", json_path]
    assert main(argv) == 0
    return argv, csv_path, json_path


def test_sweep_rigid_body_gross_sliding(sweep_files):
    """Over the angles, above the threshold: e_t = 1 - mu(1+e)/tan(theta) and
    R omega' = 2.5 mu (1+e) V_n, the rigid-body closed forms, within the 2e-4 of
    tests/test_oblique.py (the compliance); the CSV and the JSON hold the same rows."""
    _, csv_path, json_path = sweep_files
    with open(csv_path, encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    cols = json.load(open(json_path, encoding="utf-8"))["columns"]
    angle = np.array([float(r["angle"]) for r in rows])
    np.testing.assert_allclose(angle, [40.0, 55.0, 70.0, 85.0], rtol=1e-12)  # A:B:N is linear
    e_t = np.array([float(r["tangential_restitution"]) for r in rows])
    omega = np.array([float(r["angular_velocity"]) for r in rows])
    th = np.radians(angle)
    np.testing.assert_allclose(e_t, 1 - MU * (1 + E) / np.tan(th), rtol=2e-4)
    np.testing.assert_allclose(RADIUS * omega, 2.5 * MU * (1 + E) * V0 * np.cos(th), rtol=2e-4)
    assert all(r["sliding"] == "true" and r["valid"] == "true" for r in rows)
    assert all(r["status_name"] == "detached" for r in rows)
    np.testing.assert_array_equal(cols["tangential_restitution"], e_t)
    assert cols["target_youngs_modulus"] == [None] * 4  # rigid: inf, null in JSON


def test_sweep_over_friction_and_spin(tmp_path):
    """`--friction-range` and `--omega0-range`: their outer product (4 impacts at 70 deg, as
    many lanes as the angle sweep), each in gross sliding (|V_c| = |V_t - R omega0| >=
    3.5 mu (1+e) V_n), so V'_t = V_t - mu(1+e)V_n and R omega' = R omega0 + 2.5 mu (1+e) V_n,
    the rigid-body closed forms, within the compliance's 2e-4; the rows carry their own mu and
    omega0."""
    path = str(tmp_path / "mu_w.csv")
    argv = ["sweep", *OBLIQUE[1:3], *OBLIQUE[5:], "--angle", "70", "--friction-range",
            "0.05,0.2", "--omega0-range", "0:250:2", "--out", path]  # fmt: skip
    assert main(argv) == 0
    with open(path, encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    mu, w = (np.array([float(r[k]) for r in rows]) for k in ("friction", "omega0"))
    assert sorted(zip(mu.tolist(), w.tolist(), strict=True)) == [
        (0.05, 0.0), (0.05, 250.0), (0.2, 0.0), (0.2, 250.0)
    ]  # fmt: skip
    vn, vt = V0 * math.cos(math.radians(70)), V0 * math.sin(math.radians(70))
    assert np.all(vt - RADIUS * w >= 3.5 * mu * (1 + E) * vn)  # gross sliding throughout
    out_vt = np.array([float(r["tangential_velocity"]) for r in rows])
    out_w = np.array([float(r["angular_velocity"]) for r in rows])
    np.testing.assert_allclose(out_vt, vt - mu * (1 + E) * vn, rtol=2e-4)
    np.testing.assert_allclose(RADIUS * out_w, RADIUS * w + 2.5 * mu * (1 + E) * vn, rtol=2e-4)
    assert all(r["sliding"] == "true" and r["valid"] == "true" for r in rows)


def test_sweep_outputs_are_owned(capsys, sweep_files):
    """An existing table is refused without --overwrite (untouched) and replaced with it."""
    argv, csv_path, _ = sweep_files
    before = open(csv_path, "rb").read()
    assert main(argv) == 2
    assert "exists; give --overwrite" in capsys.readouterr().err
    assert open(csv_path, "rb").read() == before
    assert main([*argv, "--overwrite", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["n_impacts"] == 4 and summary["sliding"] == 4 and summary["unconverged"] == 0
    assert open(csv_path, "rb").read() == before  # the same solve again


def test_unconverged_is_not_valid(capsys, monkeypatch, tmp_path):
    """An unconverged solve is printed valid = false, reason `unconverged`, exit status 1,
    with a warning on stderr: by `impact` and by `sweep` (the solver made to report it)."""
    import jaxdem.studies

    real = jaxdem.studies.oblique_impact

    def unconverged(*args, **kwargs):
        out = real(*args, **kwargs)
        return out._replace(converged=np.zeros(np.shape(out.converged), bool))

    monkeypatch.setattr(jaxdem.studies, "oblique_impact", unconverged)
    code, r, err = run(capsys, [*OBLIQUE, "--angle", "30"])
    assert code == 1 and r["valid"] is False and r["invalid"] == ["unconverged"]
    assert r["status"] == "undecided" and "did not converge" in err
    out = str(tmp_path / "u.csv")
    code, summary, err = run(capsys, ["sweep", *OBLIQUE[1:], "--angle-range", ANGLES, "--out", out])
    assert code == 1 and summary["unconverged"] == 4 and summary["invalid"] == 4
    with open(out, encoding="utf-8") as f:
        assert all(row["valid"] == "false" for row in csv.DictReader(f))


@pytest.fixture
def no_work(monkeypatch):
    """Every solver the command line calls fails the test if a refused command reaches it."""
    import jaxdem.studies

    def forbidden(*args, **kwargs):
        raise AssertionError("the command did work before refusing its input")

    for name in ("oblique_impact", "oblique_impact_components", "oblique_impact_pair", "impact",
                 "sweep"):  # fmt: skip
        monkeypatch.setattr(jaxdem.studies, name, forbidden)


REFUSED = [
    (["--angle", "30", "--friction", "-0.1"], "--friction"),
    (["--angle", "90", "--friction", "0.3"], "--angle"),
    (["--angle", "-5", "--friction", "0.3"], "--angle"),
    (["--angle", "2 rad", "--friction", "0.3"], "--angle"),
    (["--angle", "30"], "needs --friction"),
    (["--friction", "0.3", "--restitution", "0"], "--restitution"),
    (["--friction", "0.3", "--restitution", "0.9", "--alpha-d", "0.1"], "--alpha-d"),
    (["--friction", "0.3", "--solver", "diffrax", "--steps-per-contact", "100"], "--solver gear"),
    (["--friction", "0.3", "--steps-per-contact", "100"], "--steps-per-contact"),
    (["--friction", "0.3", "--tangential-stiffness-ratio", "0"], "--tangential-stiffness-ratio"),
    (["--angle", "30", "--tangential-stiffness-ratio", "2"], "needs --friction"),
    # Options that the oblique solve does not read (Tomas' law's; a rigid target's nu).
    (["--friction", "0.3", "--yield-law", "printed"], "--yield-law"),
    (["--friction", "0.3", "--damping-overlap", "total"], "--damping-overlap"),
    (["--friction", "0.3", "--target-poisson-ratio", "0.1"], "--target-poisson-ratio"),
    (["--friction", "0.3", "--separation", "1e-9"], "--separation"),
]


@pytest.mark.parametrize(("argv", "named"), REFUSED)
def test_refusals(capsys, no_work, argv, named):
    """Bad oblique input: one line naming the flag, exit status 2, before any computation."""
    rigid = ["--mass-factor", "1", "--adhesion-force", "0", "--target-youngs-modulus", "inf"]
    assert main(["impact", "--v0", "1", *rigid, *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and named in err, err


#: Two spheres (`--radius-1`, `--radius-2`): test 4's alumina sphere on a steel sphere of twice
#: its radius, at rest and spinning, the flags of `AL2O3` less R_eff and the mass factor.
PAIR = ["impact", "--v0", str(V0), "--friction", str(MU), "--restitution", str(E),
        "--youngs-modulus", "380e9", "--poisson-ratio", "0.23", "--density", "4000",
        "--adhesion-force", "0", "--radius-1", str(RADIUS), "--omega0", "120"]  # fmt: skip
STEEL = ["--radius-2", "5e-3", "--density-2", "7800", "--target-youngs-modulus", "2e11",
         "--target-poisson-ratio", "0.3", "--omega0-2", "-80"]  # fmt: skip


def test_two_spheres_conserve_momentum(capsys):
    """`jaxdem impact ... --radius-1 R1 --radius-2 R2`: sphere 1 at |V| and 30 deg onto sphere
    2 at rest, both spinning. After the impact the linear momentum m1 v1 + m2 v2 is what
    sphere 1 brought (both components), each sphere's angular momentum about the contact point
    is kept (m1(v1t + j R1 w1), m2(v2t - j R2 w2): the contact force acts there, j = 0.4), the
    kinetic energy lost is the damping and friction work of the relative motion, and the
    relative normal velocity is e times the approach."""
    code, r, _ = run(capsys, [*PAIR, *STEEL, "--angle", "30"])
    assert code == 0 and r["valid"] and r["status"] == "detached"
    assert (r["youngs_modulus_1"], r["poisson_ratio_1"]) == (380e9, 0.23)
    assert (r["youngs_modulus_2"], r["poisson_ratio_2"]) == (2e11, 0.3)
    s1, s2 = r["sphere_1"], r["sphere_2"]
    m1, m2 = (4.0 / 3.0 * math.pi * rho * rad**3 for rho, rad in ((4000, RADIUS), (7800, 5e-3)))
    assert s1["mass"] == pytest.approx(m1, rel=1e-12) and s2["mass"] == pytest.approx(m2, rel=1e-12)
    th = math.radians(30.0)
    vn, vt = V0 * math.cos(th), V0 * math.sin(th)
    v1 = np.array([s1["normal_velocity"], s1["tangential_velocity"]])
    v2 = np.array([s2["normal_velocity"], s2["tangential_velocity"]])
    np.testing.assert_allclose(m1 * v1 + m2 * v2, [m1 * vn, m1 * vt], rtol=1e-12)
    j, w1, w2 = 0.4, s1["angular_velocity"], s2["angular_velocity"]
    assert m1 * (v1[1] + j * RADIUS * w1) == pytest.approx(
        m1 * (vt + j * RADIUS * 120.0), rel=1e-12
    )
    assert m2 * (v2[1] - j * 5e-3 * w2) == pytest.approx(m2 * (0.0 - j * 5e-3 * -80.0), rel=1e-9)
    assert (v2[0] - v1[0]) / vn == pytest.approx(E, abs=1e-7)

    def kinetic(m, v, rad, w):
        return 0.5 * m * (v @ v) + 0.5 * j * m * rad**2 * w**2

    before = kinetic(m1, np.array([vn, vt]), RADIUS, 120.0) + kinetic(m2, np.zeros(2), 5e-3, -80.0)
    after = kinetic(m1, v1, RADIUS, w1) + kinetic(m2, v2, 5e-3, w2)
    lost = r["energy_damping"] + r["energy_friction"]
    assert before - after == pytest.approx(lost, rel=1e-6)
    assert w1 != 120.0 and w2 != -80.0  # the contact torque turned both


def test_two_spheres_in_a_sweep(capsys, tmp_path):
    """`jaxdem sweep ... --radius-1 R1 --radius-2 R2 --angle-range 10:70:4`: each row is one
    impact of the pair (the sweep's four lanes, rolling to sliding). Every row keeps the linear
    momentum sphere 1 brought, sphere 2's angular momentum about the contact point, and the
    relative normal velocity e times the approach; R* and m* are the pair's, and the table has
    no R_eff or mass-factor column of a preset that does not apply."""
    out = str(tmp_path / "pair.csv")
    argv = ["sweep", *PAIR[1:], *STEEL, "--angle-range", "10:70:4", "--out", out]
    code, summary, _ = run(capsys, argv)
    assert code == 0
    m1, m2 = (4.0 / 3.0 * math.pi * rho * rad**3 for rho, rad in ((4000, RADIUS), (7800, 5e-3)))
    assert summary["sphere_radius"] == pytest.approx(RADIUS * 5e-3 / (RADIUS + 5e-3), rel=1e-12)
    assert summary["sphere_mass"] == pytest.approx(m1 * m2 / (m1 + m2), rel=1e-12)
    with open(out, encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 4 and "r_eff" not in rows[0] and "mass_factor" not in rows[0]
    sliding = [r["sliding"] for r in rows]
    assert sliding[0] == "false" and sliding[-1] == "true"
    for r in rows:
        assert r["valid"] == "true" and r["status_name"] == "detached"
        th = math.radians(float(r["angle"]))
        vn, vt = V0 * math.cos(th), V0 * math.sin(th)
        v1 = np.array([float(r[f"sphere_1_{k}_velocity"]) for k in ("normal", "tangential")])
        v2 = np.array([float(r[f"sphere_2_{k}_velocity"]) for k in ("normal", "tangential")])
        np.testing.assert_allclose(m1 * v1 + m2 * v2, [m1 * vn, m1 * vt], rtol=1e-12)
        w2 = float(r["sphere_2_angular_velocity"])
        assert v2[1] - 0.4 * 5e-3 * w2 == pytest.approx(0.4 * 5e-3 * 80.0, rel=1e-9)
        assert (v2[0] - v1[0]) / vn == pytest.approx(E, abs=1e-7)
    # R_eff is the pair's: refused beside the radii, before any work (exit 2, the flag named).
    assert main([*argv[:-1], str(tmp_path / "other.csv"), "--r-eff", "1e-3"]) == 2
    assert "--r-eff is not taken with --radius-1" in capsys.readouterr().err


def test_two_spheres_with_a_flat_are_the_wall(capsys, oblique_30):
    """`--radius-2 inf`: sphere 2 is a flat (R* = R1, m* = m1), unmoved, and sphere 1 rebounds
    as `jaxdem impact --angle 30` on the rigid plane says (the same solve)."""
    rigid = ["--radius-2", "inf", "--target-youngs-modulus", "inf"]
    code, r, _ = run(capsys, [*PAIR[:-2], *rigid, "--angle", "30"])
    assert code == 0 and r["sphere_2"]["radius"] is None and r["sphere_2"]["mass"] is None
    assert [r["sphere_2"][k] for k in ("normal_velocity", "tangential_velocity",
                                       "angular_velocity")] == [0.0, 0.0, 0.0]  # fmt: skip
    for key in ("normal_restitution", "tangential_restitution", "angular_velocity", "sliding"):
        assert r[key] == pytest.approx(oblique_30[key], rel=1e-12), key
    assert r["sphere_1"]["angular_velocity"] == pytest.approx(oblique_30["angular_velocity"],
                                                             rel=1e-12)  # fmt: skip


#: An adhesive sphere of test 4's alumina at 2 mm/s, damped (w = 1 J/m^2: JKR's snap-off
#: work is some 1/9 of the kinetic energy, DMT's van der Waals tail 1/100; e = 0.31 with JKR's
#: break at the pull-off force, 0.16 at the instability, 0.40 with DMT's tail, 0.41 without).
ADHESIVE_SPHERE = ["--v0", "0.002", "--angle", "30", "--friction", "0.3", "--alpha-d", "0.3",
                   "--youngs-modulus", "380e9", "--poisson-ratio", "0.23", "--density", "4000",
                   "--surface-energy", "1", "--target-youngs-modulus", "inf"]  # fmt: skip


@pytest.mark.parametrize(
    ("law", "without"),
    [(["--model", "jkr", "--detachment", "force"], ["--model", "jkr"]),
     (["--model", "dmt", "--vdw-tail", "--separation", "4e-10"], ["--model", "dmt"])],
)  # fmt: skip
def test_two_spheres_with_a_flat_keep_the_normal_laws_options(capsys, law, without):
    """A flat as sphere 2 is the wall with the normal law's options too, JKR's break at the
    pull-off force and DMT's van der Waals tail, each of which changes the rebound: the pair
    solves what the wall solves. Tabor's parameter (R w^2/(E*^2 z0^3))^(1/3) = 6.1 is in JKR's
    range (>= 5), out of DMT's (<= 0.1): the DMT impacts say so, as the head-on impact does."""
    wall = ["impact", *ADHESIVE_SPHERE, "--r-eff", "2.5e-3", "--mass-factor", "1"]
    flat = ["impact", *ADHESIVE_SPHERE, "--radius-1", "2.5e-3", "--radius-2", "inf"]
    (c1, w, err), (c2, p, _) = run(capsys, [*wall, *law]), run(capsys, [*flat, *law])
    c3, plain, _ = run(capsys, [*wall, *without])
    assert c1 == c2 == c3 == 0 and w["status"] == p["status"] == plain["status"] == "detached"
    e_star = 1.0 / (1.0 - 0.23**2) * 380e9
    mu = (2.5e-3 / (e_star**2 * 4e-10**3)) ** (1.0 / 3.0)
    assert (f"note: Tabor's parameter is {mu:.3g}" in err) == (law[1] == "dmt"), err
    for key in ("normal_restitution", "tangential_restitution", "angular_velocity"):
        assert p[key] == pytest.approx(w[key], rel=1e-12), key
    assert abs(w["normal_restitution"] - plain["normal_restitution"]) > 1e-3


PAIR_REFUSED = [
    (["--radius-2", "5e-3"], "need --radius-1 and --radius-2"),
    (["--radius-2", "5e-3", "--r-eff", "1e-3"], "--r-eff is not taken"),
    (["--radius-2", "5e-3", "--mass-factor", "1"], "--mass-factor is not taken"),
    (["--radius-2", "0"], "--radius-2 must be > 0"),
    (["--radius-2", "5e-3", "--density-2", "-1"], "--density-2"),
    (["--radius-2", "inf", "--omega0-2", "10"], "--omega0-2 must be 0"),
]


@pytest.mark.parametrize(("argv", "named"), PAIR_REFUSED)
def test_two_sphere_refusals(capsys, no_work, argv, named):
    """Bad two-sphere input: one line naming the flag, exit status 2, before any computation;
    `--radius-1` alone (the first case's mirror) and the oblique flags' own checks likewise."""
    base = PAIR if "need --radius-1" not in named else [*PAIR[:-4], *PAIR[-2:]]
    assert main([*base, *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and named in err, err


ADHESIVE = [
    # The presets are adhesive: the oblique elastic law (Hertz-Tsuji) says so, and what to give;
    # the adhesive laws of the oblique solve are DMT, with or without the tail, and JKR
    # (tests/test_oblique_adhesion.py runs them).
    (["--friction", "0.3"], "give --adhesion-force 0"),
    (["--friction", "0.3", "--model", "jkr", "--surface-energy", "0"], "--surface-energy"),
    (["--friction", "0.3", "--model", "dmt", "--restitution", "0.8"], "--restitution 0.8"),
    (["--friction", "0.3", "--model", "elastic-plastic", "--adhesion-force", "0"], "plastic"),
    # The exact inverse of --restitution is refused where the contact is adhesive or plastic.
    (["--model", "elastic", "--restitution", "0.8"], "adhesion_force = -2.64e-09 < 0"),
    (["--restitution", "0.8", "--adhesion-force", "0"], "elastic-plastic is plastic"),
    # A rigid target is the oblique path's only so far.
    (["--model", "elastic", "--target-youngs-modulus", "inf"], "--target-youngs-modulus inf"),
]


@pytest.mark.parametrize(("argv", "named"), ADHESIVE)
def test_adhesive_or_plastic_refused(capsys, no_work, argv, named):
    """An adhesive elastic contact (F_h0 < 0), JKR without adhesion or a plastic law for an
    oblique impact, --restitution where the contact is adhesive or plastic: refused,
    exit 2, saying what the oblique solve takes."""
    assert main(["impact", "--v0", "1", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and named in err, err
    if "--friction" in argv and "--restitution" not in argv and "--surface-energy" not in argv:
        assert "the oblique impact's normal law" in err


def test_sweep_refusals(capsys, no_work, tmp_path):
    out = str(tmp_path / "t.csv")
    base = ["sweep", *OBLIQUE[1:], "--out", out]
    for argv, named in [
        (["--angle-range", "0:95:3"], "--angle-range"),
        (["--angle-range", "0:80:3", "--r-eff-range", "1e-3:2e-3:2"], "--r-eff-range"),
        (["--angle", "10", "--angle-range", "0:80:3"], "not both"),
        (["--angle-range", "0:80:3", "--chunk-size", "4"], "--chunk-size"),
        (["--angle-range", "0:80:3", "--adhesion-scaling", "fixed"], "--adhesion-scaling"),
    ]:
        assert main([*base, *argv]) == 2, argv
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and named in err, err
    assert main([*base[:-1], str(tmp_path / "t.zarr"), "--angle", "10"]) == 2
    assert ".csv, .json or .npz" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_adhesive_oblique_impact(capsys):
    """`--model jkr` (ammonium fluorescein on silicon, undamped): captured below the snap-off
    speed V_s of Thornton & Ning (eq. 57) in V_n = |V| cos(angle), status stuck with null
    restitutions; above it e = (1 - V_s^2/V_n^2)^(1/2) (eq. 54)."""
    c = 4.0 * math.pi * (2.0 * math.pi) ** (2.0 / 3.0) * (0.15 + 0.025 * 4.0 ** (-1.0 / 3.0))
    w, r, rho = 0.2, 2.45e-6, 1350.0
    e_star = 1.0 / ((1 - 0.3**2) / 1.2e9 + (1 - 0.3**2) / 182e9)
    work = c * (w**5 * r**4 / e_star**2) ** (1.0 / 3.0)
    vs = math.sqrt(2.0 * work / (4.0 / 3.0 * math.pi * rho * r**3))
    base = ["impact", "--material", "ammonium-fluorescein-silicon", "--model", "jkr"]
    cos = math.cos(math.radians(30.0))
    code, r1, _ = run(
        capsys, [*base, "--angle", "30", "--friction", "0.3", "--v0", str(0.9 * vs / cos)]
    )
    assert code == 0 and r1["status"] == "stuck" and r1["stuck"] and r1["valid"]
    assert r1["normal_restitution"] is None and r1["normal_law"] == "jkr-tsuji"
    code, r2, _ = run(
        capsys, [*base, "--angle", "30", "--friction", "0.3", "--v0", str(2.0 * vs / cos)]
    )
    assert code == 0 and r2["status"] == "detached" and not r2["stuck"]
    assert r2["normal_restitution"] == pytest.approx(math.sqrt(1.0 - 0.25), rel=1e-6)
    # --detachment force: the contact breaks at the force minimum u^3 = 3/4, where the snap-off
    # work is the JKR potential there, 3/20 - 3/40 (3/4)^(1/3) in JKR's units (0.08186 against
    # 0.16575 at the instability): so the impact that stuck above rebounds.
    ratio = (0.15 - 0.075 * 0.75 ** (1.0 / 3.0)) / (0.15 + 0.025 * 0.25 ** (1.0 / 3.0))
    code, r3, _ = run(capsys, [*base, "--detachment", "force", "--angle", "30", "--friction",
                               "0.3", "--v0", str(0.9 * vs / cos)])  # fmt: skip
    assert code == 0 and r3["status"] == "detached" and r3["detachment"] == "force"
    assert r3["normal_restitution"] == pytest.approx(math.sqrt(1.0 - ratio / 0.81), rel=1e-6)
