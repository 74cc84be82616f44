"""Skills talk to the backend interface only: no MuJoCo, no sim, no ground truth."""

from __future__ import annotations

import ast
from pathlib import Path

SKILLS = Path(__file__).resolve().parents[2] / "skills"
ALLOWED_PREFIXES = ("routing.backend", "routing.ik", "routing.force", "routing.tactile",
                    "routing.tree.registry", "routing.errors", "routing.telemetry",
                    "routing.profiling", "skills",
                    "numpy", "scipy",
                    "py_trees", "__future__", "dataclasses", "typing", "weakref", "math",
                    "collections")
FORBIDDEN = ("mujoco", "sim", "GroundTruth", "ground_truth")


def _imports(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    names = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            names.append(node.module or "")
            names += [f"{node.module}.{a.name}" for a in node.names]
    return names


def test_every_skill_module_imports_only_the_allowed_layers():
    files = sorted(SKILLS.rglob("*.py"))
    assert len(files) >= 6
    for f in files:
        for name in _imports(f):
            root = name.split(".")[0]
            assert root not in FORBIDDEN and not any(
                part in FORBIDDEN for part in name.split(".")), f"{f.name} imports {name}"
            assert name.startswith(ALLOWED_PREFIXES), f"{f.name} imports {name}"


def test_the_checker_catches_a_forbidden_import(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("import numpy\nfrom sim.backend import SimGroundTruth\nimport mujoco\n")
    names = _imports(bad)
    assert any(n.split(".")[0] in FORBIDDEN for n in names)
    assert "mujoco" in names
