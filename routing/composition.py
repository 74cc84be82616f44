"""How the core meets the application layer without naming it.

The application layer (``routing/app``) wires the core to the simulation, the hardware backend
and the skill package: it registers the backend factories (:data:`routing.backend.BACKEND_FACTORIES`),
the skill package (:func:`routing.tree.registry.register_skill_package`) and the default robot
model (:func:`routing.robot_description.set_default_model_path`), and leaves here the
``"module:function"`` that does so (:func:`set_composer`). Processes the core starts itself
(the sweep's workers) call it first (:func:`compose_worker`), so they are wired the same way.
"""

from __future__ import annotations

import importlib

from routing.errors import ConfigError

_composer: str | None = None


def set_composer(spec: str | None) -> None:
    """Remember the ``"module:function"`` (no arguments) that wires this process."""
    global _composer
    _composer = spec


def composer() -> str | None:
    """The ``"module:function"`` given to :func:`set_composer`, or None."""
    return _composer


def compose_worker(spec: str | None) -> None:
    """Call the composer ``spec`` (``"module:function"``) in a worker process; None: nothing."""
    if spec is None:
        return
    module_name, _, func = spec.partition(":")
    if not module_name or not func:
        raise ConfigError(f"composer {spec!r}: expected 'module:function'")
    getattr(importlib.import_module(module_name), func)()
