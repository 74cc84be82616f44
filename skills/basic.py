"""Small leaves: MoveTo, OpenHand, Wait, and the InContact / CableLost conditions."""

from __future__ import annotations

import numpy as np
from py_trees.common import Status

from routing.errors import ConfigError
from routing.ik.experiments import INITIAL_Q_RAD
from routing.tree.registry import Param, SkillSpec, register_skill
from skills.base import ControlledSkill, Line
from skills.held_grasp import GRASP_IN_OPTIONAL, GRASP_OUT

#: Named joint configurations (ROBOT_JOINT_NAMES order, rad).
NAMED_Q_RAD: dict[str, np.ndarray] = {"home": np.asarray(INITIAL_Q_RAD, dtype=float)}


@register_skill
class MoveTo(ControlledSkill):
    """Move to a named joint pose, or move the held grasp point to a position."""

    SPEC = SkillSpec(
        name="MoveTo",
        doc="pose 'home': interpolate all joints to the paper's initial configuration. "
            "pose 'point': move the grasp point (V bottom or gel centre, whichever is held) "
            "in a straight line to position_m at speed_m_s, keeping the grasp.",
        params=(
            Param("pose", "str", default="point", choices=("home", "point"),
                  doc="named pose or 'point'"),
            Param("position_m", "vector", unit="m", length=3, default=[0.45, 0.0, 0.15],
                  doc="goal of the grasp point in W (pose 'point')"),
            Param("speed_m_s", "float", unit="m/s", default=0.1, min=0.005, max=0.5,
                  doc="straight-line speed (pose 'point')"),
            Param("duration_s", "float", unit="s", default=2.0, min=0.1, max=30.0,
                  doc="joint interpolation time (named poses)"),
        ),
        inputs=(GRASP_IN_OPTIONAL,),
        outputs=(GRASP_OUT,),
    )

    def start(self) -> None:
        ctl = self.ctl
        if self.params["pose"] == "point":
            if ctl.grip_point_w is None:
                ctl.grip_point_w = ctl.centre_w(ctl.q_target_rad)
                ctl.mode = "parallel"
                ctl.gap_m = ctl.gel_gap_m(ctl.q_target_rad)
            self.path = Line(ctl.grip_point_w, self.params["position_m"], self.params["speed_m_s"])
            self.unreachable = _reach_residual(ctl, self.params["position_m"])
        else:
            if self.params["pose"] not in NAMED_Q_RAD:
                raise ConfigError(f"MoveTo.pose: unknown pose {self.params['pose']!r}; valid: "
                                  f"{', '.join(sorted(NAMED_Q_RAD))}, point")
            self.q0 = ctl.q_target_rad.copy()
            self.q1 = NAMED_Q_RAD[self.params["pose"]]

    def update(self) -> Status:
        ctl = self.ctl
        t = self.elapsed_s() + self.backend.control_period_s
        if self.params["pose"] == "point":
            if self.unreachable is not None:
                self.feedback_message = self.unreachable
                return Status.FAILURE
            p = self.path.at(t)
            if ctl.mode == "v":
                ctl.command_v(p, ctl.theta_rad)
            else:
                ctl.command_parallel(p, ctl.gap_m)
            return Status.SUCCESS if self.path.done(t - 0.2) else Status.RUNNING
        u = min(1.0, t / self.params["duration_s"])
        u = 0.5 - 0.5 * np.cos(np.pi * u)
        ctl.grip_point_w = None
        ctl.send(self.q0 + u * (self.q1 - self.q0), 0.0)
        return Status.SUCCESS if t >= self.params["duration_s"] + 0.2 else Status.RUNNING


#: A goal the IK cannot bring the grasp point closer to than this is unreachable, m.
REACH_TOLERANCE_M = 0.01


def _reach_residual(ctl, goal_w: np.ndarray) -> str | None:
    """None when the arm can put the held grasp point at ``goal_w`` (W, m); else the reason
    with the IK's residual (a full solve at the goal, warm-started from the current target)."""
    goal = np.asarray(goal_w, dtype=float)
    if ctl.mode == "v":
        q = ctl.solve(ctl.v_objectives(goal, ctl.hand_rot_w, ctl.theta_rad, ctl.rx_rad,
                                       ctl.rz_rad), max_iter=200)
        reached = ctl.bottom_w(q)
    else:
        q = ctl.solve(ctl.parallel_objectives(goal, ctl.hand_rot_w, ctl.gap_m, ctl.rx_rad,
                                              ctl.rz_rad), max_iter=200)
        reached = ctl.centre_w(q)
    residual = float(np.linalg.norm(reached - goal))
    if residual <= REACH_TOLERANCE_M:
        return None
    return (f"target position_m {np.round(goal, 4).tolist()} is out of the arm's reach: the "
            f"best IK solution puts the grasp point {residual:.3f} m from it (residual; "
            f"tolerance {REACH_TOLERANCE_M} m), at {np.round(reached, 3).tolist()}")


@register_skill
class OpenHand(ControlledSkill):
    """Release the cable: open the fingers to a gap, no grip force."""

    SPEC = SkillSpec(
        name="OpenHand",
        doc="Open the fingers in parallel to gap_m around the current grip centre, with no "
            "grip force; the arm holds still.",
        params=(
            Param("gap_m", "float", unit="m", default=0.035, min=0.0, max=0.06,
                  doc="gap between the gel centres"),
            Param("duration_s", "float", unit="s", default=0.5, min=0.05, max=10.0,
                  doc="opening time"),
        ),
        inputs=(GRASP_IN_OPTIONAL,),
        outputs=(GRASP_OUT,),
    )

    def start(self) -> None:
        self.centre = self.ctl.centre_w(self.ctl.q_target_rad)
        self.gap0 = self.ctl.gel_gap_m()
        self.ctl.reset_tactile()

    def update(self) -> Status:
        u = min(1.0, self.elapsed_s() / self.params["duration_s"])
        self.ctl.command_parallel(self.centre, self.gap0 + u * (self.params["gap_m"] - self.gap0),
                                  0.0)
        return Status.SUCCESS if u >= 1.0 else Status.RUNNING


@register_skill
class Wait(ControlledSkill):
    """Hold the current grasp for a time."""

    SPEC = SkillSpec(
        name="Wait",
        doc="Keep sending the held grasp for duration_s.",
        params=(Param("duration_s", "float", unit="s", default=0.5, min=0.0, max=600.0,
                      doc="time to wait"),),
        inputs=(GRASP_IN_OPTIONAL,),
    )

    def update(self) -> Status:
        self.ctl.hold()
        return Status.SUCCESS if self.elapsed_s() >= self.params["duration_s"] else Status.RUNNING


def _in_contact(ctl, min_gap_m: float, max_gap_m: float) -> tuple[bool, str]:
    r = ctl.tactile()
    if ctl.tactile_seen_contact and r is not None:
        return bool(r.estimate.good_contact), (r.estimate.reason or "good tactile contact")
    if ctl.mode == "v":
        # proprioception cannot see a cable in the V; assume held while the V is closed
        gap = ctl.bottoms_gap_m()
        return gap <= max_gap_m, f"V bottoms {gap * 1e3:.1f} mm apart (no tactile contact data)"
    gap = ctl.gel_gap_m()
    ok = min_gap_m <= gap <= max_gap_m
    return ok, f"gel gap {gap * 1e3:.1f} mm (no tactile contact data)"


_CONTACT_PARAMS = (
    Param("min_gap_m", "float", unit="m", default=0.0015, min=0.0, max=0.03,
          doc="without tactile data: smallest gel gap that means a cable is held"),
    Param("max_gap_m", "float", unit="m", default=0.012, min=0.001, max=0.05,
          doc="without tactile data: largest gel (or V bottom) gap that means it is held"),
)


@register_skill
class InContact(ControlledSkill):
    """Condition: SUCCESS while both sensors have good contact with the cable."""

    SPEC = SkillSpec(
        name="InContact",
        doc="SUCCESS when the tactile estimate reports good contact on both pads (without "
            "tactile data: the measured finger gap says something is held), else FAILURE.",
        params=_CONTACT_PARAMS,
        ordered=(("min_gap_m", "max_gap_m"),),
    )

    def update(self) -> Status:
        ok, why = _in_contact(self.ctl, self.params["min_gap_m"], self.params["max_gap_m"])
        self.feedback_message = why
        return Status.SUCCESS if ok else Status.FAILURE


@register_skill
class CableLost(ControlledSkill):
    """Condition: SUCCESS when the cable has been lost (no contact for a while)."""

    SPEC = SkillSpec(
        name="CableLost",
        doc="SUCCESS once InContact has been false for at least for_s; else FAILURE.",
        params=(*_CONTACT_PARAMS,
                Param("for_s", "float", unit="s", default=0.2, min=0.0, max=10.0,
                      doc="how long contact must be missing")),
        ordered=(("min_gap_m", "max_gap_m"),),
    )

    def start(self) -> None:
        self.t_ok = self.backend.time_s()

    def update(self) -> Status:
        ok, why = _in_contact(self.ctl, self.params["min_gap_m"], self.params["max_gap_m"])
        now = self.backend.time_s()
        if ok:
            self.t_ok = now
        self.feedback_message = why
        return Status.SUCCESS if now - self.t_ok >= self.params["for_s"] else Status.FAILURE
