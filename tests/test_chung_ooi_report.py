"""`jaxdem reproduce --benchmark chung-ooi --smoke`: every figure, and a REPORT.md whose table
rows agree with the closed forms where the physics says they must — checked against this file's
own transcription of the closed forms (Hertz; the rigid-body oblique impact, Thornton, Cummins &
Cleary 2013; test 7's no-slip answer; test 8's pair, against its rigid body and test 6), on the
numbers of the tables.

One smoke run (a few points per test, one compiled program of 16 lanes) for the module.
"""

from __future__ import annotations

import contextlib
import csv
import io
import math
import pathlib
import re

import pytest

from jaxdem.cli._main import build_parser, main
from jaxdem.io import OWNER_MARKER
from jaxdem.paper import _chung_ooi as co

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
FIGURES = tuple(f"chung_ooi_test{n}.png" for n in range(1, 9))
J = 0.4  # solid sphere, I = j m R^2


@pytest.fixture(scope="module")
def report_dir(tmp_path_factory) -> tuple[pathlib.Path, str]:
    out = tmp_path_factory.mktemp("chung_ooi") / "report"
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        rc = main(["reproduce", "--benchmark", "chung-ooi", "--smoke", "--out", str(out)])
    assert rc == 0, err.getvalue()
    return out, err.getvalue()


@pytest.fixture(scope="module")
def tables(report_dir) -> dict[int, list[dict]]:
    """Test number -> its table rows, numbers parsed."""
    return _tables(report_dir[0])


def _tables(folder: pathlib.Path) -> dict[int, list[dict]]:
    text = (folder / "REPORT.md").read_text(encoding="utf-8")
    out = {}
    for number, section in re.findall(r"^## Test (\d+):(.*?)(?=^## |\Z)", text, re.M | re.S):
        rows = [ln for ln in section.splitlines() if ln.startswith("|")][2:]
        parsed = []
        for line in rows:
            material, x, quantity, j, c, d, verdict = (s.strip() for s in line.split("|")[1:-1])
            parsed.append(
                {
                    "material": material,
                    "x": float(x),
                    "quantity": quantity,
                    "jaxdem": float(j),
                    "closed": float(c),
                    "difference": float(d.split()[0]),
                    "verdict": verdict,
                }
            )
        out[int(number)] = parsed
    return out


def _check(row: dict, expected: float, tol: float) -> None:
    """The closed-form column is this file's closed form (to the table's 10 digits), jaxdem's
    value agrees with it within `tol` (relative; absolute where it is 0) and the report says
    so."""
    assert row["closed"] == pytest.approx(expected, rel=2e-9, abs=1e-300), row
    assert row["jaxdem"] == pytest.approx(expected, rel=tol, abs=tol if expected == 0 else 0), row
    assert row["verdict"] == "agrees", row


def test_figures_and_report_written(report_dir):
    out, err = report_dir
    report = (out / "REPORT.md").read_text(encoding="utf-8")
    links = set(re.findall(r"!\[[^\]]*\]\(([^)]+)\)", report))
    assert links == set(FIGURES)
    for name in FIGURES:
        data = (out / name).read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 10_000, name
    assert (out / OWNER_MARKER).is_file()  # the folder is jaxdem's own
    wall = float(re.search(r"Wall time ([\d.]+) s", report).group(1))
    assert wall > 0
    progress = [ln for ln in err.splitlines() if ln.startswith("chung-ooi: test ")]
    assert [ln.split()[2].rstrip(":") for ln in progress] == [f"{n}/8" for n in range(1, 9)]


def test_every_test_runs_both_materials(tables):
    assert sorted(tables) == list(range(1, 9))
    for number, rows in tables.items():
        assert {r["material"] for r in rows} == set(co.TESTS[number]["materials"]), number


def test_csv_holds_every_row(report_dir, tables):
    with open(report_dir[0] / "chung_ooi_results.csv", newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == sum(len(t) for t in tables.values())
    for r in rows:  # full precision: the relative difference is the columns' own
        j, c, d = float(r["jaxdem"]), float(r["closed_form"]), float(r["difference"])
        assert d == pytest.approx(abs(j - c) / (abs(c) if c else 1.0), rel=1e-12, abs=1e-300)


def _hertz(mass, r_eff, e_eff, v):
    """delta_max, F_max, t_c of the elastic Hertz impact (Johnson 1985, s. 11.4):
    t_c = 2 * (2/5) B(2/5, 1/2) delta_max / v."""
    d = (15 * mass * v**2 / (16 * e_eff * math.sqrt(r_eff))) ** 0.4
    f = 4 / 3 * e_eff * math.sqrt(r_eff) * d**1.5
    t = 0.8 * math.gamma(0.4) * math.gamma(0.5) / math.gamma(0.9) * d / v
    return {"δ_max (m)": d, "F_max (N)": f, "t_c (s)": t}


def test_hertz_tests_1_2(tables):
    for number in (1, 2):
        spec = co.TESTS[number]
        r = spec["radius"]
        for row in tables[number]:
            m = co.MATERIALS[row["material"]]
            mass = 4 / 3 * math.pi * m["density"] * r**3
            e1 = m["youngs_modulus"] / (1 - m["poisson_ratio"] ** 2)
            # Test 1: two identical spheres, m* = m/2, R* = R/2, 1/E* = 2(1-nu^2)/E, 20 m/s.
            args = (mass / 2, r / 2, e1 / 2, 20.0) if number == 1 else (mass, r, e1, 0.2)
            assert row["x"] == pytest.approx(args[3], rel=1e-9)
            _check(row, _hertz(*args)[row["quantity"]], 1e-6)


def test_restitution_test_3(tables):
    assert len(tables[3]) == 2 * len(co.TESTS[3]["restitution"])
    for row in tables[3]:
        _check(row, row["x"], 1e-6)


def _sliding(vc_over_vn: float, mu: float, e: float) -> bool:
    return abs(vc_over_vn) > (1 + 1 / J) * mu * (1 + e)


def test_oblique_test_4(tables):
    """Above tan(theta) = 3.5 mu (1+e): e_t = 1 - mu(1+e)/tan(theta), R omega' =
    2.5 mu (1+e) V_n; below, the rigid body rolls (5/7), which jaxdem need not match."""
    mu, e, r, v = 0.092, 0.98, 2.5e-3, 3.9
    seen = set()
    for row in tables[4]:
        th = math.radians(row["x"])
        vn, vt = v * math.cos(th), v * math.sin(th)
        slide = _sliding(math.tan(th), mu, e)
        if row["quantity"].startswith("L'/L"):
            _check(row, 1.0, 1e-9)  # angular momentum about the contact point, every regime
            continue
        if row["quantity"] == "e_t":
            expected = 1 - mu * (1 + e) / math.tan(th) if slide else 5 / 7
        else:
            expected = (2.5 * mu * (1 + e) * vn if slide else 5 / 7 * vt) / r
        if slide:
            _check(row, expected, 2e-4)
            seen.add(row["quantity"])
        else:
            assert row["closed"] == pytest.approx(expected, rel=2e-9)
            assert row["verdict"] in ("agrees", "differs (a)")
    assert seen == {"e_t", "ω' (rad/s)"}


def test_oblique_test_5(tables):
    """V_n = 5, mu = 0.3, e = 1: above V_t = 7 mu V_n, e_t = 1 - 2 mu V_n / V_t and
    R omega'/(mu V_n) = 5."""
    mu, vn = 0.3, 5.0
    checked = 0
    for row in tables[5]:
        vt = row["x"]
        if row["quantity"].startswith("L'/L"):
            _check(row, 1.0, 1e-9)
        elif _sliding(vt / vn, mu, 1.0):
            expected = 1 - 2 * mu * vn / vt if row["quantity"] == "e_t" else 5.0
            _check(row, expected, 2e-4)
            checked += 1
    assert checked >= 4


def test_spin_test_6(tables):
    """V_t = 0, R omega0 = V_n tan(theta), mu = 0.4, e = 0.5. In gross sliding (tan(theta) >
    2.1) the rigid body gives V'_t = mu(1+e) V_n and R(omega0 - omega') = 2.5 mu (1+e) V_n;
    jaxdem's friction impulse exceeds it by the tensile tail of the unclipped Hertz-Tsuji force,
    by at most 4 % (3.3 % in full sliding, docs/model.md s. 9.2), never less."""
    mu, e = 0.4, 0.5
    checked = 0
    for row in tables[6]:
        tan = math.tan(math.radians(row["x"]))
        if row["quantity"].startswith("L'/L"):
            _check(row, 1.0, 1e-9)
            continue
        if not _sliding(tan, mu, e):
            continue
        if row["quantity"] == "V'_t/V_n":
            rigid, excess = mu * (1 + e), row["jaxdem"] / (mu * (1 + e)) - 1
        else:
            rigid = 1 - 2.5 * mu * (1 + e) / tan
            excess = (1 - row["jaxdem"]) / (1 - rigid) - 1
        assert row["closed"] == pytest.approx(rigid, rel=2e-9)
        assert 0 < excess <= 0.04, row
        assert row["verdict"] == "differs (b)"
        checked += 1
    assert checked >= 4


def test_no_slip_test_7(tables):
    """Contact points moving together: no tangential force, so omega'_1 = omega_1 and
    V'_t,1 = 0, exactly."""
    for row in tables[7]:
        expected = row["x"] if row["quantity"].startswith("ω") else 0.0
        assert row["jaxdem"] == expected and row["closed"] == expected, row
        assert row["verdict"] == "agrees"


def _by_quantity(rows: list[dict]) -> dict:
    """(material, abscissa) -> quantity -> row."""
    out: dict = {}
    for r in rows:
        out.setdefault((r["material"], r["x"]), {})[r["quantity"]] = r
    return out


def test_rigid_pair_closed_form():
    """The pair's rigid body: the slip changes by (1 + 1/j*) J/m*, 1/(j* m*) = 1/(j1 m1) +
    1/(j2 m2); for j1 = j2 its -V'_c/V_c is the sphere on a flat's for any masses, and sphere 1's
    spin tends to it as m2/m1 grows."""
    mu, e, vn = 0.4, 0.5, 0.2
    for tan in (0.5, 5.0):  # rolling, gross sliding (threshold 3.5 mu (1+e) = 2.1)
        flat = co.rigid_oblique(vn, 0.0, vn * tan, mu, e)
        for ratio in (1.0, 125_000.0):
            pair = co.rigid_pair(vn, vn * tan, mu, e, ratio)
            assert float(pair.contact_velocity) == pytest.approx(
                float(flat.contact_velocity), rel=1e-12, abs=1e-15
            )
        far = co.rigid_pair(vn, vn * tan, mu, e, 1e12)
        assert float(far.rolling_velocity_1) == pytest.approx(
            float(flat.rolling_velocity), rel=1e-11
        )
    # j1 != j2: j* from this file's transcription; the slip's change (1 + 1/j*) mu (1+e) V_n.
    j1, j2, m2 = 0.4, 2 / 3, 3.0
    j_star = 1 / ((m2 / (1 + m2)) * (1 / j1 + 1 / (j2 * m2)))
    tan = 10.0  # sliding for either j
    pair = co.rigid_pair(vn, vn * tan, mu, e, m2, (j1, j2))
    assert float(pair.contact_velocity) == pytest.approx(
        -vn * tan + (1 + 1 / j_star) * mu * (1 + e) * vn, rel=1e-12
    )


def test_large_sphere_test_8(tables):
    """Test 6's sphere (mu = 0.4, e = 0.5, R1 = 0.1) on a sphere 5 R1, 1000 times denser (m2/m1 =
    125 000), x = psi = 3.5 mu (1+e)/tan(theta). Rigid body (j* = j = 0.4): -V'_c/V_c = psi - 1 in
    gross sliding (psi < 1), 0 rolling; jaxdem's friction impulse exceeds it by the tensile tail
    as in test 6 (0 < eps <= 4 %). In every regime the slip's change is (1 + 1/j) J/m*
    (1 - V'_c/V_c = (1 + j)(m1/m*)(1 - omega'_1/omega_0)); beside test 6 (the same dimensionless
    impact) -V'_c/V_c agrees to 1e-9, the spin lost is smaller by exactly m1/(m1 + m2), the
    contact lasts ((m*/m1) 2 sqrt(1.2))^(2/5) times longer (E* halved, R* = 5R/6); sphere 1's
    angular momentum about the contact point and the pair's momentum are conserved."""
    mu, e = 0.4, 0.5
    light = 1 / (1 + 125_000)  # m1/(m1 + m2)
    keep = 1 - light  # m*/m1
    six = {(r["material"], round(r["x"])): r for r in tables[6] if r["quantity"] == "ω'/ω₀"}
    sliding = 0
    for (material, x), q in _by_quantity(tables[8]).items():
        # The table's x has 6 digits; its angles are whole degrees, as test 6's.
        theta = round(math.degrees(math.atan(3.5 * mu * (1 + e) / x)))
        tan = math.tan(math.radians(theta))
        psi = 3.5 * mu * (1 + e) / tan
        assert x == pytest.approx(psi, rel=1e-5)
        c, w = q["−V'_c/V_c"], q["ω'₁/ω₀"]
        if psi < 1:
            assert c["closed"] == pytest.approx(psi - 1, rel=1e-8)
            assert w["closed"] == pytest.approx(1 - keep * 2.5 * mu * (1 + e) / tan, rel=1e-8)
            eps = (c["jaxdem"] + 1) / psi - 1
            assert 0 < eps <= 0.04 and c["verdict"] == w["verdict"] == "differs (b)", q
            sliding += 1
        else:
            assert c["closed"] == 0 and w["closed"] == pytest.approx(1 - keep / 1.4, rel=1e-8)
            assert {c["verdict"], w["verdict"]} <= {"agrees", "differs (a)"}
        # The slip's change is (1 + 1/j) J / m*, whatever the regime.
        assert 1 + c["jaxdem"] == pytest.approx(1.4 / keep * (1 - w["jaxdem"]), rel=1e-8)
        same, lost = q["−V'_c/V_c, test 6"], q["1 − ω'₁/ω₀, test 6"]
        assert same["jaxdem"] == c["jaxdem"] and same["difference"] <= 1e-9, same
        assert lost["jaxdem"] == pytest.approx(1 - w["jaxdem"], abs=1e-9)
        assert (lost["closed"] - lost["jaxdem"]) / lost["closed"] == pytest.approx(light, abs=1e-8)
        if (material, theta) in six:  # test 6's own run (oblique_impact_components)
            w6 = six[(material, theta)]["jaxdem"]
            assert 1 - w["jaxdem"] == pytest.approx(keep * (1 - w6), rel=1e-8)
        tc = (keep * 2 * math.sqrt(1.2)) ** 0.4
        _check(q["t_c/t_c,6"], tc, 1e-9)
        _check(q["L'₁/L₁, L₁ = v₁t + jR₁ω₁"], 1.0, 1e-9)
        _check(q["‖Δp‖/(m₁V_n)"], 0.0, 1e-9)
        for r in (same, lost):
            assert r["verdict"] == "agrees", r
    assert sliding >= 2


def test_command_line_contract(report_dir, tmp_path):
    """`--benchmark` defaults to the paper; an unknown one, an existing report without
    --overwrite and a folder jaxdem did not write are refused before any work (exit 2)."""
    args = build_parser().parse_args(["reproduce", "--out", str(tmp_path / "x")])
    assert args.benchmark == "paper"
    err = io.StringIO()
    with contextlib.redirect_stderr(err), pytest.raises(SystemExit) as exit_:
        main(["reproduce", "--benchmark", "nope", "--out", str(tmp_path / "x")])
    assert exit_.value.code == 2 and "--benchmark" in err.getvalue()
    with contextlib.redirect_stderr(io.StringIO()):
        argv = ["reproduce", "--benchmark", "chung-ooi", "--smoke", "--no-progress", "--out"]
        assert main([*argv, str(report_dir[0])]) == 2
        foreign = tmp_path / "foreign"
        foreign.mkdir()
        (foreign / "notes.txt").write_text("mine")
        assert main([*argv, str(foreign)]) == 2
    assert sorted(p.name for p in foreign.iterdir()) == ["notes.txt"]
    assert not (tmp_path / "x").exists()


def test_the_suite_on_gear_agrees_as_on_diffrax(tmp_path, tables, capsys):
    """`--solver gear`: every test's table, row for row, the diffrax run's to Gear's accuracy
    at 400 steps per contact time (1e-6 of the impact's velocities: tests/test_oblique_gear.py;
    1e-5 relative here, absolute where a value is 0) with the same verdicts; the report says
    which solver ran. (The 16-lane Gear program of tests/test_oblique_gear.py: no compile of
    its own.) `--solver` is the benchmark's alone."""
    out = tmp_path / "gear"
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        argv = ["reproduce", "--benchmark", "chung-ooi", "--smoke", "--solver", "gear"]
        assert main([*argv, "--no-progress", "--out", str(out)]) == 0, err.getvalue()
    assert "Gear's scheme at 400 steps" in (out / "REPORT.md").read_text(encoding="utf-8")
    gear = _tables(out)
    assert gear.keys() == tables.keys()
    for number, rows in tables.items():
        assert len(gear[number]) == len(rows), number
        for g, d in zip(gear[number], rows, strict=True):
            assert (g["material"], g["x"], g["quantity"]) == (d["material"], d["x"], d["quantity"])
            assert g["jaxdem"] == pytest.approx(d["jaxdem"], rel=1e-5, abs=1e-5), (number, g, d)
            assert g["verdict"] == d["verdict"], (number, g, d)
    capsys.readouterr()
    assert main(["reproduce", "--solver", "gear", "--out", str(tmp_path / "paper")]) == 2
    assert "--benchmark chung-ooi only" in capsys.readouterr().err
