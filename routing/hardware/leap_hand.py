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
"""

from __future__ import annotations

import logging
import os
import select
import time
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Literal

import numpy as np

from routing import hand_servo
from routing.backend import HAND_JOINT_NAMES
from routing.errors import BackendError, ConfigError
from routing.hand_servo import DXL_TICKS_PER_REV

log = logging.getLogger(__name__)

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
LEAP_SERVO_IDS: tuple[int, ...] = tuple(range(16))

HandSafePolicy = Literal["hold", "open", "relax"]
HAND_SAFE_POLICIES: tuple[str, ...] = ("hold", "open", "relax")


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


def rad_to_ticks(q_rad: np.ndarray) -> np.ndarray:
    """URDF joint angle (rad) -> Dynamixel position ticks (the LEAP Hand's zero is at pi)."""
    return np.round((np.asarray(q_rad, dtype=float) + np.pi) * DXL_TICKS_PER_REV / TWO_PI
                    ).astype(np.int64)


def ticks_to_rad(ticks: np.ndarray) -> np.ndarray:
    """Dynamixel position ticks -> URDF joint angle (rad)."""
    return np.asarray(ticks, dtype=float) * TWO_PI / DXL_TICKS_PER_REV - np.pi


def _signed(value: int, nbytes: int) -> int:
    return int.from_bytes(int(value).to_bytes(nbytes, "little", signed=False), "little", signed=True)


@dataclass(frozen=True)
class LeapHandSettings:
    """Bus, gains and watchdog of the LEAP Hand (Dynamixel units unless the name says)."""

    port: str = "/dev/ttyUSB0"
    baudrate: int = 4_000_000
    # gains and current cap: routing.hand_servo (the same numbers make the sim's servos)
    kp: int = hand_servo.LEAP_P_GAIN    # Position P Gain (84), as in the LEAP Hand API
    ki: int = hand_servo.LEAP_I_GAIN    # Position I Gain (82); eq. (2) assumes 0
    kd: int = hand_servo.LEAP_D_GAIN    # Position D Gain (80)
    side_gain_scale: float = hand_servo.LEAP_SIDE_GAIN_SCALE  # P and D factor on the side joints
    side_ids: tuple[int, ...] = hand_servo.LEAP_SIDE_IDS      # MCP side-to-side: index, middle, ring
    goal_current_ma: int = hand_servo.LEAP_GOAL_CURRENT_MA    # Goal Current (102, RAM): mode 5's cap
    #: Dynamixel id of each active joint in HAND_JOINT_NAMES order (LEAP motor id = joint name).
    motor_ids: tuple[int, ...] = tuple(int(n) for n in HAND_JOINT_NAMES)
    #: Middle and ring finger servos, held at URDF angle 0.
    fixed_ids: tuple[int, ...] = (4, 5, 6, 7, 8, 9, 10, 11)
    retries: int = 2            # extra sync reads of the servos that did not answer, per cycle
    servo_timeout_s: float = 0.05     # watchdog: longest time a servo may go without a good reply
    max_cycle_late_s: float = 0.05    # watchdog: longest lateness of a control cycle's start
    error_poll_hz: float = 10.0       # rate of the Hardware Error Status (70) sync read
    reply_timeout_ms: float | None = None  # per packet; None: bytes + delays + 2 x latency + 2 ms
    startup_reply_timeout_ms: float = 20.0  # per packet during start-up (not time-critical)
    # EEPROM, written only by `routing hardware configure` (None: leave as it is)
    current_limit_ma: int | None = None    # Current Limit (38)
    return_delay_us: int | None = 0        # Return Delay Time (9), factory 500 us

    def __post_init__(self) -> None:
        ids = self.all_ids
        if sorted(ids) != sorted(set(ids)) or any(not 0 <= i <= 252 for i in ids):
            raise ConfigError(f"hand: motor_ids + fixed_ids must be distinct ids in [0, 252], got {ids}")
        if len(self.motor_ids) != len(HAND_JOINT_NAMES):
            raise ConfigError(f"hand.motor_ids: expected {len(HAND_JOINT_NAMES)} ids "
                              f"({', '.join(HAND_JOINT_NAMES)}), got {len(self.motor_ids)}")
        for name, lo, hi in (("kp", 0, 16383), ("ki", 0, 16383), ("kd", 0, 16383),
                             ("goal_current_ma", 0, 1750), ("retries", 0, 10)):
            value = getattr(self, name)
            if not isinstance(value, int) or not lo <= value <= hi:
                raise ConfigError(f"hand.{name}: expected an integer in [{lo}, {hi}], got {value!r}")
        for name in ("servo_timeout_s", "max_cycle_late_s", "error_poll_hz", "side_gain_scale",
                     "startup_reply_timeout_ms"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not value > 0:
                raise ConfigError(f"hand.{name}: expected a positive number, got {value!r}")
        if self.return_delay_us is not None and not 0 <= self.return_delay_us <= 508:
            raise ConfigError(f"hand.return_delay_us: expected 0..508 us, got {self.return_delay_us!r}")

    @property
    def all_ids(self) -> tuple[int, ...]:
        """Every servo on the bus: the active joints, then the fixed ones."""
        return tuple(self.motor_ids) + tuple(self.fixed_ids)

    def gains(self, dxl_id: int) -> tuple[int, int, int]:
        """(P, I, D) of one servo."""
        scale = self.side_gain_scale if dxl_id in self.side_ids else 1.0
        return round(self.kp * scale), self.ki, round(self.kd * scale)

    def kp_nm_per_rad(self, dxl_id: int | None = None) -> float:
        """Servo stiffness in N m/rad (routing.hand_servo.kp_nm_per_rad): P gain / 128 (mA per
        tick of error) x 4096 / 2 pi (ticks/rad) x 0.52 N m/A (XC330-M288 stall point); P 600
        gives 1.59 N m/rad. Without an id: the flexion joints' value (the side joints 0, 4, 8
        have x0.75)."""
        kp = self.kp if dxl_id is None else self.gains(dxl_id)[0]
        return hand_servo.kp_nm_per_rad(kp)

    def torque_limit_nm(self) -> float:
        """Torque cap of the Goal Current, N m (routing.hand_servo.torque_limit_nm): 0.182 at 350 mA."""
        return hand_servo.torque_limit_nm(self.goal_current_ma)

    @classmethod
    def from_mapping(cls, data: dict[str, Any], where: str) -> LeapHandSettings:
        """Settings from the hardware file's ``hand:`` mapping (``where`` names the file)."""
        known = {f.name for f in fields(cls)}
        bad = set(data) - known
        if bad:
            raise ConfigError(f"{where}: unknown hand key(s) {sorted(bad)}; "
                              f"valid: {', '.join(sorted(known))}")
        try:
            return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()})
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}") from None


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


def usb_latency_timer_ms(port: str, sysfs: Path = Path("/sys/bus/usb-serial/devices")) -> int | None:
    """The USB serial adapter's latency timer (ms) of ``port`` (symlinks resolved), or None when
    the port is not a USB serial device (e.g. a pseudo-terminal)."""
    tty = Path(os.path.realpath(port)).name
    try:
        return int((sysfs / tty / "latency_timer").read_text().strip())
    except (OSError, ValueError):
        return None


def check_latency_timer(port: str, sysfs: Path = Path("/sys/bus/usb-serial/devices")) -> int | None:
    """Warn when the latency timer of ``port`` is above 1 ms (FTDI default 16 ms); return it."""
    value = usb_latency_timer_ms(port, sysfs)
    if value is not None and value > 1:
        tty = Path(os.path.realpath(port)).name
        log.warning("LEAP Hand: %s has a USB latency timer of %d ms, so every reply waits up to %d ms; "
                    "set it to 1 ms: echo 1 | sudo tee %s (or a udev rule, see docs/hardware.md)",
                    port, value, value, sysfs / tty / "latency_timer")
    return value


def _import_sdk() -> Any:
    try:
        import dynamixel_sdk
    except ImportError:
        raise BackendError("the LEAP Hand driver needs dynamixel-sdk: "
                           "pip install 'dlo-routing[hardware]'") from None
    return dynamixel_sdk


def _port_with_timeout(sdk: Any, port_name: str, latency_ms: float, fixed_ms: float | None) -> Any:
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


class LeapHandDriver:
    """The LEAP Hand in current-based position mode; one bus exchange per control cycle."""

    def __init__(self, settings: LeapHandSettings, sdk: Any | None = None, clock: Any = time.monotonic):
        self._sdk = sdk if sdk is not None else _import_sdk()
        self.settings = settings
        self._clock = clock
        self._ids = settings.all_ids
        self._active_idx = np.arange(len(settings.motor_ids))
        latency = check_latency_timer(settings.port)
        self.latency_timer_ms = latency
        self._port = _port_with_timeout(self._sdk, settings.port, 1.0 if latency is None else latency,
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
                present = _signed(self._read(i, ADDR_PRESENT_POSITION, 4), 4)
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
                pending = dict(problems)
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


# --------------------------------------------------------------------------------------------
# `routing hardware configure` (EEPROM) and `routing bench hand`
# --------------------------------------------------------------------------------------------
def configure_servos(settings: LeapHandSettings, sdk: Any | None = None, dry_run: bool = False
                     ) -> list[dict[str, Any]]:
    """Write the EEPROM registers of every servo: Return Delay Time (9) and Current Limit (38) when
    set in ``settings``. Torque is switched off first (EEPROM is locked while it is on) and left off.
    Returns one row per servo and register: {"servo", "register", "before", "after"}."""
    sdk = sdk if sdk is not None else _import_sdk()
    latency = check_latency_timer(settings.port)
    # not time-critical, like the start-up: the start-up's generous reply timeout
    port = _port_with_timeout(sdk, settings.port, 1.0 if latency is None else latency,
                              max(settings.startup_reply_timeout_ms, settings.reply_timeout_ms or 0.0))
    packet = sdk.PacketHandler(2.0)
    try:
        opened = port.openPort() and port.setBaudRate(settings.baudrate)
    except Exception as exc:  # noqa: BLE001 - pyserial raises SerialException / OSError
        raise BackendError(f"LEAP Hand: cannot open {settings.port}: {exc}") from None
    if not opened:
        raise BackendError(f"LEAP Hand: cannot open {settings.port} at {settings.baudrate} baud")
    wanted: dict[int, int] = {}
    if settings.return_delay_us is not None:
        wanted[ADDR_RETURN_DELAY_TIME] = round(settings.return_delay_us / RETURN_DELAY_UNIT_US)
    if settings.current_limit_ma is not None:
        wanted[ADDR_CURRENT_LIMIT] = round(settings.current_limit_ma / DXL_CURRENT_UNIT_MA)
    rows: list[dict[str, Any]] = []

    def check(dxl_id: int, what: str, result: int, error: int) -> None:
        if result != 0 or error & ~ERRBIT_ALERT:
            text = packet.getTxRxResult(result) if result != 0 else packet.getRxPacketError(error)
            raise BackendError(f"servo {dxl_id}: {what} failed: {text}")

    def retried(fn: Any) -> Any:
        def call(*args: Any) -> Any:
            for _ in range(settings.retries + 1):
                out = fn(*args)
                result, error = out[-2:]
                if result == 0 and not error & ~ERRBIT_ALERT:
                    break
            return out
        return call

    try:
        for i in settings.all_ids:
            torque_off = False
            for addr, value in wanted.items():
                size = REGISTERS[addr][1]
                read = retried(packet.read1ByteTxRx if size == 1 else packet.read2ByteTxRx)
                before, result, error = read(port, i, addr)
                check(i, f"reading {register_name(addr)}", result, error)
                if before != value and not dry_run:
                    if not torque_off:
                        result, error = retried(packet.write1ByteTxRx)(port, i, ADDR_TORQUE_ENABLE, 0)
                        check(i, f"writing {register_name(ADDR_TORQUE_ENABLE)} = 0", result, error)
                        torque_off = True
                    write = retried(packet.write1ByteTxRx if size == 1 else packet.write2ByteTxRx)
                    result, error = write(port, i, addr, value)
                    check(i, f"writing {register_name(addr)} = {value}", result, error)
                after, result, error = read(port, i, addr)
                check(i, f"reading {register_name(addr)} back", result, error)
                rows.append({"servo": i, "register": register_name(addr), "before": before,
                             "after": after, "wanted": value})
    finally:
        port.closePort()
    return rows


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
