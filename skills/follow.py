"""Following skills: FollowWhileHolding (the V slides along a held cable) and ShapeFollow.

FollowWhileHolding (paper Sec. III-C): the arm moves the V's bottom point along a direction
at a constant speed while the fingers keep the V with the constant grip force. With tactile
feedback (good contact estimates from the sensors):

- gripping angle: theta += rate dt when the marker shear exceeds ``shear_threshold_mm``,
  theta -= rate dt when the contact is not good enough for sensing, or (``close_below_mm``)
  when the sensed cable lies that far below the gel centre, towards the V's bottom (a round
  cable sits lower in a wider V); theta in [``theta_min_deg``, ``theta_max_deg``], the
  paper's [15, 50] deg by default;
- P control of the fingertips' rotation about H's X (in-plane cable angle, estimate rz) and
  H's Z (out-of-plane angle, estimate ry): R_adjust follows the estimated in-hand pose;
- the cable is lost after ``lost_timeout_s`` with no contact at all on either pad: FAILURE
  with a reason (contact that is only "not good enough" closes the V instead);
- at the end of the motion the cable must be in the grasp: a good estimate with contact on
  both pads within the last ``lost_timeout_s``, else FAILURE (one pad touching the cable,
  or something else, is not a held cable).

Without tactile feedback (``tactile: false`` or sensors that never report contact) the V
keeps its angle and R_adjust, open loop.
"""

from __future__ import annotations

import numpy as np
from py_trees.common import Status

from routing.backend import INDEX_TIP_FRAME
from routing.geometry import rot_z
from routing.tree.registry import Param, Port, SkillSpec, register_skill
from skills.base import ControlledSkill, unit
from skills.controller import MIN_GRASP_HEIGHT_M
from skills.held_grasp import GRASP_IN, GRASP_OUT, THETA_RANGE_ORDER, THETA_RANGE_PARAMS


def _tactile_step(skill, dt: float) -> None:
    """Shared tactile feedback of the following skills (see the module docstring)."""
    prm, ctl = skill.params, skill.ctl
    r = ctl.tactile()
    if r is None:
        return
    th_min, th_max = skill.theta_range
    est = r.estimate
    now = skill.backend.time_s()
    if est.good_contact or max(est.n_points) > 0:
        skill.t_good = now  # some contact: the cable is still at the pads
    if est.on_both_pads:
        skill.t_both = now  # a cable in the grasp
    theta_before = skill.theta
    shear = [float(np.linalg.norm(s)) for s in est.shear_mm if s is not None]
    if est.good_contact:
        # P control of R_adjust towards the in-hand pose: rz (in-plane, about sensor 0's z,
        # which is -X of H) and ry (out-of-plane, about sensor 0's y, which is +Z of H)
        ctl.rx_rad = float(np.clip(ctl.rx_rad - prm["kp_rx_1_s"] * float(est.pose[5]) * dt,
                                   -0.6, 0.6))
        ctl.rz_rad = float(np.clip(ctl.rz_rad + prm["kp_rz_1_s"] * float(est.pose[4]) * dt,
                                   -0.6, 0.6))
        low = prm["close_below_mm"] > 0.0 and float(est.pose[1]) * 1e3 < -prm["close_below_mm"]
        if low:  # a round cable sits lower in a wider V: this one is near the gels' bottom
            skill.theta = max(th_min, skill.theta - np.deg2rad(prm["theta_rate_deg_s"]) * dt)
        elif shear and max(shear) > prm["shear_threshold_mm"]:
            skill.theta = min(th_max, skill.theta + np.deg2rad(prm["theta_rate_deg_s"]) * dt)
    elif ctl.tactile_seen_contact:
        skill.theta = max(th_min, skill.theta - np.deg2rad(prm["theta_rate_deg_s"]) * dt)
    if r.new:
        # (time s, theta before/after rad, good, max shear mm, contact area mm^2,
        #  in-plane rz / out-of-plane ry rad (None without good contact), R_adjust rx rad)
        prm_t = ctl.estimator.params
        area = sum(est.n_points) * prm_t.pixel_area_mm2 * prm_t.point_stride_px ** 2
        skill.trace.append((now, theta_before, skill.theta, bool(est.good_contact),
                          max(shear) if shear else 0.0, float(area),
                          float(est.pose[5]) if est.good_contact else None,
                          float(est.pose[4]) if est.good_contact else None, ctl.rx_rad))


_FEEDBACK_PARAMS = (
    Param("tactile", "bool", default=True, doc="use the tactile feedback (off: open loop)"),
    *THETA_RANGE_PARAMS,
    Param("shear_threshold_mm", "float", unit="mm", default=0.3, min=0.0, max=5.0,
          doc="marker shear above which the gripping angle opens"),
    Param("theta_rate_deg_s", "float", unit="deg/s", default=10.0, min=0.0, max=100.0,
          doc="rate of gripping-angle changes"),
    Param("close_below_mm", "float", unit="mm", default=7.0, min=0.0, max=9.0,
          doc="close the V (instead of opening it on shear) while the estimated cable line "
              "lies more than this far below the gel centre (sensor 0's -y at x = 0, towards "
              "the V's bottom; the gel ends 9.3 mm below it); 0 = off (session 9: a stiff "
              "cable dragged round a curve kept the shear high and slid out of a V opened "
              "to 50 deg)"),
    Param("kp_rx_1_s", "float", unit="Hz", default=2.0, min=0.0, max=50.0,
          doc="P gain of the rotation about H's X (in-plane angle)"),
    Param("kp_rz_1_s", "float", unit="Hz", default=0.0, min=0.0, max=50.0,
          doc="P gain of the rotation about H's Z (out-of-plane angle); 0 by default: in "
              "sim the V keeps it within ~1 deg and the noisy estimate made it worse"),
    Param("lost_timeout_s", "float", unit="s", default=2.0, min=0.04, max=10.0,
          doc="FAILURE after this long without any contact (tactile on, sensors working)"),
)


@register_skill
class FollowWhileHolding(ControlledSkill):
    """Slide the V along the held cable: the arm moves, the fingers keep the V and F_grip."""

    SPEC = SkillSpec(
        name="FollowWhileHolding",
        doc="Move the V's bottom along a direction at a constant speed with the fingers in V "
            "and constant F_grip; tactile feedback adapts the gripping angle and the tips' "
            "rotation about H's X and Z; stops after distance_m or at target_m; fails when "
            "the cable is lost.",
        params=(
            Param("direction", "vector", length=3, default=[0.0, 1.0, 0.0],
                  doc="following direction in W (normalised)"),
            Param("speed_m_s", "float", unit="m/s", default=0.025, min=0.025, max=0.10,
                  doc="speed of the hand"),
            Param("distance_m", "float", unit="m", default=0.5, min=0.0, max=2.0,
                  doc="distance to move (ignored when target_m is given)"),
            Param("target_m", "vector", unit="m", length=3, default=[0.0, 0.0, 0.0],
                  doc="stop position of the V's bottom in W; [0, 0, 0] = use distance_m"),
            Param("f_grip_n", "float", unit="N", default=1.0, min=0.1, max=3.0,
                  doc="constant grip force at the V's bottom"),
            Param("theta_deg", "float", unit="deg", default=0.0, min=0.0, max=100.0,
                  doc="gripping angle; 0 = keep the current one (from ParallelToV)"),
            *_FEEDBACK_PARAMS,
        ),
        inputs=(GRASP_IN, Port("direction_in", "vector", required=False,
                     doc="following direction in W (overrides the parameter)"),),
        outputs=(Port("followed_m", "float", unit="m", doc="distance moved by the hand"),
                 Port("theta_out_deg", "float", unit="deg", doc="gripping angle at the end"),
                 GRASP_OUT),
        ordered=THETA_RANGE_ORDER,
    )

    def start(self) -> None:
        prm, ctl = self.params, self.ctl
        d = self.optional_input("direction_in")
        self.dir = unit(d if d is not None else prm["direction"], f"{self.name}.direction")
        self.p0 = ctl.grip_point_w.copy() if (ctl.grip_point_w is not None and ctl.mode == "v") \
            else ctl.bottom_w()
        target = np.asarray(prm["target_m"], dtype=float)
        if np.any(target != 0.0):
            delta = target - self.p0
            self.distance = float(max(0.0, delta @ self.dir))
        else:
            self.distance = prm["distance_m"]
        #: the gripping-angle range (rad)
        self.theta_range = (np.deg2rad(prm["theta_min_deg"]), np.deg2rad(prm["theta_max_deg"]))
        self.theta = np.deg2rad(prm["theta_deg"]) if prm["theta_deg"] > 0 else \
            float(np.clip(ctl.theta_rad, *self.theta_range))
        self.t_good = self.backend.time_s()
        self.t_both = self.backend.time_s()
        self.t_last = self.backend.time_s()
        self.s = 0.0
        #: per new tactile estimate, see _tactile_step (for tests and plots)
        self.trace: list[tuple] = []

    def update(self) -> Status:
        prm, ctl = self.params, self.ctl
        now = self.backend.time_s()
        dt = now - self.t_last
        self.t_last = now
        if prm["tactile"]:
            _tactile_step(self, dt)
            if ctl.tactile_seen_contact and now - self.t_good > prm["lost_timeout_s"]:
                self.feedback_message = (f"cable lost: no tactile contact on either pad for "
                                         f"{now - self.t_good:.2f} s after {self.s:.3f} m")
                self._set_output("followed_m", self.s)
                return Status.FAILURE
        self.s = min(self.distance, self.s + prm["speed_m_s"] * self.backend.control_period_s)
        ctl.command_v(self.p0 + self.s * self.dir, self.theta, prm["f_grip_n"])
        self._set_output("followed_m", self.s)
        self._set_output("theta_out_deg", float(np.rad2deg(self.theta)))
        self.feedback_message = f"{self.s:.3f} / {self.distance:.3f} m"
        if self.s >= self.distance:
            if (prm["tactile"] and ctl.tactile_seen_contact
                    and now - self.t_both > prm["lost_timeout_s"]):
                self.feedback_message = (
                    f"cable not held at the end of the follow ({self.s:.3f} m): no good "
                    f"contact on both pads for {now - self.t_both:.2f} s")
                return Status.FAILURE
            return Status.SUCCESS
        return Status.RUNNING


@register_skill
class ShapeFollow(ControlledSkill):
    """Move along a cable whose two ends are fixed, steered by the in-hand pose estimate."""

    SPEC = SkillSpec(
        name="ShapeFollow",
        doc="With both cable ends fixed, slide the lightly closed fingers along the cable: "
            "each step moves along the estimated cable axis (in W) and re-centres the "
            "fingers on the estimated cable point, rotating the tips about the axis "
            "normal (global-rotation IK); succeeds within end_tolerance_m of end_m.",
        params=(
            Param("end_m", "vector", unit="m", length=3, doc="other fixed end in W"),
            Param("end_tolerance_m", "float", unit="m", default=0.03, min=0.005, max=0.2,
                  doc="success distance from end_m"),
            Param("speed_m_s", "float", unit="m/s", default=0.02, min=0.005, max=0.10,
                  doc="speed along the cable"),
            Param("gap_m", "float", unit="m", default=0.004, min=0.0, max=0.03,
                  doc="gel gap (about the cable diameter)"),
            Param("f_grip_n", "float", unit="N", default=0.3, min=0.0, max=3.0,
                  doc="light grip force"),
            Param("kp_centre_1_s", "float", unit="Hz", default=3.0, min=0.0, max=50.0,
                  doc="P gain re-centring the fingers on the cable"),
            Param("kp_yaw_1_s", "float", unit="Hz", default=2.0, min=0.0, max=50.0,
                  doc="P gain turning the hand to the cable direction"),
            Param("lost_timeout_s", "float", unit="s", default=0.5, min=0.04, max=10.0,
                  doc="FAILURE after this long without any tactile contact on either pad"),
            Param("estimate_timeout_s", "float", unit="s", default=2.0, min=0.04, max=10.0,
                  doc="FAILURE after this long without a good estimate while a pad still "
                      "touches the cable (meanwhile the hand heads for end_m)"),
            Param("max_time_s", "float", unit="s", default=120.0, min=1.0, max=3600.0,
                  doc="FAILURE after this long"),
            Param("min_height_m", "float", unit="m", default=MIN_GRASP_HEIGHT_M, min=0.0, max=0.5,
                  doc="lowest height of the grasp point (gel centres) in W: the fingertip "
                      "housings reach 20.6-21.5 mm below it and would land on the table "
                      "(top at z = 0) following a cable that sags towards it; a cable "
                      "running lower leaves the pads (FAILURE 'cable lost ... below the "
                      "lowest grasp height')"),
        ),
        outputs=(Port("followed_m", "float", unit="m", doc="path length moved"), GRASP_OUT),
    )

    def start(self) -> None:
        ctl = self.ctl
        self.centre = ctl.centre_w()
        self.yaw = 0.0
        self.t_good = self.backend.time_s()
        self.t_last = self.backend.time_s()
        self.s = 0.0
        self.end = np.asarray(self.params["end_m"], dtype=float)
        #: how far (m) the last good estimate put the cable below the gel centres when the
        #: grasp point was held at min_height_m then; None when it was not held there
        self.below_floor_m: float | None = None
        self.t_contact = self.t_good   # last reading with contact points on a pad (s)

    def update(self) -> Status:
        prm, ctl = self.params, self.ctl
        now = self.backend.time_s()
        dt = now - self.t_last
        self.t_last = now
        r = ctl.tactile()
        to_end = self.end - self.centre
        if np.linalg.norm(to_end[:2]) <= prm["end_tolerance_m"]:
            self._set_output("followed_m", self.s)
            return Status.SUCCESS
        if self.elapsed_s() > prm["max_time_s"]:
            self.feedback_message = "time limit"
            return Status.FAILURE
        axis_w = None
        if r is not None and max(r.estimate.n_points) > 0:
            self.t_contact = now
        if r is not None and r.estimate.good_contact:
            self.t_good = now
            T0 = ctl.fk()[INDEX_TIP_FRAME]
            axis_w = T0[:3, :3] @ np.asarray(r.estimate.axis, dtype=float)
            p_w = T0[:3, :3] @ np.asarray(r.estimate.point, dtype=float) + T0[:3, 3]
            err = p_w - ctl.centre_w()
            self.below_floor_m = (float(-err[2]) if self.centre[2] <= prm["min_height_m"]
                                  else None)
            err -= (err @ axis_w) * axis_w
            self.centre = self.centre + prm["kp_centre_1_s"] * dt * err
        elif ((no_contact := now - self.t_contact > prm["lost_timeout_s"])
              or now - self.t_good > prm["estimate_timeout_s"]):
            self.feedback_message = (
                f"cable lost (no tactile contact for {now - self.t_contact:.2f} s)" if no_contact
                else f"cable lost (no good tactile estimate for {now - self.t_good:.2f} s)")
            if self.below_floor_m is not None and self.below_floor_m > 0.0:
                self.feedback_message += (
                    f": it ran below the lowest grasp height (min_height_m "
                    f"{prm['min_height_m']:g} m; last contact "
                    f"{self.below_floor_m * 1e3:.1f} mm below the gel centres)")
            self._set_output("followed_m", self.s)
            return Status.FAILURE
        if axis_w is None:
            axis_w = unit(to_end, "ShapeFollow direction")
        if axis_w @ to_end < 0:
            axis_w = -axis_w
        step = prm["speed_m_s"] * self.backend.control_period_s
        self.centre = self.centre + step * axis_w
        self.centre[2] = max(self.centre[2], prm["min_height_m"])
        self.s += step
        # turn the hand about W's z so that the pads' x axes follow the cable (the pads' x
        # is along W's y at yaw 0)
        yaw_goal = float(np.arctan2(-axis_w[0], axis_w[1]))
        self.yaw += float(np.clip(yaw_goal - self.yaw, -1, 1)) * prm["kp_yaw_1_s"] * dt
        ctl.hand_rot_w = rot_z(self.yaw)
        ctl.command_parallel(self.centre, prm["gap_m"], prm["f_grip_n"])
        self._set_output("followed_m", self.s)
        return Status.RUNNING
