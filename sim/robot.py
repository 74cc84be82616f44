"""The robot model: FANUC LR Mate 200iD + LEAP Hand + two GelSight Minis, in MJCF.

``ROBOT_XML`` is the model only (what pinocchio's ``buildModelFromMJCF`` loads for the IK and
what the simulated world merges its scene into); ``SCENE_XML`` adds a floor and a light.
Sources, frames, gains and every detail that differs from the authors' URDF are documented in
``sim/models/fanuc_leaphand/README.md``.

Names are those of :mod:`routing.robot_description` (re-exported here). Units: rad, N m, m, s.
Importing this module does not import MuJoCo (the hardware backend only needs the paths and
constants); the functions that compile or inspect a model import it when called.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from routing.backend import JointLimits
from routing.errors import ModelError, choices
from routing.hand_servo import gain_scale, torque_limit_nm
from routing.robot_description import (
    ARM_JOINT_NAMES,
    GEL_SIZE_M,
    GEL_THICKNESS_M,
    HAND_COMMAND_RATE_HZ,
    HAND_FRAME,
    HAND_JOINT_NAMES,
    HAND_KP_NM_PER_RAD,
    HOME_KEY,
    HOME_Q_RAD,
    INDEX_JOINT_NAMES,
    INDEX_TIP_FRAME,
    ROBOT_JOINT_NAMES,
    THUMB_JOINT_NAMES,
    THUMB_TIP_FRAME,
    TIP_FRAMES,
)

if TYPE_CHECKING:
    import mujoco

__all__ = [
    "ACTUATOR_NAMES",
    "ARM_ACTUATOR_NAMES",
    "ARM_JOINT_NAMES",
    "ARM_KP_NM_PER_RAD",
    "GEL_CLASS",
    "GEL_GEOM_NAMES",
    "GEL_SIZE_M",
    "GEL_THICKNESS_M",
    "HAND_ACTUATOR_NAMES",
    "HAND_COMMAND_RATE_HZ",
    "HAND_FRAME",
    "HAND_JOINT_NAMES",
    "HAND_KP_NM_PER_RAD",
    "HAND_KP_PER_JOINT_NM_PER_RAD",
    "HAND_KV_NM_S_PER_RAD",
    "HAND_KV_PER_JOINT_NM_S_PER_RAD",
    "HAND_TORQUE_LIMIT_NM",
    "HOME_KEY",
    "HOME_Q_RAD",
    "INDEX_JOINT_NAMES",
    "INDEX_TIP_FRAME",
    "MODEL_DIR",
    "ROBOT_JOINT_NAMES",
    "ROBOT_XML",
    "RobotIndex",
    "SCENE_XML",
    "SITE_NAMES",
    "THUMB_JOINT_NAMES",
    "THUMB_TIP_FRAME",
    "TIP_FRAMES",
    "joint_limits",
    "load_model",
    "robot_index",
]

#: Folder of the robot model (Menagerie style: model, scene, README).
MODEL_DIR: Path = Path(__file__).resolve().parent / "models" / "fanuc_leaphand"
#: MJCF of the robot only: 14 joints, 14 position actuators, sites, gel pads, keyframe "home".
ROBOT_XML: Path = MODEL_DIR / "fanuc_leaphand.xml"
#: ROBOT_XML plus a floor and a light.
SCENE_XML: Path = MODEL_DIR / "scene.xml"

#: Position actuators, one per joint of ROBOT_JOINT_NAMES, same order ("act_" + joint name).
ARM_ACTUATOR_NAMES: tuple[str, ...] = tuple(f"act_{n}" for n in ARM_JOINT_NAMES)
HAND_ACTUATOR_NAMES: tuple[str, ...] = tuple(f"act_{n}" for n in HAND_JOINT_NAMES)
ACTUATOR_NAMES: tuple[str, ...] = ARM_ACTUATOR_NAMES + HAND_ACTUATOR_NAMES

#: Sites of the model: hand frame H, index GelSight (sensor 0), thumb GelSight (sensor 1).
SITE_NAMES: tuple[str, ...] = (HAND_FRAME, INDEX_TIP_FRAME, THUMB_TIP_FRAME)

#: Gel pad geoms (box, default class "gel"), index = sensor 0, thumb = sensor 1.
GEL_GEOM_NAMES: tuple[str, str] = ("index_gel", "thumb_gel")
GEL_CLASS = "gel"
# GEL_SIZE_M, GEL_THICKNESS_M: routing.robot_description (re-exported here).

# The hand's servos are the hardware driver's (routing.hand_servo: P 600, D 200, x0.75 on the
# side-to-side joint "0", Goal Current 350 mA). HAND_KP_NM_PER_RAD (routing.robot_description,
# re-exported here) is the flexion joints' kp; the paper's force control q_d = q + kp^-1 J^T F
# uses it (README "Actuation": derivation). The MJCF repeats these numbers (a test checks).
#: Velocity gain of the hand's flexion servos, N m s/rad.
HAND_KV_NM_S_PER_RAD = 0.08
#: kp of each active hand joint (HAND_JOINT_NAMES order), N m/rad: x0.75 on joint "0".
HAND_KP_PER_JOINT_NM_PER_RAD: tuple[float, ...] = tuple(
    HAND_KP_NM_PER_RAD * gain_scale(int(n)) for n in HAND_JOINT_NAMES)
#: kv of each active hand joint (HAND_JOINT_NAMES order), N m s/rad: D scales as P.
HAND_KV_PER_JOINT_NM_S_PER_RAD: tuple[float, ...] = tuple(
    HAND_KV_NM_S_PER_RAD * gain_scale(int(n)) for n in HAND_JOINT_NAMES)
#: Torque limit of the hand servos (actuator forcerange), N m: the Goal Current's cap, 0.182.
HAND_TORQUE_LIMIT_NM = torque_limit_nm()
#: Arm position-servo stiffness, N m/rad, joint_1..joint_6.
ARM_KP_NM_PER_RAD: tuple[float, ...] = (1.0e5, 1.0e5, 1.0e5, 2.0e4, 2.0e4, 2.0e4)

# HOME_KEY, HOME_Q_RAD (the keyframe's joints): routing.robot_description (re-exported here).


def load_model(path: Path | str = ROBOT_XML) -> mujoco.MjModel:
    """Compile an MJCF file (default: the robot) with MuJoCo; ModelError if it fails."""
    import mujoco

    path = Path(path)
    if not path.is_file():
        raise ModelError(f"robot MJCF not found: {path} (expected e.g. {ROBOT_XML})")
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except ValueError as exc:
        raise ModelError(f"{path}: MuJoCo cannot compile it: {exc}") from exc


def _id(model: mujoco.MjModel, kind: mujoco.mjtObj, name: str, what: str) -> int:
    import mujoco

    idx = mujoco.mj_name2id(model, kind, name)
    if idx < 0:
        counts = {
            mujoco.mjtObj.mjOBJ_JOINT: model.njnt,
            mujoco.mjtObj.mjOBJ_ACTUATOR: model.nu,
            mujoco.mjtObj.mjOBJ_SITE: model.nsite,
            mujoco.mjtObj.mjOBJ_GEOM: model.ngeom,
        }
        names = [mujoco.mj_id2name(model, kind, i) for i in range(counts[kind])]
        raise ModelError(f"the model has no {what} {name!r}; "
                         f"{choices(n for n in names if n)}")
    return idx


@dataclass(frozen=True)
class RobotIndex:
    """Addresses of the robot in a compiled MjModel (the robot alone or merged in a world).

    All arrays follow ROBOT_JOINT_NAMES order: ``qpos_adr`` into ``qpos``, ``dof_adr`` into
    ``qvel``/``qfrc_*``, ``actuator_id`` into ``ctrl``/``actuator_force``. ``site_id`` follows
    SITE_NAMES, ``gel_geom_id`` follows GEL_GEOM_NAMES.
    """

    joint_id: np.ndarray
    qpos_adr: np.ndarray
    dof_adr: np.ndarray
    actuator_id: np.ndarray
    site_id: np.ndarray
    gel_geom_id: np.ndarray


def robot_index(model: mujoco.MjModel) -> RobotIndex:
    """Look up the robot's joints, actuators, sites and gel geoms by name in ``model``."""
    import mujoco

    jnt = mujoco.mjtObj.mjOBJ_JOINT
    joint_id = np.array([_id(model, jnt, n, "joint") for n in ROBOT_JOINT_NAMES])
    act = mujoco.mjtObj.mjOBJ_ACTUATOR
    actuator_id = np.array([_id(model, act, n, "actuator") for n in ACTUATOR_NAMES])
    site = mujoco.mjtObj.mjOBJ_SITE
    site_id = np.array([_id(model, site, n, "site") for n in SITE_NAMES])
    geom = mujoco.mjtObj.mjOBJ_GEOM
    gel_geom_id = np.array([_id(model, geom, n, "geom") for n in GEL_GEOM_NAMES])
    return RobotIndex(
        joint_id=joint_id,
        qpos_adr=model.jnt_qposadr[joint_id].copy(),
        dof_adr=model.jnt_dofadr[joint_id].copy(),
        actuator_id=actuator_id,
        site_id=site_id,
        gel_geom_id=gel_geom_id,
    )


def joint_limits(model: mujoco.MjModel | None = None) -> JointLimits:
    """Position limits (rad) and actuator torque limits (N m) of the 14 robot joints.

    Read from ``model`` (default: ROBOT_XML compiled), in ROBOT_JOINT_NAMES order.
    """
    model = load_model() if model is None else model
    idx = robot_index(model)
    rng = model.jnt_range[idx.joint_id]
    torque = np.abs(model.actuator_forcerange[idx.actuator_id]).max(axis=1)
    return JointLimits(lower_rad=rng[:, 0].copy(), upper_rad=rng[:, 1].copy(),
                       torque_nm=torque.copy())
