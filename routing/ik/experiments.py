"""The paper's two IK experiments (Sec. IV-A, Fig. 6), with the authors' set-up.

Both start from :data:`INITIAL_Q_RAD`; every step warm-starts from the previous step's
solution. "Hand" is the frame ``palm_lower``; hand-frame poses are tip poses in that frame.

- Global rotation (5 steps): the index tip's world target keeps its initial position, its
  orientation is right-multiplied by Rz(-15 deg) (tip's own z) at each step.
- V-shape rotation (5 steps, gripping angle 10..50 deg): each tip's hand-frame target is
  Rx(-20 deg) (in H) * initial hand-frame orientation * Rx(-angle) (tip's own x), initial
  position; errors are measured at the point [0, -0.012, 0] m of each tip frame while the
  targets are the tip-frame origins' initial poses (exactly as in the authors' code, so
  that weighted errors compare with theirs).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from routing.backend import HAND_FRAME, INDEX_TIP_FRAME, THUMB_TIP_FRAME
from routing.errors import IKError, choices
from routing.geometry import rot_x, rot_z, with_rotation
from routing.ik.model import RobotKinematics
from routing.ik.objectives import (
    HandPoseInWorld,
    Objective,
    RelativeTipPositionInHand,
    TipPoseInHand,
    TipPoseInWorld,
)
from routing.ik.solvers import IKResult, solve
from routing.robot_description import HOME_Q_RAD

#: Initial joints of both experiments (ROBOT_JOINT_NAMES order: arm, index 1,0,2,3, thumb): the
#: robot's home pose, :data:`routing.robot_description.HOME_Q_RAD` (a writable copy).
INITIAL_Q_RAD = HOME_Q_RAD.copy()
#: The authors' code narrows the index abduction joint "0" to +-pi/4 (URDF: +-1.047).
AUTHORS_BOUND_OVERRIDES: dict[str, tuple[float, float]] = {"0": (-np.pi / 4, np.pi / 4)}
#: Point of each tip frame at which the V-shape errors are measured, m (tip frame).
V_SHAPE_POINT_IN_TIP = np.array([0.0, -0.012, 0.0])
V_SHAPE_TILT_RAD = np.deg2rad(-20.0)
GLOBAL_ROTATION_STEP_RAD = np.deg2rad(-15.0)
GLOBAL_ROTATION_ANGLES_DEG = (15.0, 30.0, 45.0, 60.0, 75.0)
V_SHAPE_ANGLES_DEG = (10.0, 20.0, 30.0, 40.0, 50.0)
EXPERIMENTS: tuple[str, ...] = ("global_rotation", "v_shape_rotation")


def global_rotation_steps(kin: RobotKinematics, q0: np.ndarray = INITIAL_Q_RAD
                          ) -> list[list[Objective]]:
    """Objectives of the 5 global-rotation steps (15..75 deg about the tip's z)."""
    poses = kin.fk(q0)
    Th = poses[HAND_FRAME]
    Th_inv = np.linalg.inv(Th)
    T_index = poses[INDEX_TIP_FRAME]
    T_index_h = Th_inv @ T_index
    T_thumb_h = Th_inv @ poses[THUMB_TIP_FRAME]
    rel0 = T_index_h[:3, 3] - T_thumb_h[:3, 3]
    steps = []
    R = T_index[:3, :3].copy()
    for _ in GLOBAL_ROTATION_ANGLES_DEG:
        R = R @ rot_z(GLOBAL_ROTATION_STEP_RAD)
        steps.append([
            HandPoseInWorld(np.eye(4), [0, 0, 0, 0.05, 0.05, 0]),
            TipPoseInWorld(INDEX_TIP_FRAME, with_rotation(T_index, R), [100, 100, 100, 1, 1, 1]),
            TipPoseInHand(INDEX_TIP_FRAME, T_index_h, [0, 0, 0, 0, 0.1, 0.1]),
            TipPoseInHand(THUMB_TIP_FRAME, T_thumb_h, [0, 0, 0, 0, 0.1, 0.1]),
            RelativeTipPositionInHand(rel0, [10, 10, 10]),
        ])
    return steps


def v_shape_reference(kin: RobotKinematics, q0: np.ndarray = INITIAL_Q_RAD
                      ) -> dict[str, np.ndarray]:
    """Hand-frame orientations Rx(-20 deg) * R0 of both tips: gripping angle 0."""
    poses = kin.fk(q0)
    Th_inv = np.linalg.inv(poses[HAND_FRAME])
    tilt = rot_x(V_SHAPE_TILT_RAD)
    return {tip: tilt @ (Th_inv @ poses[tip])[:3, :3] for tip in (INDEX_TIP_FRAME, THUMB_TIP_FRAME)}


def v_shape_steps(kin: RobotKinematics, q0: np.ndarray = INITIAL_Q_RAD
                  ) -> list[list[Objective]]:
    """Objectives of the 5 V-shape steps (gripping angle 10..50 deg)."""
    poses = kin.fk(q0)
    Th = poses[HAND_FRAME]
    Th_inv = np.linalg.inv(Th)
    T_index_h = Th_inv @ poses[INDEX_TIP_FRAME]
    T_thumb_h = Th_inv @ poses[THUMB_TIP_FRAME]
    p_index_w = poses[INDEX_TIP_FRAME][:3, 3]
    T_index_w = np.eye(4)
    T_index_w[:3, 3] = p_index_w  # rotation unused (weight 0)
    tilt = rot_x(V_SHAPE_TILT_RAD)
    pt = V_SHAPE_POINT_IN_TIP
    steps = []
    for angle_deg in V_SHAPE_ANGLES_DEG:
        grip = rot_x(-np.deg2rad(angle_deg))
        tgt_index = with_rotation(T_index_h, tilt @ T_index_h[:3, :3] @ grip)
        tgt_thumb = with_rotation(T_thumb_h, tilt @ T_thumb_h[:3, :3] @ grip)
        steps.append([
            HandPoseInWorld(Th, [0, 0, 0, 10, 10, 10]),
            TipPoseInWorld(INDEX_TIP_FRAME, T_index_w, [100, 100, 100, 0, 0, 0], point_in_tip=pt),
            TipPoseInHand(INDEX_TIP_FRAME, tgt_index, [1, 0, 0, 0.1, 0.1, 0.01], point_in_tip=pt),
            TipPoseInHand(THUMB_TIP_FRAME, tgt_thumb, [1, 0, 0, 0.1, 0.1, 0.01], point_in_tip=pt),
            RelativeTipPositionInHand(np.zeros(3), [100, 100, 100], points=(pt, pt)),
        ])
    return steps


def grip_angle_deg(kin: RobotKinematics, q_rad: np.ndarray,
                   reference: dict[str, np.ndarray]) -> float:
    """Gripping angle reached, deg: mean over both tips of the rotation about the tip's own
    x axis, measured from its gripping-angle-0 orientation ``reference`` (in H), sign such
    that the requested Rx(-angle) gives +angle."""
    poses = kin.fk(q_rad)
    Th_inv = np.linalg.inv(poses[HAND_FRAME])
    angles = []
    for tip, R_ref in reference.items():
        D = R_ref.T @ (Th_inv @ poses[tip])[:3, :3]
        angles.append(-np.degrees(np.arctan2(D[2, 1], D[1, 1])))
    return float(np.mean(angles))


STEP_BUILDERS: dict[str, Callable[..., list[list[Objective]]]] = {
    "global_rotation": global_rotation_steps,
    "v_shape_rotation": v_shape_steps,
}


@dataclass
class ExperimentRun:
    """Per-step results of one experiment with one method."""

    experiment: str
    method: str
    results: list[IKResult] = field(default_factory=list)
    ms: list[float] = field(default_factory=list)
    ms_min: list[float] = field(default_factory=list)
    cpu_ms: list[float] = field(default_factory=list)
    grip_angle_deg: list[float] = field(default_factory=list)
    relative_tip_error_m: list[float] = field(default_factory=list)

    @property
    def weighted_error(self) -> list[float]:
        return [r.weighted_error for r in self.results]

    @property
    def iterations(self) -> list[int]:
        return [r.iterations for r in self.results]


def run_experiment(kin: RobotKinematics, experiment: str, method: str = "fast", repeats: int = 0,
                   authors_bounds: bool = True, q0: np.ndarray = INITIAL_Q_RAD) -> ExperimentRun:
    """Run one experiment: solve every step warm-started from the previous solution.

    ``repeats`` > 0 also times each step: median (``ms``) and minimum (``ms_min``) wall
    time, and median CPU time of this process (``cpu_ms``), of that many solves of the step
    from the same warm start, ms.
    ``authors_bounds`` narrows joint "0" to +-pi/4 as the authors' code does.
    """
    if experiment not in STEP_BUILDERS:
        raise IKError(f"experiment: unknown IK experiment {experiment!r}; {choices(EXPERIMENTS)}")
    bounds = kin.bounds_with(AUTHORS_BOUND_OVERRIDES) if authors_bounds else None
    steps = STEP_BUILDERS[experiment](kin, q0)
    reference = v_shape_reference(kin, q0) if experiment == "v_shape_rotation" else None
    run = ExperimentRun(experiment, method)
    q = np.array(q0, dtype=float)
    for objectives in steps:
        res = solve(kin, q, objectives, method=method, bounds=bounds)
        if repeats > 0:
            times, cpu = [], []
            for _ in range(repeats):
                t0, c0 = time.perf_counter(), time.process_time()
                solve(kin, q, objectives, method=method, bounds=bounds)
                times.append(time.perf_counter() - t0)
                cpu.append(time.process_time() - c0)
            run.ms.append(1e3 * float(np.median(times)))
            run.ms_min.append(1e3 * float(np.min(times)))
            run.cpu_ms.append(1e3 * float(np.median(cpu)))
        run.results.append(res)
        rel = next(e for o, e in zip(objectives, res.errors, strict=True)
                   if isinstance(o, RelativeTipPositionInHand))
        run.relative_tip_error_m.append(float(np.linalg.norm(rel)))
        if reference is not None:
            run.grip_angle_deg.append(grip_angle_deg(kin, res.q_rad, reference))
        q = res.q_rad
    return run
