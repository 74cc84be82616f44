"""The application layer: the one place that names the simulation, the hardware backend and
the skill package, and wires them to the core.

:func:`compose` registers the backend factories ("sim", "hardware"), the skill package and the
project's robot model, and is called by the command line (``routing/cli.py``), by the sweep's
worker processes (through :mod:`routing.composition`) and by the tests (``tests/conftest.py``).
The rest of ``routing`` imports none of ``sim``, ``routing.hardware``, ``skills`` or this
package (tests/test_layering.py). See docs/architecture.md.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

#: Backend factories of the project ("module:function").
BACKEND_FACTORIES: dict[str, str] = {
    "sim": "sim.backend:create",
    "hardware": "routing.app:create_hardware",
}
#: The package whose modules hold the project's skills.
SKILL_PACKAGE = "skills"
#: This module's composer, handed to the core for its worker processes.
COMPOSER = "routing.app:compose"
#: With ``ROUTING_TEST_SKILLS=1`` the test behaviours of :mod:`routing.tree.testing` are
#: registered too (group "testing"; used by tests that start ``routing`` in a subprocess).
TEST_SKILLS_ENV = "ROUTING_TEST_SKILLS"


def robot_model_path() -> Path:
    """The project's robot MJCF (arm + hand + sensors): ``sim/models/fanuc_leaphand/fanuc_leaphand.xml``.

    Importing :mod:`sim.robot` does not import MuJoCo."""
    from sim.robot import ROBOT_XML

    return Path(ROBOT_XML)


def compose() -> None:
    """Wire the core to this project's backends, skills and robot model (idempotent)."""
    from routing import composition
    from routing.backend import register_backend
    from routing.robot_description import registered_model_path, set_default_model_path
    from routing.tree.registry import register_skill_package

    for name, factory in BACKEND_FACTORIES.items():
        register_backend(name, factory)
    register_skill_package(SKILL_PACKAGE)
    if registered_model_path() is None:
        set_default_model_path(robot_model_path())
    composition.set_composer(COMPOSER)
    if os.environ.get(TEST_SKILLS_ENV) == "1":
        from routing.tree.testing import register_testing_skills

        register_testing_skills()


def create_hardware(**options: Any) -> Any:
    """Backend factory "hardware": :func:`routing.hardware.create` with the project's robot model."""
    from routing.hardware import create

    options.setdefault("robot_model_path", robot_model_path())
    return create(**options)
