"""Multi-objective inverse kinematics of the arm-hand system (paper eq. 1).

Pure pinocchio + numpy/scipy; never imports MuJoCo or ``sim``.

    kin = RobotKinematics(backend.robot_model_path())  # or a path; default: docs/ik.md
    objs = [TipPoseInWorld("index", T_w, [100, 100, 100, 1, 1, 1]), ...]
    res = solve(kin, q0_rad, objs, method="fast")  # or "slsqp" (paper), "dls" (baseline)
    res.q_rad, res.weighted_error, res.iterations, res.status, res.converged
"""

from routing.ik.limits import ConfigurationLimit
from routing.ik.model import KinematicState, RobotKinematics, default_model_path, fk
from routing.ik.objectives import (
    AffineTerms,
    FramePoseInFrame,
    FramePoseInWorld,
    HandPoseInWorld,
    Objective,
    RelativeTipPositionInHand,
    TipPoseInHand,
    TipPoseInWorld,
)
from routing.ik.solvers import METHODS, IKResult, Problem, solve, solve_dls, solve_fast, solve_sqp
from routing.ik.terms import PointTerm, RotationErrorTerm

__all__ = [
    "METHODS",
    "AffineTerms",
    "ConfigurationLimit",
    "FramePoseInFrame",
    "FramePoseInWorld",
    "HandPoseInWorld",
    "IKResult",
    "KinematicState",
    "Objective",
    "PointTerm",
    "Problem",
    "RelativeTipPositionInHand",
    "RobotKinematics",
    "RotationErrorTerm",
    "TipPoseInHand",
    "TipPoseInWorld",
    "default_model_path",
    "fk",
    "solve",
    "solve_dls",
    "solve_fast",
    "solve_sqp",
]
