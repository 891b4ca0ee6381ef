"""The architecture the house style asks for: the numerical core is free of leaves."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SOURCE = Path(__file__).resolve().parents[1] / "src" / "mrff"
LEAVES = {"plots"}  # the plotting package


def _imported_modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


@pytest.mark.parametrize(
    "path",
    [p for p in sorted(SOURCE.rglob("*.py")) if p.relative_to(SOURCE).parts[0] not in LEAVES],
    ids=lambda p: str(p.relative_to(SOURCE)),
)
def test_only_the_plotting_module_imports_matplotlib(path):
    imported = _imported_modules(path)
    assert not any(name.split(".")[0] == "matplotlib" for name in imported), path


def test_no_sympy_at_run_time():
    for path in SOURCE.rglob("*.py"):
        assert "sympy" not in {n.split(".")[0] for n in _imported_modules(path)}, path


def test_public_surface_is_one_import_a_line():
    lines = (SOURCE / "__init__.py").read_text().splitlines()
    imports = [line for line in lines if line.startswith(("from ", "import "))]
    assert imports and all("," not in line for line in imports)
