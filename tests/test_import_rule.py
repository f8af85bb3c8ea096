"""DESIGN.md's import rule: drow_detect and drow_track never import each other; fusion may
import both; evaluation may import all three; nothing imports evaluation."""

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
FORBIDDEN = {
    "drow_detect": {"drow_track", "fusion", "evaluation"},
    "drow_track": {"drow_detect", "fusion", "evaluation"},
    "fusion": {"evaluation"},
    "evaluation": set(),
}


def _imported_packages(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), str(path))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_package_imports_only_downwards(package):
    files = sorted((REPO / package).rglob("*.py"))
    assert files, f"package {package} has no modules"
    found = {f: _imported_packages(f) & FORBIDDEN[package] for f in files}
    bad = [(f.relative_to(REPO), sorted(names)) for f, names in found.items() if names]
    assert not bad, f"{package} breaks the import rule: {bad}"
