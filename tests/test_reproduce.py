"""`jaxdem reproduce --smoke`: it writes the figures and a report whose restitution table holds
the exact Antypov–Elliott values (checked against helpers' own transcription of the formula)."""

from __future__ import annotations

import math
import pathlib
import re

import numpy as np
import pytest
from helpers import PAPER_TABLE, antypov_elliott_restitution

from jaxdem.cli._main import main

FIGURES = (
    "fig2_phases.png",
    "fig3_sticking_oscillations.png",
    "fig4_force_displacement.png",
    "fig5_critical_sticking_velocity.png",
)
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def report_dir(tmp_path_factory) -> pathlib.Path:
    out = tmp_path_factory.mktemp("reproduce")
    assert main(["reproduce", "--smoke", "--no-progress", "--out", str(out)]) == 0
    return out


def _table(report: str, heading_start: str) -> list[list[str]]:
    """The rows (cells as strings) of the first markdown table after a heading."""
    section = report.split(heading_start, 1)[1].split("\n## ", 1)[0]
    rows = [line for line in section.splitlines() if line.startswith("|")]
    cells = [[c.strip() for c in re.split(r"(?<!\\)\|", row)[1:-1]] for row in rows]
    return [c for c in cells[2:]]  # drop the header and the |---| line


def test_figures_written(report_dir: pathlib.Path):
    for name in FIGURES:
        data = (report_dir / name).read_bytes()
        assert data.startswith(PNG_MAGIC), name
        assert len(data) > 10_000, name
    report = (report_dir / "REPORT.md").read_text(encoding="utf-8")
    for link in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", report):
        assert (report_dir / link).is_file(), link
    assert set(FIGURES) <= set(re.findall(r"!\[[^\]]*\]\(([^)]+)\)", report))


def test_xi_table_is_antypov_elliott(report_dir: pathlib.Path):
    report = (report_dir / "REPORT.md").read_text(encoding="utf-8")
    rows = _table(report, "## The restitution table")
    assert len(rows) == len(PAPER_TABLE)
    for row in rows:
        alpha, xi_paper, e_sim, e_exact = (float(x) for x in row[:4])
        assert xi_paper == pytest.approx(PAPER_TABLE[alpha], abs=1e-12)
        expected = float(antypov_elliott_restitution(alpha))
        # Printed with 6 decimals: the simulated e and the exact column both within rounding.
        assert e_exact == pytest.approx(expected, abs=1e-6)
        assert e_sim == pytest.approx(expected, abs=2e-6)
        # The paper's two-digit table is the same law, to its precision.
        assert abs(xi_paper - expected) < 0.01
        # The inverse of the paper's xi, by the closed form alpha(e).
        le = math.log(xi_paper)
        alpha_exact = -math.sqrt(5) * le / math.sqrt(le**2 + math.pi**2)
        assert float(row[6]) == pytest.approx(alpha_exact, abs=1e-6)
        fitted = row[5].split()[0]
        if fitted != "–":  # not computed in smoke mode (compile time)
            assert float(fitted) == pytest.approx(alpha_exact, abs=1e-5)


def test_gear_and_diffrax_agree(report_dir: pathlib.Path):
    report = (report_dir / "REPORT.md").read_text(encoding="utf-8")
    rows = _table(report, "## Gear against diffrax")
    assert rows
    for row in rows:
        assert row[4] == row[5], row  # same outcome
        e_gear, e_ref = (np.nan if x == "–" else float(x) for x in row[6:8])
        if row[4] == "detached":
            assert e_gear == pytest.approx(e_ref, rel=1e-4, abs=1e-6)
