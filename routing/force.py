"""Hybrid position/force control for a position-controlled hand (paper eq. 2).

The LEAP Hand's Dynamixel servos run current-based position control with no integral term,
so in a quasi-static grasp the joint torque is ``tau = kp (q_d - q)``. Asking a fingertip to
exert a force ``F_d`` on the object is then a position offset:

    q_d = q_t + kp^-1 J(q_t)^T F_d                                   (eq. 2)

with ``q_t`` the finger's target from the IK and ``J`` the 3 x 4 positional Jacobian of the
fingertip contact point, expressed in the same frame as ``F_d``. For gripping, the index tip
pushes towards the thumb tip and the thumb tip towards the index tip with ``F_grip`` each,
along the line between them.

Pure numpy: the caller gives Jacobians and tip positions (from ``routing.ik``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from routing.errors import ConfigError


@dataclass(frozen=True)
class GripCommand:
    """Result of :func:`grip_joint_targets`.

    ``q_index_rad`` / ``q_thumb_rad`` are the 4 joint targets per finger to send;
    ``force_index_n`` / ``force_thumb_n`` the commanded tip forces (frame of the Jacobians);
    ``torque_limited`` is true when the force offset had to be scaled down to respect the
    servo torque limit, ``joint_limited`` when a target was clipped to a joint limit.
    """

    q_index_rad: np.ndarray
    q_thumb_rad: np.ndarray
    force_index_n: np.ndarray
    force_thumb_n: np.ndarray
    torque_limited: bool
    joint_limited: bool


def _check_vec(name: str, value: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != shape:
        raise ConfigError(f"force control: {name} must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"force control: {name} contains NaN or inf")
    return arr


def force_offset_rad(
    jacobian_tip: np.ndarray,
    force_n: np.ndarray,
    kp_nm_per_rad: float | np.ndarray,
    torque_limit_nm: float | np.ndarray,
) -> tuple[np.ndarray, bool]:
    """Joint offset ``kp^-1 J^T F`` (rad) for one finger, scaled to respect the torque limit.

    ``jacobian_tip`` is (3, n) m/rad, ``force_n`` (3,) N in the Jacobian's frame. The offset is
    scaled uniformly (direction kept) so that ``|kp * offset| <= torque_limit`` per joint.
    Returns (offset, scaled?).
    """
    tau = jacobian_tip.T @ force_n
    kp = np.broadcast_to(np.asarray(kp_nm_per_rad, dtype=float), tau.shape)
    tau_max = np.broadcast_to(np.asarray(torque_limit_nm, dtype=float), tau.shape)
    if np.any(kp <= 0):
        raise ConfigError(f"force control: kp must be > 0 N m/rad, got {kp_nm_per_rad}")
    ratio = np.max(np.abs(tau) / np.maximum(tau_max, 1e-12)) if tau.size else 0.0
    scaled = bool(ratio > 1.0)
    if scaled:
        tau = tau / ratio
    return tau / kp, scaled


def grip_forces_n(p_index: np.ndarray, p_thumb: np.ndarray, f_grip_n: float) -> tuple[np.ndarray, np.ndarray]:
    """Tip forces for a grip of ``f_grip_n`` N along the line between the tips.

    Returns (force on the index tip, force on the thumb tip): each pushes towards the other tip.
    When the tips coincide (closer than 0.1 mm) no direction is defined and zero is returned.
    """
    d = np.asarray(p_thumb, dtype=float) - np.asarray(p_index, dtype=float)
    n = float(np.linalg.norm(d))
    if n < 1e-4:
        return np.zeros(3), np.zeros(3)
    u = d / n
    return f_grip_n * u, -f_grip_n * u


def grip_joint_targets(
    q_index_t_rad: np.ndarray,
    q_thumb_t_rad: np.ndarray,
    jac_index: np.ndarray,
    jac_thumb: np.ndarray,
    p_index: np.ndarray,
    p_thumb: np.ndarray,
    f_grip_n: float,
    kp_nm_per_rad: float | np.ndarray,
    torque_limit_nm: float | np.ndarray,
    lower_rad: np.ndarray,
    upper_rad: np.ndarray,
    grip_direction: np.ndarray | None = None,
) -> GripCommand:
    """Eq. (2) for both fingers: IK targets plus the grip-force offsets, clipped to limits.

    ``q_*_t_rad`` (4,) IK targets; ``jac_*`` (3, 4) positional Jacobians of the tip contact
    points at the IK targets; ``p_*`` (3,) tip positions (same frame as the Jacobians);
    ``lower_rad``/``upper_rad`` (8,) limits of index then thumb joints. ``grip_direction``
    optionally overrides the index->thumb unit direction (needed when the tips touch, e.g. a
    closed V, where the line between them is undefined): the index is pushed along it and the
    thumb against it.
    """
    if not np.isfinite(f_grip_n) or f_grip_n < 0:
        raise ConfigError(f"force control: f_grip_n must be a finite force >= 0 N, got {f_grip_n}")
    qi = _check_vec("q_index_t_rad", q_index_t_rad, (4,))
    qt = _check_vec("q_thumb_t_rad", q_thumb_t_rad, (4,))
    ji = _check_vec("jac_index", jac_index, (3, 4))
    jt = _check_vec("jac_thumb", jac_thumb, (3, 4))
    if grip_direction is not None:
        u = _check_vec("grip_direction", grip_direction, (3,))
        u = u / max(float(np.linalg.norm(u)), 1e-12)
        f_i, f_t = f_grip_n * u, -f_grip_n * u
    else:
        f_i, f_t = grip_forces_n(_check_vec("p_index", p_index, (3,)),
                                 _check_vec("p_thumb", p_thumb, (3,)), f_grip_n)
    kp = np.broadcast_to(np.asarray(kp_nm_per_rad, dtype=float), (8,))
    tau_max = np.broadcast_to(np.asarray(torque_limit_nm, dtype=float), (8,))
    di, si = force_offset_rad(ji, f_i, kp[:4], tau_max[:4])
    dt, st = force_offset_rad(jt, f_t, kp[4:], tau_max[4:])
    q = np.concatenate([qi + di, qt + dt])
    lo = _check_vec("lower_rad", lower_rad, (8,))
    hi = _check_vec("upper_rad", upper_rad, (8,))
    q_clipped = np.clip(q, lo, hi)
    return GripCommand(
        q_index_rad=q_clipped[:4],
        q_thumb_rad=q_clipped[4:],
        force_index_n=f_i,
        force_thumb_n=f_t,
        torque_limited=si or st,
        joint_limited=bool(np.any(q_clipped != q)),
    )
