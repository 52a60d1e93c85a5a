"""The package's architecture, checked on its source: folders by concern, one-way edges, no cycle,
public names across folders, rooms you can hold in your head (docs/architecture.md).

Every `import` of a jaxdem module by another (at module level or inside a function, where the
edges import lazily; not the imports for type checkers only) is an edge. Between folders the
edges go one way, from the edges of the package to its core:

    cli → paper → plot → studies → io → integrate → contact → parameters, runtime

and an edge into another folder imports the public names of that folder's package
(`from ..integrate import gear_solve`), never its private modules or underscored names. The
integrators know no contact physics, and the core imports no plotting, CLI or progress-bar
package at module level.
"""

from __future__ import annotations

import ast
import pathlib

PACKAGE = pathlib.Path(__file__).resolve().parents[1] / "jaxdem"

#: Folders (and the package's top-level modules), lowest first. A file may import files of its
#: own level or below only.
LEVELS = [
    {"_version", "_params", "_runtime"},
    {"contact"},
    {"integrate"},
    {"io"},
    {"studies"},
    {"plot"},
    {"paper"},
    {"cli"},
    {"__init__"},
]
CORE = {"_params", "_runtime", "contact", "integrate", "io", "studies"}
EDGE_PACKAGES = {"matplotlib", "argparse", "tqdm", "xarray", "zarr", "pint", "pandas", "h5netcdf"}
#: Longest module and function, in lines.
MODULE_LINES, FUNCTION_LINES = 500, 120


def _module(path: pathlib.Path) -> str:
    """`a.b` for jaxdem/a/b.py (a folder's `__init__.py` is the folder itself)."""
    parts = list(path.relative_to(PACKAGE).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" and len(parts) > 1 else parts)


def _folder(module: str) -> str:
    return module.split(".")[0]


def _tree(path: pathlib.Path) -> ast.Module:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    # Imports for type checkers only (`if TYPE_CHECKING:`) are no edges: they never run.
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            node.body = []
    return tree


def _edges(path: pathlib.Path, top_only: bool = False) -> list[tuple[str, list[str]]]:
    """(imported jaxdem module, names) for every import of a jaxdem module in the file (at
    module level only, with `top_only`)."""
    package = (
        _module(path).split(".") if path.name == "__init__.py" else _module(path).split(".")[:-1]
    )
    if path == PACKAGE / "__init__.py":
        package = []
    edges = []
    tree = _tree(path)
    for node in tree.body if top_only else ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level:
            base = package[: len(package) - node.level + 1]
            target = ".".join(base + ([node.module] if node.module else []))
            if node.module is None:  # `from . import name`: a module of that package, or a name
                for alias in node.names:
                    sub = PACKAGE.joinpath(*base, alias.name)
                    is_module = sub.with_suffix(".py").exists() or (sub / "__init__.py").exists()
                    edges.append(
                        (".".join([*base, alias.name]), []) if is_module else (target, [alias.name])
                    )
            else:
                edges.append((target or "__init__", [a.name for a in node.names]))
        elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("jaxdem."):
            edges.append((node.module.removeprefix("jaxdem."), [a.name for a in node.names]))
    return edges


def _files() -> list[pathlib.Path]:
    return sorted(PACKAGE.rglob("*.py"))


def _level(module: str) -> int:
    folder = _folder(module) if module else "__init__"
    return next(i for i, group in enumerate(LEVELS) if folder in group)


def test_every_file_is_in_a_folder_of_the_table():
    folders = {_folder(_module(p)) for p in _files()}
    placed = set().union(*LEVELS)
    assert folders == placed, (folders - placed, placed - folders)


def test_each_folder_is_a_family():
    """A folder groups three or more siblings (its `__init__.py` not counted)."""
    for folder in set().union(*LEVELS):
        path = PACKAGE / folder
        if path.is_dir():
            siblings = [
                p for p in path.glob("*.py") if p.name not in ("__init__.py", "__main__.py")
            ]
            assert len(siblings) >= 3, (folder, [p.name for p in siblings])


def test_edges_between_folders_go_one_way():
    for path in _files():
        me = _module(path)
        for target, _ in _edges(path):
            where = f"{path.relative_to(PACKAGE)} imports {target}"
            assert _level(target) <= _level(me), where


def test_edges_into_a_folder_use_its_public_names():
    """Across folders: the folder's package and names without an underscore (the private
    `_runtime` folder is plumbing: its modules are imported by name)."""
    for path in _files():
        me = _module(path)
        for target, names in _edges(path):
            if _folder(target) == _folder(me) or _folder(target) in ("_runtime",):
                continue
            where = f"{path.relative_to(PACKAGE)} imports {target}: {names}"
            assert not any(part.startswith("_") for part in target.split(".")[1:]), where
            assert not any(n.startswith("_") and not n.startswith("__") for n in names), where


def test_module_level_imports_have_no_cycle():
    graph = {_module(p): {t for t, _ in _edges(p, top_only=True)} for p in _files()}
    state: dict[str, int] = {}

    def visit(node: str, trail: list[str]) -> None:
        state[node] = 1
        for nxt in graph.get(node, ()):
            assert state.get(nxt) != 1, " -> ".join([*trail, node, nxt])
            if nxt not in state:
                visit(nxt, [*trail, node])
        state[node] = 2

    for node in graph:
        if node not in state:
            visit(node, [])


def test_integrators_know_no_contact_physics():
    """Gear and the diffrax reference integrate any hybrid system: only the adapter
    (`integrate/_system.py`) knows the contact models."""
    for name in ("_gear.py", "_reference.py", "_lanes.py"):
        targets = {_folder(t) for t, _ in _edges(PACKAGE / "integrate" / name)}
        assert targets <= {"integrate", "_runtime"}, (name, targets)


def test_core_imports_no_edge_package_at_module_level():
    for path in _files():
        if _folder(_module(path)) not in CORE:
            continue
        for node in _tree(path).body:
            names = (
                [a.name for a in node.names]
                if isinstance(node, ast.Import)
                else [node.module]
                if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module
                else []
            )
            top = {n.split(".")[0] for n in names}
            assert not top & EDGE_PACKAGES, (path.name, top & EDGE_PACKAGES)


def test_rooms_you_can_hold_in_your_head():
    """No module over `MODULE_LINES` lines, no function over `FUNCTION_LINES`."""
    for path in _files():
        text = path.read_text(encoding="utf-8")
        where = path.relative_to(PACKAGE)
        assert len(text.splitlines()) <= MODULE_LINES, (str(where), len(text.splitlines()))
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = node.end_lineno - node.lineno + 1
                assert length <= FUNCTION_LINES, (str(where), node.name, length)
