"""Shared by the scripts/build_*_notebook.py builders: write a notebook without outputs."""

from __future__ import annotations

import pathlib

import nbformat


def write_notebook(cells: list, name: str) -> pathlib.Path:
    """Write `notebooks/<name>` from `cells`: ("markdown" | "code", source) pairs or nbformat
    cells. Saved without outputs (CI executes the notebooks; git keeps them stripped)."""
    nb = nbformat.v4.new_notebook()
    nb.metadata["kernelspec"] = {
        "name": "python3",
        "display_name": "Python 3",
        "language": "python",
    }
    for cell in cells:
        if isinstance(cell, tuple):
            kind, source = cell
            make = (
                nbformat.v4.new_markdown_cell if kind == "markdown" else nbformat.v4.new_code_cell
            )
            cell = make(source)
        nb.cells.append(cell)
    path = pathlib.Path(__file__).resolve().parent.parent / "notebooks" / name
    path.parent.mkdir(exist_ok=True)
    nbformat.write(nb, path)
    return path
