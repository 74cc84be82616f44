"""The hardware backend: the real LEAP Hand, FANUC arm and GelSight Minis, one module per device.

- :mod:`routing.hardware.backend`: :class:`HardwareBackend` (the :class:`routing.backend.Backend`
  of the real robot), the hardware file (:class:`HardwareConfig`), the safe policy and the
  factory :func:`create`;
- :mod:`routing.hardware.leap_hand`: the LEAP Hand's Dynamixel bus driver;
- :mod:`routing.hardware.fanuc_stream_motion`: the FANUC arm over Stream Motion (J519);
- :mod:`routing.hardware.hand_commands`: ``routing hardware configure``, ``routing bench hand``.

The GelSight Mini camera driver is :mod:`routing.tactile.gelsight_mini`. This package imports
nothing from ``sim`` or ``skills``; the robot model path is passed in by the application layer
(``robot_model_path=`` of :func:`create`). See docs/hardware.md.
"""

from routing.hardware.backend import (
    HAND_OPEN_Q_RAD,
    ArmDriver,
    GelSightMiniDriver,
    HandDriver,
    HardwareBackend,
    HardwareConfig,
    TactileDriver,
    create,
    decide_safe_policy,
    limits_from_model,
    tactile_drivers,
)
from routing.hardware.leap_hand import (
    ADDR_CURRENT_LIMIT,
    ADDR_GOAL_CURRENT,
    ADDR_GOAL_POSITION,
    ADDR_OPERATING_MODE,
    ADDR_POSITION_D_GAIN,
    ADDR_POSITION_I_GAIN,
    ADDR_POSITION_P_GAIN,
    ADDR_PRESENT_CURRENT,
    ADDR_PRESENT_POSITION,
    ADDR_PRESENT_VELOCITY,
    ADDR_TORQUE_ENABLE,
    DXL_TICKS_PER_REV,
    HAND_SAFE_POLICIES,
    MODE_CURRENT_BASED_POSITION,
    HandFault,
    HandReading,
    HandSafePolicy,
    LeapHandDriver,
    LeapHandSettings,
    rad_to_ticks,
    ticks_to_rad,
)

__all__ = [
    "ADDR_CURRENT_LIMIT", "ADDR_GOAL_CURRENT", "ADDR_GOAL_POSITION", "ADDR_OPERATING_MODE",
    "ADDR_POSITION_D_GAIN", "ADDR_POSITION_I_GAIN", "ADDR_POSITION_P_GAIN", "ADDR_PRESENT_CURRENT",
    "ADDR_PRESENT_POSITION", "ADDR_PRESENT_VELOCITY", "ADDR_TORQUE_ENABLE", "DXL_TICKS_PER_REV",
    "HAND_OPEN_Q_RAD", "HAND_SAFE_POLICIES", "MODE_CURRENT_BASED_POSITION", "ArmDriver",
    "GelSightMiniDriver", "HandDriver", "HandFault", "HandReading", "HandSafePolicy", "HardwareBackend",
    "HardwareConfig", "LeapHandDriver", "LeapHandSettings", "TactileDriver", "create",
    "decide_safe_policy", "limits_from_model", "rad_to_ticks", "tactile_drivers", "ticks_to_rad",
]
