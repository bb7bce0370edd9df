"""The package's floors (README, "Layout"): every module imports only from floors below its own
(or, inside one floor, without cycles), and nothing is imported inside a function except the
optional dependencies. Read from the source with ``ast``, so a late import cannot hide."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "python" / "tissue"

#: Floor of every module, lowest first; a module may import only from its own floor or below.
# fmt: off
FLOORS: dict[str, int] = {
    "tissue._core": 0, "tissue.errors": 0, "tissue._validate": 0, "tissue._progress": 0, "tissue._polygons": 0,
    "tissue._tissue": 1, "tissue.scene": 1, "tissue.uniaxial_box": 1, "tissue.builders": 1, "tissue.params": 1,
    "tissue.threads": 1, "tissue.specimens": 1,
    "tissue.measure": 2, "tissue.theory": 2, "tissue.reference": 2, "tissue.stability": 2, "tissue.grips": 2,
    "tissue.stretch_config": 2,
    "tissue.io": 3,
    "tissue.sweep": 4,
    "tissue.tensile": 5, "tissue.periodic": 5,
    "tissue.defects": 6, "tissue.disorder": 6,
    "tissue.plotting": 7,
    "tissue.cli": 8, "tissue.__main__": 8, "tissue": 9,
}
# fmt: on

#: May be imported inside a function: optional dependencies the package works without.
OPTIONAL = {
    "distributed",
    "dask",
    "tyssue",
    "pandas",
    "shapely",
    "xarray",
    "imageio",
    "imageio_ffmpeg",
    "IPython",
    "matplotlib",
}


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


def _floor(module: str) -> int:
    while module not in FLOORS:
        assert "." in module, f"{module} has no floor in FLOORS: add it (and to the README's Layout)"
        module = module.rsplit(".", 1)[0]
    return FLOORS[module]


def _resolve(module: str, is_package: bool, node: ast.ImportFrom) -> list[str]:
    """The tissue modules a relative ``from ... import ...`` names."""
    base = module.split(".")
    base = base if is_package else base[:-1]
    base = base[: len(base) - (node.level - 1)]
    target = ".".join(base + ([node.module] if node.module else []))
    known = {*_modules(), "tissue._core"}  # the extension has no .py file
    names = [f"{target}.{a.name}" for a in node.names if f"{target}.{a.name}" in known]
    return names or [target]


def _imports(module: str, path: Path) -> tuple[list[str], list[tuple[int, str]]]:
    """(tissue modules imported at module level, [(line, name)] of imports inside functions)."""
    tree = ast.parse(path.read_text(), str(path))
    top: list[str] = []
    late: list[tuple[int, str]] = []

    def visit(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            nested = in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
            if isinstance(child, (ast.Import, ast.ImportFrom)):
                if isinstance(child, ast.ImportFrom) and child.level:
                    names = _resolve(module, path.name == "__init__.py", child)
                elif isinstance(child, ast.ImportFrom):
                    names = [child.module or ""]
                else:
                    names = [a.name for a in child.names]
                if in_function:
                    late.extend((child.lineno, n) for n in names)
                elif isinstance(child, ast.ImportFrom) and child.level:
                    top.extend(names)
                elif any(n.startswith("tissue") for n in names):
                    top.extend(n for n in names if n.startswith("tissue"))
            visit(child, nested)

    visit(tree, False)
    return top, late


MODULES = _modules()


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_only_from_lower_floors(module):
    top, _ = _imports(module, MODULES[module])
    own = _floor(module)
    for target in top:
        if target == "tissue._core":
            continue
        assert _floor(target) <= own, (
            f"{module} (floor {own}) imports {target} (floor {_floor(target)}), a floor above it"
        )


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_imports_inside_functions(module):
    _, late = _imports(module, MODULES[module])
    bad = [(line, name) for line, name in late if name.split(".")[0] not in OPTIONAL]
    assert not bad, f"{module} imports inside functions (only optional dependencies may): {bad}"


@pytest.mark.parametrize("module", sorted(MODULES))
def test_first_line_says_what_the_module_is_for(module):
    doc = ast.get_docstring(ast.parse(MODULES[module].read_text()))
    assert doc and len(doc.splitlines()[0]) > 20, f"{module} needs a docstring whose first line says what it is for"


def test_no_import_cycles():
    graph = {m: [t for t in _imports(m, p)[0] if t in MODULES and t != m] for m, p in MODULES.items()}
    state: dict[str, int] = {}  # 1 on the stack, 2 done

    def walk(m: str, stack: list[str]) -> None:
        state[m] = 1
        for t in graph[m]:
            # A package's __init__ importing its own submodules is how packages are made.
            if t.startswith(m + "."):
                continue
            if state.get(t) == 1:
                pytest.fail(f"import cycle: {' -> '.join([*stack, m, t])}")
            if t not in state:
                walk(t, [*stack, m])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            walk(m, [])


def test_floor_table_matches_the_package():
    stale = [
        m
        for m in FLOORS
        if m != "tissue._core" and m not in MODULES and not any(k.startswith(m + ".") for k in MODULES)
    ]
    optional_later: set[str] = set()
    assert not [m for m in stale if m not in optional_later], f"FLOORS names modules that do not exist: {stale}"
