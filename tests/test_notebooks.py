"""Every notebook in notebooks/ runs top to bottom (smoke mode) and is committed without outputs.

Each notebook is executed by nbclient in a fresh `python3` kernel with `JAXDEM_SMOKE=1`, in its
own folder (as Jupyter runs it, so that notebooks may find the repository's scripts; the PNG
files they save there are git-ignored). A missing kernel or a failing cell fails the test;
nothing is skipped.
"""

from __future__ import annotations

import pathlib

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOK_DIR = pathlib.Path(__file__).resolve().parent.parent / "notebooks"
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("*.ipynb"))

#: Seconds one cell may run in smoke mode before the test fails.
CELL_TIMEOUT = 300


def test_notebooks_found():
    names = {p.name for p in NOTEBOOKS}
    assert "single_impact.ipynb" in names, names


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_saved_without_outputs(path: pathlib.Path):
    nb = nbformat.read(path, as_version=4)
    for i, cell in enumerate(nb.cells):
        if cell.cell_type == "code":
            assert cell.outputs == [], f"{path.name}: cell {i} has outputs"
            assert cell.execution_count is None, f"{path.name}: cell {i} has an execution count"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_runs(path: pathlib.Path, monkeypatch):
    monkeypatch.setenv("JAXDEM_SMOKE", "1")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    nb = nbformat.read(path, as_version=4)
    client = NotebookClient(
        nb,
        timeout=CELL_TIMEOUT,
        kernel_name="python3",
        resources={"metadata": {"path": str(path.parent)}},
    )
    client.execute()  # raises CellExecutionError / NoSuchKernel: the test fails
    errors = [
        out
        for cell in nb.cells
        if cell.cell_type == "code"
        for out in cell.get("outputs", [])
        if out.get("output_type") == "error"
    ]
    assert not errors, errors
