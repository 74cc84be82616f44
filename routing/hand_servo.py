"""The LEAP Hand's position servos: the register values the hardware driver writes and the
joint-space servo they make (one source for ``routing.hardware.leap_hand``, ``routing.backend`` and
the simulation's actuators, ``sim.robot`` / the MJCF).

The hand's Dynamixel XC330-M288-T run in current-based position mode (5) with zero
integral gain, i.e. the paper's tau = kp (q_d - q) - kv qdot, with the current (so the
torque) capped by Goal Current. Conversions (derivation: sim/models/fanuc_leaphand/README.md,
"Actuation"):

- kp (N m/rad) = P / 128 (mA per tick of error) x 4096 / 2 pi (ticks/rad) x 1e-3 x K_t;
- torque limit (N m) = Goal Current (mA) x 1e-3 x K_t,

with K_t = 0.93 N m / 1.8 A = 0.52 N m/A (the XC330-M288-T's stall point). The LEAP Hand API
lowers P and D by 0.75 on the side-to-side (MCP abduction) joints, motor ids 0, 4, 8 (index,
middle, ring; of the active joints only the index's ``"0"``).
"""

from __future__ import annotations

import math

#: Position P Gain (register 84) of every servo, as in the LEAP Hand API.
LEAP_P_GAIN = 600
#: Position I Gain (82): 0 (eq. (2) assumes a pure P servo).
LEAP_I_GAIN = 0
#: Position D Gain (80), as in the LEAP Hand API.
LEAP_D_GAIN = 200
#: Factor on P and D of the side-to-side joints.
LEAP_SIDE_GAIN_SCALE = 0.75
#: Motor ids of the side-to-side (MCP abduction) joints: index, middle, ring.
LEAP_SIDE_IDS: tuple[int, ...] = (0, 4, 8)
#: Goal Current (102, RAM), mA: the current cap of current-based position mode.
LEAP_GOAL_CURRENT_MA = 350

#: Encoder ticks per revolution of the XC330.
DXL_TICKS_PER_REV = 4096
#: Torque per current of the XC330-M288-T, N m/A (stall 0.93 N m at 1.8 A, rounded).
XC330_TORQUE_PER_CURRENT_NM_A = 0.52


def kp_nm_per_rad(p_gain: float = LEAP_P_GAIN) -> float:
    """Servo stiffness (N m/rad) of a Position P Gain: P / 128 mA per tick x ticks/rad x K_t."""
    return p_gain / 128.0 * DXL_TICKS_PER_REV / (2.0 * math.pi) * 1e-3 * XC330_TORQUE_PER_CURRENT_NM_A


def torque_limit_nm(goal_current_ma: float = LEAP_GOAL_CURRENT_MA) -> float:
    """Torque cap (N m) of a Goal Current (mA)."""
    return goal_current_ma * 1e-3 * XC330_TORQUE_PER_CURRENT_NM_A


def gain_scale(motor_id: int) -> float:
    """Factor on P and D of one servo (LEAP_SIDE_GAIN_SCALE on the side-to-side joints)."""
    return LEAP_SIDE_GAIN_SCALE if motor_id in LEAP_SIDE_IDS else 1.0
