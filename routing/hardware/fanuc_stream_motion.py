"""FANUC Stream Motion (option J519): an :class:`routing.hardware.ArmDriver` over UDP.

The controller (R-30iB Plus / R-30iB Mini Plus with J519, TP program running Stream Motion)
listens on UDP port 60015. The exchange, all fields big-endian (network order):

1. the driver asks, per axis and quantity, for the joint limits the controller enforces
   (threshold request, type 3: velocity deg/s, acceleration deg/s^2, jerk deg/s^3);
2. it sends the start packet (type 200); the controller then sends one status packet every
   control period (8 ms or 4 ms: sequence number, flags, joint angles in degrees, motor currents,
   on newer controllers also force data);
3. every status packet that says "ready for commands" is answered by exactly one command packet
   (type 201) with the same sequence number and the six joint angles in degrees;
4. the stream ends with a command flagged "last", then the stop packet (type 2).

A real-time sender thread does step 3: it interpolates the joint targets the backend writes
(at 90 Hz) to the controller's rate with a jerk-limited follower that never exceeds the limits
read in step 1 (times ``limit_fraction``), so the controller never aborts the stream for a step
that is too large.

Joint convention: the model's joint angles ``q`` (rad, the MJCF ``joint_1``..``joint_6``) map
to the controller's ``c`` (deg) as ``d = sign * degrees(q) + zero_offset_deg`` then
``c3 = d3 - j23_coupling * d2`` (FANUC's J2/J3 interaction: with ``j23_coupling: 1`` the
controller's J3 is the forearm's angle to the horizontal instead of its angle to the upper
arm). All three are options in the hardware file; see docs/fanuc.md.

Deadman: more than ``max_missed_status`` consecutive missed or late status packets, a sequence
gap or out-of-order packet, a status that says the controller is not ready, in error, e-stopped,
in a contact stop or scaled by the safety function, ends the stream (a smooth stop with the last
command flagged when the controller still answers) and every later ``read``/``write`` raises
:class:`routing.errors.BackendError` with the reason, so the tree cannot end in SUCCESS.

Packet layouts: FANUC's J519 manual, as used in FANUC's ROS 2 driver
(``FANUC-CORPORATION/fanuc_driver``, ``fanuc_libs/stream_motion``); this code is our own.
"""

from __future__ import annotations

import atexit
import collections
import logging
import math
import socket
import sys
import threading
import time
import weakref
from dataclasses import dataclass
from typing import Any

import numpy as np

from routing.errors import BackendError, ConfigError, choices
from routing.hardware.jerk_limited import AxisLimits, JerkLimitedFollower
from routing.hardware.stream_motion_options import OPTION_DOC, float_list, float_option, int_option
from routing.hardware.stream_motion_packets import (
    COMMAND_FMT,
    COMMAND_UNUSED,
    CONTACT_STOP_ESCP,
    CONTACT_STOP_NAMES,
    CONTACT_STOP_STOP,
    IO_BYTES,
    MAX_AXES,
    N_ARM_AXES,
    PACKET_COMMAND,
    PACKET_START,
    PACKET_STOP,
    PACKET_THRESHOLD,
    ROBOT_E_STOPPED,
    ROBOT_IN_ERROR,
    ROBOT_TP_ENABLED,
    START_STOP_FMT,
    STATUS_COMMAND_RECEIVED,
    STATUS_FORCE_FMT,
    STATUS_FORCE_SIZE,
    STATUS_HEAD_FMT,
    STATUS_IN_MOTION,
    STATUS_READY,
    STATUS_SYSRDY,
    STATUS_V3_SIZE,
    STREAM_MOTION_PORT,
    THRESHOLD_ACCELERATION,
    THRESHOLD_ENTRIES,
    THRESHOLD_JERK,
    THRESHOLD_NAMES,
    THRESHOLD_REPLY_FMT,
    THRESHOLD_REQUEST_FMT,
    THRESHOLD_VELOCITY,
    THRESHOLD_VERSION,
    StatusPacket,
    ThresholdReply,
    pack_command,
    pack_start,
    pack_stop,
    pack_threshold_request,
    unpack_status,
    unpack_threshold_reply,
)

log = logging.getLogger(__name__)

# --------------------------------------------------------------------------------------------
# Joint convention
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class JointConvention:
    """Model joints (rad, MJCF) <-> controller joints (deg).

    ``d = sign * degrees(q) + zero_offset_deg``; ``c = d`` except
    ``c3 = d3 - j23_coupling * d2`` (J2/J3 interaction).
    """

    signs: tuple[float, ...] = (1.0,) * N_ARM_AXES
    zero_offsets_deg: tuple[float, ...] = (0.0,) * N_ARM_AXES
    j23_coupling: float = 0.0

    def to_controller_deg(self, q_rad: np.ndarray) -> np.ndarray:
        d = np.asarray(self.signs) * np.degrees(np.asarray(q_rad, float)) + self.zero_offsets_deg
        d[2] -= self.j23_coupling * d[1]
        return d

    def to_model_rad(self, c_deg: np.ndarray) -> np.ndarray:
        d = np.array(c_deg[:N_ARM_AXES], dtype=float)
        d[2] += self.j23_coupling * d[1]
        return np.radians((d - self.zero_offsets_deg) * np.asarray(self.signs))

    def rate_to_model(self, c_dot_deg: np.ndarray) -> np.ndarray:
        """Controller joint rates (deg/s) -> model joint rates (rad/s) (no offsets)."""
        d = np.array(c_dot_deg[:N_ARM_AXES], dtype=float)
        d[2] += self.j23_coupling * d[1]
        return np.radians(d * np.asarray(self.signs))


# --------------------------------------------------------------------------------------------
# The driver
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ArmStatus:
    """What the last status packet said, in the model convention.

    ``stamp_s``: the controller's time stamp (ms counter / 1000, resolution 2 ms);
    ``received_s``: host ``time.monotonic()`` at reception.
    """

    positions_rad: np.ndarray
    velocities_rad_s: np.ndarray
    joints_deg: np.ndarray              # controller convention
    currents_a: np.ndarray              # (6,)
    force: np.ndarray | None            # (6,) N, N m; None when the controller sends none
    safety_scale: float
    sequence_no: int
    stamp_s: float
    received_s: float


class StreamMotionFault(Exception):
    """Internal: the stream must end; ``args[0]`` is the reason."""


class FanucStreamMotionArm:
    """ArmDriver for FANUC Stream Motion (J519). Keyword options: see
    :data:`routing.hardware.stream_motion_options.OPTION_DOC`.

    ``read()`` -> (q rad, dq rad/s) measured, model convention; ``write(q_rad)`` sets the
    target the sender thread interpolates to; ``stop()`` brakes smoothly and ends the stream;
    ``check()`` raises :class:`BackendError` once the stream has failed.
    """

    def __init__(self, **options: Any):
        unknown = set(options) - set(OPTION_DOC)
        if unknown:
            raise ConfigError(f"arm.options: unknown key(s) {sorted(unknown)}; "
                              f"{choices(OPTION_DOC)}")
        if "host" not in options:
            raise ConfigError("arm.options.host: the controller's IP address is required")
        o = options
        self.host = str(o["host"])
        self.port = int_option(o, "port", STREAM_MOTION_PORT, 1, 65535)
        self.local_port = int_option(o, "local_port", 0, 0, 65535)
        self.version = int_option(o, "protocol_version", 3, 1, 255)
        self.period_ms = int_option(o, "period_ms", 8, 1, 100)
        if self.period_ms not in (4, 8):
            raise ConfigError(f"arm.options.period_ms: 4 or 8, got {self.period_ms}")
        signs = float_list("joint_signs", o.get("joint_signs", 1.0), N_ARM_AXES)
        if any(s not in (1.0, -1.0) for s in signs):
            raise ConfigError(f"arm.options.joint_signs: each must be 1 or -1, got {list(signs)}")
        self.convention = JointConvention(
            signs=signs,
            zero_offsets_deg=float_list("zero_offsets_deg", o.get("zero_offsets_deg", 0.0),
                                         N_ARM_AXES),
            j23_coupling=float_option(o, "j23_coupling", 0.0, -1.0, 1.0))
        self.limit_fraction = float_option(o, "limit_fraction", 0.8, 1e-3, 1.0)
        self.max_speed_deg_s = np.array(float_list("max_speed_deg_s",
                                                    o.get("max_speed_deg_s", 30.0), N_ARM_AXES))
        if np.any(self.max_speed_deg_s <= 0):
            raise ConfigError("arm.options.max_speed_deg_s: must be > 0")
        self.max_missed = int_option(o, "max_missed_status", 2, 0, 1000)
        self.late_factor = float_option(o, "late_factor", 1.5, 1.0, 100.0)
        self.connect_timeout_s = float_option(o, "connect_timeout_s", 1.0, 1e-3, 60.0)
        scale = o.get("safety_scale_unscaled")
        self.safety_scale_unscaled = None if scale is None else float_option(
            o, "safety_scale_unscaled", 0.0, -1e9, 1e9)
        self.target_period_s = 1.0 / float_option(o, "target_rate_hz", 90.0, 1.0, 1000.0)
        self.stop_timeout_s = float_option(o, "stop_timeout_s", 2.0, 0.01, 60.0)
        self.period_s = self.period_ms / 1000.0

        self._lock = threading.Lock()
        self._targets: collections.deque[tuple[float, np.ndarray]] = collections.deque(maxlen=64)
        self._fault: str | None = None
        self._stop_requested = threading.Event()
        self._stream_ended = threading.Event()
        self._status: ArmStatus | None = None
        self._prev_status: StatusPacket | None = None
        self._closed = False
        self.commands_sent = 0
        self.late_count = 0
        self.max_gap_s = 0.0  # longest interval between two status packets seen (host clock)
        self.max_lateness_s = 0.0  # largest handling delay by the controller's time stamps
        self._offset: tuple[float, float] | None = None
        self._period_checked = False
        self.thresholds: dict[tuple[int, int], ThresholdReply] = {}

        if sys.getswitchinterval() > 0.001:  # let the sender thread take the GIL within 1 ms
            sys.setswitchinterval(0.001)
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._sock.bind(("", self.local_port))
            self._sock.connect((self.host, self.port))
            self._sock.send(pack_stop(self.version))  # end a stream left over by a crashed run
            self.limits = self._read_limits()
            self._follower, first = self._start_stream()
        except OSError as exc:
            self._sock.close()
            raise BackendError(f"FANUC Stream Motion {self.host}:{self.port}: {exc}") from None
        except BackendError:
            self._sock.close()
            raise
        self._thread = threading.Thread(target=self._run, args=(first,), daemon=True,
                                        name="fanuc-stream-motion")
        self._thread.start()
        # a process that exits without close() (a crash after the backend was built) still
        # stops the arm smoothly and sends the stop packet
        ref = weakref.ref(self)

        def close_at_exit() -> None:
            arm = ref()
            if arm is not None:
                arm.close()

        self._atexit = close_at_exit
        atexit.register(self._atexit)

    # ---- start-up
    def _recv(self, timeout_s: float) -> bytes | None:
        self._sock.settimeout(max(timeout_s, 1e-4))
        try:
            return self._sock.recv(2048)
        except TimeoutError:
            return None
        except ConnectionRefusedError:  # ICMP port unreachable from an earlier send
            return None

    def _read_limits(self) -> AxisLimits:
        values = np.zeros((3, N_ARM_AXES))
        for axis in range(1, N_ARM_AXES + 1):
            for kind in (THRESHOLD_VELOCITY, THRESHOLD_ACCELERATION, THRESHOLD_JERK):
                reply = self._request_threshold(axis, kind)
                self.thresholds[(axis, kind)] = reply
                limit = reply.conservative()
                if not (math.isfinite(limit) and limit > 0):
                    raise BackendError(f"FANUC Stream Motion: the controller's "
                                       f"{THRESHOLD_NAMES[kind]} limit of axis {axis} is "
                                       f"{limit!r}; expected a positive number")
                values[kind, axis - 1] = limit
        lim = AxisLimits(values[0], values[1], values[2]).scaled(self.limit_fraction)
        lim.velocity = np.minimum(lim.velocity, self.max_speed_deg_s)
        log.info("FANUC limits used (deg/s, deg/s^2, deg/s^3): %s %s %s",
                 lim.velocity, lim.acceleration, lim.jerk)
        return lim

    def _request_threshold(self, axis: int, kind: int) -> ThresholdReply:
        for _attempt in range(3):
            self._sock.send(pack_threshold_request(axis, kind))
            deadline = time.monotonic() + self.connect_timeout_s
            while (left := deadline - time.monotonic()) > 0:
                data = self._recv(left)
                if data is None:
                    break
                if len(data) != THRESHOLD_REPLY_FMT.size:
                    continue  # a stray status packet of an old stream
                reply = unpack_threshold_reply(data)
                if reply.axis == axis and reply.kind == kind:
                    return reply
        raise BackendError(f"FANUC Stream Motion {self.host}:{self.port}: no answer to the "
                           f"{THRESHOLD_NAMES[kind]} limit request of axis {axis} "
                           f"(3 x {self.connect_timeout_s:g} s); check the network, the IP "
                           f"address and that option J519 is installed")

    def _start_stream(self) -> tuple[JerkLimitedFollower, StatusPacket]:
        self._sock.send(pack_start(self.version))
        deadline = time.monotonic() + max(2.0, self.connect_timeout_s)
        got_any = None
        while (left := deadline - time.monotonic()) > 0:
            data = self._recv(left)
            if data is None:
                break
            try:
                st = unpack_status(data)
            except ValueError:
                continue
            got_any = st
            if st.status & STATUS_READY:
                reason = self._status_fault(st, baseline=True)
                if reason:
                    raise BackendError(f"FANUC Stream Motion: cannot start: {reason}")
                if self.safety_scale_unscaled is None:
                    self.safety_scale_unscaled = st.safety_scale
                follower = JerkLimitedFollower(st.joints_deg[:N_ARM_AXES], self.limits,
                                               self.period_s)
                self._publish(st, time.monotonic())
                return follower, st
        self._sock.send(pack_stop(self.version))
        if got_any is None:
            raise BackendError(f"FANUC Stream Motion {self.host}:{self.port}: no status packet "
                               f"after the start packet; is the Stream Motion TP program running?")
        raise BackendError(f"FANUC Stream Motion: the controller never became ready for commands "
                           f"(status 0x{got_any.status:02x}): "
                           f"{self._status_fault(got_any) or 'check alarms and the TP program'}")

    # ---- status checks
    def _status_fault(self, st: StatusPacket, baseline: bool = False) -> str | None:
        if st.robot_status & ROBOT_E_STOPPED:
            return "controller e-stopped"
        if st.robot_status & ROBOT_IN_ERROR:
            return "controller in error (alarm)"
        if st.contact_stop in (CONTACT_STOP_STOP, CONTACT_STOP_ESCP):
            return f"contact stop ({CONTACT_STOP_NAMES[st.contact_stop]})"
        if not st.status & STATUS_READY:
            return f"controller not ready for commands (status 0x{st.status:02x})"
        ref = self.safety_scale_unscaled
        if not baseline and ref is not None and st.safety_scale < ref - 1e-6 * max(1.0, abs(ref)):
            return f"motion scaled by the safety function (safety_scale {st.safety_scale:g} " \
                   f"< {ref:g})"
        return None

    def _publish(self, st: StatusPacket, t_host: float) -> None:
        c = st.joints_deg[:N_ARM_AXES]
        prev = self._prev_status
        rate = np.zeros(N_ARM_AXES)
        if prev is not None:
            dt_ms = (st.time_stamp_ms - prev.time_stamp_ms) & 0xFFFFFFFF
            dt = dt_ms / 1000.0 if dt_ms > 0 else self.period_s
            rate = (c - prev.joints_deg[:N_ARM_AXES]) / dt
        self._prev_status = st
        status = ArmStatus(positions_rad=self.convention.to_model_rad(c),
                           velocities_rad_s=self.convention.rate_to_model(rate),
                           joints_deg=c.copy(), currents_a=st.current[:N_ARM_AXES].copy(),
                           force=None if st.force is None else st.force.copy(),
                           safety_scale=st.safety_scale, sequence_no=st.sequence_no,
                           stamp_s=st.time_stamp_ms / 1000.0, received_s=t_host)
        with self._lock:
            self._status = status

    # ---- the real-time thread
    def _reference(self, t: float) -> tuple[np.ndarray | None, np.ndarray | None]:
        """Targets interpolated at ``t`` minus one target period (so two bracket it)."""
        with self._lock:
            targets = list(self._targets)
        if not targets:
            return None, None
        tau = t - 1.5 * self.target_period_s
        if tau <= targets[0][0] or len(targets) == 1:
            return (targets[0][1] if tau <= targets[0][0] else targets[-1][1]), None
        for (t0, c0), (t1, c1) in zip(targets[:-1], targets[1:], strict=True):
            if t0 <= tau < t1 and t1 - t0 > 1e-6:
                s = (tau - t0) / (t1 - t0)
                return c0 + s * (c1 - c0), (c1 - c0) / (t1 - t0)
        return targets[-1][1], None

    def _receive_status(self, expected_seq: int, last_t: float, run: int
                        ) -> tuple[StatusPacket, float, int]:
        """Next status packet, its host time and the new count of consecutive missed/late
        periods; raises StreamMotionFault (with the offending packet, if any)."""
        window = self.late_factor * self.period_s
        timeouts = 0
        while True:
            data = self._recv(window)
            t = time.monotonic()
            if data is None:
                timeouts += 1
                if run + timeouts > self.max_missed:
                    what = "controller silent" if run == 0 else \
                        "status packets late or missing"
                    raise StreamMotionFault(
                        f"{what}: no status packet for {(t - last_t) * 1e3:.0f} ms "
                        f"({run + timeouts} late/missed periods of {self.period_ms} ms in a "
                        f"row, more than max_missed_status={self.max_missed})", None)
                continue
            try:
                st = unpack_status(data)
            except ValueError as exc:
                log.warning("FANUC Stream Motion: ignored packet: %s", exc)
                continue
            if st.sequence_no != expected_seq:
                kind = "gap" if st.sequence_no > expected_seq else "out-of-order packet"
                raise StreamMotionFault(f"status sequence {kind}: got {st.sequence_no}, "
                                        f"expected {expected_seq}", st)
            self.max_gap_s = max(self.max_gap_s, t - last_t)
            # by time stamps only once they are known to tick at period_ms (first 20 packets)
            lateness = self._stamp_lateness(st, t) if self._period_checked else 0.0
            self.max_lateness_s = max(self.max_lateness_s, lateness)
            if t - last_t > window or lateness > window:
                self.late_count += 1
                run += max(timeouts, 1)
                if run > self.max_missed:
                    raise StreamMotionFault(
                        f"status packets late: {run} missed/late periods in a row (the last "
                        f"{(t - last_t) * 1e3:.0f} ms after the one before, handled "
                        f"{lateness * 1e3:.0f} ms late by its time stamp; period "
                        f"{self.period_ms} ms; more than max_missed_status={self.max_missed})",
                        st)
            else:
                run = 0
            return st, t, run

    def _stamp_lateness(self, st: StatusPacket, t_host: float) -> float:
        """How much later than the fastest packet so far this one is handled (s), by the
        controller's time stamps: catches a late controller and a starved sender thread
        (packets waiting in the socket). The reference may drift up by 100 ppm (clocks)."""
        if st.time_stamp_ms == 0:
            return 0.0
        offset = t_host - st.time_stamp_ms / 1000.0
        if self._offset is None:
            self._offset = (offset, t_host)
        ref, t_ref = self._offset
        ref += 1e-4 * (t_host - t_ref)
        if offset <= ref:
            self._offset = (offset, t_host)
            return 0.0
        self._offset = (ref, t_host)
        return offset - ref

    def _run(self, first: StatusPacket) -> None:
        st, t = first, time.monotonic()
        stamps: list[int] = []
        run = 0
        try:
            self._send_command(st.sequence_no, False)
            while True:
                expected = (st.sequence_no + 1) & 0xFFFFFFFF
                st, t, run = self._receive_status(expected, t, run)
                self._publish(st, t)
                reason = self._status_fault(st)
                if reason:
                    raise StreamMotionFault(reason, st)
                if len(stamps) < 20:
                    stamps.append(st.time_stamp_ms)
                    if len(stamps) == 20:
                        self._check_period(stamps, st)
                if self._stop_requested.is_set():
                    self._smooth_stop(st)
                    return
                ref_p, ref_v = self._reference(t)
                self._follower.step(ref_p if ref_p is not None else self._follower.p.copy(),
                                    ref_v)
                self._send_command(st.sequence_no, False)
        except StreamMotionFault as fault:
            reason, packet = fault.args
            with self._lock:
                self._fault = reason
            log.error("FANUC Stream Motion: %s", reason)
            if packet is None:  # a late controller may still answer: then stop smoothly
                packet = self._next_status_any(st.sequence_no)
            if packet is None or not packet.status & STATUS_READY:
                self._end_stream()  # nothing to answer, or the controller stopped by itself
            else:
                self._smooth_stop(packet)
        except Exception as exc:  # noqa: BLE001 - the thread must always end the stream
            with self._lock:
                self._fault = f"sender thread crashed: {type(exc).__name__}: {exc}"
            self._end_stream()
        finally:
            self._stream_ended.set()

    def _check_period(self, stamps: list[int], st: StatusPacket) -> None:
        deltas = np.mod(np.diff(np.array(stamps, dtype=np.int64)), 1 << 32)
        if np.all(deltas == 0):
            return  # the controller fills no time stamp: lateness by arrival only
        typical = float(np.percentile(deltas, 25))  # a late packet only makes deltas longer
        if not 0.7 <= typical / self.period_ms <= 1.4:  # tells 4 from 8 ms, tolerates jitter
            raise StreamMotionFault(f"the controller's period is {typical:g} ms by its time "
                                    f"stamps, the hardware file says period_ms: "
                                    f"{self.period_ms}", st)
        self._offset = None  # restart the reference of the stamp lateness
        self._period_checked = True

    def _send_command(self, seq: int, last: bool) -> None:
        self._sock.send(pack_command(self.version, seq, self._follower.p, last))
        self.commands_sent += 1

    def _smooth_stop(self, st: StatusPacket) -> None:
        """Answer ``st`` and the following status packets braking within the limits, flag the
        last command (at rest), then send the stop packet. Cut short if the controller stops
        talking or after ``stop_timeout_s``."""
        try:
            for _ in range(max(1, int(self.stop_timeout_s / self.period_s))):
                at_rest = self._follower.at_rest()  # then this step repeats the last position
                self._follower.step(None, None)
                self._send_command(st.sequence_no, at_rest)
                if at_rest:
                    break
                nxt = self._next_status_any(st.sequence_no)
                if nxt is None or not nxt.status & STATUS_READY:
                    break  # the controller stopped talking or stopped by itself: cut
                st = nxt
                self._publish(st, time.monotonic())
            else:
                log.warning("FANUC Stream Motion: not at rest after %g s of braking",
                            self.stop_timeout_s)
        except OSError as exc:
            log.warning("FANUC Stream Motion: smooth stop failed: %s", exc)
        self._end_stream()

    def _next_status_any(self, after_seq: int) -> StatusPacket | None:
        """While stopping: the next status packet newer than ``after_seq`` (gaps accepted)."""
        deadline = time.monotonic() + (self.max_missed + 1) * self.late_factor * self.period_s
        while (left := deadline - time.monotonic()) > 0:
            raw = self._recv(left)
            if raw is None:
                return None
            try:
                cand = unpack_status(raw)
            except ValueError:
                continue
            if cand.sequence_no > after_seq:
                return cand
        return None

    def _end_stream(self) -> None:
        try:
            self._sock.send(pack_stop(self.version))
        except OSError as exc:
            log.warning("FANUC Stream Motion: sending the stop packet failed: %s", exc)

    # ---- ArmDriver
    def check(self) -> None:
        """Raise :class:`BackendError` if the stream has failed."""
        with self._lock:
            fault = self._fault
        if fault is not None:
            raise BackendError(f"FANUC Stream Motion: {fault}")

    def status(self) -> ArmStatus:
        """The last status packet (model convention), with currents, force and time stamp."""
        self.check()
        with self._lock:
            st = self._status
        assert st is not None  # set before the thread starts
        return st

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        st = self.status()
        return st.positions_rad.copy(), st.velocities_rad_s.copy()

    def write(self, q_rad: np.ndarray) -> None:
        self.check()
        if self._stream_ended.is_set() or self._stop_requested.is_set():
            raise BackendError("FANUC Stream Motion: the stream was stopped; no more commands")
        q = np.asarray(q_rad, dtype=float)
        if q.shape != (N_ARM_AXES,) or not np.all(np.isfinite(q)):
            raise ConfigError(f"FANUC arm command: expected 6 finite joint angles in rad, got {q!r}")
        c = self.convention.to_controller_deg(q)
        with self._lock:
            self._targets.append((time.monotonic(), c))

    def stop(self) -> None:
        """Brake smoothly to rest, flag the last command and end the stream (blocking)."""
        self._stop_requested.set()
        self._stream_ended.wait(timeout=self.stop_timeout_s + 1.0)

    def close(self) -> None:
        if self._closed:
            return
        atexit.unregister(self._atexit)
        self.stop()
        self._thread.join(timeout=self.stop_timeout_s + 1.0)
        self._closed = True
        self._sock.close()


#: The driver's names and, re-exported, the packets' (routing.hardware.stream_motion_packets)
#: and the follower's (routing.hardware.jerk_limited).
__all__ = [
    "ArmStatus", "AxisLimits", "COMMAND_FMT", "COMMAND_UNUSED", "CONTACT_STOP_ESCP",
    "CONTACT_STOP_NAMES", "CONTACT_STOP_STOP", "FanucStreamMotionArm", "IO_BYTES",
    "JerkLimitedFollower", "JointConvention", "MAX_AXES", "N_ARM_AXES", "PACKET_COMMAND",
    "PACKET_START", "PACKET_STOP", "PACKET_THRESHOLD", "ROBOT_E_STOPPED", "ROBOT_IN_ERROR",
    "ROBOT_TP_ENABLED", "START_STOP_FMT", "STATUS_COMMAND_RECEIVED", "STATUS_FORCE_FMT",
    "STATUS_FORCE_SIZE", "STATUS_HEAD_FMT", "STATUS_IN_MOTION", "STATUS_READY", "STATUS_SYSRDY",
    "STATUS_V3_SIZE", "STREAM_MOTION_PORT", "StatusPacket", "THRESHOLD_ACCELERATION",
    "THRESHOLD_ENTRIES", "THRESHOLD_JERK", "THRESHOLD_NAMES", "THRESHOLD_REPLY_FMT",
    "THRESHOLD_REQUEST_FMT", "THRESHOLD_VELOCITY", "THRESHOLD_VERSION", "ThresholdReply",
    "pack_command", "pack_start", "pack_stop", "pack_threshold_request", "unpack_status",
    "unpack_threshold_reply",
]
