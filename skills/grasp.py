"""Grasping skills: RobustGrasp (parallel), ParallelToV (open the V), VToParallel (rigid grasp).

Contact is judged from the tactile estimate when the sensors deliver good contact (with
contact on both pads the gap must lie in [``min_gap_tactile_m``, ``max_gap_m``]: a soft
cable may be squeezed thinner than ``min_gap_m``); when they never do (e.g. the
simulation's placeholder sensors), from
proprioception: the measured gap between the gel centres after closing with the grip force
(FK of the measured finger joints) is between ``min_gap_m`` and ``max_gap_m``, i.e.
something holds the fingers apart.
"""

from __future__ import annotations

import numpy as np
from py_trees.common import Status

from routing.tree.registry import Param, Port, SkillSpec, register_skill
from skills.base import ControlledSkill, Line
from skills.controller import CENTRE_IN_TIP, MIN_GRASP_HEIGHT_M, V_POINT_IN_TIP
from skills.held_grasp import GRASP_IN, GRASP_OUT, THETA_RANGE_ORDER, THETA_RANGE_PARAMS


@register_skill
class RobustGrasp(ControlledSkill):
    """Grasp the cable near a point under a few cm of position uncertainty."""

    SPEC = SkillSpec(
        name="RobustGrasp",
        doc="Move the open parallel fingers above a guessed cable point, descend so the cable "
            "is between the gels, close with the grip force until contact (tactile: a good "
            "estimate while settling, the last settle_s; else proprioceptive gap), re-centre "
            "the hand on the cable (and, when the estimate puts the cable more than "
            "recentre_mm from the gel centre along the gels, open, move there and close "
            "again, once). When a close misses, open, lift by search_lift_m and try "
            "again: first search_drop_m below the guess (a limp cable sags below it), then "
            "+1, -1, +2, -2, ... x search_step_m from the guess along the fingers' closing "
            "direction (search_tries closes more at most).",
        params=(
            Param("point_m", "vector", unit="m", length=3, default=[0.40, -0.41, 0.05],
                  doc="guessed cable point in W (the gel centres are brought there)"),
            Param("open_gap_m", "float", unit="m", default=0.035, min=0.01, max=0.06,
                  doc="gap between the gel centres while approaching"),
            Param("approach_height_m", "float", unit="m", default=0.06, min=0.0, max=0.3,
                  doc="start of the descent above the point"),
            Param("move_speed_m_s", "float", unit="m/s", default=0.2, min=0.01, max=0.5,
                  doc="speed to the approach point"),
            Param("descend_speed_m_s", "float", unit="m/s", default=0.05, min=0.005, max=0.2,
                  doc="descent speed"),
            Param("close_speed_m_s", "float", unit="m/s", default=0.03, min=0.002, max=0.2,
                  doc="closing speed of the gap"),
            Param("f_grip_n", "float", unit="N", default=1.0, min=0.1, max=3.0,
                  doc="grip force while closing and holding"),
            Param("min_gap_m", "float", unit="m", default=0.001, min=0.0, max=0.03,
                  doc="proprioceptive contact: smallest gap that means a cable is held (the "
                      "bare gels meet at 0.8 mm, a 3 mm rope squeezed at 1 N reads 1.2-1.5 "
                      "mm)"),
            Param("min_gap_tactile_m", "float", unit="m", default=0.001, min=0.0, max=0.03,
                  doc="least gel gap when the tactile estimate reports good contact with "
                      "points on both pads (a squeezed soft cable: rope 1.21-6.8 mm in 26 "
                      "sweep grasps; the bare gels touching each other: 0.8-0.9 mm, and "
                      "the estimate may still see contact on both pads)"),
            Param("max_gap_m", "float", unit="m", default=0.012, min=0.001, max=0.05,
                  doc="proprioceptive contact: largest gap that means the fingers closed on it"),
            Param("settle_s", "float", unit="s", default=0.4, min=0.0, max=5.0,
                  doc="wait after closing before judging contact"),
            Param("search_tries", "int", default=5, min=0, max=10,
                  doc="closes at other points after a miss (0: fail on the first miss)"),
            Param("search_drop_m", "float", unit="m", default=0.008, min=0.0, max=0.03,
                  doc="the first search point: this much below the guess (0: none)"),
            Param("search_step_m", "float", unit="m", default=0.015, min=0.002, max=0.05,
                  doc="spacing of the search points along the closing direction (the open "
                      "fingers catch a cable within about +-15 mm of their centre)"),
            Param("search_lift_m", "float", unit="m", default=0.03, min=0.005, max=0.3,
                  doc="lift between two closes (the fingertips clear the cable)"),
            Param("recentre_mm", "float", unit="mm", default=5.0, min=0.0, max=9.0,
                  doc="tactile re-centring: when the good estimate of the grasp puts the cable "
                      "more than this far from the gel centre along the gels (sensor 0's y; "
                      "the gel ends 9.3 mm from it), open, move the hand by that offset and "
                      "close again, once; 0 = off. (A rope sagging below the guess is caught "
                      "by the gels' lower edge and slides out of the V's bottom later.)"),
            Param("min_height_m", "float", unit="m", default=MIN_GRASP_HEIGHT_M, min=0.0,
                  max=0.5, doc="lowest grasp point (gel centres) in W for the re-centring: "
                               "the fingertip housings reach 20.6-21.5 mm below it"),
        ),
        inputs=(Port("point", "vector", unit="m", required=False,
                     doc="guessed cable point in W (overrides point_m)"),),
        outputs=(Port("grasp_point", "vector", unit="m", doc="re-centred grasp point in W"),
                 Port("gap_m", "float", unit="m", doc="gel gap after closing"),
                 Port("closes", "int", doc="closes it took to find the cable (1: the guess "
                      "was right; the re-centring close is not counted)"),
                 Port("recentred_mm", "float", unit="mm",
                      doc="offset of the cable from the gel centre (sensor 0's y) that the "
                          "re-centring corrected; 0 when none was needed"),
                 GRASP_OUT),
        ordered=(("min_gap_m", "max_gap_m"), ("min_gap_tactile_m", "max_gap_m")),
    )

    def start(self) -> None:
        p = self.optional_input("point")
        self.point = np.asarray(p if p is not None else self.params["point_m"], dtype=float)
        self.guess = self.point.copy()
        self.ctl.hand_rot_w = np.eye(3)
        #: closes done, and why each missed
        self.closes = 0
        self.misses: list[str] = []
        up = np.array([0.0, 0.0, self.params["approach_height_m"]])
        c0 = self.ctl.centre_w(self.ctl.q_target_rad)
        self.phase = "move"
        self.path = Line(c0, self.point + up, self.params["move_speed_m_s"])
        #: per new tactile estimate while settling after the close: good on both pads
        self.settle_frames: list[bool] = []
        #: the cable's offset (m, sensor 0's y) in the newest good estimate with contact on
        #: both pads while settling; None without one
        self.settle_offset_m: float | None = None
        #: the offset the re-centring corrected (m), None before it
        self.recentred_m: float | None = None
        self.recentre_close = False  # the close under way is the re-centring one
        self.t_phase = self.backend.time_s()

    def _next(self, phase: str) -> None:
        self.phase = phase
        self.t_phase = self.backend.time_s()

    def update(self) -> Status:
        prm, ctl = self.params, self.ctl
        t = self.backend.time_s() - self.t_phase
        if self.phase == "move":
            ctl.command_parallel(self.path.at(t + self.backend.control_period_s),
                                 prm["open_gap_m"], 0.0)
            if self.path.done(t) and t > self.path.duration_s + 0.2:
                self.path = Line(self.path.goal, self.point, prm["descend_speed_m_s"])
                self._next("descend")
        elif self.phase == "descend":
            ctl.command_parallel(self.path.at(t + self.backend.control_period_s), prm["open_gap_m"])
            if self.path.done(t) and t > self.path.duration_s + 0.1:
                self.settle_frames, self.settle_offset_m = [], None
                self._next("close")
        elif self.phase == "release":  # a miss: open again where the fingers closed
            if self._opened(self.point, t):
                up = np.array([0.0, 0.0, prm["search_lift_m"]])
                self.path = Line(self.point, self.point + up, prm["descend_speed_m_s"])
                self._next("lift")
        elif self.phase == "lift":
            ctl.command_parallel(self.path.at(t + self.backend.control_period_s),
                                 prm["open_gap_m"], 0.0)
            if self.path.done(t):
                self.point = self._search_point(len(self.misses))
                up = np.array([0.0, 0.0, prm["search_lift_m"]])
                self.path = Line(self.path.goal, self.point + up, prm["move_speed_m_s"])
                self._next("move")
        elif self.phase == "reopen":  # re-centring: open where the fingers hold the cable
            if self._opened(self.path.start, t):
                self._next("descend")
        elif self.phase == "close":
            gap = max(0.0, prm["open_gap_m"] - prm["close_speed_m_s"] * t)
            ctl.command_parallel(self.point, gap, prm["f_grip_n"])
            r = ctl.tactile()
            if gap <= 0.0 and r is not None and r.new:
                e = r.estimate
                self.settle_frames.append(e.on_both_pads)
                if e.on_both_pads and e.pose is not None:
                    self.settle_offset_m = float(e.pose[1])
            if gap <= 0.0 and t > prm["open_gap_m"] / prm["close_speed_m_s"] + prm["settle_s"]:
                if self.recentre_close:
                    self.recentre_close = False
                else:
                    self.closes += 1
                status = self._judge()
                if status == Status.SUCCESS and self._recentre():
                    return Status.RUNNING
                if status == Status.FAILURE and len(self.misses) < prm["search_tries"]:
                    self.misses.append(self.feedback_message)
                    self._next("release")
                    return Status.RUNNING
                if status == Status.FAILURE and self.misses:
                    self.feedback_message = (
                        f"no cable found: {self.closes} closes from the guess "
                        f"{np.round(self.guess, 4).tolist()} to +-"
                        f"{self._max_offset_m() * 1e3:.0f} mm along the closing direction; "
                        f"last: {self.feedback_message}")
                self._set_output("closes", self.closes)
                return status
        self.feedback_message = self.phase if not self.misses else \
            f"{self.phase} (search: close {self.closes + 1})"
        return Status.RUNNING

    def _opened(self, at_w: np.ndarray, t: float) -> bool:
        """Open the fingers around ``at_w`` (W, m) at twice the closing speed with no grip
        force, ``t`` s into the opening; True once open (the estimator's warm start then
        forgotten: the cable was let go)."""
        prm = self.params
        self.ctl.command_parallel(at_w, min(prm["open_gap_m"], 2.0 * prm["close_speed_m_s"] * t),
                                  0.0)
        if t <= 0.5 * prm["open_gap_m"] / prm["close_speed_m_s"] + 0.1:
            return False
        self.ctl.reset_tactile()
        return True

    def _recentre(self) -> bool:
        """After a successful close: start the re-centring when the sensed cable lies more
        than recentre_mm from the gel centre (once per grasp); True when it started."""
        prm, ctl = self.params, self.ctl
        off = self.settle_offset_m
        if (self.recentred_m is not None or prm["recentre_mm"] <= 0.0 or off is None
                or abs(off) * 1e3 <= prm["recentre_mm"]):
            self._set_output("recentred_mm", 0.0 if self.recentred_m is None
                             else self.recentred_m * 1e3)
            return False
        self.recentred_m = off
        self.recentre_close = True
        centre = ctl.centre_w()
        # the gel centre moved by the offset along sensor 0's y, in W
        shift_w = ctl.point_in_sensor0_to_w(np.array([0.0, off, 0.0])) - \
            ctl.point_in_sensor0_to_w(np.zeros(3))
        goal = centre + shift_w
        goal[2] = max(goal[2], prm["min_height_m"])
        self.point = goal
        self.path = Line(centre, goal, prm["descend_speed_m_s"])
        self._next("reopen")
        self.feedback_message = f"re-centring: cable {off * 1e3:+.1f} mm from the gel centre"
        return True

    def _search_point(self, k: int) -> np.ndarray:
        """The k-th search point (k >= 1): search_drop_m below the guess, then the guess
        moved +1, -1, +2, -2, ... steps along the fingers' closing direction in W."""
        drop = self.params["search_drop_m"]
        if drop > 0:
            if k == 1:
                return self.guess - np.array([0.0, 0.0, drop])
            k -= 1
        n = (k + 1) // 2
        sign = 1.0 if k % 2 == 1 else -1.0
        axis_w = self.ctl.hand_rot_w @ self.ctl.grip_axis_in_hand
        axis_w = axis_w - axis_w[2] * np.array([0.0, 0.0, 1.0])  # horizontal
        axis_w = axis_w / max(float(np.linalg.norm(axis_w)), 1e-9)
        return self.guess + sign * n * self.params["search_step_m"] * axis_w

    def _max_offset_m(self) -> float:
        lateral = len(self.misses) - (1 if self.params["search_drop_m"] > 0 else 0)
        return ((max(lateral, 0) + 1) // 2) * self.params["search_step_m"]

    def _judge(self) -> Status:
        prm, ctl = self.params, self.ctl
        gap = ctl.gel_gap_m()
        r = ctl.tactile()   # None before any estimate
        # judged over the settle window, not one frame: a single estimate without good
        # contact (a frame between two good ones) does not fail the grasp
        frames = self.settle_frames or ([] if r is None else [r.estimate.on_both_pads])
        # a cable between the gels presses both: "good" from one pad alone is the bare gels
        # touching each other (0 and 1226 points, 1.0 mm gap, measured beside the cable)
        tactile = None if not frames else any(frames)
        if tactile is False and (ctl.tactile_seen_contact or ctl.tactile_live):
            self.feedback_message = (f"tactile: no good contact on both pads after closing "
                                     f"({len(frames)} estimate(s) while settling)")
            return Status.FAILURE
        # good contact with points on both pads: a cable is there even when a soft one is
        # squeezed below min_gap_m (rope, 3 mm: 1.2 mm gap at 1 N). With no cable the bare
        # gels touch (0.8 mm gap) and the estimate can still say "good" from one pad alone
        # (0 and 1249 points), so both pads must see contact, and min_gap_tactile_m holds
        lower = min(prm["min_gap_tactile_m"], prm["min_gap_m"]) if tactile else prm["min_gap_m"]
        if not (lower <= gap <= prm["max_gap_m"]):
            self.feedback_message = (f"no cable between the fingers: gel gap {gap * 1e3:.1f} mm "
                                     f"outside [{lower * 1e3:.1f}, "
                                     f"{prm['max_gap_m'] * 1e3:.1f}] mm")
            return Status.FAILURE
        # re-centre: put the hand's grip centre where the fingers met the cable
        centre = ctl.centre_w()
        # the IK target gap = the measured one, so that only eq. (2) makes the grip force
        ctl.command_parallel(centre, gap, prm["f_grip_n"])
        self._set_output("grasp_point", centre)
        self._set_output("gap_m", gap)
        self.feedback_message = f"grasped, gap {gap * 1e3:.1f} mm"
        return Status.SUCCESS


@register_skill
class ParallelToV(ControlledSkill):
    """From the parallel grasp, open the gripping angle into the V until contact quality drops."""

    SPEC = SkillSpec(
        name="ParallelToV",
        doc="Paper Sec. III-C: start from the parallel grasp (gripping angle 0, the gels on the "
            "cable) and increase the gripping angle about the cable, the tips' bottoms closing "
            "until they meet (the V, then F_grip presses the bottoms together) and the V opening "
            "further until the contact quality drops (confirm_frames consecutive new tactile "
            "estimates without good contact on both pads: any sensor losing it ends the "
            "opening); keep the last angle with good contact, within "
            "[theta_min, theta_max]. Without tactile contact the angle goes to default_theta_deg.",
        params=(
            *THETA_RANGE_PARAMS,
            Param("default_theta_deg", "float", unit="deg", default=30.0, min=15.0, max=100.0,
                  doc="angle used when the sensors give no contact information"),
            Param("rate_deg_s", "float", unit="deg/s", default=20.0, min=1.0, max=200.0,
                  doc="opening rate of the gripping angle"),
            Param("confirm_frames", "int", default=2, min=1, max=10,
                  doc="consecutive new estimates without good contact that end the opening"),
            Param("f_grip_n", "float", unit="N", default=1.0, min=0.1, max=3.0,
                  doc="grip force (at the gel centres while the bottoms close, then at the "
                      "bottoms)"),
        ),
        inputs=(GRASP_IN,),
        outputs=(Port("theta_deg", "float", unit="deg", doc="initial gripping angle"), GRASP_OUT),
        ordered=THETA_RANGE_ORDER,
    )

    def start(self) -> None:
        ctl = self.ctl
        self.gap = max(ctl.gel_gap_m(), 1e-4)  # the parallel grasp: gels on the cable
        centre = ctl.centre_w()
        r = ctl.tactile()
        if r is not None and r.estimate.good_contact and r.estimate.pose is not None:
            # hinge the V about the cable where the sensors feel it (the axis at x = 0)
            centre = ctl.point_in_sensor0_to_w(np.asarray(r.estimate.pose[:3], dtype=float))
        self.up = ctl.up_w()
        self.h = float(-V_POINT_IN_TIP[1])  # bottom point below the gel centre, m
        self.centre = centre
        prm = self.params
        #: the gripping-angle range, the no-contact angle (rad) and the opening rate (rad/s)
        self.theta_range = (np.deg2rad(prm["theta_min_deg"]), np.deg2rad(prm["theta_max_deg"]))
        self.default_theta = np.deg2rad(prm["default_theta_deg"])
        self.rate_rad_s = np.deg2rad(prm["rate_deg_s"])
        self.theta = 0.0
        self.last_good: float | None = None
        self.bad_run = 0
        self.t_last = self.backend.time_s()
        self.adjust0 = (ctl.rx_rad, ctl.rz_rad)
        #: (backend time s, theta rad, bottoms gap m, good contact or None) per tick
        self.trace: list[tuple[float, float, float, bool | None]] = []
        self.final: float | None = None
        #: a frame captured back at the final angle had good contact within SETTLE_S
        self.settle_good: bool | None = None

    def _theta_at(self, t_s: float) -> float:
        """Commanded angle at backend time ``t_s`` (the last logged tick not after it)."""
        theta = 0.0
        for t, th, _, _ in self.trace:
            if t > t_s + 1e-9:
                break
            theta = th
        return theta

    def _bottoms_gap_m(self, theta: float) -> float:
        """Gap between the bottoms when the gels keep the parallel gap at the cable."""
        return max(0.0, self.gap - 2.0 * self.h * np.tan(0.5 * theta))

    def _command(self, theta: float, w_adjust: float) -> None:
        prm, ctl = self.params, self.ctl
        g = self._bottoms_gap_m(theta)
        # bottoms below the cable point along the tips' bisector; grip force at the gel
        # centres (on the cable) until the bottoms meet, then at the bottoms (the V)
        bottom = self.centre - self.h * np.cos(0.5 * theta) * self.up
        ctl.v_force_point = CENTRE_IN_TIP.copy() if g > 1e-4 else V_POINT_IN_TIP.copy()
        ctl.rx_rad = self.adjust0[0] * w_adjust
        ctl.rz_rad = self.adjust0[1] * w_adjust
        ctl.grip_point_w = bottom.copy()
        ctl.theta_rad = float(theta)
        q = ctl.solve(ctl.v_objectives(bottom, ctl.hand_rot_w, theta, ctl.rx_rad, ctl.rz_rad,
                                       bottoms_gap_m=g))
        ctl.send(q, prm["f_grip_n"], "v")

    def update(self) -> Status:
        prm, ctl = self.params, self.ctl
        now = self.backend.time_s()
        dt = now - self.t_last
        self.t_last = now
        r = ctl.tactile()
        sensing = ctl.tactile_seen_contact
        if self.final is not None:
            return self._settle(r, now)
        th_min = self.theta_range[0]
        goal = self.theta_range[1] if sensing else self.default_theta
        good = None
        if sensing and r is not None and r.new:
            # the paper: "increased until any tactile sensor loses contact with the DLO" (a
            # good estimate from one pad alone is a sensor that lost it)
            good = bool(r.estimate.good_contact and r.estimate.on_both_pads)
            if good:
                # the angle when the frame was captured (the frames are ~0.1 s old)
                self.last_good = self._theta_at(r.stamp_s)
                self.bad_run = 0
            else:
                self.bad_run += 1
                # quality dropped after the V was formed: keep the last angle with contact
                if (self.bad_run >= prm["confirm_frames"] and self.last_good is not None
                        and self._bottoms_gap_m(self.theta) <= 1e-4 and self.theta >= th_min):
                    return self._finish(self.last_good)
        self.trace.append((now, self.theta, self._bottoms_gap_m(self.theta), good))
        self.theta = min(goal, self.theta + self.rate_rad_s * dt)
        self._command(self.theta, max(0.0, 1.0 - self.elapsed_s() / 0.5))
        if self.theta >= goal - 1e-9 and self.elapsed_s() > 0.5:
            return self._finish(self.theta if not sensing or self.last_good is None
                                else self.last_good)
        return Status.RUNNING

    def _finish(self, theta: float) -> Status:
        """Go back to ``theta`` and wait for a frame captured there (``_settle``)."""
        theta = float(np.clip(theta, *self.theta_range))
        self.ctl.v_force_point = V_POINT_IN_TIP.copy()
        self.final = theta
        self.t_final = self.backend.time_s()
        self.bottom = self.centre - self.h * np.cos(0.5 * theta) * self.up
        self.ctl.command_v(self.bottom, theta, self.params["f_grip_n"], 0.0, 0.0)
        self._set_output("theta_deg", float(np.rad2deg(theta)))
        self.feedback_message = f"theta {np.rad2deg(theta):.1f} deg (settling)"
        if not self.ctl.tactile_seen_contact:
            return Status.SUCCESS
        return Status.RUNNING

    def _settle(self, r, now: float) -> Status:
        """Hold the final V until a frame captured after the return to it shows good contact
        again (the frames in flight still show the wider V), at most SETTLE_S."""
        final = self.final
        assert final is not None  # set by _finish before the settling starts
        self.ctl.command_v(self.bottom, final, self.params["f_grip_n"], 0.0, 0.0)
        seen = (r is not None and r.new and r.stamp_s >= self.t_final
                and bool(r.estimate.good_contact))
        if seen:
            self.settle_good = True
        elif now - self.t_final > self.SETTLE_S:
            self.settle_good = False
        if seen or now - self.t_final > self.SETTLE_S:
            self.feedback_message = f"theta {np.rad2deg(final):.1f} deg"
            return Status.SUCCESS
        return Status.RUNNING

    #: longest wait for good contact back at the final angle, s
    SETTLE_S = 0.5


@register_skill
class VToParallel(ControlledSkill):
    """Switch from following (V) to a rigid parallel grasp: gripping angle to 0, force up."""

    SPEC = SkillSpec(
        name="VToParallel",
        doc="Close the V into a parallel grasp around the cable (gripping angle to 0) and "
            "raise the grip force to f_rigid_n: the cable can no longer slide. Optionally "
            "narrow the V to narrow_deg first (about its bottoms).",
        params=(
            Param("f_rigid_n", "float", unit="N", default=1.2, min=0.5, max=3.0,
                  doc="grip force of the rigid grasp; the LEAP Hand's 350 mA Goal Current "
                      "(0.182 N m) lets the index give about 1.45 N in this grasp: more "
                      "saturates it and the cable drifts out of the pads"),
            Param("duration_s", "float", unit="s", default=0.6, min=0.05, max=5.0,
                  doc="time to close"),
            Param("settle_s", "float", unit="s", default=0.3, min=0.0, max=5.0,
                  doc="wait after closing"),
            Param("cable_diameter_m", "float", unit="m", default=0.004, min=0.0005, max=0.03,
                  doc="cable diameter, to find its height in the V"),
            Param("narrow_deg", "float", unit="deg", default=0.0, min=0.0, max=100.0,
                  doc="first narrow the V to this gripping angle about its bottoms over "
                      "narrow_s (only when it is wider): the walls lift the cable towards the "
                      "gel centres before the pads close on it; 0 = close at once"),
            Param("narrow_s", "float", unit="s", default=0.4, min=0.05, max=5.0,
                  doc="time of the narrowing"),
        ),
        inputs=(GRASP_IN,),
        outputs=(Port("grasp_point", "vector", unit="m", doc="rigid grasp point (gel centres) in W"),
                 GRASP_OUT),
    )

    def start(self) -> None:
        ctl = self.ctl
        #: (bottoms in W (m), gripping angle at the start (rad)) while narrowing, else None
        self.narrowing: tuple[np.ndarray, float] | None = None
        narrow = np.deg2rad(self.params["narrow_deg"])
        if narrow > 0.0 and ctl.theta_rad > narrow + 1e-6:
            self.narrowing = (ctl.bottom_w(), float(ctl.theta_rad))
            self.t_narrow = self.backend.time_s()
            return
        self._start_close()

    def _start_close(self) -> None:
        """The parallel grasp's centre and the closing's start gap from the V as it is now."""
        ctl = self.ctl
        self.t_close = self.backend.time_s()
        theta = max(ctl.theta_rad, np.deg2rad(5.0))
        up = ctl.up_w()
        bottom = ctl.bottom_w()
        r = 0.5 * self.params["cable_diameter_m"]
        h_cable = r / np.sin(0.5 * theta)  # cable axis above the V's apex
        h_centre = float(-V_POINT_IN_TIP[1])
        # keep the cable where it is: put the gel centres at the cable's height
        self.centre = bottom + min(h_cable, h_centre) * up
        self.gap0 = 2 * h_centre * np.tan(0.5 * theta)

    def update(self) -> Status:
        prm, ctl = self.params, self.ctl
        if self.narrowing is not None:
            bottom, theta0 = self.narrowing
            v = min(1.0, (self.backend.time_s() - self.t_narrow) / prm["narrow_s"])
            ctl.command_v(bottom, theta0 + v * (np.deg2rad(prm["narrow_deg"]) - theta0))
            if v >= 1.0:
                self.narrowing = None
                self._start_close()
            return Status.RUNNING
        elapsed = self.backend.time_s() - self.t_close
        u = min(1.0, elapsed / prm["duration_s"])
        f = ctl.f_grip_n + u * (prm["f_rigid_n"] - ctl.f_grip_n)
        d = prm["cable_diameter_m"]
        ctl.command_parallel(self.centre, d + (1 - u) * (self.gap0 - d), f)
        if elapsed >= prm["duration_s"] + prm["settle_s"]:
            ctl.command_parallel(self.centre, d, prm["f_rigid_n"])
            self._set_output("grasp_point", self.centre.copy())
            return Status.SUCCESS
        return Status.RUNNING
