"""The type checker: mypy on routing/ and skills/ must be clean ([tool.mypy] in pyproject.toml).

Both packages ship ``py.typed``. The configuration starts lenient (missing stubs ignored,
untyped functions not checked, the known debt listed per module); a new type error in a
typed function fails this test, so CI (``python -m pytest -q``) runs the checker.
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def test_both_packages_ship_py_typed():
    assert (REPO / "routing" / "py.typed").is_file()
    assert (REPO / "skills" / "py.typed").is_file()
    pyproject = (REPO / "pyproject.toml").read_text()
    assert 'routing = ["py.typed"]' in pyproject and 'skills = ["py.typed"]' in pyproject


def _mypy(*args: str, cwd: Path = REPO) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "mypy", "--no-error-summary", "--cache-dir",
                           str(REPO / ".mypy_cache"), *args], cwd=cwd, capture_output=True,
                          text=True, timeout=600)


@pytest.mark.skipif(importlib.util.find_spec("mypy") is None,
                    reason="mypy is not installed (pip install '.[test]')")
def test_mypy_is_clean_on_routing_and_skills():
    out = _mypy("--config-file", str(REPO / "pyproject.toml"), "routing", "skills")
    assert out.returncode == 0, out.stdout[-6000:] + out.stderr[-2000:]


@pytest.mark.skipif(importlib.util.find_spec("mypy") is None,
                    reason="mypy is not installed (pip install '.[test]')")
def test_mypy_finds_a_type_error(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("def f(x: int) -> str:\n    return x\n")
    out = _mypy("--config-file", str(REPO / "pyproject.toml"), str(bad), cwd=tmp_path)
    assert out.returncode == 1 and "Incompatible return value type" in out.stdout, out.stdout
