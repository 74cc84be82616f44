"""PlaceOnFixture: carry the rigidly grasped cable to a clip, press it in, check the seat.

The press is eq. (2) on the fingers: on top of the IK's position targets, the finger joints
get ``kp^-1 J^T F`` for a downward force ``press_force_n`` at the gel centres (half each),
while the arm holds the press height. On the way the tips return to the hand's reference
orientation (the following's R_adjust would tilt them onto the clip).

Seat check (``check``), never ground truth:

- ``slip`` (default): lift up to ``retreat_m`` with the grip lowered to ``check_grip_n``
  and follow the cable's contact position along the fingers (mean of both pads' tactile
  contact points). A cable seated in the clip 3 cm away is held down and slides through the
  lightened grasp towards the fingertips: ``check_slide_mm`` of slide is "seated" and stops
  the lift (further on, a held cable slides out of the grasp); a cable lying on the clip or
  free comes up with the fingers. No contact on both pads at the press point means the
  cable is not in the grasp.
  Independent of the cable's bending stiffness (the side force below is not: a seated rope
  reads 0.07 N, a seated soft tube 0.07-0.48 N).
- ``side_force`` (used when the sensors never reported contact, e.g. blank frames):
  move ``check_m`` to the side of the slot and back; a seated cable holds the fingers back
  (``ArmHandController.hand_force_w``: the servo deflections, eq. 2 read backwards). When it
  says "not seated" the skill can search across the slot (``attempts`` > 1: lift
  ``retry_lift_m``, shift by 0, +s, -s, +2s, ..., press, check again; default 1, since more
  passed unseated cables in the randomized episodes; no retry after a reading below
  ``-check_min_n``: not the cable).

``pull_m`` > 0 draws the grasp along the slot after the press until the sensed pull reaches
``pull_force_n`` (a taut cable is pulled down into the clip; a limp one cannot be pushed)
and, with ``pull_return``, back to the press point. Measured numbers: docs/skills.md.
"""

from __future__ import annotations

import numpy as np
from py_trees.common import Status

from routing.force import force_offset_rad
from routing.geometry import rot_x, rot_z
from routing.tree.registry import Param, SkillSpec, register_skill
from skills.base import ControlledSkill, Line
from skills.controller import CENTRE_IN_TIP
from skills.held_grasp import GRASP_IN, GRASP_OUT

#: Duration (s) of the seat check's side move (out and back).
CHECK_S = 1.6
#: Hold (s) after the retreat lift before the slip check's last reading (a fresh frame);
#: also the window at the press's end in which the contact position before the lift is read.
SLIP_SETTLE_S = 0.3
#: Least contact points (subsampled) on each pad for the slip check's contact position.
SLIDE_MIN_POINTS = 20


@register_skill
class PlaceOnFixture(ControlledSkill):
    """Carry the cable (rigid parallel grasp) over a clip, tilt it down into the slot, press."""

    SPEC = SkillSpec(
        name="PlaceOnFixture",
        doc="With a rigid grasp (VToParallel), move the grasp point to offset_m beyond the "
            "clip along the slot direction at carry height with the pads turned along the slot, "
            "lower to press_height_m (optionally holding at dwell_height_m for dwell_s on "
            "the way; optionally rolling the hand by tilt_deg about H's X), "
            "hold for press_s, pressing down with press_force_n through the fingers (eq. 2); "
            "optionally draw pull_m along the slot and back (pull_return); "
            "then check the seat by sensing (check): slip = lift up to retreat_m with the "
            "grip lowered to check_grip_n; a seated cable is held down by the clip and its "
            "tactile contact position slides check_slide_mm towards the fingertips (the "
            "lift stops there); side_force (without tactile contact) "
            "= move check_m to the side of the slot and back, "
            "a seated cable holds the fingers back (force from the servo deflections); less "
            "than check_min_n is 'not seated': lift retry_lift_m, shift the press point across the "
            "slot by the next of +s, -s, +2s, -2s, ... (s = retry_step_m), lower, press and "
            "check again, up to attempts presses in all (no retry after a reading below "
            "-check_min_n: not the cable); FAILURE 'cable not seated' when all fail. Then "
            "lift retreat_m.",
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
            Param("dwell_height_m", "float", unit="m", default=0.0, min=0.0, max=0.2,
                  doc="on the way down, hold the grasp point at this height (clamped to "
                      "[press_height_m, carry_height_m]) for dwell_s before going on to "
                      "press_height_m: a snap-in clip's flaps close over a cable pressed in "
                      "at the seat, which a press below it would lever back out of the "
                      "open flaps (a limp rope bent over the clip's end)"),
            Param("dwell_s", "float", unit="s", default=0.0, min=0.0, max=10.0,
                  doc="time of the hold at dwell_height_m (0 = straight down to the press)"),
            Param("retreat_m", "float", unit="m", default=0.035, min=0.0, max=0.2,
                  doc="lift of the grasp point after pressing (slip check: at most this)"),
            Param("press_force_n", "float", unit="N", default=0.3, min=0.0, max=2.0,
                  doc="downward force added at the gel centres while lowering and pressing "
                      "(eq. 2, split over the two fingers)"),
            Param("check", "str", default="slip", choices=("slip", "side_force", "none"),
                  doc="seat check: slip (default) = the tactile contact position's slide "
                      "along the fingers during the retreat lift (a seated cable is held down by "
                      "the clip and slides towards the fingertips; side_force when the "
                      "sensors never reported contact, e.g. blank frames); side_force = the "
                      "servo-force side move (misses seated soft cables: docs/skills.md); none"),
            Param("check_slide_mm", "float", unit="mm", default=2.0, min=0.1, max=10.0,
                  doc="slip check: seated when the cable's tactile contact position (mean "
                      "of both pads' points, along the fingers) slides at least this far "
                      "towards the fingertips "
                      "during the lift; the lift stops there (a held cable would otherwise "
                      "slide out of the grasp)"),
            Param("lower_after_check", "bool", default=False,
                  doc="slip check passed: lower back to the press point (the held cable "
                      "slack again) before ending"),
            Param("check_grip_n", "float", unit="N", default=0.3, min=0.05, max=3.0,
                  doc="slip check: grip force during the lift, low enough that a seated "
                      "cable slides through the grasp instead of being pulled out of the clip"),
            Param("check_m", "float", unit="m", default=0.02, min=0.0, max=0.05,
                  doc="seat check: after the press move the grasp this far to the side of "
                      "the slot and back (1.6 s, static readings); 0 = no check"),
            Param("check_min_n", "float", unit="N", default=0.5, min=0.0, max=5.0,
                  doc="seat check: least sideways force (fingers' servo deflections) with "
                      "which a seated cable holds the fingers back; less is FAILURE"),
            Param("attempts", "int", default=1, min=1, max=9,
                  doc="presses in all (1 = no retry) while the seat check says not seated "
                      "(slip: lower back to the press point, press again, with the draw if "
                      "pull_on is retry; side_force: across the slot, and more than 1 can "
                      "pass an unseated cable, docs/skills.md)"),
            Param("retry_step_m", "float", unit="m", default=0.002, min=0.0, max=0.01,
                  doc="search step across the slot between attempts (0, +s, -s, +2s, ...)"),
            Param("retry_lift_m", "float", unit="m", default=0.01, min=0.0, max=0.05,
                  doc="lift of the grasp point before shifting for the next attempt"),
            Param("pull_m", "float", unit="m", default=0.0, min=0.0, max=0.1,
                  doc="after the press, draw the grasp up to this far along slot_direction "
                      "(away from the clip) at the press height, pressing on, until the "
                      "cable pulls back with pull_force_n: a taut cable is pulled down into "
                      "the clip (a limp one cannot be pushed); 0 = no pull"),
            Param("pull_force_n", "float", unit="N", default=0.8, min=0.05, max=5.0,
                  doc="sensed pull (servo deflections, eq. 2 backwards, along the slot) at "
                      "which the draw stops"),
            Param("pull_speed_m_s", "float", unit="m/s", default=0.02, min=0.002, max=0.1,
                  doc="speed of the draw"),
            Param("pull_on", "str", default="first", choices=("first", "retry"),
                  doc="draw (pull_m > 0) after every press (first) or only on the presses "
                      "after a failed slip check (retry: a stiff cable seated by the press "
                      "slides up through the grasp when drawn from below the clip)"),
            Param("pull_return", "bool", default=True,
                  doc="after the draw, move back to the press point at pull_speed_m_s (the "
                      "cable slack again, so that the seat check's lift reads the clip, not "
                      "the tension of the draw)"),
        ),
        inputs=(GRASP_IN,),
        outputs=(GRASP_OUT,),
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
        # carry, then down to the press (through the dwell point when there is a hold)
        stops = [self.above, self.press]
        if prm["dwell_s"] > 0.0:
            dwell_h = min(max(prm["dwell_height_m"], prm["press_height_m"]), prm["carry_height_m"])
            stops.insert(1, np.array([above[0], above[1], dwell_h]))
        self.lines = [Line(p0, self.above, prm["speed_m_s"])] + [
            Line(a, b, 0.5 * prm["speed_m_s"]) for a, b in zip(stops, stops[1:], strict=False)]
        #: hold (s) at the end of each approach line: dwell_s at the dwell point
        self.holds_s = [0.0] * len(self.lines)
        if prm["dwell_s"] > 0.0:
            self.holds_s[1] = float(prm["dwell_s"])
        self.k = 0
        self.t_seg = self.backend.time_s()
        self.rx0, self.rz0 = ctl.rx_rad, ctl.rz_rad   # R_adjust left by the following (rad)
        self.f_hold_n = ctl.f_grip_n   # the rigid grasp's grip force (N), back on a retry
        self.verdict = Status.RUNNING   # the slip check's verdict while lowering after it
        self.check_tare_n: np.ndarray | None = None
        self.side_force_n = 0.0
        self.side_read = False
        self.phase = "approach"
        self.attempt = 0
        self.press_w = self.press.copy()   # press point of the current attempt (W, m)
        #: (offset across the slot (m), sensed side force (N)) of each finished attempt
        self.attempt_log: list[tuple[float, float]] = []
        h = max(float(np.hypot(d[0], d[1])), 1e-9)
        self.slot_w = np.array([d[0], d[1], 0.0]) / h   # slot direction, horizontal (W)
        self.pulled = False
        self.pull_force_n = 0.0   # sensed pull at the end of the draw (N)
        self.pulled_m = 0.0       # length of the draw (m)
        self.side_w = np.array([-d[1], d[0], 0.0]) / h  # across the slot (W)
        # the pads' x axes (the held cable) along the slot: H's yaw = slot yaw - 90 deg
        self.yaw = float(np.arctan2(d[1], d[0]) - np.pi / 2)
        # the seat check actually used: the slip check needs sensors that have reported
        # contact in this run (blank frames, e.g. `--tactile off`: the side-force check)
        method = prm["check"]
        if method == "slip" and not ctl.tactile_seen_contact:
            method = "side_force"
        if method == "side_force" and prm["check_m"] <= 0.0:
            method = "none"
        self.method = method
        #: slip check: the contact position along the fingers (sensor 0's y, mm) at the
        #: press's end, its slide towards the fingertips during the lift (mm), and the lift
        #: done when it was read (m)
        self.line_before_mm: float | None = None
        self.slide_mm: float | None = None
        self.lifted_m = 0.0
        #: (estimate, its contact position) of the last estimate read: once per new frame
        self._line_of: tuple[object, float | None] = (None, None)

    def _press_offsets(self, q: np.ndarray, force_n: float) -> np.ndarray:
        """``q`` (14,) with eq. (2) finger offsets for ``force_n`` (N) straight down in W,
        half at each gel centre."""
        ctl = self.ctl
        if force_n <= 0.0:
            return q
        q = q.copy()
        state = ctl.kin.state(ctl.kin.to_model_q(q), jacobians=True)
        f = np.array([0.0, 0.0, -0.5 * force_n])
        for jac, sl in zip(ctl.finger_jacobians(state, CENTRE_IN_TIP),
                           (slice(6, 10), slice(10, 14)), strict=True):
            dq, _ = force_offset_rad(jac, f, ctl.kp, ctl.tau_max[sl.start - 6:sl.stop - 6])
            q[sl] += dq
        return q

    def _command(self, centre_w: np.ndarray, force_n: float,
                 f_grip_n: float | None = None) -> None:
        ctl = self.ctl
        ctl.grip_point_w = np.asarray(centre_w, dtype=float).copy()
        q = ctl.solve(ctl.parallel_objectives(ctl.grip_point_w, ctl.hand_rot_w, ctl.gap_m,
                                              ctl.rx_rad, ctl.rz_rad))
        ctl.send(self._press_offsets(q, force_n), f_grip_n, "parallel")

    def _offset_m(self, attempt: int) -> float:
        """Offset (m) across the slot of attempt ``attempt``: 0, +s, -s, +2s, -2s, ..."""
        k = (attempt + 1) // 2
        return (k if attempt % 2 else -k) * self.params["retry_step_m"] + 0.0

    def _next(self, phase: str) -> None:
        self.phase = phase
        self.t_seg = self.backend.time_s()

    def update(self) -> Status:
        prm, ctl = self.params, self.ctl
        t = self.backend.time_s() - self.t_seg + self.backend.control_period_s
        if self.phase == "approach":
            line = self.lines[self.k]
            u = min(1.0, t / max(line.duration_s, 1e-6))
            if self.k == 0:
                # carry: turn the pads along the slot and bring the tips back to the hand's
                # reference orientation (R_adjust -> identity: the following's corrections
                # tilt the fingertips, up to 34 deg, towards the clip they then land on)
                ctl.hand_rot_w = rot_z(u * self.yaw)
                ctl.command_parallel(line.at(t), ctl.gap_m, rx_rad=(1.0 - u) * self.rx0,
                                     rz_rad=(1.0 - u) * self.rz0)
            else:
                # the roll grows with the height lost over the whole descent (one or two lines)
                z0, z1 = self.above[2], self.press[2]
                down = float(np.clip((z0 - line.at(t)[2]) / max(z0 - z1, 1e-9), 0.0, 1.0))
                ctl.hand_rot_w = rot_z(self.yaw) @ rot_x(down * np.deg2rad(prm["tilt_deg"]))
                self._command(line.at(t), prm["press_force_n"])
            if line.done(t - self.holds_s[self.k]):
                self.k += 1
                self.t_seg = self.backend.time_s()
                if self.k >= len(self.lines):
                    self._next("press")
            return Status.RUNNING
        if self.phase == "retry":
            # lift, shift across the slot, lower (pressing while lowering, as the approach)
            line = self.lines[self.k]
            last = self.k == len(self.lines) - 1
            self._command(line.at(t), prm["press_force_n"] if last else 0.0, self.f_hold_n)
            if line.done(t):
                self.k += 1
                self.t_seg = self.backend.time_s()
                if self.k >= len(self.lines):
                    self._next("press")
            return Status.RUNNING
        if self.phase == "press":
            self._command(self.press_w, prm["press_force_n"])
            if self.method == "slip":
                ctl.tactile()   # keep the estimate fresh for the reading at the press's end
                if t >= prm["press_s"] - SLIP_SETTLE_S:
                    # the contact position: the newest one with both pads in contact
                    y = self._line_along_mm()
                    if y is not None:
                        self.line_before_mm = y
            if t >= prm["press_s"]:
                if (prm["pull_m"] > 0.0 and not self.pulled
                        and (prm["pull_on"] == "first" or self.attempt > 0)):
                    self.pulled = True
                    self.pull_tare_n = ctl.hand_force_w()
                    self.pull_from = self.press_w.copy()
                    self.line_before_mm = None   # read again at the end of the next press
                    self._next("pull")
                    return Status.RUNNING
                self._next("check" if self.method == "side_force" else "retreat")
            return Status.RUNNING
        if self.phase == "pull":
            # draw along the slot, pressing on, until the cable pulls back (taut over the clip)
            s = min(prm["pull_m"], prm["pull_speed_m_s"] * t)
            self.press_w = self.pull_from + s * self.slot_w
            self._command(self.press_w, prm["press_force_n"])
            if self.method == "slip":
                ctl.tactile()
            self.pull_force_n = float(-(ctl.hand_force_w() - self.pull_tare_n) @ self.slot_w)
            if self.pull_force_n >= prm["pull_force_n"] or s >= prm["pull_m"]:
                self.pulled_m = s
                # back to the press point (slack) or hold the press at the drawn point
                self._next("pull_back" if prm["pull_return"] and s > 0.0 else "press")
            return Status.RUNNING
        if self.phase == "pull_back":
            s = max(0.0, self.pulled_m - prm["pull_speed_m_s"] * t)
            self.press_w = self.pull_from + s * self.slot_w
            self._command(self.press_w, prm["press_force_n"])
            if self.method == "slip":
                ctl.tactile()
            if s <= 0.0:
                self._next("press")
            return Status.RUNNING
        if self.phase == "check":
            # seat check (static, from the servo deflections): settle at the press point,
            # read a tare, move check_m to the side of the slot, settle, read again, move
            # back. A seated cable is held by the clip 3 cm away and pulls the fingers
            # back towards the slot; a free one follows the fingers.
            if t < CHECK_S:
                phase = int(t / (CHECK_S / 4))
                frac = (t - phase * CHECK_S / 4) / (CHECK_S / 4)
                offset = {0: 0.0, 1: frac, 2: 1.0, 3: 1.0 - frac}[min(phase, 3)]
                if phase == 1 and self.check_tare_n is None:
                    self.check_tare_n = ctl.hand_force_w()
                if phase == 3 and self.check_tare_n is not None and not self.side_read:
                    self.side_read = True
                    self.side_force_n = float(
                        -(ctl.hand_force_w() - self.check_tare_n) @ self.side_w)
                self._command(self.press_w + prm["check_m"] * offset * self.side_w, 0.0)
                return Status.RUNNING
            self.attempt_log.append((self._offset_m(self.attempt), self.side_force_n))
            # a cable lying on the flaps or free follows the fingers (about 0 N); a reading
            # below -check_min_n (fingers pushed along the side move) is not the cable: no
            # retry then (rope, seeds 9 and 11: -8 N, and a later shifted press read +3.5 N
            # with the cable not in the clip)
            if (self.side_force_n >= prm["check_min_n"] or self.attempt + 1 >= prm["attempts"]
                    or self.side_force_n < -prm["check_min_n"]):
                self._next("retreat")
                return Status.RUNNING
            self.attempt += 1
            lift = np.array([0.0, 0.0, prm["retry_lift_m"]])
            new = self.press + self._offset_m(self.attempt) * self.side_w
            v = 0.5 * prm["speed_m_s"]
            self.lines = [Line(self.press_w, self.press_w + lift, v),
                          Line(self.press_w + lift, new + lift, v),
                          Line(new + lift, new, v)]
            self.k = 0
            self.press_w = new
            self.check_tare_n, self.side_read, self.side_force_n = None, False, 0.0
            self._next("retry")
            return Status.RUNNING
        if self.phase == "retreat":
            # straight up (no press force); the slip check follows the contact meanwhile
            # and stops the lift once a held cable has slid check_slide_mm
            if self.method == "slip" and self.line_before_mm is None:
                return self._after_slip()   # no cable in the grasp at the press point
            retreat = self._retreat_w()
            u = min(1.0, t / max(prm["retreat_m"] / (0.5 * prm["speed_m_s"]), 1e-6))
            grip = prm["check_grip_n"] if self.method == "slip" else None
            self.lifted_m = u * prm["retreat_m"]
            self._command(self.press_w + u * (retreat - self.press_w), 0.0, grip)
            if self.method == "slip":
                ctl.tactile()
                if self._slid():
                    return self._after_slip()
            if u < 1.0:
                return Status.RUNNING
            if self.method == "slip":
                self._next("settle")
                return Status.RUNNING
            return self._verdict_side_force()
        if self.phase == "lower":
            # seated: back down to the press point with the light grip (the held cable slides
            # back, slack again), then the rigid grip; a cable drawn taut between the clip
            # and a lifted grasp was pulled out by the next skill's V (usb, seed 19)
            line = self.lines[0]
            done = line.done(t)
            self._command(line.at(t), 0.0, self.f_hold_n if done else prm["check_grip_n"])
            return self.verdict if done else Status.RUNNING
        # settle after the full lift (slip check): hold, then read a fresh frame
        self._command(self._retreat_w(), 0.0, prm["check_grip_n"])
        ctl.tactile()
        if t < SLIP_SETTLE_S and not self._slid():
            return Status.RUNNING
        return self._after_slip()

    def _after_slip(self) -> Status:
        """The slip check's verdict; on "not seated" with the cable still in the grasp and
        attempts left: lower back to the press point and press again (RUNNING)."""
        status = self._verdict_slip()
        if status == Status.SUCCESS and self.params["lower_after_check"] and self.lifted_m > 0:
            self.verdict = status
            self._back_to_press("lower")
            return Status.RUNNING
        held = self.line_before_mm is not None and self._line_along_mm() is not None
        if status == Status.SUCCESS or not held or self.attempt + 1 >= self.params["attempts"]:
            return status
        self.attempt_log.append((0.0, float(self.slide_mm or 0.0)))
        self.attempt += 1
        self.pulled = False
        self.line_before_mm, self.slide_mm, self.lifted_m = None, None, 0.0
        self._back_to_press("retry")
        return Status.RUNNING

    def _back_to_press(self, phase: str) -> None:
        """Start ``phase`` along one line from the commanded grip point (the press point
        before any command) down to the press point, at half the carry speed."""
        g = self.ctl.grip_point_w
        here = np.array(self.press_w if g is None else g, dtype=float)
        self.lines = [Line(here, self.press_w, 0.5 * self.params["speed_m_s"])]
        self.k = 0
        self._next(phase)

    def _retreat_w(self) -> np.ndarray:
        """End of the retreat lift (W, m): ``retreat_m`` above the current press point."""
        return self.press_w + np.array([0.0, 0.0, self.params["retreat_m"]])

    def _line_along_mm(self) -> float | None:
        """Position of the cable's contact along the fingers (mm): the mean sensor-0 y of the
        contact points of both pads (sensor 0's frame; smaller = nearer the fingertips);
        None unless both pads have at least SLIDE_MIN_POINTS. Not the fitted line, which a
        taut rope's contact often fails ("not elongated") while both pads still hold it."""
        r = self.ctl.tactile(run_estimator=False)   # the newest estimate, not a new one
        e = None if r is None else r.estimate
        if e is self._line_of[0]:
            return self._line_of[1]
        p0 = None if e is None else e.points0_m
        p1 = None if e is None else e.points1_in_0_m
        y = None
        if p0 is not None and p1 is not None and min(len(p0), len(p1)) >= SLIDE_MIN_POINTS:
            y = float(np.mean(np.concatenate([p0[:, 1], p1[:, 1]]))) * 1e3
        self._line_of = (e, y)
        return y

    def _slid(self) -> bool:
        """True (and ``slide_mm`` set) once the contact has slid ``check_slide_mm``
        towards the fingertips since the press."""
        y = self._line_along_mm()
        if y is None or self.line_before_mm is None:
            return False
        self.slide_mm = self.line_before_mm - y
        return self.slide_mm >= self.params["check_slide_mm"]

    def _verdict_slip(self) -> Status:
        prm = self.params
        if self.line_before_mm is None:
            self.feedback_message = ("cable not seated: no cable in the grasp at the press "
                                     "point (tactile contact on both pads: none)")
            return Status.FAILURE
        lim = prm["check_slide_mm"]
        if self.slide_mm is not None and self.slide_mm >= lim:
            self.feedback_message = (
                f"seated: the cable slid {self.slide_mm:.1f} mm towards the fingertips while "
                f"the hand lifted {self.lifted_m * 1e3:.0f} mm: the clip held it down")
            return Status.SUCCESS
        if self._line_along_mm() is None:
            self.feedback_message = ("cable not seated: the cable left the grasp during the "
                                     f"{self.lifted_m * 1e3:.0f} mm lift (no tactile "
                                     "contact on both pads)")
            return Status.FAILURE
        slid = "no" if self.slide_mm is None else f"{self.slide_mm:.1f} mm"
        self.feedback_message = (
            f"cable not seated: the cable slid {slid} towards the fingertips during the "
            f"{self.lifted_m * 1e3:.0f} mm lift (seated: >= {lim:g} mm, check_slide_mm); it "
            "came up with the fingers, nothing held it down")
        return Status.FAILURE

    def _verdict_side_force(self) -> Status:
        prm = self.params
        if self.method == "none":
            self.feedback_message = "pressed (no seat check)"
            return Status.SUCCESS
        tries = ", ".join(f"{o * 1e3:+.0f} mm: {f:.3f} N" for o, f in self.attempt_log)
        if self.side_force_n < prm["check_min_n"]:
            self.feedback_message = (
                f"cable not seated: moved {prm['check_m']:g} m to the side of the slot, the "
                f"cable held the fingers back with {self.side_force_n:.3f} N < check_min_n "
                f"{prm['check_min_n']:g} N ({len(self.attempt_log)} attempt(s) across the "
                f"slot: {tries})")
            return Status.FAILURE
        self.feedback_message = (f"seated: the clip held the cable against the side move with "
                                 f"{self.side_force_n:.3f} N (attempts: {tries})")
        return Status.SUCCESS
