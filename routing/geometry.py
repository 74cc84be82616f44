"""Rotations and 4x4 poses: the one home of the small geometry helpers.

Rotations are 3x3 float64 matrices acting on column vectors (``R @ p``); angles are in
radians, right-handed about the named axis. Poses are 4x4 homogeneous matrices (numpy), the
rotation in ``[:3, :3]`` and the position in metres in ``[:3, 3]``. Pure numpy: imported by
the core, the skills and ``sim`` alike.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["rot_x", "rot_y", "rot_z", "rot_axis", "rpy_to_matrix", "pose_from", "with_rotation"]


def rot_x(a_rad: float) -> np.ndarray:
    """Rotation by ``a_rad`` about x (3, 3)."""
    c, s = np.cos(a_rad), np.sin(a_rad)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a_rad: float) -> np.ndarray:
    """Rotation by ``a_rad`` about y (3, 3)."""
    c, s = np.cos(a_rad), np.sin(a_rad)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a_rad: float) -> np.ndarray:
    """Rotation by ``a_rad`` about z (3, 3)."""
    c, s = np.cos(a_rad), np.sin(a_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


_AXES = {"x": rot_x, "y": rot_y, "z": rot_z}


def rot_axis(axis: str, a_rad: float) -> np.ndarray:
    """Rotation by ``a_rad`` about ``axis`` (``"x"``, ``"y"`` or ``"z"``)."""
    try:
        return _AXES[axis](a_rad)
    except KeyError:
        raise ValueError(f"rotation axis must be 'x', 'y' or 'z', got {axis!r}") from None


def rpy_to_matrix(rpy_rad: Sequence[float] | np.ndarray) -> np.ndarray:
    """Rotation of roll, pitch, yaw (rad): ``rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)``, expanded."""
    r, p, y = rpy_rad
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def pose_from(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """4x4 pose from rotation (3, 3) and position (3,) (m)."""
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def with_rotation(T: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Copy of the pose ``T`` (4, 4) with its rotation replaced by ``R`` (3, 3); position kept."""
    out = np.array(T, dtype=float)
    out[:3, :3] = R
    return out
