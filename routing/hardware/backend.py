"""The hardware backend: LEAP Hand (Dynamixel), a 6-DoF arm driver and two GelSight Minis.

It implements :class:`routing.backend.Backend` over three small driver interfaces so that each
device can be replaced without touching the skills:

- :class:`HandDriver`: :class:`routing.hardware.leap_hand.LeapHandDriver` talks to the LEAP Hand's 16
  Dynamixel XC330 servos in current-based position mode (operating mode 5) with the integral
  gain at zero, as the paper's force control assumes; one sync write and one sync read per
  control cycle, with a watchdog (see routing/hardware/leap_hand.py). It needs ``dynamixel-sdk``
  (``pip install .[hardware]``).
- :class:`ArmDriver`: the arm's own interface (ROS, the vendor's streaming API, ...) is loaded
  from ``arm.driver: "package.module:Class"`` in the hardware file; it receives the file's
  ``arm.options`` as keyword arguments.
- :class:`TactileDriver`: :class:`GelSightMiniDriver` (``routing/tactile/gelsight_mini.py``)
  reads a GelSight Mini camera with OpenCV, crops it to 320 x 240 and gives depth (~0.1 mm
  units) from the sensor's calibration file (``tactile.calibration``, made by
  ``routing gelsight calibrate``) and tracked markers; stale frames and camera faults raise.

The safe policy at the end of a run is decided in one place, :func:`decide_safe_policy`. A hand
fault (watchdog) ends the run: :meth:`HardwareBackend.step` raises and :meth:`Backend.fault`
reports it, so the runner ends with FAILURE. The hardware file (YAML) is given with ``routing run
--hardware-config FILE`` or the environment variable ``ROUTING_HARDWARE_CONFIG``. See
docs/hardware.md.
"""

from __future__ import annotations

import importlib
import logging
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import yaml

from routing.backend import (
    ARM_JOINT_NAMES,
    HAND_COMMAND_RATE_HZ,
    HAND_JOINT_NAMES,
    ROBOT_JOINT_NAMES,
    TACTILE_SHAPE,
    Backend,
    BackendBundle,
    CommandReport,
    HandRateLimiter,
    JointLimits,
    JointState,
    SafePolicy,
    TactileFrame,
)
from routing.errors import BackendError, ConfigError, choices
from routing.hardware.leap_hand import (
    HAND_SAFE_POLICIES,
    HandReading,
    HandSafePolicy,
    LeapHandDriver,
    LeapHandSettings,
)

log = logging.getLogger(__name__)

#: Hand posture of the "open" safe policy (index and thumb straight), rad; as in the simulation.
HAND_OPEN_Q_RAD = np.zeros(len(HAND_JOINT_NAMES))


class HandDriver(Protocol):
    """The hand, one bus exchange per control cycle; joints in HAND_JOINT_NAMES order, rad."""

    @property
    def reading(self) -> HandReading: ...  # newest good read (positions, velocities, currents)
    def arm_watchdog(self) -> None: ...  # the control loop starts now
    # write targets (None: keep), read the state; raises HandFault (a BackendError) on a fault
    def cycle(self, q_target_rad: np.ndarray | None, budget_s: float) -> HandReading: ...
    # hold (q_hold_rad, None = goals last sent) / open (q_open_rad) / relax; returns problems
    def make_safe(self, policy: HandSafePolicy, q_hold_rad: np.ndarray | None,
                  q_open_rad: np.ndarray) -> list[str]: ...
    def relax(self) -> list[str]: ...  # torque off on every servo; returns problems
    def close(self) -> None: ...


class ArmDriver(Protocol):
    """Arm joints joint_1..joint_6, rad."""

    def read(self) -> tuple[np.ndarray, np.ndarray]: ...
    def write(self, q_rad: np.ndarray) -> None: ...
    def stop(self) -> None: ...
    def close(self) -> None: ...


class TactileDriver(Protocol):
    """One GelSight sensor."""

    def latest(self) -> TactileFrame | None: ...
    def close(self) -> None: ...


def _load_object(spec: str, field_name: str) -> Any:
    """Import ``package.module:name`` named by a config field."""
    if not isinstance(spec, str) or ":" not in spec:
        raise ConfigError(f"{field_name}: expected 'package.module:Name', got {spec!r}")
    module_name, attr = spec.split(":", 1)
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ConfigError(f"{field_name}: cannot import module {module_name!r}: {exc}") from None
    if not hasattr(module, attr):
        raise ConfigError(f"{field_name}: module {module_name!r} has no {attr!r}")
    return getattr(module, attr)


def decide_safe_policy(requested: str, override: HandSafePolicy | None) -> HandSafePolicy:
    """The one place that decides what the hand does when a run on hardware ends.

    ``requested`` is what the runner asks for: ``run.safe_policy`` of the tree after a failure,
    fault or timeout, "hold" after SUCCESS. ``override`` is the hardware file's ``safe_policy``
    (a site's rule for every end of run), None when the file has no such key. Policies: "hold"
    keeps the last commanded targets (eq. 2 force offset included), "open" moves the index and
    thumb to HAND_OPEN_Q_RAD, "relax" switches the torque off.
    """
    policy = override if override is not None else requested
    if policy not in HAND_SAFE_POLICIES:
        raise BackendError(f"make_safe: unknown policy {policy!r}; {choices(HAND_SAFE_POLICIES)}")
    return policy  # type: ignore[return-value]


# --------------------------------------------------------------------------------------------
# GelSight Mini
# --------------------------------------------------------------------------------------------
# The real driver (capture, crop, depth from RGB, markers, stale-frame errors) lives in
# routing/tactile/gelsight_mini.py; imported here for ``routing.hardware.GelSightMiniDriver``.
from routing.tactile.gelsight_mini import GelSightMiniDriver, tactile_drivers  # noqa: E402,F401


# --------------------------------------------------------------------------------------------
# The backend
# --------------------------------------------------------------------------------------------
@dataclass
class HardwareConfig:
    """Parsed hardware file (see docs/hardware.md)."""

    arm_driver: str
    arm_options: dict[str, Any] = field(default_factory=dict)
    hand: LeapHandSettings = field(default_factory=LeapHandSettings)
    tactile: dict[str, Any] = field(default_factory=dict)  # the raw tactile: section (gelsight_mini)
    control_rate_hz: float = HAND_COMMAND_RATE_HZ
    #: The site's safe policy for every end of run (overrides the tree's run.safe_policy).
    safe_policy: HandSafePolicy | None = None

    @classmethod
    def load(cls, path: Path, require_arm: bool = True) -> HardwareConfig:
        try:
            data = yaml.safe_load(path.read_text())
        except OSError as exc:
            raise ConfigError(f"{path}: cannot read hardware file: {exc.strerror}") from None
        except yaml.YAMLError as exc:
            raise ConfigError(f"{path}: not valid YAML: {exc}") from None
        if not isinstance(data, dict):
            raise ConfigError(f"{path}: expected a mapping with keys arm, hand, tactile")
        known = {"arm", "hand", "tactile", "control_rate_hz", "safe_policy"}
        unknown = set(data) - known
        if unknown:
            raise ConfigError(f"{path}: unknown key(s) {sorted(unknown)}; {choices(known)}")
        arm = data.get("arm") or {}
        if not isinstance(arm, dict):
            raise ConfigError(f"{path}: arm: expected a mapping with keys driver, options")
        if require_arm and "driver" not in arm:
            raise ConfigError(f"{path}: arm.driver is required ('package.module:Class')")
        hand_data = data.get("hand") or {}
        if not isinstance(hand_data, dict):
            raise ConfigError(f"{path}: hand: expected a mapping (see docs/hardware.md)")
        hand = LeapHandSettings.from_mapping(hand_data, str(path))
        tactile = data.get("tactile") or {}
        policy = data.get("safe_policy")
        if policy is not None and policy not in HAND_SAFE_POLICIES:
            raise ConfigError(f"{path}: safe_policy must be one of {', '.join(HAND_SAFE_POLICIES)} "
                              f"(or absent: the tree's run.safe_policy decides), got {policy!r}")
        rate = data.get("control_rate_hz", HAND_COMMAND_RATE_HZ)
        if not isinstance(rate, (int, float)) or not 1.0 <= rate <= 1000.0:
            raise ConfigError(f"{path}: control_rate_hz must be a number in [1, 1000] Hz, got {rate!r}")
        return cls(
            arm_driver=arm.get("driver", ""),
            arm_options=dict(arm.get("options") or {}),
            hand=hand,
            tactile=dict(tactile),
            control_rate_hz=float(rate),
            safe_policy=policy,
        )


class HardwareBackend(Backend):
    """The real robot. ``step()`` waits for the cycle's start, then runs one hand bus cycle.

    ``clock`` must be the clock of the hand driver (both default to ``time.monotonic``).
    """

    name = "hardware"

    def __init__(self, arm: ArmDriver, hand: HandDriver, tactile: tuple[TactileDriver, ...],
                 limits: JointLimits, model_path: Path | None,
                 control_rate_hz: float = HAND_COMMAND_RATE_HZ,
                 clock: Callable[[], float] = time.monotonic, sleep: Callable[[float], None] = time.sleep,
                 t0: float | None = None, hand_kp_nm_per_rad: float | None = None,
                 safe_policy_override: HandSafePolicy | None = None, max_cycle_late_s: float = 0.05,
                 info: dict[str, Any] | None = None):
        self._arm, self._hand, self._tactile = arm, hand, tactile
        self._limits = limits
        self._model_path = model_path
        self._period = 1.0 / control_rate_hz
        self._clock, self._sleep = clock, sleep
        self._t0 = clock() if t0 is None else t0
        self._next_tick = self._t0
        self._started = False
        self._limiter = HandRateLimiter()
        self._warned: set[str] = set()
        self._hand_kp = LeapHandSettings().kp_nm_per_rad() if hand_kp_nm_per_rad is None \
            else hand_kp_nm_per_rad
        self._override = safe_policy_override
        self._max_late_s = max_cycle_late_s
        self._hand_new: np.ndarray | None = None  # accepted, not yet on the bus
        self._hand_commanded: np.ndarray | None = None  # newest accepted hand target, rad
        self._fault: str | None = None
        self.info = info if info is not None else {}

    @property
    def control_period_s(self) -> float:
        return self._period

    def time_s(self) -> float:
        return self._clock() - self._t0

    def _trip(self, reason: str) -> None:
        self._fault = reason
        self.info["fault"] = reason
        self.info["fault_t_s"] = round(self.time_s(), 6)
        self.info["fault_clock_s"] = self._clock()  # on the backend clock (time.monotonic)
        log.error("hardware fault: %s", reason)
        raise BackendError(reason)

    def fault(self) -> str | None:
        return self._fault

    def step(self) -> None:
        """Wait for the cycle's start; then sync write the hand targets and sync read its state.
        Raises BackendError on a hand fault or a cycle that started more than
        ``max_cycle_late_s`` after its deadline (the watchdog; the run then ends FAILURE)."""
        if self._fault is not None:
            raise BackendError(self._fault)
        if not self._started:  # the control loop starts with the first step (after the tree's setup)
            self._started = True
            self._next_tick = self._clock()
            self._hand.arm_watchdog()
        delay = self._next_tick - self._clock()
        if delay > 0:
            self._sleep(delay)
        now = self._clock()
        late = now - self._next_tick
        self._next_tick = max(self._next_tick + self._period, now)
        check = getattr(self._arm, "check", None)  # a streaming arm's deadman (docs/fanuc.md)
        if check is not None:
            try:
                check()  # raises BackendError once the arm's stream has failed
            except BackendError as exc:
                self._trip(f"arm: {exc}")  # a fault like the hand's: the run ends FAILURE
        q = self._limiter.take(self.time_s())  # a deferred hand command is due now
        if q is not None:
            self._hand_new = self._hand_commanded = q
        target, self._hand_new = self._hand_new, None
        try:  # the bus first: a dead servo is named even when the loop was late as well
            self._hand.cycle(target, budget_s=self._period)
        except BackendError as exc:
            self._trip(str(exc))
        if late > self._max_late_s:
            self._trip(f"missed cycle deadline: the control cycle started {late * 1e3:.0f} ms late "
                       f"(limit {self._max_late_s * 1e3:.0f} ms, period {self._period * 1e3:.1f} ms)")

    def arm_state(self) -> JointState:
        q, dq = self._arm.read()
        return JointState(np.asarray(q, float), np.asarray(dq, float), self.time_s())

    def hand_state(self) -> JointState:
        r = self._hand.reading
        return JointState(np.asarray(r.positions_rad, float), np.asarray(r.velocities_rad_s, float),
                          float(r.stamp_s - self._t0))

    def hand_currents_ma(self) -> np.ndarray:
        """Present Current of the active hand joints (HAND_JOINT_NAMES order) at the last cycle, mA."""
        return np.asarray(self._hand.reading.currents_ma, float).copy()

    def _clip(self, q_rad: np.ndarray, names: tuple[str, ...]) -> tuple[np.ndarray, tuple[str, ...]]:
        q = np.asarray(q_rad, dtype=float)
        if q.shape != (len(names),) or not np.all(np.isfinite(q)):
            raise ConfigError(f"joint command must be {len(names)} finite values in rad "
                              f"({', '.join(names)}), got {q!r}")
        return self._limits.clip_reported(q, names, self._warned)

    def command_arm(self, q_rad: np.ndarray) -> CommandReport:
        if self._fault is not None:
            raise BackendError(f"no arm command after a hardware fault: {self._fault}")
        q, hit = self._clip(q_rad, ARM_JOINT_NAMES)
        self._arm.write(q)
        return CommandReport(q, hit)

    def command_hand(self, q_rad: np.ndarray) -> CommandReport:
        """Accept a hand target; it goes on the bus in the next step (at most 90 Hz, newest wins)."""
        if self._fault is not None:
            raise BackendError(f"no hand command after a hardware fault: {self._fault}")
        q, hit = self._clip(q_rad, HAND_JOINT_NAMES)
        if self._limiter.offer(q, self.time_s()):
            self._hand_new = self._hand_commanded = q
            return CommandReport(q, hit)
        return CommandReport(q, hit, deferred=True)

    def tactile(self) -> tuple[TactileFrame, TactileFrame]:
        frames = []
        for i, driver in enumerate(self._tactile):
            frame = driver.latest()
            if frame is None:
                frame = TactileFrame(sensor=i, depth=np.zeros(TACTILE_SHAPE, np.float32), stamp_s=-1.0)
            frames.append(frame)
        return frames[0], frames[1]

    def joint_limits(self) -> JointLimits:
        return self._limits

    def hand_kp_nm_per_rad(self) -> float:
        return self._hand_kp

    def robot_model_path(self) -> Path:
        if self._model_path is None:
            raise BackendError("this hardware backend was made without a robot model path")
        return self._model_path

    def make_safe(self, policy: SafePolicy = "hold") -> None:
        """Stop the arm, then the hand per :func:`decide_safe_policy` ("hold": the last commanded
        targets, force offset included; "open"; "relax"), trying every servo. Raises
        BackendError listing what could not be confirmed."""
        applied = decide_safe_policy(policy, self._override)
        self.info["safe_policy_applied"] = applied
        problems = []
        try:
            self._arm.stop()
        except Exception as exc:  # noqa: BLE001 - the hand must be made safe anyway
            problems.append(f"arm stop failed: {type(exc).__name__}: {exc}")
        q_open = self._limits.clip(HAND_OPEN_Q_RAD, HAND_JOINT_NAMES)[0]
        try:
            problems += self._hand.make_safe(applied, self._hand_commanded, q_open)
        except Exception as exc:  # noqa: BLE001
            problems.append(f"hand {applied} failed: {type(exc).__name__}: {exc}")
        self._limiter.sent(self.time_s())  # drop a pending command
        self._hand_new = None
        self.info["safe_done_clock_s"] = self._clock()
        if problems:
            self.info["make_safe_problems"] = problems
            message = f"make_safe({applied!r}): " + "; ".join(problems)
            if self._fault is None:  # e.g. the bus died in the last cycles: never a SUCCESS
                self._fault = message
                self.info["fault"] = message
            raise BackendError(message)

    def close(self) -> None:
        devices: tuple[Any, ...] = (self._arm, self._hand, *self._tactile)
        for dev in devices:
            try:
                dev.close()
            except Exception as exc:  # noqa: BLE001 - closing must go on for every device
                log.warning("closing %s: %s", type(dev).__name__, exc)


def limits_from_model(model_path: Path) -> JointLimits:
    """Joint position limits of the 14 joints from the robot MJCF (via pinocchio)."""
    import pinocchio as pin

    model = pin.buildModelFromMJCF(str(model_path))
    lower, upper, torque = [], [], []
    for name in ROBOT_JOINT_NAMES:
        if not model.existJointName(name):
            raise ConfigError(f"{model_path}: robot model has no joint {name!r}")
        jid = model.getJointId(name)
        iq = model.joints[jid].idx_q
        lower.append(model.lowerPositionLimit[iq])
        upper.append(model.upperPositionLimit[iq])
        torque.append(model.effortLimit[model.joints[jid].idx_v])
    return JointLimits(np.array(lower), np.array(upper), np.array(torque))


def _undo(steps: list[tuple[str, Callable[[], Any]]]) -> str:
    """Run the undo steps in reverse order; every step is tried. Returns what was done."""
    done = []
    for what, fn in reversed(steps):
        try:
            problems = fn()
            done.append(what + (f" (with problems: {'; '.join(problems)})" if problems else ""))
        except Exception as exc:  # noqa: BLE001 - undo the rest anyway
            done.append(f"{what} FAILED ({type(exc).__name__}: {exc})")
    return ", ".join(done) if done else "nothing had been started"


def create(scene: Any = None, seed: int = 0, hardware_config: str | Path | None = None,
           realtime: bool = True, robot_model_path: str | Path | None = None, **_: Any) -> BackendBundle:
    """Backend factory for ``--backend hardware``. ``robot_model_path`` is the robot's MJCF (the
    joint limits, :meth:`Backend.robot_model_path`), given by the application layer. Devices start
    in the order arm, hand, cameras; when one fails, the ones started are undone (cameras
    released, hand torqued off and its port closed, arm stopped and closed) and the error says
    what failed and what was undone."""
    if scene is not None:
        log.warning("the hardware backend ignores the tree's scene: section")
    path = hardware_config or os.environ.get("ROUTING_HARDWARE_CONFIG")
    if not path:
        raise BackendError("the hardware backend needs a hardware file: pass --hardware-config FILE "
                           "or set ROUTING_HARDWARE_CONFIG (see docs/hardware.md)")
    if robot_model_path is None:
        raise BackendError("the hardware backend needs the robot model (robot_model_path=<MJCF>); "
                           "the application layer gives the project's")
    model_path = Path(robot_model_path)
    cfg = HardwareConfig.load(Path(path))
    limits = limits_from_model(model_path)
    arm_cls = _load_object(cfg.arm_driver, "arm.driver")
    t0 = time.monotonic()
    started: list[tuple[str, Callable[[], Any]]] = []
    step = f"arm driver {cfg.arm_driver}"
    try:
        arm = arm_cls(**cfg.arm_options)
        started.append(("arm stopped and closed", lambda: _stop_and_close(arm)))
        step = f"LEAP Hand on {cfg.hand.port}"
        hand = LeapHandDriver(cfg.hand, clock=time.monotonic)
        started.append((f"hand torqued off and {cfg.hand.port} closed",
                        lambda: _relax_and_close(hand)))
        step = "GelSight Minis (tactile:)"
        # tactile_drivers releases the cameras it opened when one of them fails
        sensors = tactile_drivers(cfg.tactile, Path(path), lambda: time.monotonic() - t0)
        for i, sensor in enumerate(sensors):
            started.append((f"GelSight {i} released", sensor.close))
    except Exception as exc:  # noqa: BLE001 - every failure undoes the devices started
        undone = _undo(started)
        detail = str(exc) if isinstance(exc, (BackendError, ConfigError)) else f"{type(exc).__name__}: {exc}"
        also = "also undone" if "undone:" in detail else "undone"
        raise BackendError(f"hardware start failed at {step}: {detail}; {also}: {undone}") from None
    info = {"hardware_config": str(path), "hand_latency_timer_ms": hand.latency_timer_ms,
            "safe_policy_override": cfg.safe_policy}
    backend = HardwareBackend(arm, hand, tuple(sensors), limits, model_path, cfg.control_rate_hz, t0=t0,
                              hand_kp_nm_per_rad=cfg.hand.kp_nm_per_rad(),
                              safe_policy_override=cfg.safe_policy,
                              max_cycle_late_s=cfg.hand.max_cycle_late_s, info=info)
    return BackendBundle(backend=backend, ground_truth=None, info=info)


def _stop_and_close(arm: ArmDriver) -> None:
    try:
        arm.stop()
    finally:
        arm.close()


def _relax_and_close(hand: LeapHandDriver) -> list[str]:
    try:
        return hand.relax()
    finally:
        hand.close()
