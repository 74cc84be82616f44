"""The one seam between skills and the world: the backend interface.

Skills talk to a :class:`Backend` only. The simulation and the real robot (the hardware
package) implement it identically; the application layer registers their factories.
Ground truth lives behind a separate interface, :class:`GroundTruth`, that only the runner
(for metrics) and tests receive; skills never get a reference to it.

Conventions (see docs/architecture.md):

- Joint vectors are radians. The arm has 6 joints ``joint_1..joint_6``; the hand's active
  joints are the index finger in kinematic order (LEAP motors ``1, 0, 2, 3``) then the
  thumb (``12, 13, 14, 15``): :data:`HAND_JOINT_NAMES`. Middle and ring fingers are fixed.
- Tactile frame 0 is the index-tip GelSight Mini, frame 1 the thumb-tip one.
- Depth images are 240 x 320 float32 in sensor depth units (about 0.1 mm of gel
  indentation, larger = pressed deeper), the format of the real recordings.
- Times are seconds on the backend's clock (simulated time in sim).
"""

from __future__ import annotations

import importlib
import logging
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Protocol, runtime_checkable

import numpy as np

from routing.errors import BackendError, choices
from routing.robot_description import (  # noqa: F401 - re-exported: the robot's names
    ARM_JOINT_NAMES,
    HAND_COMMAND_RATE_HZ,
    HAND_FRAME,
    HAND_JOINT_NAMES,
    HAND_KP_NM_PER_RAD,
    INDEX_JOINT_NAMES,
    INDEX_TIP_FRAME,
    ROBOT_JOINT_NAMES,
    TACTILE_SHAPE,
    THUMB_JOINT_NAMES,
    THUMB_TIP_FRAME,
    TIP_FRAMES,
)

log = logging.getLogger(__name__)

SafePolicy = Literal["open", "hold"]


@dataclass(frozen=True)
class JointState:
    """Measured joint positions (rad) and velocities (rad/s) at ``stamp_s``."""

    positions_rad: np.ndarray
    velocities_rad_s: np.ndarray
    stamp_s: float


@dataclass(frozen=True)
class CommandReport:
    """What a backend did with a joint command.

    ``clipped`` names the joints whose commanded value was outside their limits and was
    clipped to them; ``commanded_rad`` is what was actually sent. ``deferred`` is true when
    the command arrived faster than the device accepts and will be applied at the next
    allowed instant (the newest command wins; earlier pending ones are dropped).
    """

    commanded_rad: np.ndarray
    clipped: tuple[str, ...] = ()
    deferred: bool = False


@dataclass(frozen=True)
class TactileFrame:
    """One GelSight Mini frame.

    ``depth`` is (240, 320) float32 in sensor depth units (~0.1 mm, larger = deeper).
    ``marker_px`` / ``marker_init_px`` are (M, 2) marker centroids in pixels (column, row)
    now and at rest, or None when the sensor gives no markers. ``stamp_s`` is the time the
    frame was captured; it is older than the backend time by the sensor latency.
    """

    sensor: int
    depth: np.ndarray
    stamp_s: float
    marker_px: np.ndarray | None = None
    marker_init_px: np.ndarray | None = None


@dataclass(frozen=True)
class JointLimits:
    """Position limits (rad) and torque limits (N m) of the 14 robot joints."""

    lower_rad: np.ndarray
    upper_rad: np.ndarray
    torque_nm: np.ndarray
    names: tuple[str, ...] = ROBOT_JOINT_NAMES

    def clip(self, q_rad: np.ndarray, names: tuple[str, ...]) -> tuple[np.ndarray, tuple[str, ...]]:
        """Clip joints ``names`` of ``q_rad`` to their limits; return (clipped q, clipped names)."""
        idx = [self.names.index(n) for n in names]
        lo, hi = self.lower_rad[idx], self.upper_rad[idx]
        q = np.asarray(q_rad, dtype=float)
        out = np.clip(q, lo, hi)
        hit = tuple(n for n, a, b in zip(names, q, out, strict=True) if a != b)
        return out, hit

    def clip_reported(self, q_rad: np.ndarray, names: tuple[str, ...], warned: set[str]
                      ) -> tuple[np.ndarray, tuple[str, ...]]:
        """:meth:`clip`, logging a warning the first time each joint (kept in ``warned``) is
        clipped; every backend reports clipped commands this way."""
        out, hit = self.clip(q_rad, names)
        for n in hit:
            if n not in warned:
                warned.add(n)
                i = self.names.index(n)
                log.warning("joint %s: command %.4f rad is outside [%.4f, %.4f] rad; clipped "
                            "(warned once per joint)", n, float(np.asarray(q_rad)[names.index(n)]),
                            self.lower_rad[i], self.upper_rad[i])
        return out, hit


class HandRateLimiter:
    """The hand's command-rate rule, shared by every backend: at most ``rate_hz`` commands per
    second; a command that arrives sooner waits for the next allowed instant, newest wins."""

    def __init__(self, rate_hz: float = HAND_COMMAND_RATE_HZ):
        self.period_s = 1.0 / rate_hz
        self._last_sent_s = -np.inf
        self.pending: np.ndarray | None = None

    def _slot_open(self, now_s: float) -> bool:
        return now_s >= self._last_sent_s + self.period_s - 1e-9

    def offer(self, q: np.ndarray, now_s: float) -> bool:
        """True when ``q`` may be sent now (it is then marked sent); else it becomes pending."""
        if self._slot_open(now_s):
            self.sent(now_s)
            return True
        self.pending = q
        return False

    def take(self, now_s: float) -> np.ndarray | None:
        """The pending command if it is due at ``now_s`` (marked sent), else None."""
        if self.pending is None or not self._slot_open(now_s):
            return None
        q = self.pending
        self.sent(now_s)
        return q

    def sent(self, now_s: float) -> None:
        """Record a command sent at ``now_s`` (also one that bypassed the limit, e.g. safety)."""
        self._last_sent_s = now_s
        self.pending = None


class Backend(ABC):
    """Interface that skills use, identical for simulation and hardware.

    One call to :meth:`step` advances one control cycle (``control_period_s``). Commands
    take effect from the next step on. All methods are non-blocking except :meth:`step`,
    which in real time waits for the cycle's end.
    """

    #: Short name: "sim" or "hardware".
    name: str = "backend"

    @property
    @abstractmethod
    def control_period_s(self) -> float:
        """Duration of one control cycle, s."""

    @abstractmethod
    def time_s(self) -> float:
        """Current backend time, s."""

    @abstractmethod
    def step(self) -> None:
        """Advance one control cycle."""

    @abstractmethod
    def arm_state(self) -> JointState:
        """Arm joints ``joint_1..joint_6``."""

    @abstractmethod
    def hand_state(self) -> JointState:
        """Active hand joints in :data:`HAND_JOINT_NAMES` order."""

    @abstractmethod
    def command_arm(self, q_rad: np.ndarray) -> CommandReport:
        """Set the arm's joint position targets (6,), rad; clipped to the limits."""

    @abstractmethod
    def command_hand(self, q_rad: np.ndarray) -> CommandReport:
        """Set the hand's joint position targets (8,), rad; clipped, at most 90 Hz."""

    @abstractmethod
    def tactile(self) -> tuple[TactileFrame, TactileFrame]:
        """Newest available frames of sensor 0 (index) and sensor 1 (thumb)."""

    @abstractmethod
    def joint_limits(self) -> JointLimits:
        """Limits of the 14 robot joints in :data:`ROBOT_JOINT_NAMES` order."""

    @abstractmethod
    def robot_model_path(self) -> Path:
        """MJCF file of the robot (arm + hand + sensors), loaded by the IK with pinocchio."""

    @abstractmethod
    def make_safe(self, policy: SafePolicy = "hold") -> None:
        """Leave the robot safe: stop the arm; open the hand ("open") or keep the grip ("hold")."""

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release devices or simulation resources."""

    def hand_kp_nm_per_rad(self) -> float:
        """Stiffness kp of the hand's position servos, N m/rad (tau = kp (q_d - q) - kv qdot).

        Eq. (2) of the force control divides by it; a backend whose servo gains differ from
        the LEAP Hand default overrides this.
        """
        return HAND_KP_NM_PER_RAD

    def fault(self) -> str | None:
        """Why the backend can no longer be trusted (a dead servo bus, a watchdog), or None.

        The runner ends a run with a fault as FAILURE with this reason, never as SUCCESS.
        """
        return None

    def hand_currents_ma(self) -> np.ndarray | None:
        """Present motor currents of the active hand joints (HAND_JOINT_NAMES order), mA, where
        the backend measures them (hardware); None otherwise."""
        return None

    def robot_q(self) -> np.ndarray:
        """The 14 IK variables (arm, index, thumb) from the measured state, rad."""
        return np.concatenate([self.arm_state().positions_rad, self.hand_state().positions_rad])


@runtime_checkable
class GroundTruth(Protocol):
    """Simulation-only truth for metrics and tests. Never handed to skills."""

    def cable_vertices_w(self) -> np.ndarray:
        """(N, 3) cable vertex positions in the world frame, m, from the clamped end."""
        ...

    def grasp_arc_length_m(self) -> float | None:
        """Arc length from the clamped end to the cable point between the fingertips, m;
        None when the cable is not between the pads."""
        ...

    def cable_between_pads(self) -> bool:
        """True when the cable passes between the two gel pads."""
        ...

    def seated_in_fixture(self, fixture: str) -> bool:
        """True when the cable is pressed into the named fixture's slot."""
        ...

    def metrics(self) -> dict[str, Any]:
        """Episode metrics (JSON-serialisable) for result.json."""
        ...


@dataclass
class BackendBundle:
    """What a backend factory returns: the backend, and ground truth where it exists."""

    backend: Backend
    ground_truth: GroundTruth | None = None
    info: dict[str, Any] = field(default_factory=dict)


#: Backend factories by name: "module:function" called as f(scene=..., seed=..., **options).
#: Empty in the core: the application layer (``routing.app.compose``) registers "sim" and
#: "hardware"; tests and experiments may add their own.
BACKEND_FACTORIES: dict[str, str] = {}


def register_backend(name: str, factory: str) -> None:
    """Register (or keep) the backend factory ``"module:function"`` under ``name``."""
    if ":" not in factory:
        raise BackendError(f"backend {name!r}: factory {factory!r}; expected 'module:function'")
    BACKEND_FACTORIES.setdefault(name, factory)


def create_backend(name: str, **options: Any) -> BackendBundle:
    """Create a backend by name (as registered in :data:`BACKEND_FACTORIES`, e.g. "sim")."""
    if name not in BACKEND_FACTORIES:
        raise BackendError(f"unknown backend {name!r}; {choices(BACKEND_FACTORIES)}")
    module_name, func_name = BACKEND_FACTORIES[name].split(":")
    factory = getattr(importlib.import_module(module_name), func_name)
    bundle = factory(**options)
    if not isinstance(bundle, BackendBundle):
        raise BackendError(f"backend factory {BACKEND_FACTORIES[name]} returned {type(bundle)}")
    return bundle
