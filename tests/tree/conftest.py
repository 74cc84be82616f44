"""Fixtures of the tree tests: the "testing" skills, a fake backend, a clean blackboard."""

from __future__ import annotations

from pathlib import Path

import py_trees
import pytest

from routing.tree import testing as tree_testing
from routing.tree.registry import unregister_skill

DATA = Path(__file__).resolve().parent / "data"


@pytest.fixture(autouse=True)
def testing_skills():
    """Register the test behaviours for one test; remove them afterwards."""
    tree_testing.register_testing_skills()
    py_trees.blackboard.Blackboard.clear()
    yield
    for cls in tree_testing.TESTING_SKILLS:
        unregister_skill(cls.SPEC.name)
    py_trees.blackboard.Blackboard.clear()


@pytest.fixture
def data_dir() -> Path:
    return DATA


@pytest.fixture
def fake_backend(monkeypatch):
    """Register the fake backend as 'fake' (and as 'hardware', to test its scene warning)."""
    from routing import backend

    monkeypatch.setitem(backend.BACKEND_FACTORIES, "fake", "routing.tree.testing:create_fake")
    monkeypatch.setitem(backend.BACKEND_FACTORIES, "hardware", "routing.tree.testing:create_fake")
    tree_testing.LAST_FAKE.clear()
    return tree_testing.LAST_FAKE


@pytest.fixture
def write(tmp_path):
    """write(name, text) -> path of a new file in tmp_path."""
    def _write(name: str, text: str) -> Path:
        p = tmp_path / name
        p.write_text(text, encoding="utf-8")
        return p
    return _write
