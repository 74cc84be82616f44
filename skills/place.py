"""PlaceOnFixture: carry the rigidly grasped cable to a clip and press it into the slot."""

from __future__ import annotations

import numpy as np
from py_trees.common import Status

from routing.tree.registry import Param, SkillSpec, register_skill
from skills.base import ControlledSkill, Line


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rx(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


@register_skill
class PlaceOnFixture(ControlledSkill):
    """Carry the cable (rigid parallel grasp) over a clip, tilt it down into the slot, press."""

    SPEC = SkillSpec(
        name="PlaceOnFixture",
        doc="With a rigid grasp (VToParallel), move the grasp point to offset_m beyond the "
            "clip along the slot direction at carry height with the pads turned along the slot, "
            "lower to press_height_m (optionally rolling the hand by tilt_deg about H's X), "
            "hold for press_s. Known limit: does not seat the cable in the sim's lipped "
            "table clips (docs/skills.md).",
        params=(
            Param("fixture_m", "vector", unit="m", length=3, doc="slot centre of the clip in W"),
            Param("slot_direction", "vector", length=3, default=[0.0, 1.0, 0.0],
                  doc="direction of the slot in W, pointing from the clip to the grasp"),
            Param("offset_m", "float", unit="m", default=0.03, min=0.0, max=0.2,
                  doc="grasp point beyond the clip along slot_direction"),
            Param("carry_height_m", "float", unit="m", default=0.06, min=0.02, max=0.3,
                  doc="height of the grasp point while carrying"),
            Param("press_height_m", "float", unit="m", default=0.026, min=0.0, max=0.2,
                  doc="height of the grasp point when pressing"),
            Param("tilt_deg", "float", unit="deg", default=0.0, min=-60.0, max=60.0,
                  doc="roll of the hand about H's X while lowering (cable end down)"),
            Param("speed_m_s", "float", unit="m/s", default=0.08, min=0.005, max=0.3,
                  doc="carry speed"),
            Param("press_s", "float", unit="s", default=0.5, min=0.0, max=10.0,
                  doc="time holding the press"),
            Param("retreat_m", "float", unit="m", default=0.02, min=0.0, max=0.2,
                  doc="lift of the grasp point after pressing"),
        ),
    )

    def start(self) -> None:
        prm, ctl = self.params, self.ctl
        d = np.asarray(prm["slot_direction"], dtype=float)
        d = d / max(np.linalg.norm(d), 1e-9)
        fx = np.asarray(prm["fixture_m"], dtype=float)
        above = fx + prm["offset_m"] * d
        self.above = np.array([above[0], above[1], prm["carry_height_m"]])
        self.press = np.array([above[0], above[1], prm["press_height_m"]])
        p0 = ctl.grip_point_w if ctl.grip_point_w is not None else ctl.centre_w()
        self.lines = [Line(p0, self.above, prm["speed_m_s"]),
                      Line(self.above, self.press, 0.5 * prm["speed_m_s"])]
        self.retreat = self.press + np.array([0.0, 0.0, prm["retreat_m"]])
        self.k = 0
        self.t_seg = self.backend.time_s()
        # the pads' x axes (the held cable) along the slot: H's yaw = slot yaw - 90 deg
        self.R0 = ctl.hand_rot_w.copy()
        self.yaw = float(np.arctan2(d[1], d[0]) - np.pi / 2)

    def update(self) -> Status:
        prm, ctl = self.params, self.ctl
        t = self.backend.time_s() - self.t_seg + self.backend.control_period_s
        if self.k < len(self.lines):
            line = self.lines[self.k]
            u = min(1.0, t / max(line.duration_s, 1e-6))
            if self.k == 0:
                ctl.hand_rot_w = _rz(u * self.yaw)
            else:
                ctl.hand_rot_w = _rz(self.yaw) @ _rx(u * np.deg2rad(prm["tilt_deg"]))
            ctl.command_parallel(line.at(t), ctl.gap_m)
            if line.done(t):
                self.k += 1
                self.t_seg = self.backend.time_s()
            return Status.RUNNING
        if t < prm["press_s"]:
            ctl.hold()
            return Status.RUNNING
        # retreat straight up
        u = min(1.0, (t - prm["press_s"]) / max(prm["retreat_m"] / (0.5 * prm["speed_m_s"]), 1e-6))
        ctl.command_parallel(self.press + u * (self.retreat - self.press), ctl.gap_m)
        return Status.SUCCESS if u >= 1.0 else Status.RUNNING
