"""The Dynamixel bus of the LEAP Hand: XC330 servos, Protocol 2.0 (dynamixel-sdk).

The control table (addresses, names, sizes), units, the Hardware Error Status bits, the angle
to tick conversion (LEAP angle = URDF joint angle + pi; ticks = LEAP angle x 4096 / 2 pi), the
SDK import and a port whose reply timeout follows the adapter's real USB latency timer. No
state: :mod:`routing.hardware.leap_hand` drives the hand with these, and re-exports them.
"""

from __future__ import annotations

import os
import select
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from routing.errors import BackendError
from routing.hand_servo import DXL_TICKS_PER_REV

TWO_PI = 2.0 * np.pi
DXL_RPM_UNIT = 0.229  # rev/min per Present Velocity unit
DXL_CURRENT_UNIT_MA = 1.0  # mA per Present Current / Goal Current unit (XC330)
RETURN_DELAY_UNIT_US = 2.0  # Return Delay Time unit, microseconds

# Dynamixel X-series (XC330) control table, Protocol 2.0: address -> (name, size in bytes).
ADDR_RETURN_DELAY_TIME = 9
ADDR_OPERATING_MODE = 11
ADDR_CURRENT_LIMIT = 38
ADDR_TORQUE_ENABLE = 64
ADDR_HARDWARE_ERROR_STATUS = 70
ADDR_POSITION_D_GAIN = 80
ADDR_POSITION_I_GAIN = 82
ADDR_POSITION_P_GAIN = 84
ADDR_GOAL_CURRENT = 102
ADDR_GOAL_POSITION = 116
ADDR_PRESENT_CURRENT = 126
ADDR_PRESENT_VELOCITY = 128
ADDR_PRESENT_POSITION = 132
STATE_READ_LENGTH = 10  # 126..135: current (2), velocity (4), position (4)
EEPROM_END = 64  # addresses below are EEPROM (writable only with torque off)
REGISTERS: dict[int, tuple[str, int]] = {
    ADDR_RETURN_DELAY_TIME: ("Return Delay Time", 1),
    ADDR_OPERATING_MODE: ("Operating Mode", 1),
    ADDR_CURRENT_LIMIT: ("Current Limit", 2),
    ADDR_TORQUE_ENABLE: ("Torque Enable", 1),
    ADDR_HARDWARE_ERROR_STATUS: ("Hardware Error Status", 1),
    ADDR_POSITION_D_GAIN: ("Position D Gain", 2),
    ADDR_POSITION_I_GAIN: ("Position I Gain", 2),
    ADDR_POSITION_P_GAIN: ("Position P Gain", 2),
    ADDR_GOAL_CURRENT: ("Goal Current", 2),
    ADDR_GOAL_POSITION: ("Goal Position", 4),
    ADDR_PRESENT_CURRENT: ("Present Current", 2),
    ADDR_PRESENT_VELOCITY: ("Present Velocity", 4),
    ADDR_PRESENT_POSITION: ("Present Position", 4),
}
MODE_CURRENT_BASED_POSITION = 5
#: Hardware Error Status (70) bits.
HARDWARE_ERROR_BITS: dict[int, str] = {0: "input voltage", 2: "overheating", 3: "motor encoder",
                                       4: "electrical shock", 5: "overload"}
ERRBIT_ALERT = 0x80  # status packet error byte: the servo has a hardware error


def register_name(addr: int, length: int | None = None) -> str:
    """'Goal Position (116)' or, for a block read, 'Present Current..Present Position (126, 10 bytes)'."""
    name = REGISTERS.get(addr, (f"address {addr}", 0))[0]
    if length is None or length == REGISTERS.get(addr, ("", -1))[1]:
        return f"{name} ({addr})"
    last = max((a for a in REGISTERS if addr <= a < addr + length), default=addr)
    return f"{name}..{REGISTERS[last][0]} ({addr}, {length} bytes)"


def hardware_error_text(status: int) -> str:
    """Names of the bits set in a Hardware Error Status value."""
    names = [n for bit, n in HARDWARE_ERROR_BITS.items() if status & (1 << bit)]
    return ", ".join(names) if names else "no bit named"


def rad_to_ticks(q_rad: ArrayLike) -> np.ndarray:
    """URDF joint angle (rad) -> Dynamixel position ticks (the LEAP Hand's zero is at pi)."""
    return np.round((np.asarray(q_rad, dtype=float) + np.pi) * DXL_TICKS_PER_REV / TWO_PI
                    ).astype(np.int64)


def ticks_to_rad(ticks: ArrayLike) -> np.ndarray:
    """Dynamixel position ticks -> URDF joint angle (rad)."""
    return np.asarray(ticks, dtype=float) * TWO_PI / DXL_TICKS_PER_REV - np.pi


def to_signed(value: int, nbytes: int) -> int:
    """A register value read as unsigned ``nbytes`` bytes, as the signed integer it encodes."""
    return int.from_bytes(int(value).to_bytes(nbytes, "little", signed=False), "little", signed=True)


def usb_latency_timer_ms(port: str, sysfs: Path = Path("/sys/bus/usb-serial/devices")) -> int | None:
    """The USB serial adapter's latency timer (ms) of ``port`` (symlinks resolved), or None when
    the port is not a USB serial device (e.g. a pseudo-terminal)."""
    tty = Path(os.path.realpath(port)).name
    try:
        return int((sysfs / tty / "latency_timer").read_text().strip())
    except (OSError, ValueError):
        return None


def import_sdk() -> Any:
    """The ``dynamixel_sdk`` module; a BackendError naming the extra to install without it."""
    try:
        import dynamixel_sdk
    except ImportError:
        raise BackendError("the LEAP Hand driver needs dynamixel-sdk: "
                           "pip install 'dlo-routing[hardware]'") from None
    return dynamixel_sdk


def port_with_timeout(sdk: Any, port_name: str, latency_ms: float, fixed_ms: float | None) -> Any:
    """A PortHandler whose reply timeout follows the real latency timer (the SDK assumes 16 ms)."""

    class _Port(sdk.PortHandler):
        #: Sum of the Return Delay Times of the replies the next request waits for, ms.
        reply_delay_ms = 0.0
        #: Fixed reply timeout, ms (None: from the packet's length and the latency timer).
        timeout_ms = fixed_ms

        def setPacketTimeout(self, packet_length: int) -> None:  # noqa: N802 - SDK name
            self.packet_start_time = self.getCurrentTime()
            if self.timeout_ms is not None:
                self.packet_timeout = self.timeout_ms + self.reply_delay_ms
            else:
                self.packet_timeout = (self.tx_time_per_byte * packet_length + self.reply_delay_ms
                                       + 2.0 * latency_ms + 2.0)

        def readPort(self, length: int) -> bytes:  # noqa: N802 - SDK name
            # wait (at most 1 ms, never past the packet timeout) for bytes instead of spinning:
            # the SDK polls a non-blocking port in a loop, which takes a whole CPU core
            remaining_s = (self.packet_timeout - self.getTimeSinceStart()) * 1e-3
            if remaining_s > 0 and self.ser.in_waiting == 0:
                select.select([self.ser.fileno()], [], [], min(remaining_s, 1e-3))
            return self.ser.read(length)

    return _Port(port_name)
