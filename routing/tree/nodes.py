"""Runtime nodes of the tree language: :class:`SimTimeout` (a timeout on the backend's clock)
and :class:`Guard` (a blackboard condition ``key OP value``)."""

from __future__ import annotations

import json
from typing import Any

import py_trees
from py_trees.common import Status
from py_trees.ports import PortsMixin

from routing.errors import ConfigError, choices
from routing.tree.criteria import _compare
from routing.tree.schema import (
    GUARD_OPS,
)


class SimTimeout(py_trees.decorators.Timeout):
    """py_trees' Timeout on the backend's clock (simulated time in sim).

    Uses ``backend.time_s()`` from ``setup(backend=...)``; wall-clock time without one.
    """

    def setup(self, **kwargs: Any) -> None:
        backend = kwargs.get("backend")
        self._clock = backend.time_s if backend is not None else None

    def _now(self) -> float:
        clock = getattr(self, "_clock", None)
        if clock is None:
            import time
            return time.monotonic()
        return float(clock())

    def initialise(self) -> None:
        self.finish_time = self._now() + self.duration
        self.feedback_message = ""

    def update(self) -> Status:
        now = self._now()
        if self.decorated.status == Status.RUNNING and now > self.finish_time - 1e-12:
            self.feedback_message = f"timed out after {self.duration:g} s"
            self.decorated.stop(Status.INVALID)
            return Status.FAILURE
        return self.decorated.status


class Guard(PortsMixin, py_trees.decorators.EternalGuard, register=False):
    """py_trees' EternalGuard with a blackboard condition ``key OP value``.

    ``key`` is an absolute blackboard key, ``op`` one of :data:`GUARD_OPS`, ``value`` the
    JSON text of the literal compared with. A missing key means the condition fails.
    """

    INPUT_PORTS: dict = {}
    OUTPUT_PORTS: dict = {}

    def __init__(self, name: str, child: py_trees.behaviour.Behaviour, key: str,
                 op: str = "truthy", value: str = "null",
                 behaviour_class_name: str | None = None) -> None:
        if op not in GUARD_OPS:
            raise ConfigError(f"guard {name}: unknown op {op!r}; {choices(GUARD_OPS)}")
        self.key = key
        self.op = op
        self.value_json = value
        self.value = json.loads(value)
        super().__init__(name=name, child=child, condition=self._holds, blackboard_keys=[key],
                         behaviour_class_name=behaviour_class_name or "Guard")

    def _holds(self) -> bool:
        bb = py_trees.blackboard.Blackboard
        if not bb.exists(self.key):
            return False
        actual = bb.get(self.key)
        try:
            return bool(_compare(actual, self.op, self.value))
        except Exception:  # noqa: BLE001 - incomparable (e.g. an array): does not hold
            return False
