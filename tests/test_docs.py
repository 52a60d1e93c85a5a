"""The documentation site covers the package: every public name of `jaxdem` has an entry in the
API reference, and every notebook is a page. (CI builds the site with `mkdocs build --strict`,
which fails on a name mkdocstrings cannot find or a broken link; these checks catch what strict
mode cannot: a name or a notebook left out.)"""

from __future__ import annotations

import pathlib
import re

import jaxdem

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _api() -> str:
    return "\n".join(
        p.read_text(encoding="utf-8") for p in sorted((ROOT / "docs" / "api").glob("*.md"))
    )


def test_every_public_name_is_in_the_api_reference():
    listed = set(re.findall(r"^::: jaxdem\.(\w+)$", _api(), re.M))
    missing = sorted(set(jaxdem.__all__) - listed)
    assert not missing, f"add to a page of docs/api/: {missing}"
    assert not listed - set(jaxdem.__all__), sorted(listed - set(jaxdem.__all__))


def test_every_name_the_api_reference_lists_imports():
    """Each `::: jaxdem.a.b` of docs/api/ is a module or a name that exists (a test imports them)."""
    import importlib

    for path in re.findall(r"^::: (jaxdem[\w.]*)", _api(), re.M):
        try:
            importlib.import_module(path)
        except ModuleNotFoundError:
            module, _, name = path.rpartition(".")
            assert hasattr(importlib.import_module(module), name), path


def test_every_notebook_is_a_page():
    nav = (ROOT / "mkdocs.yml").read_text(encoding="utf-8")
    pages = set(re.findall(r"notebooks/(\w+\.ipynb)", nav))
    assert pages == {p.name for p in (ROOT / "notebooks").glob("*.ipynb")}
