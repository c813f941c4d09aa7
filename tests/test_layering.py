"""The layer rules of docs/architecture.md, checked on the source: imports only go downwards."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "letac"

LAYER = {
    "types": 0,
    "errors": 0,
    "interfaces": 0,
    "config": 0,
    "version": 0,
    "outputs": 0,
    "parallel": 0,
    "ray_cluster": 0,
    "physics": 1,
    "tactile": 1,
    "datasets": 1,
    "sim": 2,
    "control": 2,
    "learning": 3,
    "hardware": 3,
    "runtime": 3,
    "collect": 3,
    "bench": 4,
    "cli": 5,
}


def module_imports(path: Path) -> list[tuple[str, bool]]:
    """(imported module, is_top_level) for every import in a file."""
    tree = ast.parse(path.read_text(), filename=str(path))
    top_level = {id(n) for n in tree.body}
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, id(node) in top_level) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.append((node.module, id(node) in top_level))
    return out


def package_of(path: Path) -> str:
    rel = path.relative_to(SRC).parts
    return rel[0].removesuffix(".py")


FILES = sorted(p for p in SRC.rglob("*.py") if p.name != "__init__.py" or p.parent != SRC)


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(SRC)))
def test_imports_go_downwards_and_torch_stays_in_learning(path: Path):
    pkg = package_of(path)
    if pkg not in LAYER:
        pytest.fail(f"{path}: package {pkg!r} has no layer in docs/architecture.md")
    for name, _top in module_imports(path):
        root = name.split(".")[0]
        if root in ("torch", "torchvision") and pkg not in ("learning",):
            # the CLI may import learning lazily, never torch itself
            pytest.fail(f"{path}: imports {name}; torch belongs in letac.learning only")
        if root == "letac" and "." in name:
            target = name.split(".")[1]
            if target in LAYER and target != "cli" and LAYER[target] > LAYER[pkg]:
                pytest.fail(f"{path}: layer {LAYER[pkg]} ({pkg}) imports {name} (layer {LAYER[target]})")
