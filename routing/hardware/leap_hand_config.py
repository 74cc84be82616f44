"""The LEAP Hand's configuration: the hardware file's ``hand:`` settings
(:class:`LeapHandSettings`), the safe policies, the USB latency timer check, and the EEPROM
set-up of ``routing hardware configure`` (:func:`configure_servos`; never done at run start).
:mod:`routing.hardware.leap_hand` re-exports every name.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Literal

from routing import hand_servo
from routing.backend import HAND_JOINT_NAMES
from routing.errors import BackendError, ConfigError
from routing.hardware.dynamixel import (
    ADDR_CURRENT_LIMIT,
    ADDR_RETURN_DELAY_TIME,
    ADDR_TORQUE_ENABLE,
    DXL_CURRENT_UNIT_MA,
    ERRBIT_ALERT,
    REGISTERS,
    RETURN_DELAY_UNIT_US,
    import_sdk,
    port_with_timeout,
    register_name,
    usb_latency_timer_ms,
)

#: The LEAP Hand's one logger (the driver's too), whichever module of the hand logs.
log = logging.getLogger("routing.hardware.leap_hand")

LEAP_SERVO_IDS: tuple[int, ...] = tuple(range(16))

HandSafePolicy = Literal["hold", "open", "relax"]
HAND_SAFE_POLICIES: tuple[str, ...] = ("hold", "open", "relax")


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
        values: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}
        try:
            return cls(**values)
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}") from None


def check_latency_timer(port: str, sysfs: Path = Path("/sys/bus/usb-serial/devices")) -> int | None:
    """Warn when the latency timer of ``port`` is above 1 ms (FTDI default 16 ms); return it."""
    value = usb_latency_timer_ms(port, sysfs)
    if value is not None and value > 1:
        tty = Path(os.path.realpath(port)).name
        log.warning("LEAP Hand: %s has a USB latency timer of %d ms, so every reply waits up to %d ms; "
                    "set it to 1 ms: echo 1 | sudo tee %s (or a udev rule, see docs/hardware.md)",
                    port, value, value, sysfs / tty / "latency_timer")
    return value


def configure_servos(settings: LeapHandSettings, sdk: Any | None = None, dry_run: bool = False
                     ) -> list[dict[str, Any]]:
    """Write the EEPROM registers of every servo: Return Delay Time (9) and Current Limit (38) when
    set in ``settings``. Torque is switched off first (EEPROM is locked while it is on) and left off.
    Returns one row per servo and register: {"servo", "register", "before", "after"}."""
    sdk = sdk if sdk is not None else import_sdk()
    latency = check_latency_timer(settings.port)
    # not time-critical, like the start-up: the start-up's generous reply timeout
    port = port_with_timeout(sdk, settings.port, 1.0 if latency is None else latency,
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
