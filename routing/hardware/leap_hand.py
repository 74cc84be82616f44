"""LEAP Hand driver: 16 Dynamixel XC330 servos on one Protocol 2.0 bus (dynamixel-sdk).

Start-up (:meth:`LeapHandDriver.__init__`), for every servo id 0-15:

1. read Operating Mode (11); torque off (64 <- 0);
2. operating mode 5 (current-based position) written only when it differs (it is in EEPROM);
3. position P (84), I (82), D (80) gains; P and D x0.75 on the side-to-side joints 0, 4, 8;
4. Goal Current (102, RAM) <- ``goal_current_ma`` (the grip current cap);
5. Goal Position (116) <- Present Position (132), so nothing moves at torque-on; torque on (64 <- 1).

No other EEPROM register is written at run start: Current Limit (38) and Return Delay Time (9)
are set only by ``routing hardware configure`` (:func:`configure_servos`). A failed start
torques off every servo it had enabled, closes the port, and raises a :class:`BackendError`
naming what failed and what was undone.

Every control cycle (:meth:`LeapHandDriver.cycle`) is one sync write of Goal Position (116, 4
bytes) and one sync read of Present Current, Velocity and Position (126, 10 bytes) for all 16
servos; a lost reply is retried (``retries``) while the cycle budget allows; Hardware Error
Status (70) is sync read at ``error_poll_hz``. The watchdog raises :class:`HandFault` when a
servo has had no good reply for ``servo_timeout_s`` or reports a hardware error; the message
names the servo, the register and the SDK's own text (``getTxRxResult``/``getRxPacketError``).

Angles: LEAP angle = URDF joint angle + pi; ticks = LEAP angle x 4096 / 2 pi.

This module is the driver; the bus (control table, units, SDK port) is
:mod:`routing.hardware.dynamixel`, the settings and the EEPROM set-up are
:mod:`routing.hardware.leap_hand_config`; both re-exported here.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from routing.errors import BackendError
from routing.hand_servo import DXL_TICKS_PER_REV
from routing.hardware.dynamixel import (
    ADDR_CURRENT_LIMIT,
    ADDR_GOAL_CURRENT,
    ADDR_GOAL_POSITION,
    ADDR_HARDWARE_ERROR_STATUS,
    ADDR_OPERATING_MODE,
    ADDR_POSITION_D_GAIN,
    ADDR_POSITION_I_GAIN,
    ADDR_POSITION_P_GAIN,
    ADDR_PRESENT_CURRENT,
    ADDR_PRESENT_POSITION,
    ADDR_PRESENT_VELOCITY,
    ADDR_RETURN_DELAY_TIME,
    ADDR_TORQUE_ENABLE,
    DXL_CURRENT_UNIT_MA,
    DXL_RPM_UNIT,
    EEPROM_END,
    ERRBIT_ALERT,
    HARDWARE_ERROR_BITS,
    MODE_CURRENT_BASED_POSITION,
    REGISTERS,
    RETURN_DELAY_UNIT_US,
    STATE_READ_LENGTH,
    TWO_PI,
    hardware_error_text,
    import_sdk,
    port_with_timeout,
    rad_to_ticks,
    register_name,
    ticks_to_rad,
    to_signed,
    usb_latency_timer_ms,
)
from routing.hardware.leap_hand_config import (
    HAND_SAFE_POLICIES,
    LEAP_SERVO_IDS,
    HandSafePolicy,
    LeapHandSettings,
    check_latency_timer,
    configure_servos,
)

log = logging.getLogger(__name__)

class HandFault(BackendError):
    """The hand's watchdog tripped: ``servo``, ``register`` and the SDK's text are in the message."""

    def __init__(self, message: str, servo: int | None = None, register: int | None = None):
        super().__init__(message)
        self.servo = servo
        self.register = register


@dataclass(frozen=True)
class HandReading:
    """One sync read of the active joints (HAND_JOINT_NAMES order) at ``stamp_s`` (driver clock)."""

    positions_rad: np.ndarray
    velocities_rad_s: np.ndarray
    currents_ma: np.ndarray
    stamp_s: float


class LeapHandDriver:
    """The LEAP Hand in current-based position mode; one bus exchange per control cycle."""

    def __init__(self, settings: LeapHandSettings, sdk: Any | None = None, clock: Any = time.monotonic):
        self._sdk = sdk if sdk is not None else import_sdk()
        self.settings = settings
        self._clock = clock
        self._ids = settings.all_ids
        self._active_idx = np.arange(len(settings.motor_ids))
        latency = check_latency_timer(settings.port)
        self.latency_timer_ms = latency
        self._port = port_with_timeout(self._sdk, settings.port, 1.0 if latency is None else latency,
                                        settings.reply_timeout_ms)
        self._packet = self._sdk.PacketHandler(2.0)
        self._goal_ticks = np.zeros(len(self._ids), dtype=np.int64)
        self._last_good = dict.fromkeys(self._ids, -np.inf)
        self._last_problem: dict[int, str] = {}
        self._fault: HandFault | None = None
        self._readers: dict[tuple[tuple[int, ...], int, int], Any] = {}
        self._writer = self._sdk.GroupSyncWrite(self._port, self._packet, ADDR_GOAL_POSITION, 4)
        self._next_error_poll = -np.inf
        self._return_delay_ms = 0.0  # Return Delay Time (9) of the slowest servo, read at start
        self.stats = {"cycles": 0, "retries": 0, "lost_replies": 0, "error_polls": 0}
        self._reading = HandReading(np.zeros(len(settings.motor_ids)), np.zeros(len(settings.motor_ids)),
                                    np.zeros(len(settings.motor_ids)), -np.inf)
        self._start()

    # ----------------------------------------------------------------------------- start-up
    def _start(self) -> None:
        s = self.settings
        try:
            opened = self._port.openPort() and self._port.setBaudRate(s.baudrate)
        except Exception as exc:  # noqa: BLE001 - pyserial raises SerialException / OSError
            raise BackendError(f"LEAP Hand: cannot open {s.port}: {exc}") from None
        if not opened:
            raise BackendError(f"LEAP Hand: cannot open {s.port} at {s.baudrate} baud")
        enabled: list[int] = []
        # start-up is not time-critical: a generous timeout rides out a busy adapter or host
        self._port.timeout_ms = max(s.startup_reply_timeout_ms, s.reply_timeout_ms or 0.0)
        try:
            self._port.reply_delay_ms = 0.5  # the factory Return Delay Time, until it is known
            delays = {i: self._read(i, ADDR_RETURN_DELAY_TIME, 1) * RETURN_DELAY_UNIT_US for i in self._ids}
            self._return_delay_ms = max(delays.values()) * 1e-3
            slow = sorted(i for i, d in delays.items() if d > 0)
            if slow:
                log.warning("LEAP Hand: servo(s) %s have a Return Delay Time of up to %.0f us, which adds "
                            "%.1f ms to every %d-servo sync read; set it to 0 once with `routing hardware "
                            "configure` (docs/hardware.md)", _ids_text(slow), max(delays.values()),
                            len(self._ids) * self._return_delay_ms, len(self._ids))
            self._port.reply_delay_ms = self._return_delay_ms
            modes = {i: self._read(i, ADDR_OPERATING_MODE, 1) for i in self._ids}
            for i in self._ids:
                self._write(i, ADDR_TORQUE_ENABLE, 0)
            for i in self._ids:
                if modes[i] != MODE_CURRENT_BASED_POSITION:
                    log.info("LEAP Hand: servo %d operating mode %d -> %d (EEPROM)", i, modes[i],
                             MODE_CURRENT_BASED_POSITION)
                    self._write(i, ADDR_OPERATING_MODE, MODE_CURRENT_BASED_POSITION)
                p, i_gain, d = s.gains(i)
                self._write(i, ADDR_POSITION_P_GAIN, p)
                self._write(i, ADDR_POSITION_I_GAIN, i_gain)
                self._write(i, ADDR_POSITION_D_GAIN, d)
                self._write(i, ADDR_GOAL_CURRENT, s.goal_current_ma)
            for k, i in enumerate(self._ids):
                present = to_signed(self._read(i, ADDR_PRESENT_POSITION, 4), 4)
                self._write(i, ADDR_GOAL_POSITION, present)
                self._goal_ticks[k] = present
            for i in self._ids:
                enabled.append(i)  # counted before the write: a lost reply may still have enabled it
                self._write(i, ADDR_TORQUE_ENABLE, 1)
            problems = self._exchange_state()
            if problems:
                i = min(problems)
                raise BackendError(f"servo {i}: {problems[i]}")
        except BackendError as exc:
            undone = self._undo_start(enabled)
            raise BackendError(f"LEAP Hand start failed: {exc}; undone: {undone}") from None
        finally:
            self._port.timeout_ms = s.reply_timeout_ms
        # the fixed fingers are held at URDF angle 0 from the first cycle on
        fixed = np.arange(len(s.motor_ids), len(self._ids))
        self._goal_ticks[fixed] = rad_to_ticks(np.zeros(len(fixed)))

    def _undo_start(self, enabled: list[int]) -> str:
        failed = []
        for i in enabled:
            try:
                self._write(i, ADDR_TORQUE_ENABLE, 0)
            except BackendError:
                failed.append(i)
        parts = []
        if enabled:
            ok = [i for i in enabled if i not in failed]
            parts.append(f"torque off on servo(s) {_ids_text(ok)}" if ok else "no torque off succeeded")
            if failed:
                parts.append(f"torque off FAILED on servo(s) {_ids_text(failed)}")
        else:
            parts.append("no servo had been torqued on")
        try:
            self._port.closePort()
            parts.append(f"port {self.settings.port} closed")
        except Exception as exc:  # noqa: BLE001
            parts.append(f"closing {self.settings.port} failed: {exc}")
        return ", ".join(parts)

    # ----------------------------------------------------------------------------- single registers
    def _txrx_text(self, result: int, error: int) -> str:
        if result != 0:
            return self._packet.getTxRxResult(result)
        return self._packet.getRxPacketError(error)

    def _write(self, dxl_id: int, addr: int, value: int) -> None:
        """Write one register with a status reply, retried; BackendError naming servo and register."""
        size = REGISTERS[addr][1]
        fn = {1: self._packet.write1ByteTxRx, 2: self._packet.write2ByteTxRx,
              4: self._packet.write4ByteTxRx}[size]
        raw = int(value) & ((1 << (8 * size)) - 1)
        for _ in range(self.settings.retries + 1):
            result, error = self._call(fn, dxl_id, addr, raw)
            if result == 0 and error & ~ERRBIT_ALERT == 0:
                return
        raise BackendError(f"servo {dxl_id}: writing {register_name(addr)} = {int(value)} failed: "
                           f"{self._txrx_text(result, error & ~ERRBIT_ALERT)}")

    def _read(self, dxl_id: int, addr: int, size: int) -> int:
        fn = {1: self._packet.read1ByteTxRx, 2: self._packet.read2ByteTxRx,
              4: self._packet.read4ByteTxRx}[size]
        for _ in range(self.settings.retries + 1):
            value, result, error = self._call(fn, dxl_id, addr)
            if result == 0 and error & ~ERRBIT_ALERT == 0:
                return int(value)
        raise BackendError(f"servo {dxl_id}: reading {register_name(addr)} failed: "
                           f"{self._txrx_text(result, error & ~ERRBIT_ALERT)}")

    def _call(self, fn: Any, *args: Any) -> Any:
        try:
            return fn(self._port, *args)
        except Exception as exc:  # noqa: BLE001 - a vanished USB device raises from pyserial
            self._port.is_using = False
            raise BackendError(f"serial port {self.settings.port}: {type(exc).__name__}: {exc}") from None

    # ----------------------------------------------------------------------------- sync read / write
    def _sync_read(self, ids: tuple[int, ...], addr: int, length: int
                   ) -> tuple[dict[int, tuple[bytes, int]], dict[int, str]]:
        """One sync read; returns ({id: (data, error byte)}, {id: SDK text of what went wrong})."""
        key = (ids, addr, length)
        group = self._readers.get(key)
        if group is None:
            group = self._sdk.GroupSyncRead(self._port, self._packet, addr, length)
            for i in ids:
                group.addParam(i)
            self._readers[key] = group
        self._port.reply_delay_ms = len(ids) * self._return_delay_ms
        try:
            result = self._call(lambda port: group.txPacket())
        finally:
            self._port.reply_delay_ms = self._return_delay_ms
        if result != 0:
            text = self._packet.getTxRxResult(result)
            return {}, dict.fromkeys(ids, text)
        got: dict[int, tuple[bytes, int]] = {}
        corrupt: set[int] = set()
        last = 0
        # read status packets by id (GroupSyncRead.rxPacket stops at the first missing servo and
        # drops the error byte, which carries the hardware error alert)
        while len(got) < len(ids):
            packet, last = self._call(self._packet.rxPacket, False)
            if last == 0:
                dxl_id = packet[4]
                # a late reply to an earlier request has another length: not an answer to this one
                if dxl_id in ids and len(packet) == 11 + length:
                    got[dxl_id] = (bytes(packet[9:9 + length]), packet[8])
                continue
            if packet and len(packet) > 4 and last != self._sdk.COMM_RX_TIMEOUT:
                corrupt.add(packet[4])
            if self._port.isPacketTimeout():
                break
        self._port.is_using = False
        problems = {}
        for i in ids:
            if i in got:
                continue
            problems[i] = self._packet.getTxRxResult(
                self._sdk.COMM_RX_CORRUPT if i in corrupt else self._sdk.COMM_RX_TIMEOUT)
        return got, problems

    def _sync_write(self, addr: int, values: dict[int, int]) -> None:
        size = REGISTERS[addr][1]
        writer = self._writer if addr == ADDR_GOAL_POSITION else self._sdk.GroupSyncWrite(
            self._port, self._packet, addr, size)
        writer.clearParam()
        for i, v in values.items():
            writer.addParam(i, list((int(v) & ((1 << (8 * size)) - 1)).to_bytes(size, "little")))
        result = self._call(lambda port: writer.txPacket())
        if result != 0:
            raise BackendError(f"sync write of {register_name(addr)} failed: "
                               f"{self._packet.getTxRxResult(result)}")

    def _exchange_state(self, budget_end_s: float = np.inf) -> dict[int, str]:
        """Sync read 126..135 of every servo, retrying the missing ones while the budget allows;
        returns {servo: problem} of the servos without a good reply."""
        got, problems = self._sync_read(self._ids, ADDR_PRESENT_CURRENT, STATE_READ_LENGTH)
        tries = 0
        while (problems and tries < self.settings.retries
               and self._clock() + self._retry_cost_s(len(problems)) < budget_end_s):
            tries += 1
            self.stats["retries"] += 1
            more, problems = self._sync_read(tuple(problems), ADDR_PRESENT_CURRENT, STATE_READ_LENGTH)
            got.update(more)
        self.stats["lost_replies"] += len(problems)
        now = self._clock()
        reg = register_name(ADDR_PRESENT_CURRENT, STATE_READ_LENGTH)
        problems = {i: f"sync read of {reg}: {text}" for i, text in problems.items()}
        alerts = []
        r = self._reading
        pos, vel, cur = r.positions_rad.copy(), r.velocities_rad_s.copy(), r.currents_ma.copy()
        index = {dxl_id: k for k, dxl_id in enumerate(self.settings.motor_ids)}
        for i, (data, error) in got.items():
            if error & ~ERRBIT_ALERT:
                problems[i] = f"sync read of {reg}: {self._packet.getRxPacketError(error & ~ERRBIT_ALERT)}"
                continue
            if error & ERRBIT_ALERT:
                alerts.append(i)
            self._last_good[i] = now
            self._last_problem.pop(i, None)
            k = index.get(i)
            if k is not None:
                cur[k] = int.from_bytes(data[0:2], "little", signed=True) * DXL_CURRENT_UNIT_MA
                vel[k] = int.from_bytes(data[2:6], "little", signed=True) * DXL_RPM_UNIT * TWO_PI / 60.0
                pos[k] = ticks_to_rad(int.from_bytes(data[6:10], "little", signed=True))
        no_reply = f"sync read of {reg}: {self._packet.getTxRxResult(self._sdk.COMM_RX_TIMEOUT)}"
        for i, text in problems.items():
            # a corrupted reply since the last good one says more than a later missing one
            if not (text == no_reply and i in self._last_problem):
                self._last_problem[i] = text
        self._reading = HandReading(pos, vel, cur, now)
        if alerts:
            self._raise_hardware_error(alerts[0], "alert bit of its status packet")
        return problems

    def _retry_cost_s(self, n_servos: int) -> float:
        """Longest time a sync read of ``n_servos`` can take (its reply timeout), s."""
        if self.settings.reply_timeout_ms is not None:
            return (self.settings.reply_timeout_ms + self._return_delay_ms * n_servos) * 1e-3
        latency = 1.0 if self.latency_timer_ms is None else self.latency_timer_ms
        byte_ms = 10_000.0 / self.settings.baudrate  # 10 bits per byte
        return (((11 + STATE_READ_LENGTH) * byte_ms + self._return_delay_ms) * n_servos
                + 2.0 * latency + 2.0) * 1e-3

    def _raise_hardware_error(self, dxl_id: int, seen_in: str) -> None:
        try:
            status = self._read(dxl_id, ADDR_HARDWARE_ERROR_STATUS, 1)
            detail = (f"{register_name(ADDR_HARDWARE_ERROR_STATUS)} = 0x{status:02x} "
                      f"({hardware_error_text(status)})")
        except BackendError as exc:
            detail = f"reading {register_name(ADDR_HARDWARE_ERROR_STATUS)} failed ({exc})"
        self._trip(HandFault(f"servo {dxl_id}: hardware error ({seen_in}): {detail}: "
                             f"{self._packet.getRxPacketError(ERRBIT_ALERT)}",
                             servo=dxl_id, register=ADDR_HARDWARE_ERROR_STATUS))

    def _poll_hardware_errors(self) -> None:
        self.stats["error_polls"] += 1
        got, _ = self._sync_read(self._ids, ADDR_HARDWARE_ERROR_STATUS, 1)
        for i, (data, error) in got.items():
            status = data[0] if data else 0
            if status or error & ERRBIT_ALERT:
                self._trip(HandFault(
                    f"servo {i}: hardware error (poll): {register_name(ADDR_HARDWARE_ERROR_STATUS)} = "
                    f"0x{status:02x} ({hardware_error_text(status)}): "
                    f"{self._packet.getRxPacketError(ERRBIT_ALERT)}",
                    servo=i, register=ADDR_HARDWARE_ERROR_STATUS))

    def _trip(self, fault: HandFault) -> None:
        self._fault = fault
        raise fault

    # ----------------------------------------------------------------------------- public API
    @property
    def reading(self) -> HandReading:
        """The newest good sync read of the active joints."""
        return self._reading

    @property
    def fault(self) -> HandFault | None:
        """The watchdog's fault, once it tripped (the driver then refuses further cycles)."""
        return self._fault

    @property
    def goal_ticks(self) -> dict[int, int]:
        """The goal position last sent to each servo, ticks."""
        return {i: int(t) for i, t in zip(self._ids, self._goal_ticks, strict=True)}

    def arm_watchdog(self) -> None:
        """Start the watchdog's clock now (call when the control loop starts)."""
        now = self._clock()
        for i in self._ids:
            self._last_good[i] = max(self._last_good[i], now)

    def cycle(self, q_target_rad: np.ndarray | None, budget_s: float) -> HandReading:
        """One control cycle: sync write Goal Position (active joints <- ``q_target_rad``, rad, or
        the previous goals when None), sync read 126..135, poll 70 when due, check the watchdog.
        Retries end ``budget_s`` after the call. Raises :class:`HandFault`."""
        if self._fault is not None:
            raise self._fault
        t0 = self._clock()
        if q_target_rad is not None:
            self._goal_ticks[self._active_idx] = rad_to_ticks(q_target_rad)
        try:
            self._sync_write(ADDR_GOAL_POSITION, self.goal_ticks)
            problems = self._exchange_state(budget_end_s=t0 + budget_s)
            if t0 >= self._next_error_poll and len(problems) < len(self._ids):  # not on a silent bus
                self._next_error_poll = t0 + 1.0 / self.settings.error_poll_hz
                self._poll_hardware_errors()
        except HandFault:
            raise
        except BackendError as exc:
            self._trip(HandFault(f"LEAP Hand bus: {exc}"))
        self.stats["cycles"] += 1
        now = self._clock()
        limit = self.settings.servo_timeout_s
        stale = [(now - self._last_good[i], -k, i) for k, i in enumerate(self._ids)
                 if now - self._last_good[i] > limit]
        if stale:  # name the longest silent servo; on a tie the first in bus order (it broke the chain)
            age, _, i = max(stale)
            others = sorted(j for _, _, j in stale if j != i)
            also = f" (also without reply: servo(s) {_ids_text(others)})" if others else ""
            self._trip(HandFault(
                f"servo {i}: no good reply for {age * 1e3:.0f} ms (watchdog limit "
                f"{limit * 1e3:.0f} ms); since its last good reply: "
                f"{self._last_problem.get(i, 'no reply')}{also}",
                servo=i, register=ADDR_PRESENT_CURRENT))
        return self._reading

    def make_safe(self, policy: HandSafePolicy, q_hold_rad: np.ndarray | None,
                  q_open_rad: np.ndarray) -> list[str]:
        """Leave the hand safe; every servo is tried (one sync write reaches all of them), then
        each servo's register is read back. Returns the problems (empty when all confirmed).

        - "hold": Goal Position <- ``q_hold_rad`` (the last commanded targets, force offset included;
          None keeps the goals last sent);
        - "open": Goal Position <- ``q_open_rad`` (active joints; the fixed fingers keep theirs);
        - "relax": Torque Enable <- 0 (the fingers go limp).
        """
        if policy not in HAND_SAFE_POLICIES:
            raise BackendError(f"make_safe: unknown hand policy {policy!r}; "
                               f"valid: {', '.join(HAND_SAFE_POLICIES)}")
        if policy == "relax":
            addr, wanted = ADDR_TORQUE_ENABLE, dict.fromkeys(self._ids, 0)
        else:
            q = q_hold_rad if policy == "hold" else q_open_rad
            if q is not None:
                self._goal_ticks[self._active_idx] = rad_to_ticks(q)
            addr, wanted = ADDR_GOAL_POSITION, self.goal_ticks
        size = REGISTERS[addr][1]
        pending = dict(wanted)
        problems: dict[int, str] = {}
        for _ in range(self.settings.retries + 1):
            try:
                self._sync_write(addr, pending)
                got, missing = self._sync_read(tuple(pending), addr, size)
            except BackendError as exc:
                problems = dict.fromkeys(pending, str(exc))
                break
            problems = dict(missing)
            if not got:  # nobody answered: the bus is gone, more tries only cost time
                pending = {i: wanted[i] for i in problems}
                break
            for i, (data, _err) in got.items():
                value = int.from_bytes(data, "little", signed=size == 4)
                if value == wanted[i]:
                    pending.pop(i)
                else:
                    problems[i] = f"read back {value}, expected {wanted[i]}"
            for i in missing:
                pending.setdefault(i, wanted[i])
            if not pending:
                return []
        return [f"servo {i}: {policy}: {register_name(addr)} not confirmed: {text}"
                for i, text in sorted(problems.items()) if i in pending]

    def relax(self) -> list[str]:
        """Torque off on every servo (all tried); the problems, empty when all confirmed."""
        return self.make_safe("relax", None, np.zeros(len(self.settings.motor_ids)))

    def close(self) -> None:
        """Close the serial port (torque stays as it is: make_safe decides that)."""
        try:
            self._port.closePort()
        except Exception as exc:  # noqa: BLE001
            log.warning("LEAP Hand: closing %s: %s", self.settings.port, exc)


def _ids_text(ids: list[int] | tuple[int, ...]) -> str:
    """'0-4, 12-15' for a list of ids."""
    ids = sorted(ids)
    if not ids:
        return "none"
    runs, start, prev = [], ids[0], ids[0]
    for i in ids[1:] + [None]:
        if i is not None and i == prev + 1:
            prev = i
            continue
        runs.append(f"{start}" if start == prev else f"{start}-{prev}")
        if i is not None:
            start = prev = i
    return ", ".join(runs)


def bench_loop(settings: LeapHandSettings, cycles: int = 900, rate_hz: float = 90.0,
               sdk: Any | None = None) -> dict[str, Any]:
    """Run ``cycles`` control cycles at ``rate_hz`` (hold the start pose) and time each cycle's
    sync write + sync read (wall time, and the host's CPU time in the driver); the hand is relaxed
    at the end. Returns times in ms; "late_cycles" counts cycles more than one period behind."""
    driver = LeapHandDriver(settings, sdk=sdk)
    period = 1.0 / rate_hz
    times, cpu, late, fault = [], [], 0, None
    try:
        driver.arm_watchdog()
        q = driver.reading.positions_rad.copy()
        next_t = time.monotonic()
        for _ in range(cycles):
            delay = next_t - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            elif -delay > period:
                late += 1
            next_t += period
            t0, c0 = time.perf_counter(), time.thread_time()
            try:
                driver.cycle(q, budget_s=period)
            except HandFault as exc:
                fault = str(exc)
                break
            times.append((time.perf_counter() - t0) * 1e3)
            cpu.append((time.thread_time() - c0) * 1e3)
    finally:
        problems = driver.relax()
        driver.close()
    t = np.array(times or [np.nan])
    return {"cycles": len(t), "rate_hz": rate_hz, "median_ms": float(np.median(t)),
            "p95_ms": float(np.percentile(t, 95)), "max_ms": float(t.max()), "late_cycles": late,
            "cpu_median_ms": float(np.median(cpu or [np.nan])),
            "retries": driver.stats["retries"], "lost_replies": driver.stats["lost_replies"],
            "relax_problems": problems, "fault": fault}


#: The driver's names and, re-exported, those of the bus (routing.hardware.dynamixel) and the
#: configuration (routing.hardware.leap_hand_config): ``from routing.hardware.leap_hand import X``
#: keeps working for every public name of the module before the split.
__all__ = [
    "ADDR_CURRENT_LIMIT", "ADDR_GOAL_CURRENT", "ADDR_GOAL_POSITION",
    "ADDR_HARDWARE_ERROR_STATUS", "ADDR_OPERATING_MODE", "ADDR_POSITION_D_GAIN",
    "ADDR_POSITION_I_GAIN", "ADDR_POSITION_P_GAIN", "ADDR_PRESENT_CURRENT",
    "ADDR_PRESENT_POSITION", "ADDR_PRESENT_VELOCITY", "ADDR_RETURN_DELAY_TIME",
    "ADDR_TORQUE_ENABLE", "DXL_CURRENT_UNIT_MA", "DXL_RPM_UNIT", "DXL_TICKS_PER_REV",
    "EEPROM_END", "ERRBIT_ALERT", "HAND_SAFE_POLICIES", "HARDWARE_ERROR_BITS", "HandFault",
    "HandReading", "HandSafePolicy", "LEAP_SERVO_IDS", "LeapHandDriver", "LeapHandSettings",
    "MODE_CURRENT_BASED_POSITION", "REGISTERS", "RETURN_DELAY_UNIT_US", "STATE_READ_LENGTH",
    "TWO_PI", "bench_loop", "check_latency_timer", "configure_servos", "hardware_error_text",
    "import_sdk", "port_with_timeout", "rad_to_ticks", "register_name", "ticks_to_rad",
    "to_signed", "usb_latency_timer_ms",
]
