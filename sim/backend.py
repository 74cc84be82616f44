"""MuJoCo implementation of the backend interface, and the sim-only ground truth.

:func:`create` builds the world of a :class:`routing.scene.SceneConfig` (robot + table +
cable + fixtures), lets the cable settle, and returns a
:class:`routing.backend.BackendBundle` whose ``backend`` is a :class:`SimBackend` and whose
``ground_truth`` is a :class:`SimGroundTruth` (a separate object: the backend keeps no
public reference to it, so skills, which only get the backend, cannot reach it).

Timing: one :meth:`SimBackend.step` is one control cycle of ``1 / control_rate_hz`` s,
made of ``n_substeps`` physics steps of equal length no longer than ``timestep_s``. Arm
commands apply from the next cycle. Hand commands are limited to the LEAP Hand's 90 Hz:
a command that arrives before the next 90 Hz slot is deferred to it (newest wins).
"""

from __future__ import annotations

import logging
import math
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from routing import profiling
from routing.backend import (
    ARM_JOINT_NAMES,
    HAND_COMMAND_RATE_HZ,
    HAND_JOINT_NAMES,
    Backend,
    BackendBundle,
    CommandReport,
    HandRateLimiter,
    JointLimits,
    JointState,
    SafePolicy,
    TactileFrame,
)
from routing.errors import BackendError, ConfigError
from routing.scene import SceneConfig, default_scene
from sim import install_mujoco_warning_log
from sim.cable import between_pads
from sim.fixtures import seated
from sim.tactile_placeholder import PlaceholderTactile, TactileSource, sensor_poses_w
from sim.world import DEFAULT_TIMESTEP_S, World, build_world, cable_vertices

install_mujoco_warning_log()

log = logging.getLogger(__name__)

#: Hand posture of make_safe("open") (index and thumb straight), rad.
HAND_OPEN_Q_RAD = np.zeros(len(HAND_JOINT_NAMES))
#: Time the cable is left to settle on the table before t = 0, s.
DEFAULT_SETTLE_S = 0.3
#: MuJoCo's instability warnings: a NaN or a value beyond mjMAXVAL (1e10) in qpos, qvel or
#: qacc. MuJoCo then resets the whole state to the model's start (clock back to 0) before
#: anything can see a NaN, so these counters are the only trace of a divergence.
DIVERGENCE_WARNINGS = {
    "bad qpos": mujoco.mjtWarning.mjWARN_BADQPOS,
    "bad qvel": mujoco.mjtWarning.mjWARN_BADQVEL,
    "bad qacc": mujoco.mjtWarning.mjWARN_BADQACC,
}


def _as_vector(q: Any, n: int, what: str) -> np.ndarray:
    try:
        arr = np.asarray(q, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise BackendError(f"{what}: expected {n} joint positions in rad, got {q!r}") from exc
    if arr.shape != (n,):
        raise BackendError(f"{what}: expected {n} joint positions in rad, got shape "
                           f"{np.shape(q)}")
    if not np.isfinite(arr).all():
        raise BackendError(f"{what}: joint positions must be finite, got {arr.tolist()}")
    return arr


class SimBackend(Backend):
    """The robot, cable and sensors simulated in MuJoCo. See the module docstring."""

    name = "sim"

    def __init__(self, world: World, *, control_rate_hz: float = 90.0, realtime: bool = False,
                 timestep_s: float = DEFAULT_TIMESTEP_S, tactile: TactileSource | None = None,
                 settle_s: float = DEFAULT_SETTLE_S) -> None:
        if not world.has_robot:
            raise BackendError("SimBackend needs a world with the robot (build_world(robot=True))")
        if not (1.0 <= control_rate_hz <= 1000.0):
            raise BackendError(f"control_rate_hz={control_rate_hz:g} is out of range; "
                               f"valid: 1 .. 1000 Hz")
        from sim.robot import joint_limits, robot_index

        self.world = world
        self.model = world.model
        self.data = world.make_data()
        self._idx = robot_index(self.model)
        self._limits = joint_limits(self.model)
        self._period = 1.0 / control_rate_hz
        self.n_substeps = max(1, math.ceil(self._period / timestep_s - 1e-9))
        self.model.opt.timestep = self._period / self.n_substeps
        self._realtime = realtime
        self._tactile = tactile if tactile is not None else PlaceholderTactile()
        self._hand_limiter = HandRateLimiter(HAND_COMMAND_RATE_HZ)
        self._warned: set[str] = set()
        #: MuJoCo's warning counters (a live view) and the divergence warnings' indices
        self._warn_number = self.data.warning.number
        self._warn_idx = [int(w) for w in DIVERGENCE_WARNINGS.values()]
        self._observers: list = []
        self._renderer: mujoco.Renderer | None = None
        self._viewer: Any = None
        self.stats = {"clipped_commands": 0, "deferred_hand_commands": 0, "steps": 0}
        self._arm_dofs = self._idx.dof_adr[:6]
        self._hand_dofs = self._idx.dof_adr[6:]
        # initial targets = home positions; let the cable settle, then start the clock at 0
        self.data.ctrl[self._idx.actuator_id] = self.data.qpos[self._idx.qpos_adr]
        self._warn_counts = self._divergence_counts()
        for _ in range(int(round(settle_s / self.model.opt.timestep))):
            mujoco.mj_step(self.model, self.data)
            self._check_diverged("settling", 0.0)
        self.data.time = 0.0
        self._wall0 = time.perf_counter()
        self._check_finite("settling")
        self._good_state = self._snapshot()

    # ----------------------------------------------------------------- Backend interface
    @property
    def control_period_s(self) -> float:
        """Duration of one control cycle, s."""
        return self._period

    def time_s(self) -> float:
        """Simulated time, s (0 after settling)."""
        return float(self.data.time)

    def step(self) -> None:
        """Advance one control cycle (``n_substeps`` physics steps)."""
        q_due = self._hand_limiter.take(self.time_s())
        if q_due is not None:
            self._apply_hand(q_due)
        self._good_state = self._snapshot()
        prof = profiling.active()
        for _ in range(self.n_substeps):
            t_before = float(self.data.time)
            with prof.section("physics"):
                mujoco.mj_step(self.model, self.data)
            self._check_diverged(f"control cycle {self.stats['steps'] + 1}", t_before)
        self.stats["steps"] += 1
        self._check_finite("step")
        t = float(self.data.time)
        with prof.section("gelsight"):
            self._tactile.update(self.model, self.data, t)
        with prof.section("truth"):
            for obs in self._observers:
                obs(t)
        if self._viewer is not None:
            if self._viewer.is_running():
                self._viewer.sync()
            else:
                self._viewer = None
        if self._realtime:
            lag = t - (time.perf_counter() - self._wall0)
            if lag > 0:
                time.sleep(lag)

    def arm_state(self) -> JointState:
        """Arm joints joint_1..joint_6, rad and rad/s."""
        return JointState(positions_rad=self.data.qpos[self._idx.qpos_adr[:6]].copy(),
                          velocities_rad_s=self.data.qvel[self._arm_dofs].copy(),
                          stamp_s=self.time_s())

    def hand_state(self) -> JointState:
        """Hand joints in HAND_JOINT_NAMES order, rad and rad/s."""
        return JointState(positions_rad=self.data.qpos[self._idx.qpos_adr[6:]].copy(),
                          velocities_rad_s=self.data.qvel[self._hand_dofs].copy(),
                          stamp_s=self.time_s())

    def command_arm(self, q_rad: np.ndarray) -> CommandReport:
        """Arm position targets (6,), rad; clipped to the joint limits (reported)."""
        q = _as_vector(q_rad, 6, "command_arm")
        q, clipped = self._clip(q, ARM_JOINT_NAMES)
        self.data.ctrl[self._idx.actuator_id[:6]] = q
        return CommandReport(commanded_rad=q.copy(), clipped=clipped)

    def command_hand(self, q_rad: np.ndarray) -> CommandReport:
        """Hand position targets (8,), rad; clipped; applied at most at 90 Hz (else deferred)."""
        q = _as_vector(q_rad, len(HAND_JOINT_NAMES), "command_hand")
        q, clipped = self._clip(q, HAND_JOINT_NAMES)
        if self._hand_limiter.offer(q, self.time_s()):
            self._apply_hand(q)
            return CommandReport(commanded_rad=q.copy(), clipped=clipped)
        self.stats["deferred_hand_commands"] += 1
        return CommandReport(commanded_rad=q.copy(), clipped=clipped, deferred=True)

    def tactile(self) -> tuple[TactileFrame, TactileFrame]:
        """Newest frames of sensor 0 (index) and 1 (thumb) from the tactile source."""
        return self._tactile.frames(self.model, self.data, self.time_s())

    def joint_limits(self) -> JointLimits:
        """Limits of the 14 robot joints (ROBOT_JOINT_NAMES order)."""
        return self._limits

    def robot_model_path(self) -> Path:
        """The robot MJCF (``sim.robot.ROBOT_XML``)."""
        from sim.robot import ROBOT_XML

        return Path(ROBOT_XML)

    def make_safe(self, policy: SafePolicy = "hold") -> None:
        """Hold the arm where it is; open the hand ("open") or keep its targets ("hold")."""
        if policy not in ("open", "hold"):
            raise BackendError(f"make_safe: unknown policy {policy!r}; valid: hold, open")
        self.data.ctrl[self._idx.actuator_id[:6]] = self.data.qpos[self._idx.qpos_adr[:6]]
        if policy == "open":
            q, _ = self._limits.clip(HAND_OPEN_Q_RAD, HAND_JOINT_NAMES)
            self._apply_hand(q)
        self._hand_limiter.sent(self.time_s())

    def close(self) -> None:
        """Drop observers and the off-screen renderer (MuJoCo objects go with the backend)."""
        self._observers.clear()
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # ----------------------------------------------------------------- sim extras
    @property
    def tactile_source(self) -> TactileSource:
        """The tactile source in use (placeholder or GelSight simulation)."""
        return self._tactile

    def render_rgb(self, width: int = 640, height: int = 480, camera: str | int | None = None
                   ) -> np.ndarray:
        """(height, width, 3) uint8 image of the scene from a named camera (default "hand",
        sim.world.CAMERA_NAMES); BackendError without OpenGL/EGL or for an unknown camera."""
        limits = {"width": (width, self.model.vis.global_.offwidth),
                  "height": (height, self.model.vis.global_.offheight)}
        for what, (value, top) in limits.items():
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not (
                    1 <= value <= top):
                raise BackendError(f"render_rgb: {what} {value!r} is out of range; valid: "
                                   f"integers 1 .. {top} (the model's offscreen framebuffer)")
        if camera is None:  # the close view of the hand, else the whole table
            camera = "hand" if mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA,
                                                 "hand") >= 0 else "overview"
        if isinstance(camera, str) and mujoco.mj_name2id(
                self.model, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
            names = [self.model.camera(i).name for i in range(self.model.ncam)]
            raise BackendError(f"render_rgb: unknown camera {camera!r}; valid: "
                               f"{', '.join(sorted(n for n in names if n)) or '(none)'}")
        try:
            renderer = self._renderer
            if renderer is None or renderer.width != width or renderer.height != height:
                if renderer is not None:
                    renderer.close()
                renderer = mujoco.Renderer(self.model, height=height, width=width)
                self._renderer = renderer
            renderer.update_scene(self.data, camera=camera)
            return renderer.render().copy()
        except Exception as exc:  # noqa: BLE001 - GL errors come in many types
            gl = os.environ.get("MUJOCO_GL", "(unset)")
            raise BackendError(
                f"render_rgb: no OpenGL context ({type(exc).__name__}: {exc}); MUJOCO_GL={gl}. "
                f"Headless: apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri and set "
                f"MUJOCO_GL=egl") from exc

    def launch_viewer(self) -> None:
        """Open MuJoCo's passive viewer on the live simulation; it is synced every step and
        closed with the backend. BackendError when there is no display."""
        require_display()
        import mujoco.viewer

        self._viewer = mujoco.viewer.launch_passive(self.model, self.data)

    def add_observer(self, callback: Callable[[float], None]) -> None:
        """Call ``callback(t_s)`` after every control cycle (metrics, recorders; never skills)."""
        self._observers.append(callback)

    # ----------------------------------------------------------------- internals
    def _clip(self, q: np.ndarray, names: tuple[str, ...]) -> tuple[np.ndarray, tuple[str, ...]]:
        out, clipped = self._limits.clip_reported(q, names, self._warned)
        if clipped:
            self.stats["clipped_commands"] += 1
        return out, clipped

    def _apply_hand(self, q: np.ndarray) -> None:
        self.data.ctrl[self._idx.actuator_id[6:]] = q

    def _check_finite(self, where: str) -> None:
        # a finite sum means every entry is finite (an inf or NaN makes the sum inf or NaN;
        # MuJoCo keeps |values| below 1e10, far from overflowing a sum of a few hundred)
        if math.isfinite(float(self.data.qpos.sum()) + float(self.data.qvel.sum())):
            return
        if not (np.isfinite(self.data.qpos).all() and np.isfinite(self.data.qvel).all()):
            raise BackendError(f"simulation diverged at t = {self.time_s():.4f} s (NaN/inf "
                               f"state during {where})")

    def _divergence_counts(self) -> tuple[int, ...]:
        return tuple(self._warn_number[self._warn_idx].tolist())

    def _snapshot(self) -> dict[str, Any]:
        d = self.data
        return {"time": float(d.time), "qpos": d.qpos.copy(), "qvel": d.qvel.copy(),
                "act": d.act.copy(), "ctrl": d.ctrl.copy(), "mocap_pos": d.mocap_pos.copy(),
                "mocap_quat": d.mocap_quat.copy(), "cycle": self.stats["steps"]}

    def _check_diverged(self, where: str, t_before_s: float) -> None:
        """BackendError when MuJoCo flagged an instability in the last physics step (its
        warning counters grew, or its clock went backwards after an automatic reset). The
        state of the last good control cycle is put back, so that what is logged and
        measured after the error is that state, not MuJoCo's reset."""
        counts = self._divergence_counts()
        reset = float(self.data.time) < t_before_s - 1e-12
        if counts == self._warn_counts and not reset:
            return
        grew = [name for (name, w), n, n0 in zip(DIVERGENCE_WARNINGS.items(), counts,
                                                  self._warn_counts, strict=True) if n != n0]
        self._warn_counts = counts
        details = []
        for name in grew:
            w = DIVERGENCE_WARNINGS[name]
            details.append(f"{name} in dof {int(self.data.warning[w].lastinfo)}")
        what = ", ".join(details) or "MuJoCo reset the state"
        good = getattr(self, "_good_state", None)
        kept = ""
        if good is not None:
            self._restore(good)
            kept = (f"; the state of the last good control cycle ({good['cycle']}, t = "
                    f"{good['time']:.4f} s) is kept")
        self.stats["diverged_at_s"] = t_before_s
        raise BackendError(f"simulation diverged at t = {t_before_s:.4f} s during {where} "
                           f"(MuJoCo warning: {what}){kept}")

    def _restore(self, state: dict[str, Any]) -> None:
        d = self.data
        d.time = state["time"]
        for key in ("qpos", "qvel", "act", "ctrl", "mocap_pos", "mocap_quat"):
            getattr(d, key)[:] = state[key]
        mujoco.mj_forward(self.model, d)


def require_display() -> None:
    """BackendError unless a display for an interactive window is available."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY")
                                                 or os.environ.get("WAYLAND_DISPLAY")):
        raise BackendError("no display: DISPLAY and WAYLAND_DISPLAY are unset, so the MuJoCo "
                           "viewer cannot open a window (use render_rgb with MUJOCO_GL=egl "
                           "for off-screen images)")


class SimGroundTruth:
    """Simulation truth for metrics and tests (implements routing.backend.GroundTruth)."""

    def __init__(self, backend: SimBackend) -> None:
        self._world = backend.world
        self._data = backend.data
        self._model = backend.model
        self._radius = backend.world.scene.cable.material.radius_m
        self._period = backend.control_period_s
        self._s_min = math.inf
        self._s_max = -math.inf
        self._t_between = 0.0
        self._steps = 0
        self._ever_seated: set[str] = set()
        self._vmax = 0.0
        #: arc length between the pads when a fixture was first seated (m), and the max after
        self._s_at_seat: float | None = None
        self._s_max_after_seat = -math.inf
        #: the cable vertices of the current cycle while the observer runs (else None)
        self._cable_in_cycle: np.ndarray | None = None
        backend.add_observer(self._observe)

    def cable_vertices_w(self) -> np.ndarray:
        """(N, 3) cable vertex positions in W, m, from the clamped end."""
        return cable_vertices(self._world, self._data)

    def _cable(self) -> np.ndarray:
        """The cable vertices (W, m): read once per control cycle inside the observer."""
        c = self._cable_in_cycle
        return c if c is not None else self.cable_vertices_w()

    def _between(self) -> tuple[bool, float]:
        ok, _, s = between_pads(self._cable(), sensor_poses_w(self._model, self._data),
                                self._radius)
        return ok, s

    def grasp_arc_length_m(self) -> float | None:
        """Arc length (m) from the clamped end to the cable point closest to the midpoint of the
        two sensor frames; None when that point is not between the pads."""
        ok, s = self._between()
        return s if ok else None

    def cable_between_pads(self) -> bool:
        """True when the cable passes between the two gel pads (see sim.cable.between_pads)."""
        return self._between()[0]

    def seated_in_fixture(self, fixture: str) -> bool:
        """True when the cable is in the named fixture's slot below its lips; the clamp
        ("clamp" or the clamp's name) is seated while its pinned end is in place."""
        scene = self._world.scene
        if fixture == scene.clamp.name:
            p = self._cable()[0]
            return bool(np.hypot(*(p[:2] - np.asarray(scene.clamp.position_m))) < 1e-3)
        if fixture not in self._world.clips:
            raise ConfigError(f"unknown fixture {fixture!r}; valid: "
                              f"{', '.join(sorted(scene.fixture_names()))}")
        geom, cable = self._world.clips[fixture], self._cable()
        return self._near_clip(geom, cable) and seated(geom, cable, self._radius)

    def metrics(self) -> dict[str, Any]:
        """Episode metrics: arc-length range reached between the pads (m), time between the
        pads (s), seated fixtures now and ever, max cable vertex speed (m/s), sim time (s),
        ``followed_after_seated_m``: max arc length between the pads after the first time a
        clip was seated minus the arc length there at that time (None: never seated with the
        cable between the pads; the arc length is taken at the first cycle with it between)."""
        scene = self._world.scene
        return {
            "sim_time_s": float(self._data.time),
            "grasp_arc_length_min_m": None if self._s_min == math.inf else self._s_min,
            "grasp_arc_length_max_m": None if self._s_max == -math.inf else self._s_max,
            "time_between_pads_s": self._t_between,
            "fraction_between_pads": self._t_between / max(self._steps * self._period, 1e-12),
            "cable_between_pads": self.cable_between_pads(),
            "seated_fixtures": sorted(f.name for f in scene.fixtures
                                      if self.seated_in_fixture(f.name)),
            "ever_seated_fixtures": sorted(self._ever_seated),
            "followed_after_seated_m": (None if self._s_at_seat is None
                                        else max(0.0, self._s_max_after_seat - self._s_at_seat)),
            "max_cable_speed_m_s": self._vmax,
            "cable_preset": scene.cable.preset,
            "cable_length_m": scene.cable.length_m,
        }

    # ------------------------------------------------------------ per-tick log (runner only)
    def sample(self) -> dict[str, Any]:
        """Truth for the run's per-tick log, in the terms of the tactile estimate: whether
        the cable is between the pads, the grasp point's arc length (m), and the cable's
        in-hand pose in sensor 0's frame at that point: in-plane angle rz = atan2(t_y, t_x)
        and tilt ry = -atan2(t_z, hypot(t_x, t_y)) of the tangent t (t_x > 0), deg, and the
        offset y where the cable line crosses x = 0, mm (None when not between the pads)."""
        from sim.cable import arc_lengths

        pads = sensor_poses_w(self._model, self._data)
        cable = self.cable_vertices_w()
        ok, p, s = between_pads(cable, pads, self._radius)
        out: dict[str, Any] = {"cable_between_pads": ok, "grasp_arc_length_m": s if ok else None}
        if not ok:
            return out
        i = int(np.clip(np.searchsorted(arc_lengths(cable), s) - 1, 0, len(cable) - 2))
        R0, o0 = pads[0][:3, :3], pads[0][:3, 3]
        t = R0.T @ (cable[i + 1] - cable[i])
        t = t / max(float(np.linalg.norm(t)), 1e-12)
        if t[0] < 0:
            t = -t
        q = R0.T @ (p - o0)
        out["angle_deg"] = float(np.degrees(np.arctan2(t[1], t[0])))
        out["tilt_deg"] = float(np.degrees(-np.arctan2(t[2], np.hypot(t[0], t[1]))))
        out["offset_y_mm"] = (float((q[1] - q[0] * t[1] / t[0]) * 1e3) if abs(t[0]) > 1e-6
                              else None)
        return out

    def layout(self) -> dict[str, Any]:
        """Clamp and fixtures of the scene seen from above (W, m, rad), for plots."""
        scene = self._world.scene
        return {"clamp": {"name": scene.clamp.name, "position_m": list(scene.clamp.position_m),
                          "yaw_rad": scene.clamp.yaw_rad},
                "fixtures": [{"name": f.name, "position_m": list(f.position_m),
                              "yaw_rad": f.yaw_rad} for f in scene.fixtures],
                "table": {"center_m": list(scene.table.center_m),
                          "size_m": list(scene.table.size_m)}}

    def _near_clip(self, geom: Any, cable_w: np.ndarray) -> bool:
        """False only when no point of the cable polyline can be in the clip's slot: every
        vertex is farther from the clip frame's origin than the slot region's bounding radius
        plus the longest segment (a point on a segment is within one segment length of its
        first vertex) plus a 5 mm margin. Saves :func:`sim.fixtures.seated` (which samples
        the polyline at 1 mm) on the cycles when the cable is nowhere near the clip."""
        seg = np.diff(cable_w, axis=0)
        seg_max_m = math.sqrt(float(np.einsum("ij,ij->i", seg, seg).max()))
        z_reach = max(abs(geom.lip_bottom_m), abs(geom.wall_top_m), self._radius) + self._radius
        reach = (math.hypot(0.5 * geom.length_m, 0.5 * geom.slot_width_m, z_reach)
                 + seg_max_m + 0.005)
        # the distance to the clip frame's origin does not depend on the frame's yaw
        d = cable_w - (geom.position_m[0], geom.position_m[1], geom.top_z_m)
        return bool((np.einsum("ij,ij->i", d, d) <= reach * reach).any())

    def _observe(self, t_s: float) -> None:
        self._cable_in_cycle = self.cable_vertices_w()  # read once for every test below
        try:
            self._observe_cycle()
        finally:
            self._cable_in_cycle = None

    def _observe_cycle(self) -> None:
        self._steps += 1
        ok, s = self._between()
        if ok:
            self._t_between += self._period
            self._s_min = min(self._s_min, s)
            self._s_max = max(self._s_max, s)
        for f in self._world.clips:
            if f not in self._ever_seated and self.seated_in_fixture(f):
                self._ever_seated.add(f)
        if self._ever_seated and ok:
            if self._s_at_seat is None:
                self._s_at_seat = s
            self._s_max_after_seat = max(self._s_max_after_seat, s)
        adr = self._model.flex_vertadr[self._world.flex_id]
        num = self._model.flex_vertnum[self._world.flex_id]
        bodies = self._model.flex_vertbodyid[adr:adr + num]
        v = np.linalg.norm(self._data.cvel[bodies, 3:], axis=1)
        self._vmax = max(self._vmax, float(v.max()))


def _noise_scaled(scale: float) -> Any:
    """GelSightParams with every noise amplitude times ``scale`` (None for 1: the defaults)."""
    if scale == 1.0:
        return None
    from dataclasses import replace

    from sim.gelsight import GelSightParams

    p = GelSightParams()
    bgs = tuple(replace(b, noise_std=b.noise_std * scale, drift_std=b.drift_std * scale,
                        temporal_std=b.temporal_std * scale,
                        level_wander_std=b.level_wander_std * scale) for b in p.background)
    return replace(p, background=bgs, marker_noise_px=p.marker_noise_px * scale)


def create(scene: SceneConfig | None = None, seed: int = 0, control_rate_hz: float = 90.0,
           realtime: bool = False, *, timestep_s: float = DEFAULT_TIMESTEP_S,
           tactile: str | TactileSource = "gelsight", settle_s: float = DEFAULT_SETTLE_S,
           tactile_noise_scale: float = 1.0, **kw: Any) -> BackendBundle:
    """Build the simulated world and return BackendBundle(SimBackend, SimGroundTruth).

    ``seed`` (the episode seed) seeds the random cable shape when the scene's cable gives
    no ``seed`` of its own. ``tactile`` is "gelsight" (the simulated GelSight
    Minis of sim.gelsight, seeded with ``seed``), "placeholder" (flat frames) or a TactileSource.
    ``tactile_noise_scale`` multiplies the GelSight simulation's noise amplitudes (background
    noise, drift, temporal noise, level wander, marker noise; 1 = the real sensor's).
    """
    if kw:
        raise BackendError(f"sim backend: unknown option(s) {', '.join(sorted(kw))}; valid: "
                           f"control_rate_hz, realtime, scene, seed, settle_s, tactile, "
                           f"tactile_noise_scale, timestep_s")
    if isinstance(tactile_noise_scale, bool) or not isinstance(tactile_noise_scale, (int, float)) \
            or not (0.0 < tactile_noise_scale <= 10.0):
        raise BackendError(f"sim backend: tactile_noise_scale {tactile_noise_scale!r} is out of "
                           f"range; valid: > 0 and <= 10")
    scene = scene or default_scene()
    if not isinstance(scene, SceneConfig):
        raise BackendError(f"sim backend: scene must be a SceneConfig, got {type(scene).__name__}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise BackendError(f"sim backend: seed must be an integer >= 0, got {seed!r}")
    if scene.cable.seed is None:
        from dataclasses import replace

        scene = replace(scene, cable=replace(scene.cable, seed=int(seed)))
    if isinstance(tactile, str):
        if tactile not in ("gelsight", "placeholder"):
            raise BackendError(f"sim backend: unknown tactile source {tactile!r}; valid: "
                               f"gelsight, placeholder (or pass a TactileSource object)")
        if tactile == "gelsight":
            from sim.gelsight import MujocoGelSight

            source: TactileSource = MujocoGelSight(_noise_scaled(tactile_noise_scale), seed=seed)
        else:
            source = PlaceholderTactile()
    elif isinstance(tactile, TactileSource):
        source = tactile
    else:
        raise BackendError(f"sim backend: tactile must be 'gelsight', 'placeholder' or a TactileSource, got "
                           f"{type(tactile).__name__}")
    world = build_world(scene, robot=True, timestep_s=timestep_s)
    backend = SimBackend(world, control_rate_hz=control_rate_hz, realtime=realtime,
                         timestep_s=timestep_s, tactile=source, settle_s=settle_s)
    truth = SimGroundTruth(backend)
    info = {"backend": "sim", "scene": scene.name, "n_cable_vertices": scene.cable.n_vertices,
            "timestep_s": backend.model.opt.timestep, "n_substeps": backend.n_substeps,
            "control_rate_hz": control_rate_hz, "tactile": getattr(source, "name",
                                                                   type(source).__name__),
            "compile_s": world.compile_s}
    return BackendBundle(backend=backend, ground_truth=truth, info=info)
