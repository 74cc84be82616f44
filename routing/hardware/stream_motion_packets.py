"""FANUC Stream Motion (J519) packets: types, status bits, the big-endian layouts, and
packing / unpacking of the start, stop, threshold, command and status packets.

Layouts: FANUC's J519 manual, as used in FANUC's ROS 2 driver (``FANUC-CORPORATION/fanuc_driver``,
``fanuc_libs/stream_motion``); this code is our own. No sockets and no state:
:mod:`routing.hardware.fanuc_stream_motion` (the driver) uses these and re-exports them.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

STREAM_MOTION_PORT = 60015
N_ARM_AXES = 6
MAX_AXES = 9

# Packet types (external device -> controller unless noted).
PACKET_STOP = 2
PACKET_THRESHOLD = 3          # request; the controller's answer has the same type
PACKET_START = 200
PACKET_COMMAND = 201
THRESHOLD_VERSION = 1         # version number of the threshold request
THRESHOLD_VELOCITY, THRESHOLD_ACCELERATION, THRESHOLD_JERK = 0, 1, 2
THRESHOLD_NAMES = {THRESHOLD_VELOCITY: "velocity", THRESHOLD_ACCELERATION: "acceleration",
                   THRESHOLD_JERK: "jerk"}
THRESHOLD_ENTRIES = 20        # limit table: 20 speed bands (5 % .. 100 % of the max speed)
COMMAND_UNUSED = 0xFFFF
IO_BYTES = 256

# Status byte bits (controller -> external device).
STATUS_READY = 0x01           # ready for command packets (the Stream Motion TP program runs)
STATUS_COMMAND_RECEIVED = 0x02
STATUS_SYSRDY = 0x04
STATUS_IN_MOTION = 0x08
# robot_status byte bits.
ROBOT_IN_ERROR = 0x01
ROBOT_TP_ENABLED = 0x02
ROBOT_E_STOPPED = 0x04
CONTACT_STOP_NAMES = {0: "none", 1: "SAFE", 2: "STOP", 3: "DSBL", 4: "ESCP"}
CONTACT_STOP_STOP, CONTACT_STOP_ESCP = 2, 4

# Big-endian struct layouts.
START_STOP_FMT = struct.Struct(">II")                       # type, version: 8 bytes
THRESHOLD_REQUEST_FMT = struct.Struct(">IIII")              # type, version, axis, kind: 16
THRESHOLD_REPLY_FMT = struct.Struct(">IIIIII20f20f")        # + max cart speed, interval: 184
COMMAND_FMT = struct.Struct(f">IIIBBH9d{IO_BYTES}s")        # 344 bytes
STATUS_HEAD_FMT = struct.Struct(">IIIBBBBI9f9f9ff")         # 132 bytes, both versions
STATUS_FORCE_FMT = struct.Struct(">6fI")                    # 28 bytes, newer version only
STATUS_V3_SIZE = STATUS_HEAD_FMT.size + IO_BYTES            # 388: no force data
STATUS_FORCE_SIZE = STATUS_HEAD_FMT.size + STATUS_FORCE_FMT.size + IO_BYTES  # 416


def pack_start(version: int) -> bytes:
    """Start packet (type 200): the controller starts sending status packets."""
    return START_STOP_FMT.pack(PACKET_START, version)


def pack_stop(version: int) -> bytes:
    """Stop packet (type 2): the controller stops the stream."""
    return START_STOP_FMT.pack(PACKET_STOP, version)


def pack_threshold_request(axis: int, kind: int) -> bytes:
    """Threshold request (type 3) for ``axis`` 1..9 and ``kind`` 0 velocity, 1 acc, 2 jerk."""
    if not 1 <= axis <= MAX_AXES or kind not in THRESHOLD_NAMES:
        raise ValueError(f"threshold request: axis {axis} (1..9), kind {kind} (0, 1, 2)")
    return THRESHOLD_REQUEST_FMT.pack(PACKET_THRESHOLD, THRESHOLD_VERSION, axis, kind)


def pack_command(version: int, sequence_no: int, joints_deg: np.ndarray, last: bool) -> bytes:
    """Command packet (type 201): joint angles (deg, controller convention) for one period."""
    q = np.zeros(MAX_AXES)
    q[:len(joints_deg)] = joints_deg
    return COMMAND_FMT.pack(PACKET_COMMAND, version, sequence_no & 0xFFFFFFFF, int(bool(last)),
                            1, COMMAND_UNUSED, *q.tolist(), bytes(IO_BYTES))


@dataclass(frozen=True)
class ThresholdReply:
    """The controller's limit table for one axis and one quantity (deg/s, deg/s^2, deg/s^3)."""

    axis: int
    kind: int
    max_cartesian_speed: int
    interval: int
    no_payload: tuple[float, ...]
    full_payload: tuple[float, ...]

    def conservative(self) -> float:
        """The smallest entry of the table (any speed band, any payload)."""
        return float(min(min(self.no_payload), min(self.full_payload)))


def unpack_threshold_reply(data: bytes) -> ThresholdReply:
    if len(data) != THRESHOLD_REPLY_FMT.size:
        raise ValueError(f"threshold reply of {len(data)} bytes, expected {THRESHOLD_REPLY_FMT.size}")
    v = THRESHOLD_REPLY_FMT.unpack(data)
    return ThresholdReply(axis=v[2], kind=v[3], max_cartesian_speed=v[4], interval=v[5],
                          no_payload=tuple(v[6:26]), full_payload=tuple(v[26:46]))


@dataclass(frozen=True)
class StatusPacket:
    """One status packet of the controller (angles in deg, controller convention)."""

    packet_type: int
    version: int
    sequence_no: int
    status: int
    robot_status: int
    contact_stop: int
    time_stamp_ms: int
    position: np.ndarray        # (9,) Cartesian position of the flange (mm, deg)
    joints_deg: np.ndarray      # (9,)
    current: np.ndarray         # (9,) motor currents (A)
    safety_scale: float
    force: np.ndarray | None    # (6,) Fx Fy Fz (N) Mx My Mz (N m); None in the older version
    force_sensor_type: int | None


def unpack_status(data: bytes) -> StatusPacket:
    """Decode a status packet of either version (388 bytes without force data, 416 with)."""
    if len(data) not in (STATUS_V3_SIZE, STATUS_FORCE_SIZE):
        raise ValueError(f"status packet of {len(data)} bytes, expected {STATUS_V3_SIZE} "
                         f"(without force data) or {STATUS_FORCE_SIZE} (with force data)")
    h = STATUS_HEAD_FMT.unpack_from(data, 0)
    force = fs_type = None
    if len(data) == STATUS_FORCE_SIZE:
        f = STATUS_FORCE_FMT.unpack_from(data, STATUS_HEAD_FMT.size)
        force, fs_type = np.array(f[:6]), int(f[6])
    return StatusPacket(packet_type=h[0], version=h[1], sequence_no=h[2], status=h[3],
                        robot_status=h[4], contact_stop=h[5], time_stamp_ms=h[7],
                        position=np.array(h[8:17]), joints_deg=np.array(h[17:26]),
                        current=np.array(h[26:35]), safety_scale=float(h[35]),
                        force=force, force_sensor_type=fs_type)

