"""Shared pieces of the skills: the controller-owning base class and straight-line motions."""

from __future__ import annotations

import numpy as np
import py_trees

from routing.errors import ConfigError
from routing.tree.registry import Skill
from skills.controller import ArmHandController, controller_for


class ControlledSkill(Skill):
    """A skill that drives the robot through the backend's shared :class:`ArmHandController`.

    ``self.ctl`` is set in ``initialise``; ``self.t0_s`` is the backend time of activation.
    A skill with the input port ``grasp_in`` (:mod:`skills.held_grasp`) takes the held grasp
    from it before ``start``; one with the output port ``grasp_out`` writes the grasp it
    leaves when it ends (any status). ``terminate`` keeps the hand safe: it re-sends the
    held grasp (the fingers keep their grip force, the arm stops at its target), unless the
    subclass overrides ``safe_stop``.
    """

    ctl: ArmHandController

    def initialise(self) -> None:
        if self.backend is None:
            raise ConfigError(f"skill {self.name}: no backend (setup(backend=...) not called)")
        self.ctl = controller_for(self.backend)
        self.t0_s = self.backend.time_s()
        self.feedback_message = ""
        self._take_grasp()
        self.start()

    def _take_grasp(self) -> None:
        port = self.SPEC.port("grasp_in")
        if port is None:
            return
        grasp = self.optional_input("grasp_in")
        if grasp is not None:
            self.ctl.take_grasp(grasp)
        elif port.required:
            raise ConfigError(f"skill {self.name}: no held grasp on its port grasp_in (key "
                              f"{self._get_blackboard_key('grasp_in')}): the skill that makes "
                              f"one has not run before it")

    def start(self) -> None:
        """Subclass hook called at activation."""

    def optional_input(self, port: str):
        """Value of an optional input port, None when nothing was written to it."""
        try:
            return self.get_input(port)
        except Exception:  # noqa: BLE001 - py_trees raises its own NoDataAvailable types
            return None

    def elapsed_s(self) -> float:
        """Backend time since activation, s."""
        return self.backend.time_s() - self.t0_s

    def terminate(self, new_status: py_trees.common.Status) -> None:
        if getattr(self, "ctl", None) is None:
            return
        if new_status == py_trees.common.Status.INVALID:
            self.safe_stop()
        if self.SPEC.port("grasp_out") is not None:
            self._set_output("grasp_out", self.ctl.held_grasp())

    def safe_stop(self) -> None:
        """Leave the hand safe when interrupted: stop the arm and hold the current grasp."""
        q = self.ctl.q_target_rad.copy()
        q[:6] = self.backend.arm_state().positions_rad
        self.ctl.send(q)


class Line:
    """Straight-line path from ``start`` to ``goal`` (W, m) at ``speed_m_s``."""

    def __init__(self, start: np.ndarray, goal: np.ndarray, speed_m_s: float) -> None:
        if speed_m_s <= 0:
            raise ConfigError(f"path speed must be > 0 m/s, got {speed_m_s}")
        self.start = np.asarray(start, dtype=float).copy()
        self.goal = np.asarray(goal, dtype=float).copy()
        self.length_m = float(np.linalg.norm(self.goal - self.start))
        self.duration_s = self.length_m / speed_m_s

    def at(self, t_s: float) -> np.ndarray:
        """Point at time ``t_s`` after the start (clamped to the goal)."""
        if self.duration_s <= 0:
            return self.goal.copy()
        u = min(max(t_s / self.duration_s, 0.0), 1.0)
        return self.start + u * (self.goal - self.start)

    def done(self, t_s: float) -> bool:
        return t_s >= self.duration_s


def unit(v: np.ndarray, what: str) -> np.ndarray:
    """``v`` normalised; ConfigError naming ``what`` for a zero vector."""
    v = np.asarray(v, dtype=float)
    n = float(np.linalg.norm(v))
    if not np.isfinite(n) or n < 1e-9:
        raise ConfigError(f"{what}: expected a non-zero direction [x, y, z], got {v.tolist()}")
    return v / n
