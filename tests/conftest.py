"""Shared test fixtures: repository paths and the shared real-data folder."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from routing.app import compose

# The tests run the core wired as the command line wires it: the backends "sim" and "hardware",
# the skills package and the project's robot model (routing/app). Test behaviours register in
# tests/tree/conftest.py (and in subprocesses with ROUTING_TEST_SKILLS=1).
compose()

# Headless machines (CI) render with EGL on the CPU; a desktop keeps its own GL choice.
if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
    os.environ.setdefault("MUJOCO_GL", "egl")

REPO_ROOT = Path(__file__).resolve().parents[1]
SHARED_DIR = REPO_ROOT.parent / "shared"
GELSIGHT_REAL_DIR = SHARED_DIR / "data" / "gelsight_real"
REFERENCE_URDF = SHARED_DIR / "reference" / "fanuc_leaphand.urdf"


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO_ROOT


@pytest.fixture(scope="session")
def gelsight_seq0() -> Path:
    """The real GelSight sequence seq0; skips when ../shared is absent."""
    seq = GELSIGHT_REAL_DIR / "seq0"
    if not seq.is_dir():
        pytest.skip(f"real GelSight data not found at {seq} (needs ../shared/data/gelsight_real)")
    return seq


@pytest.fixture(scope="session")
def reference_urdf() -> Path:
    """The authors' URDF of the FANUC arm + LEAP Hand; skips when ../shared is absent."""
    if not REFERENCE_URDF.is_file():
        pytest.skip(f"reference URDF not found at {REFERENCE_URDF} (needs ../shared/reference)")
    return REFERENCE_URDF
