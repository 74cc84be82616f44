"""The robot's description: joint names, frames, gel size, image shape and the home pose.

The one module that says what the robot (FANUC LR Mate 200iD + LEAP Hand + two GelSight Minis)
is made of, shared by the backend interface, the IK, the simulation and the hardware backend.
It imports neither MuJoCo nor a backend. The robot's model *file* is not named here: a backend
gives it (:meth:`routing.backend.Backend.robot_model_path`), and the application layer
(``routing/app``) registers the project's model as the default of the tools that run without a
backend (:func:`set_default_model_path`).

Units: rad, m, N m, Hz. Conventions: docs/architecture.md.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from routing.errors import ModelError
from routing.hand_servo import LEAP_P_GAIN, kp_nm_per_rad

ARM_JOINT_NAMES: tuple[str, ...] = tuple(f"joint_{i}" for i in range(1, 7))
INDEX_JOINT_NAMES: tuple[str, ...] = ("1", "0", "2", "3")
THUMB_JOINT_NAMES: tuple[str, ...] = ("12", "13", "14", "15")
HAND_JOINT_NAMES: tuple[str, ...] = INDEX_JOINT_NAMES + THUMB_JOINT_NAMES
#: The 14 IK variables, in order: arm, index, thumb.
ROBOT_JOINT_NAMES: tuple[str, ...] = ARM_JOINT_NAMES + HAND_JOINT_NAMES

#: Frame (MJCF site / pinocchio frame) names shared by the model, the IK and the backend.
HAND_FRAME = "palm_lower"
INDEX_TIP_FRAME = "finger0_tip_center"
THUMB_TIP_FRAME = "thumb_tip_center"
TIP_FRAMES: tuple[str, str] = (INDEX_TIP_FRAME, THUMB_TIP_FRAME)

#: Highest rate at which the LEAP Hand accepts position commands (Dynamixel bus), Hz.
HAND_COMMAND_RATE_HZ = 90.0

#: Tactile image shape (rows, columns) of both GelSight Minis.
TACTILE_SHAPE: tuple[int, int] = (240, 320)
#: Gel contact surface (x, y) extent in the sensor frame, m (14.3 mm along x, 18.6 mm along y).
GEL_SIZE_M: tuple[float, float] = (0.0143, 0.0186)
#: Gel pad thickness, m: the pad occupies -GEL_THICKNESS_M <= z <= 0 of the sensor frame.
GEL_THICKNESS_M = 0.003

#: Stiffness of the LEAP Hand's current-based position loop with the P gain the hardware
#: driver writes (routing.hand_servo.LEAP_P_GAIN = 600, the LEAP Hand API's), N m/rad: 1.589
#: (derivation: sim/models/fanuc_leaphand/README.md, "Actuation"). Eq. (2) divides by it. The
#: side-to-side joint "0" has 0.75 x this on the hardware and in the sim (hand_servo).
HAND_KP_NM_PER_RAD = kp_nm_per_rad(LEAP_P_GAIN)

#: Name of the MJCF keyframe that holds the paper's initial configuration.
HOME_KEY = "home"
#: The paper's initial joints (ROBOT_JOINT_NAMES order), rad. The robot MJCF's keyframe
#: :data:`HOME_KEY` holds the same values (:func:`home_q_rad` reads it; a test compares them).
HOME_Q_RAD: np.ndarray = np.array(
    [0.0, 0.0, 0.0, 0.0, -np.pi / 2, 0.0,
     1.8714565, 0.11044662, -0.48933986, 0.15493207,
     1.57079637, 0.00460194, 0.61359233, -0.6304661]
)
HOME_Q_RAD.setflags(write=False)


def home_q_rad(model_path: str | Path, key: str = HOME_KEY) -> np.ndarray:
    """The joints of keyframe ``key`` of the robot MJCF ``model_path`` (ROBOT_JOINT_NAMES order,
    rad), read with ElementTree (no MuJoCo). The keyframe's ``qpos`` must list the model's 14
    joints in that order; ModelError otherwise."""
    path = Path(model_path)
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise ModelError(f"{path}: cannot read the robot MJCF: {exc}") from None
    for node in root.iter("key"):
        if node.get("name") == key:
            try:
                q = np.array([float(v) for v in (node.get("qpos") or "").split()])
            except ValueError:
                raise ModelError(f"{path}: keyframe {key!r}: qpos is not a list of numbers") from None
            if q.shape != (len(ROBOT_JOINT_NAMES),):
                raise ModelError(f"{path}: keyframe {key!r}: expected {len(ROBOT_JOINT_NAMES)} qpos "
                                 f"values ({', '.join(ROBOT_JOINT_NAMES)}), got {q.size}")
            return q
    raise ModelError(f"{path}: no keyframe named {key!r}")


_default_model_path: Path | None = None


def set_default_model_path(path: str | Path | None) -> None:
    """Register the robot model used when no backend gives one (the IK's default, the IK
    benchmark); called by the application layer. None forgets it."""
    global _default_model_path
    _default_model_path = None if path is None else Path(path)


def registered_model_path() -> Path | None:
    """The model registered by :func:`set_default_model_path`, or None."""
    return _default_model_path


def reference_urdf_path() -> Path | None:
    """The authors' URDF at ``<repo>/../shared/reference/fanuc_leaphand.urdf`` if present."""
    repo_root = Path(__file__).resolve().parents[1]
    path = repo_root.parent / "shared" / "reference" / "fanuc_leaphand.urdf"
    return path if path.is_file() else None


def default_model_path() -> Path:
    """The registered robot model if it exists, else the reference URDF; ModelError if neither."""
    for path in (_default_model_path, reference_urdf_path()):
        if path is not None and path.is_file():
            return path
    raise ModelError(
        "no robot model found: no model registered by the application layer "
        "(routing.app.compose()) and ../shared/reference/fanuc_leaphand.urdf does not exist; "
        "pass path=<.xml or .urdf>"
    )
