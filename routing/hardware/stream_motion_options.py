"""The options of the FANUC Stream Motion driver (the hardware file's ``arm.options``): what
each one means (:data:`OPTION_DOC`) and their checked reading, every error naming the option.
"""

from __future__ import annotations

import math
from typing import Any

from routing.errors import ConfigError
from routing.hardware.stream_motion_packets import STREAM_MOTION_PORT

#: The hardware file's ``arm.options`` of the FANUC driver: name -> what it means.
OPTION_DOC = {
    "host": "controller IP address (required)",
    "port": f"controller UDP port (default {STREAM_MOTION_PORT})",
    "local_port": "local UDP port (0 = any)",
    "protocol_version": "version number in start/command/stop packets (default 3)",
    "period_ms": "controller period in ms: 8 or 4 (checked against its time stamps)",
    "joint_signs": "6 values +1/-1: controller sign of each model joint",
    "zero_offsets_deg": "6 values: controller angle (deg) at model angle 0",
    "j23_coupling": "J2/J3 interaction factor: 0 (J3 relative to J2) or 1 (J3 to horizontal)",
    "limit_fraction": "fraction (0, 1] of the controller's limits the follower uses",
    "max_speed_deg_s": "cap on each joint's speed (deg/s), a number or 6 numbers",
    "max_missed_status": "consecutive missed/late status packets tolerated",
    "late_factor": "a status arriving later than late_factor * period counts as late",
    "connect_timeout_s": "timeout of each threshold request and of the start (s)",
    "safety_scale_unscaled": "safety_scale value meaning 'not scaled' (default: value at start)",
    "target_rate_hz": "rate of the backend's joint targets (default 90)",
    "stop_timeout_s": "longest smooth stop before the stream is cut (s)",
}


def float_list(name: str, value: Any, n: int) -> tuple[float, ...]:
    """``value`` (one number or ``n`` numbers) as ``n`` finite floats; a ConfigError naming the option."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = [value] * n
    try:
        out = tuple(float(x) for x in value)
    except (TypeError, ValueError):
        raise ConfigError(f"arm.options.{name}: expected {n} numbers, got {value!r}") from None
    if len(out) != n or not all(math.isfinite(x) for x in out):
        raise ConfigError(f"arm.options.{name}: expected {n} finite numbers, got {value!r}")
    return out


def int_option(o: dict[str, Any], name: str, default: int, lo: int, hi: int) -> int:
    """``o[name]`` (or ``default``) as an integer in [lo, hi]; a ConfigError naming the option."""
    v = o.get(name, default)
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise ConfigError(f"arm.options.{name}: expected an integer in [{lo}, {hi}], got {v!r}")
    return v


def float_option(o: dict[str, Any], name: str, default: float, lo: float, hi: float) -> float:
    """``o[name]`` (or ``default``) as a number in [lo, hi]; a ConfigError naming the option."""
    v = o.get(name, default)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not lo <= v <= hi:
        raise ConfigError(f"arm.options.{name}: expected a number in [{lo}, {hi}], got {v!r}")
    return float(v)
