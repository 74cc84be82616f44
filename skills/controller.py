"""The shared arm-hand controller of the skills: IK targets + grip force (eq. 2) + tactile.

One :class:`ArmHandController` exists per backend (:func:`controller_for`); every skill of a
tree uses the same one, so that the IK warm start, the commanded targets and the tactile
estimator's warm start carry over from skill to skill. The grasp itself passes from skill to
skill through ports (:mod:`skills.held_grasp`): a skill takes it with :meth:`take_grasp`
when it starts and leaves it with :meth:`held_grasp` when it ends.

Per control cycle a skill builds IK objectives (e.g. :meth:`ArmHandController.v_objectives`),
calls :meth:`ArmHandController.solve` (one warm-started "fast" IK solve, ~1 ms) and
:meth:`ArmHandController.send`, which adds the grip-force offsets of eq. (2)
(``q_d = q_t + kp^-1 J^T F``, routing.force) to the finger targets and commands arm and hand.

Frames and names (docs/architecture.md): W world, H = ``palm_lower``; tip frames are the
GelSight sensor frames (z = gel normal towards the other tip, y along the finger towards its
base, x along the cable). The V (paper Sec. III-C): the tips' bottoms, the point
:data:`V_POINT_IN_TIP` (12 mm below the sensor centre), are pressed together with
``F_grip`` while each tip rotates by half the gripping angle theta about its own x axis,
so that theta is the angle between the two gels, the opening of the V (paper Sec. III-C:
"the angle of the V shape (i.e., gripping angle theta)"): ``R_tip_in_H = R_adjust R_ref
Rx(-theta / 2)``.

Only routing.backend / routing.ik / routing.force / routing.tactile are used: no MuJoCo, no
simulation, no ground truth.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from typing import Any

import numpy as np

import routing.profiling as profiling
from routing.backend import (
    HAND_FRAME,
    INDEX_TIP_FRAME,
    THUMB_TIP_FRAME,
    Backend,
)
from routing.errors import ConfigError
from routing.force import grip_joint_targets
from routing.geometry import pose_from, rot_x, rot_z
from routing.ik import (
    HandPoseInWorld,
    Objective,
    RelativeTipPositionInHand,
    RobotKinematics,
    TipPoseInHand,
    TipPoseInWorld,
    solve,
)
from routing.ik.experiments import INITIAL_Q_RAD, V_SHAPE_POINT_IN_TIP
from routing.tactile import TactileEstimate, TactileEstimator
from routing.telemetry import telemetry_for
from skills.held_grasp import HeldGrasp

#: Bottom point of each tip used for the V (tip frame, m): 12 mm below the sensor centre.
V_POINT_IN_TIP = np.asarray(V_SHAPE_POINT_IN_TIP, dtype=float)
#: Point of each tip used for a parallel grasp (tip frame, m): the gel centre.
CENTRE_IN_TIP = np.zeros(3)
#: Lowest height of a grasp point (gel centres) in W, m: the fingertip housings reach
#: 20.6-21.5 mm below it and would land on the table (top at z = 0).
MIN_GRASP_HEIGHT_M = 0.023
#: Weights of H's orientation in W (paper V-shape task: diag(0, 0, 0, 10, 10, 10)).
W_HAND_ROT = np.array([0.0, 0.0, 0.0, 10.0, 10.0, 10.0])
#: Weights of the index bottom's (or centre's) position in W (paper: diag(100, 100, 100, 0, 0, 0)).
W_BOTTOM_W = np.array([100.0, 100.0, 100.0, 0.0, 0.0, 0.0])
#: Weights of each tip's pose in H in the V (paper: diag(1, 0, 0, 0.1, 0.1, 0.01); small
#: y/z position weights keep the V's bottom where it was put).
W_TIP_V = np.array([1.0, 0.3, 0.3, 0.1, 0.1, 0.02])
#: Weight of the relative position of the two bottoms (paper: 100).
W_REL = np.array([100.0, 100.0, 100.0])
#: Fingers' joint offsets larger than this (rad) from the IK target are not sent at once.
MAX_HAND_STEP_RAD = 0.05


@dataclass(frozen=True)
class TactileReading:
    """The newest tactile estimate and when its frames were captured (backend time, s)."""

    estimate: TactileEstimate
    stamp_s: float
    new: bool


class ArmHandController:
    """IK, eq. (2) grip force and tactile estimation on one backend (see the module doc).

    ``q_target_rad`` (14,) is the last IK target (arm, index, thumb; without the force
    offsets), ``f_grip_n`` the grip force currently applied, ``mode`` "v" (force at the tip
    bottoms) or "parallel" (force at the gel centres).
    """

    def __init__(self, backend: Backend, kp_nm_per_rad: float | None = None,
                 method: str = "fast") -> None:
        self.backend = backend
        self.kin = RobotKinematics(backend.robot_model_path())
        lim = backend.joint_limits()
        if tuple(lim.names) != tuple(self.kin.joint_names):
            raise ConfigError(f"controller: backend joints {lim.names} differ from the IK model's "
                              f"{self.kin.joint_names}")
        self.limits = lim
        self.kp = float(backend.hand_kp_nm_per_rad() if kp_nm_per_rad is None else kp_nm_per_rad)
        self.tau_max = np.asarray(lim.torque_nm[6:], dtype=float)
        self.method = method
        self._perm = self.kin.from_model_q(np.arange(self.kin.nq)).astype(int)
        self.bounds = (np.maximum(self.kin.lower_rad, lim.lower_rad),
                       np.minimum(self.kin.upper_rad, lim.upper_rad))
        self.q_target_rad = backend.robot_q()
        self.f_grip_n = 0.0
        self.mode = "v"
        #: where the grip force acts in the V (tip frame, m)
        self.v_force_point = V_POINT_IN_TIP.copy()
        #: the held grasp: H orientation in W, grip point in W (the bottoms in "v", the gel
        #: centres' midpoint in "parallel"), gripping angle, gap, R_adjust angles (rad); the
        #: skills pass it on through their grasp ports (:meth:`held_grasp`, :meth:`take_grasp`)
        self.hand_rot_w = np.eye(3)
        self.grip_point_w: np.ndarray | None = None
        self.theta_rad = 0.0
        self.gap_m = 0.0
        self.rx_rad = 0.0
        self.rz_rad = 0.0
        self.estimator = TactileEstimator()
        self._last_stamp = -np.inf
        self._last_estimate: TactileEstimate | None = None
        self._last_estimate_stamp = -np.inf
        #: true once any estimate reported good contact: the sensors work on this backend
        self.tactile_seen_contact = False
        #: true once both sensors delivered a frame with texture (a live gel's background
        #: and noise; flat frames, e.g. the placeholder source, never are): a "no contact"
        #: estimate then means no contact, even before the first contact was seen
        self.tactile_live = False
        # reference hand configuration (paper Sec. IV): the tips touching in parallel
        ref = self.kin.fk(INITIAL_Q_RAD, (HAND_FRAME, INDEX_TIP_FRAME, THUMB_TIP_FRAME))
        Th_inv = np.linalg.inv(ref[HAND_FRAME])
        self.ref_tip_in_hand = {t: Th_inv @ ref[t] for t in (INDEX_TIP_FRAME, THUMB_TIP_FRAME)}
        pi = self.ref_tip_in_hand[INDEX_TIP_FRAME]
        pt = self.ref_tip_in_hand[THUMB_TIP_FRAME]
        #: midpoint of the two bottoms in H at the reference configuration (m)
        self.ref_bottom_in_hand = 0.5 * ((pi[:3, :3] @ V_POINT_IN_TIP + pi[:3, 3])
                                         + (pt[:3, :3] @ V_POINT_IN_TIP + pt[:3, 3]))
        #: midpoint of the two gel centres in H at the reference configuration (m)
        self.ref_centre_in_hand = 0.5 * (pi[:3, 3] + pt[:3, 3])
        #: unit grip direction in H (index -> thumb): the index gel normal at the reference
        self.grip_axis_in_hand = pi[:3, 2] / np.linalg.norm(pi[:3, 2])
        #: the 14 joint targets last sent (arm; fingers with the eq. (2) offsets), rad
        self.q_command_rad = self.q_target_rad.copy()
        #: objectives already built, by class and arguments (see :meth:`_objective`)
        self._objectives: dict[tuple, Objective] = {}
        #: (objectives, (q0 bytes, max_iter, method), q) of the last IK solve
        self._last_solve: tuple | None = None
        self._offer_telemetry()

    def _objective(self, cls: type, *args: Any, **kw: Any) -> Objective:
        """``cls(*args, **kw)``, or the equal objective built before from the same
        arguments (compared by value, arrays by dtype, shape and bytes). A held grasp
        rebuilds the same targets every cycle; reusing the objective skips its validation
        and lets the solver reuse what it derived from it (objectives are not changed after
        construction). At most 256 are kept."""
        def k(v: Any) -> Any:
            if isinstance(v, np.ndarray):
                return ("a", v.dtype.str, v.shape, v.tobytes())
            if isinstance(v, (tuple, list)):
                return tuple(k(x) for x in v)
            return v
        key = (cls, tuple(k(a) for a in args), tuple((n, k(v)) for n, v in sorted(kw.items())))
        obj = self._objectives.get(key)
        if obj is None:
            if len(self._objectives) >= 256:
                self._objectives.clear()
            obj = self._objectives[key] = cls(*args, **kw)
        return obj

    def _offer_telemetry(self) -> None:
        """Read-outs for the runner's per-tick log (routing.telemetry); read only when sampled."""
        tm = telemetry_for(self.backend)
        tm.provide("q_target_rad", lambda: self.q_target_rad.tolist())
        tm.provide("q_command_rad", lambda: self.q_command_rad.tolist())
        tm.provide("grip_force_n", lambda: self.f_grip_n)
        tm.provide("grip_mode", lambda: self.mode)
        tm.provide("theta_target_deg", lambda: float(np.rad2deg(self.theta_rad)))
        tm.provide("theta_measured_deg", lambda: float(np.rad2deg(self.grip_angle_rad())))
        tm.provide("tactile", self._tactile_summary)
        tm.provide("tips_centre_w_m", lambda: self.centre_w().tolist())

    def _tactile_summary(self) -> dict | None:
        """The newest estimate in a few numbers (sensor 0's frame): capture time and age (s;
        a skill that does not use touch leaves it old), contact flag and quality, in-plane
        angle rz and tilt ry (deg), offset py at x = 0 (mm), radius (mm)."""
        e = self._last_estimate
        if e is None:
            return None
        out = {"stamp_s": float(self._last_estimate_stamp),
               "age_s": float(self.backend.time_s() - self._last_estimate_stamp),
               "good_contact": bool(e.good_contact),
               "n_points": [int(n) for n in e.n_points],
               "normal_proxy_mm": [float(v) for v in e.normal_proxy_mm]}
        if e.good_contact and e.pose is not None:
            out.update(angle_deg=float(np.rad2deg(e.pose[5])), tilt_deg=float(np.rad2deg(e.pose[4])),
                       offset_y_mm=float(e.pose[1] * 1e3),
                       radius_mm=None if e.radius_m is None else float(e.radius_m * 1e3))
        else:
            out["reason"] = e.reason
        shear = [float(np.linalg.norm(v)) for v in e.shear_mm if v is not None]
        if shear:
            out["shear_mm"] = shear
        return out

    # ------------------------------------------------------------------ kinematics
    def measured_q(self) -> np.ndarray:
        """The 14 measured joints (arm, index, thumb), rad."""
        return self.backend.robot_q()

    def fk(self, q_rad: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """World poses (4x4) of H and both tip frames at ``q_rad`` (default: measured)."""
        return self.kin.fk(self.measured_q() if q_rad is None else q_rad)

    def tip_in_hand(self, q_rad: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Poses (4x4) of both tips in H at ``q_rad`` (default: measured)."""
        poses = self.fk(q_rad)
        Th_inv = np.linalg.inv(poses[HAND_FRAME])
        return {t: Th_inv @ poses[t] for t in (INDEX_TIP_FRAME, THUMB_TIP_FRAME)}

    def grip_angle_rad(self, q_rad: np.ndarray | None = None) -> float:
        """Gripping angle (rad), the V's opening: the sum of the tips' rotations about their
        own x axes from the reference configuration, + = tops open (each tip Rx(-theta / 2))."""
        tips = self.tip_in_hand(q_rad)
        out = []
        for t, T in tips.items():
            D = self.ref_tip_in_hand[t][:3, :3].T @ T[:3, :3]
            out.append(-np.arctan2(D[2, 1], D[1, 1]))
        return float(np.sum(out))

    def bottoms_gap_m(self, q_rad: np.ndarray | None = None) -> float:
        """Distance between the two tips' bottom points (m)."""
        poses = self.fk(q_rad)
        a = poses[INDEX_TIP_FRAME][:3, :3] @ V_POINT_IN_TIP + poses[INDEX_TIP_FRAME][:3, 3]
        b = poses[THUMB_TIP_FRAME][:3, :3] @ V_POINT_IN_TIP + poses[THUMB_TIP_FRAME][:3, 3]
        return float(np.linalg.norm(a - b))

    # ------------------------------------------------------------------ objectives
    def tip_rotation_in_hand(self, tip: str, theta_rad: float, r_adjust: np.ndarray) -> np.ndarray:
        """Target rotation of ``tip`` in H: R_adjust R_ref Rx(-theta / 2); ``theta_rad`` is the
        gripping angle, the angle between the two gels."""
        return r_adjust @ self.ref_tip_in_hand[tip][:3, :3] @ rot_x(-0.5 * theta_rad)

    @staticmethod
    def adjust_rotation(rx_rad: float = 0.0, rz_rad: float = 0.0) -> np.ndarray:
        """R_adjust: rotation about H's X by ``rx_rad`` then H's Z by ``rz_rad``."""
        return rot_z(rz_rad) @ rot_x(rx_rad)

    def v_objectives(self, bottom_w: np.ndarray, hand_rot_w: np.ndarray, theta_rad: float,
                     rx_rad: float = 0.0, rz_rad: float = 0.0,
                     bottoms_gap_m: float = 0.0) -> list[Objective]:
        """IK objectives of the V (as the paper's V-shape task): the tips' bottoms together
        (or ``bottoms_gap_m`` apart along the grip axis, while a V is being formed from a
        parallel grasp) around ``bottom_w`` (W, m), H's orientation ``hand_rot_w`` (3x3, W),
        each tip rotated in H to R_adjust(rx, rz) R_ref Rx(-theta / 2); the arm moves to hold
        the bottom in place."""
        Ra = self.adjust_rotation(rx_rad, rz_rad)
        g = max(0.0, float(bottoms_gap_m))
        u_w = np.asarray(hand_rot_w) @ self.grip_axis_in_hand
        u_h = self.grip_axis_in_hand
        T_b = pose_from(np.eye(3), np.asarray(bottom_w, dtype=float) - 0.5 * g * u_w)
        mk = self._objective
        objs: list[Objective] = [
            mk(HandPoseInWorld, pose_from(hand_rot_w, np.zeros(3)), W_HAND_ROT),
            mk(TipPoseInWorld, INDEX_TIP_FRAME, T_b, W_BOTTOM_W, point_in_tip=V_POINT_IN_TIP),
        ]
        for tip, sign in ((INDEX_TIP_FRAME, -1.0), (THUMB_TIP_FRAME, 1.0)):
            R = self.tip_rotation_in_hand(tip, theta_rad, Ra)
            objs.append(mk(TipPoseInHand, tip,
                           pose_from(R, self.ref_bottom_in_hand + sign * 0.5 * g * u_h),
                           W_TIP_V, point_in_tip=V_POINT_IN_TIP))
        objs.append(mk(RelativeTipPositionInHand, -g * u_h, W_REL,
                       points=(V_POINT_IN_TIP, V_POINT_IN_TIP)))
        return objs

    def parallel_objectives(self, centre_w: np.ndarray, hand_rot_w: np.ndarray, gap_m: float,
                            rx_rad: float = 0.0, rz_rad: float = 0.0) -> list[Objective]:
        """IK objectives of a parallel grasp: the gel centres ``gap_m`` apart along the grip
        axis, their midpoint at ``centre_w`` (W, m), H's orientation ``hand_rot_w``, tips at
        R_adjust(rx, rz) times the reference orientation in H."""
        u_w = np.asarray(hand_rot_w) @ self.grip_axis_in_hand
        u_h = self.grip_axis_in_hand
        Ra = self.adjust_rotation(rx_rad, rz_rad)
        T_i = pose_from(np.eye(3), np.asarray(centre_w, dtype=float) - 0.5 * gap_m * u_w)
        mk = self._objective
        objs: list[Objective] = [
            mk(HandPoseInWorld, pose_from(hand_rot_w, np.zeros(3)), W_HAND_ROT),
            mk(TipPoseInWorld, INDEX_TIP_FRAME, T_i, W_BOTTOM_W),
        ]
        for tip, sign in ((INDEX_TIP_FRAME, -1.0), (THUMB_TIP_FRAME, 1.0)):
            R = Ra @ self.ref_tip_in_hand[tip][:3, :3]
            objs.append(mk(TipPoseInHand, tip, pose_from(R, self.ref_centre_in_hand
                                                         + sign * 0.5 * gap_m * u_h), W_TIP_V))
        objs.append(mk(RelativeTipPositionInHand, -gap_m * u_h, W_REL))
        return objs

    def solve(self, objectives: list[Objective], q0: np.ndarray | None = None,
              max_iter: int | None = None) -> np.ndarray:
        """One IK solve warm-started from ``q0`` (default: the last target); returns q (14,)."""
        q0 = self.q_target_rad if q0 is None else q0
        # a held grasp at its fixed point asks the same question again: the same objective
        # objects from the same warm start give the same answer (the solver is deterministic)
        key = (np.asarray(q0, dtype=float).tobytes(), max_iter, self.method)
        last = self._last_solve
        if (last is not None and last[1] == key and len(last[0]) == len(objectives)
                and all(a is b for a, b in zip(last[0], objectives, strict=True))):
            return last[2].copy()
        with profiling.section("ik"):
            res = solve(self.kin, q0, objectives, method=self.method, bounds=self.bounds,
                        max_iter=max_iter)
        self._last_solve = (tuple(objectives), key, res.q_rad.copy())
        return res.q_rad

    # ------------------------------------------------------------------ commands
    def send(self, q_target_rad: np.ndarray, f_grip_n: float | None = None,
             mode: str | None = None) -> None:
        """Command arm and hand: arm = ``q_target_rad[:6]``; fingers = eq. (2) with the grip
        force ``f_grip_n`` (N, default: keep) at the bottoms ("v") or gel centres
        ("parallel"), pushing the index along its gel normal and the thumb against it."""
        q_t = np.asarray(q_target_rad, dtype=float).copy()
        if f_grip_n is not None:
            if not np.isfinite(f_grip_n) or f_grip_n < 0:
                raise ConfigError(f"controller: f_grip_n must be >= 0 N, got {f_grip_n}")
            self.f_grip_n = float(f_grip_n)
        if mode is not None:
            if mode not in ("v", "parallel"):
                raise ConfigError(f"controller: unknown grip mode {mode!r}; valid: parallel, v")
            self.mode = mode
        self.q_target_rad = q_t
        with profiling.section("force"):
            q_hand = self.grip_targets(q_t)
        self.q_command_rad = np.concatenate([q_t[:6], q_hand])
        self.q_hand_cmd_rad = q_hand
        self.backend.command_arm(q_t[:6])
        self.backend.command_hand(q_hand)

    def grip_targets(self, q_t: np.ndarray) -> np.ndarray:
        """Finger joint targets (8,) of eq. (2) for the IK target ``q_t`` (14,)."""
        if self.f_grip_n <= 0.0:
            return np.clip(q_t[6:], self.limits.lower_rad[6:], self.limits.upper_rad[6:])
        point = self.v_force_point if self.mode == "v" else CENTRE_IN_TIP
        state = self.kin.state(self.kin.to_model_q(q_t), jacobians=True)
        ji, jt = self.finger_jacobians(state, point)
        pi = state.point(INDEX_TIP_FRAME, point)
        pt = state.point(THUMB_TIP_FRAME, point)
        direction = state.pose(INDEX_TIP_FRAME)[:3, 2].copy()
        cmd = grip_joint_targets(q_t[6:10], q_t[10:14], ji, jt, pi, pt, self.f_grip_n, self.kp,
                                 self.tau_max, self.limits.lower_rad[6:], self.limits.upper_rad[6:],
                                 grip_direction=direction)
        return np.concatenate([cmd.q_index_rad, cmd.q_thumb_rad])

    def command_v(self, bottom_w: np.ndarray, theta_rad: float, f_grip_n: float | None = None,
                  rx_rad: float | None = None, rz_rad: float | None = None) -> None:
        """Hold the V: bottoms at ``bottom_w`` (W, m), gripping angle ``theta_rad``, grip
        force ``f_grip_n`` (N, default: keep), R_adjust angles (rad, default: keep)."""
        self.rx_rad = self.rx_rad if rx_rad is None else float(rx_rad)
        self.rz_rad = self.rz_rad if rz_rad is None else float(rz_rad)
        self.grip_point_w = np.asarray(bottom_w, dtype=float).copy()
        self.theta_rad = float(theta_rad)
        q = self.solve(self.v_objectives(self.grip_point_w, self.hand_rot_w, self.theta_rad,
                                         self.rx_rad, self.rz_rad))
        self.send(q, f_grip_n, "v")

    def command_parallel(self, centre_w: np.ndarray, gap_m: float, f_grip_n: float | None = None,
                         rx_rad: float | None = None, rz_rad: float | None = None) -> None:
        """Hold a parallel grasp: gel centres ``gap_m`` apart around ``centre_w`` (W, m)."""
        self.rx_rad = self.rx_rad if rx_rad is None else float(rx_rad)
        self.rz_rad = self.rz_rad if rz_rad is None else float(rz_rad)
        self.grip_point_w = np.asarray(centre_w, dtype=float).copy()
        self.gap_m = float(gap_m)
        q = self.solve(self.parallel_objectives(self.grip_point_w, self.hand_rot_w, self.gap_m,
                                                self.rx_rad, self.rz_rad))
        self.send(q, f_grip_n, "parallel")

    def hold(self) -> None:
        """Re-send the held grasp (or the last target when nothing is held)."""
        if self.grip_point_w is None:
            self.send(self.q_target_rad)
        elif self.mode == "v":
            self.command_v(self.grip_point_w, self.theta_rad)
        else:
            self.command_parallel(self.grip_point_w, self.gap_m)

    def held_grasp(self) -> HeldGrasp:
        """The grasp held now, as the record the next skill takes (a copy)."""
        return HeldGrasp(self.mode, self.grip_point_w, self.hand_rot_w, self.theta_rad,
                         self.gap_m, self.rx_rad, self.rz_rad, self.f_grip_n)

    def take_grasp(self, grasp: HeldGrasp) -> None:
        """Continue ``grasp`` (from the skill before): the held grasp becomes it; nothing is
        commanded until the skill does."""
        self.mode = grasp.mode
        self.grip_point_w = None if grasp.grip_point_w is None else grasp.grip_point_w.copy()
        self.hand_rot_w = grasp.hand_rot_w.copy()
        self.theta_rad = grasp.theta_rad
        self.gap_m = grasp.gap_m
        self.rx_rad = grasp.rx_rad
        self.rz_rad = grasp.rz_rad
        self.f_grip_n = grasp.f_grip_n

    def centre_w(self, q_rad: np.ndarray | None = None) -> np.ndarray:
        """Midpoint of the two gel centres in W (m) at ``q_rad`` (default: measured)."""
        p = self.fk(q_rad)
        return 0.5 * (p[INDEX_TIP_FRAME][:3, 3] + p[THUMB_TIP_FRAME][:3, 3])

    def bottom_w(self, q_rad: np.ndarray | None = None) -> np.ndarray:
        """Midpoint of the two tips' bottom points in W (m) at ``q_rad`` (default: measured)."""
        p = self.fk(q_rad)
        a = p[INDEX_TIP_FRAME][:3, :3] @ V_POINT_IN_TIP + p[INDEX_TIP_FRAME][:3, 3]
        b = p[THUMB_TIP_FRAME][:3, :3] @ V_POINT_IN_TIP + p[THUMB_TIP_FRAME][:3, 3]
        return 0.5 * (a + b)

    def gel_gap_m(self, q_rad: np.ndarray | None = None) -> float:
        """Distance between the two gel centres (m) at ``q_rad`` (default: measured)."""
        p = self.fk(q_rad)
        return float(np.linalg.norm(p[INDEX_TIP_FRAME][:3, 3] - p[THUMB_TIP_FRAME][:3, 3]))

    def hand_force_w(self) -> np.ndarray:
        """Force (N, W) the held object exerts on the two gel centres together, from the
        servo deflections: eq. (2) read backwards, ``J^T F = -kp (q_cmd - q)`` per finger
        (quasi-static, least squares). Includes the fingers' weight: subtract a tare."""
        q_cmd = getattr(self, "q_hand_cmd_rad", None)
        if q_cmd is None:
            return np.zeros(3)
        with profiling.section("force"):
            q = self.backend.robot_q()
            state = self.kin.state(self.kin.to_model_q(q), jacobians=True)
            tau = self.kp * (np.asarray(q_cmd, dtype=float) - q[6:])
            total = np.zeros(3)
            for jac, tau_f in zip(self.finger_jacobians(state, CENTRE_IN_TIP),
                                  (tau[:4], tau[4:]), strict=True):
                total += np.linalg.lstsq(jac.T, -tau_f, rcond=None)[0]
        return total

    def finger_jacobians(self, state: Any, point_in_tip: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Translational Jacobians (3, 4) of ``point_in_tip`` (tip frame, m) on the index and
        the thumb tip w.r.t. their own four joints (HAND_JOINT_NAMES order), at ``state``."""
        return (state.point_jacobian(INDEX_TIP_FRAME, point_in_tip)[:, self._perm[6:10]],
                state.point_jacobian(THUMB_TIP_FRAME, point_in_tip)[:, self._perm[10:14]])

    def up_w(self) -> np.ndarray:
        """Unit vector from the tips' bottoms towards their tops in W (tip y, measured)."""
        p = self.fk()
        y = p[INDEX_TIP_FRAME][:3, 1] + p[THUMB_TIP_FRAME][:3, 1]
        return y / np.linalg.norm(y)

    def point_in_sensor0_to_w(self, p_s0: np.ndarray) -> np.ndarray:
        """A point given in sensor 0's frame (m) in W, with the measured joints."""
        T = self.fk()[INDEX_TIP_FRAME]
        return T[:3, :3] @ np.asarray(p_s0, dtype=float) + T[:3, 3]

    # ------------------------------------------------------------------ tactile
    def tactile(self, run_estimator: bool = True) -> TactileReading | None:
        """Estimate from the newest tactile frame pair if it is new (by stamp); else the
        previous estimate with ``new=False``; None before any estimate. ``pose_1_in_0``
        comes from FK of the measured hand joints."""
        f0, f1 = self.backend.tactile()
        stamp = float(min(f0.stamp_s, f1.stamp_s))
        if stamp > self._last_stamp and run_estimator:
            self._last_stamp = stamp
            if not self.tactile_live:
                self.tactile_live = bool(np.ptp(f0.depth) > 0 and np.ptp(f1.depth) > 0)
            poses = self.fk()
            pose_1_in_0 = np.linalg.inv(poses[INDEX_TIP_FRAME]) @ poses[THUMB_TIP_FRAME]
            m0 = None if f0.marker_px is None or f0.marker_init_px is None else (
                f0.marker_px, f0.marker_init_px)
            m1 = None if f1.marker_px is None or f1.marker_init_px is None else (
                f1.marker_px, f1.marker_init_px)
            with profiling.section("tactile"):
                self._last_estimate = self.estimator.estimate(f0.depth, f1.depth, pose_1_in_0,
                                                              m0, m1)
            self._last_estimate_stamp = stamp
            if self._last_estimate.good_contact:
                self.tactile_seen_contact = True
            return TactileReading(self._last_estimate, stamp, True)
        if self._last_estimate is None:
            return None
        return TactileReading(self._last_estimate, self._last_estimate_stamp, False)

    def reset_tactile(self) -> None:
        """Forget the estimator's warm start (after releasing the cable)."""
        self.estimator.reset()
        self._last_estimate = None


_CONTROLLERS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def controller_for(backend: Backend) -> ArmHandController:
    """The one controller of ``backend`` (created on first use)."""
    ctl = _CONTROLLERS.get(backend)
    if ctl is None:
        ctl = ArmHandController(backend)
        _CONTROLLERS[backend] = ctl
    return ctl
