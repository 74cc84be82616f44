"""A parallel jaw gripper with two GelSight pads on an ideal arm, in the cable scene.

The paper's baselines (Sec. IV-C-1, Table I) follow the cable with a parallel gripper
instead of the dexterous hand. This module builds that world from a
:class:`routing.scene.SceneConfig` (table, clamp, cable, clips as for the hand, via
``sim.world.scene_xml``) with the gripper of ``sim/models/parallel_gripper/gripper.xml``
instead of the robot, and runs it:

- :class:`GripperSim` is the gripper's small backend: one :meth:`GripperSim.step` is one
  control cycle; :meth:`GripperSim.command_tcp_pose` moves the ideal arm (mocap weld);
  :meth:`GripperSim.command_grip_force` sets the jaw force (N per jaw, > 0 closes);
  :meth:`GripperSim.tactile` returns the two pads' :class:`routing.backend.TactileFrame`
  (``sim.gelsight.GelSightSim``: 25 fps, 70 ms latency, seq0-calibrated noise).
  The hand's :class:`routing.backend.Backend` does not fit a 1-DoF gripper (it has arm and
  hand joints), so this one has its own few methods; the controllers of
  ``sim.baselines`` use only these, never the ground truth.
- :class:`GripperGroundTruth` gives the cable vertices, whether the cable is between the
  pads (``sim.cable.between_pads``, the hand's test), the held arc length and the episode
  metrics of Table I.

Frames: W the world (z up); G the gripper frame (site ``gripper_tcp``): origin at the
grasp centre, z along the fingers towards the tips, y the jaw closing axis, x = y cross z
(the cable runs along x). Two mountings (paper Fig. 1): "vertical" (fingers pointing down,
x_G = follow direction, jaws close horizontally) and "horizontal" (jaw closing axis
vertical: y_G = +z of W, x_G = follow direction, fingers pointing to the right of it).
Tactile 0 is the left jaw's pad (+y_G side: the upper one when horizontal), tactile 1 the
right jaw's. Units: m, rad, N, s.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import mujoco
import numpy as np

from routing.backend import TactileFrame
from routing.errors import BackendError, ModelError, choices
from routing.scene import SceneConfig, default_scene
from sim import install_mujoco_warning_log
from sim.cable import arc_lengths, between_pads, cable_points_w
from sim.gelsight import GelSightParams, GelSightSim
from sim.world import (
    DEFAULT_TIMESTEP_S,
    World,
    cable_vertices,
    merge_robot,
    move_free_vertices,
    scene_xml,
)

install_mujoco_warning_log()

Mounting = Literal["vertical", "horizontal"]
MOUNTINGS: tuple[str, ...] = ("vertical", "horizontal")

MODEL_DIR: Path = Path(__file__).resolve().parent / "models" / "parallel_gripper"
#: The gripper only (free base + mocap weld, jaws, pads, tendon, actuator).
GRIPPER_XML: Path = MODEL_DIR / "gripper.xml"
#: GRIPPER_XML with a floor and a light.
SCENE_XML: Path = MODEL_DIR / "scene.xml"

TCP_SITE = "gripper_tcp"
PAD_SITES: tuple[str, str] = ("pad_left_center", "pad_right_center")
GEL_GEOMS: tuple[str, str] = ("pad_left_gel", "pad_right_gel")
FINGER_JOINTS: tuple[str, str] = ("finger_left", "finger_right")
#: Gel surface |y_G| at zero closure, m (80 mm opening).
OPEN_HALF_WIDTH_M = 0.040
#: Closure limit of each jaw, m (1 mm gap when closed on nothing).
MAX_CLOSURE_M = 0.0395
#: Largest jaw force the actuator accepts, N (WSG-50 peak).
MAX_GRIP_FORCE_N = 80.0
#: Default grip force, N per jaw: low enough for the cable to slide (She et al. keep the
#: force just above the value at which the cable would slip out).
DEFAULT_GRIP_FORCE_N = 1.0
#: Gel compliance used to render the tactile images, m of indentation per N of pad force.
#: MuJoCo's contact is stiff (about 0.1 mm of overlap at 1 N), a GelSight Mini's gel is not:
#: the real seq0 contacts reach 3-5 depth units (0.3-0.5 mm). The GelSight images are
#: rendered with each pad moved towards the cable so that the rendered indentation is
#: max(MuJoCo overlap, compliance x pad normal force), capped at MAX_RENDER_INDENT_M.
GEL_COMPLIANCE_M_PER_N = 0.35e-3
MAX_RENDER_INDENT_M = 1.5e-3
#: Default height of the grasp centre above the table top during following, m.
DEFAULT_HEIGHT_M = 0.04
#: Default arc length of the grasp point from the clamp, m.
DEFAULT_GRASP_ARC_M = 0.10


def _fmt_err_choices(name: str, value: Any, valid: tuple[str, ...]) -> BackendError:
    return BackendError(f"{name}: unknown value {value!r}; {choices(valid)}")


def gripper_rotation_w(mounting: Mounting, follow_dir_w: np.ndarray) -> np.ndarray:
    """Rotation (3x3, columns x_G, y_G, z_G in W) of the gripper frame for a mounting.

    ``follow_dir_w`` (3,) is the following direction; its horizontal part is used
    (BackendError if it is vertical). "vertical": z_G = -z_W (fingers down), x_G = follow;
    "horizontal": y_G = +z_W (jaws close vertically), x_G = follow.
    """
    if mounting not in MOUNTINGS:
        raise _fmt_err_choices("mounting", mounting, MOUNTINGS)
    d = np.asarray(follow_dir_w, dtype=float).reshape(-1)
    if d.shape != (3,) or not np.isfinite(d).all():
        raise BackendError(f"follow_dir_w: expected 3 finite numbers, got {follow_dir_w!r}")
    d = np.array([d[0], d[1], 0.0])
    n = np.linalg.norm(d)
    if n < 1e-9:
        raise BackendError(f"follow_dir_w: {list(np.ravel(follow_dir_w))} has no horizontal part; "
                           f"valid: any direction not parallel to z of W")
    x = d / n
    up = np.array([0.0, 0.0, 1.0])
    if mounting == "vertical":
        z = -up
        y = np.cross(z, x)
    else:
        y = up
        z = np.cross(x, y)
    return np.column_stack([x, y, z])


def lateral_axis_w(mounting: Mounting, follow_dir_w: np.ndarray) -> np.ndarray:
    """Unit vector in W, horizontal and perpendicular to the following direction, along which
    the "moving range" of Table I is measured: +z_G when horizontal, +y_G when vertical."""
    r = gripper_rotation_w(mounting, follow_dir_w)
    return r[:, 2] if mounting == "horizontal" else r[:, 1]


def _mat2quat(rot: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(rot, dtype=float).reshape(9))
    return q


def build_gripper_world(scene: SceneConfig | None = None, *,
                        timestep_s: float = DEFAULT_TIMESTEP_S) -> World:
    """Compile the scene (table, clamp, cable, clips) with the parallel gripper."""
    scene = scene or default_scene()
    if not (1e-4 <= timestep_s <= 0.005):
        raise BackendError(f"timestep_s={timestep_s:g} is out of range; valid: 0.0001 .. 0.005 s")
    if not GRIPPER_XML.is_file():
        raise ModelError(f"gripper MJCF not found: {GRIPPER_XML}")
    t0 = time.perf_counter()
    text = merge_robot(scene_xml(scene, timestep_s), GRIPPER_XML)
    try:
        model = mujoco.MjModel.from_xml_string(text)
    except ValueError as exc:
        raise ModelError(f"the gripper scene {scene.name!r} does not compile: {exc}") from exc
    flex_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_FLEX, "cable")
    return World(model=model, scene=scene, xml=text, clips={}, has_robot=False,
                 compile_s=time.perf_counter() - t0, flex_id=flex_id,
                 info={"end_effector": "parallel_gripper"})


@dataclass(frozen=True)
class GripperState:
    """Measured gripper state: TCP pose in W (4x4, m), jaw closure (m, per jaw), opening
    between the gel surfaces (m) and the time (s)."""

    pose_tcp_w: np.ndarray
    closure_m: float
    opening_m: float
    stamp_s: float


def _cable_lift_profile(s: np.ndarray, s0: float, height_m: float, flat_m: float = 0.02,
                        ramp_m: float = 0.10) -> np.ndarray:
    """Smooth bump (N,) of ``height_m`` over |s - s0| <= flat_m with cosine ramps, m."""
    d = np.abs(s - s0)
    u = np.clip((d - flat_m) / ramp_m, 0.0, 1.0)
    return height_m * 0.5 * (1.0 + np.cos(np.pi * u))


class GripperSim:
    """The gripper world: ideal arm + 1-DoF force-controlled jaws + two simulated GelSights.

    Construction grasps the cable: the scene is compiled, the cable settles for
    ``settle_s``, the cable around arc length ``grasp_arc_m`` is lifted to ``height_m``
    above the table (a smooth 2 cm-flat bump, as after a pick), the gripper is placed with
    its grasp centre on the cable axis there (mounting ``mounting``, x_G along
    ``follow_dir_w``), the jaws are closed onto the cable and ``grip_force_n`` is applied
    for ``hold_s``; then the clock is reset to 0. ``seed`` seeds the GelSight noise.
    """

    def __init__(self, scene: SceneConfig | None = None, *, mounting: Mounting = "horizontal",
                 follow_dir_w: tuple[float, float, float] = (0.0, 1.0, 0.0),
                 grasp_arc_m: float = DEFAULT_GRASP_ARC_M, height_m: float = DEFAULT_HEIGHT_M,
                 grip_force_n: float = DEFAULT_GRIP_FORCE_N, control_rate_hz: float = 90.0,
                 timestep_s: float = DEFAULT_TIMESTEP_S, settle_s: float = 0.3,
                 hold_s: float = 0.5, seed: int = 0, tactile: bool = True,
                 gelsight: GelSightParams | None = None,
                 gel_compliance_m_per_n: float = GEL_COMPLIANCE_M_PER_N) -> None:
        if mounting not in MOUNTINGS:
            raise _fmt_err_choices("mounting", mounting, MOUNTINGS)
        if not (1.0 <= control_rate_hz <= 1000.0):
            raise BackendError(f"control_rate_hz={control_rate_hz:g} is out of range; "
                               f"valid: 1 .. 1000 Hz")
        scene = scene or default_scene()
        if not (0.005 <= height_m <= 0.3):
            raise BackendError(f"height_m={height_m:g} is out of range; valid: 0.005 .. 0.3 m")
        length = scene.cable.length_m
        if not (0.03 <= grasp_arc_m <= length - 0.03):
            raise BackendError(f"grasp_arc_m={grasp_arc_m:g} is out of range; valid: 0.03 .. "
                               f"{length - 0.03:g} m (the cable is {length:g} m)")
        self.mounting: Mounting = mounting
        self.scene = scene
        self.follow_dir_w = np.asarray(follow_dir_w, dtype=float)
        self.rot_w = gripper_rotation_w(mounting, self.follow_dir_w)
        self.world = build_gripper_world(scene, timestep_s=timestep_s)
        self.model = self.world.model
        self.data = self.world.make_data()
        self._period = 1.0 / control_rate_hz
        self.n_substeps = max(1, math.ceil(self._period / timestep_s - 1e-9))
        self.model.opt.timestep = self._period / self.n_substeps
        m = self.model
        self._mocap = m.body("gripper_target").mocapid[0]
        self._free_qadr = m.jnt_qposadr[m.joint("gripper_free").id]
        self._finger_qadr = [m.jnt_qposadr[m.joint(n).id] for n in FINGER_JOINTS]
        self._finger_dof = [m.jnt_dofadr[m.joint(n).id] for n in FINGER_JOINTS]
        self._act = m.actuator("grip").id
        self._tcp = m.site(TCP_SITE).id
        self._pads = [m.site(n).id for n in PAD_SITES]
        self._gels = [m.geom(n).id for n in GEL_GEOMS]
        self.radius_m = scene.cable.material.radius_m
        self._observers: list = []
        self._tactile = GelSightSim(gelsight, seed=seed) if tactile else None
        self._target = np.eye(4)
        if not (math.isfinite(gel_compliance_m_per_n) and 0.0 <= gel_compliance_m_per_n <= 0.01):
            raise BackendError(f"gel_compliance_m_per_n={gel_compliance_m_per_n!r} is out of range; "
                               f"valid: 0 .. 0.01 m/N")
        self.gel_compliance_m_per_n = float(gel_compliance_m_per_n)
        self.grasp_arc_m = float(grasp_arc_m)
        self.height_m = float(height_m)
        self._grasp(grasp_arc_m, height_m, grip_force_n, settle_s, hold_s)

    # ------------------------------------------------------------------ set-up
    def _set_gripper_pose(self, pose_w: np.ndarray) -> None:
        q = _mat2quat(pose_w[:3, :3])
        self.data.mocap_pos[self._mocap] = pose_w[:3, 3]
        self.data.mocap_quat[self._mocap] = q
        a = self._free_qadr
        self.data.qpos[a:a + 3] = pose_w[:3, 3]
        self.data.qpos[a + 3:a + 7] = q
        self._target = pose_w.copy()

    def _lift_cable(self, s0: float, height_m: float) -> None:
        """Lift the settled cable around arc length ``s0`` so that its axis there is
        ``height_m`` above the table, keeping every edge's length: the bump's height profile
        h(s) is applied with the horizontal shape re-parametrised by sigma(s) = int sqrt(1 -
        h'^2) ds (the free end draws in by the arc length the bump takes)."""
        d = self.data
        verts = cable_vertices(self.world, d)
        s = arc_lengths(verts)
        top = self.scene.table.top_z_m
        z_s0 = float(np.interp(s0, s, verts[:, 2]))
        fine = np.linspace(0.0, s[-1], 40 * len(s))
        h = _cable_lift_profile(fine, s0, top + height_m - z_s0)
        dh = np.gradient(h, fine)
        sigma = np.concatenate([[0.0], np.cumsum(0.5 * (np.sqrt(np.clip(1 - dh[1:] ** 2, 0, 1))
                                                        + np.sqrt(np.clip(1 - dh[:-1] ** 2, 0, 1)))
                                                 * np.diff(fine))])
        sig_v = np.interp(s, fine, sigma)
        new = np.column_stack([np.interp(sig_v, s, verts[:, 0]), np.interp(sig_v, s, verts[:, 1]),
                               verts[:, 2] + np.interp(s, fine, h)])
        move_free_vertices(self.world, d, new)
        d.qvel[:] = 0.0
        mujoco.mj_forward(self.model, d)

    def _grasp(self, s0: float, height: float, force: float, settle_s: float, hold_s: float) -> None:
        m, d = self.model, self.data
        mujoco.mj_forward(m, d)
        # park the open gripper high above the grasp point while the cable settles
        pts0 = cable_points_w(self.scene)
        s_nom = arc_lengths(pts0)
        p_grasp = np.array([np.interp(s0, s_nom, pts0[:, k]) for k in range(3)])
        top = self.scene.table.top_z_m
        park = np.eye(4)
        park[:3, :3] = self.rot_w
        park[:3, 3] = [p_grasp[0], p_grasp[1], top + 0.25]
        self._set_gripper_pose(park)
        self._set_closure(0.0)
        d.ctrl[self._act] = -2.0  # hold the jaws open
        mujoco.mj_forward(m, d)
        for _ in range(int(round(settle_s / m.opt.timestep))):
            mujoco.mj_step(m, d)
        # lift the cable around s0 (the pick), put the jaws around it and close them on it
        self._lift_cable(s0, height)
        verts = cable_vertices(self.world, d)
        p = np.array([np.interp(s0, arc_lengths(verts), verts[:, k]) for k in range(3)])
        pose = np.eye(4)
        pose[:3, :3] = self.rot_w
        pose[:3, 3] = p
        self._set_gripper_pose(pose)
        dia = self.scene.cable.material.diameter_m
        self._set_closure(OPEN_HALF_WIDTH_M - 0.5 * dia + 1e-4)
        d.qvel[:] = 0.0
        self.command_grip_force(force)
        mujoco.mj_forward(m, d)
        for _ in range(int(round(hold_s / m.opt.timestep))):
            mujoco.mj_step(m, d)
        d.time = 0.0
        self._check_finite("grasping")
        if self._tactile is not None:
            self._tactile.update(0.0, self.render_poses_w(), [(cable_vertices(self.world, d),
                                                               self.radius_m)])

    def _set_closure(self, q: float) -> None:
        for a in self._finger_qadr:
            self.data.qpos[a] = q

    def _check_finite(self, where: str) -> None:
        if not (np.isfinite(self.data.qpos).all() and np.isfinite(self.data.qvel).all()):
            raise BackendError(f"simulation diverged (NaN/inf state) during {where} at "
                               f"t={self.data.time:.4f} s")

    # ------------------------------------------------------------------ backend
    @property
    def control_period_s(self) -> float:
        """Duration of one control cycle, s."""
        return self._period

    def time_s(self) -> float:
        """Simulated time, s (0 once the cable is grasped)."""
        return float(self.data.time)

    def step(self) -> None:
        """Advance one control cycle (``n_substeps`` physics steps), then the GelSights."""
        for _ in range(self.n_substeps):
            mujoco.mj_step(self.model, self.data)
        self._check_finite("step")
        t = self.time_s()
        if self._tactile is not None:
            self._tactile.step(t, lambda: (self.render_poses_w(),
                                           [(cable_vertices(self.world, self.data),
                                             self.radius_m)]))
        for obs in self._observers:
            obs(t)

    def command_tcp_pose(self, pose_tcp_w: np.ndarray) -> None:
        """Target pose (4x4, W, m) of the grasp centre; the ideal arm follows it (weld)."""
        pose = np.asarray(pose_tcp_w, dtype=float)
        if pose.shape != (4, 4) or not np.isfinite(pose).all():
            raise BackendError(f"command_tcp_pose: expected a finite 4x4 pose, got shape "
                               f"{pose.shape}")
        rot = pose[:3, :3]
        if abs(np.linalg.det(rot) - 1.0) > 1e-6 or np.abs(rot.T @ rot - np.eye(3)).max() > 1e-6:
            raise BackendError("command_tcp_pose: the rotation block is not a rotation matrix")
        self.data.mocap_pos[self._mocap] = pose[:3, 3]
        self.data.mocap_quat[self._mocap] = _mat2quat(rot)
        self._target = pose.copy()

    def target_pose_w(self) -> np.ndarray:
        """The last commanded TCP pose (4x4, W)."""
        return self._target.copy()

    def command_grip_force(self, force_n: float) -> None:
        """Jaw force, N per jaw (> 0 closes, < 0 opens), within +-MAX_GRIP_FORCE_N."""
        f = float(force_n)
        if not math.isfinite(f) or abs(f) > MAX_GRIP_FORCE_N:
            raise BackendError(f"command_grip_force: {force_n!r} N is out of range; valid: "
                               f"-{MAX_GRIP_FORCE_N:g} .. {MAX_GRIP_FORCE_N:g} N")
        self.data.ctrl[self._act] = f

    def state(self) -> GripperState:
        """Measured TCP pose, jaw closure and opening."""
        pose = np.eye(4)
        pose[:3, :3] = self.data.site_xmat[self._tcp].reshape(3, 3)
        pose[:3, 3] = self.data.site_xpos[self._tcp]
        q = float(np.mean([self.data.qpos[a] for a in self._finger_qadr]))
        return GripperState(pose_tcp_w=pose, closure_m=q, opening_m=2.0 * (OPEN_HALF_WIDTH_M - q),
                            stamp_s=self.time_s())

    def pad_poses_w(self) -> tuple[np.ndarray, np.ndarray]:
        """4x4 poses in W of the two sensor frames (gel surface at z = 0, z out of the gel)."""
        out = []
        for sid in self._pads:
            pose = np.eye(4)
            pose[:3, :3] = self.data.site_xmat[sid].reshape(3, 3)
            pose[:3, 3] = self.data.site_xpos[sid]
            out.append(pose)
        return out[0], out[1]

    def render_poses_w(self) -> tuple[np.ndarray, np.ndarray]:
        """Sensor poses (4x4, W) given to the GelSight renderer: each pad frame moved along
        its z (towards the cable) by max(0, compliance x pad force - MuJoCo overlap), so the
        image shows the indentation of a soft gel (see GEL_COMPLIANCE_M_PER_N)."""
        poses = self.pad_poses_w()
        if self.gel_compliance_m_per_n <= 0.0:
            return poses
        forces, overlaps = self._pad_contacts()
        out = []
        for pose, f, ov in zip(poses, forces, overlaps, strict=True):
            want = min(self.gel_compliance_m_per_n * f, MAX_RENDER_INDENT_M)
            shift = max(0.0, want - ov)
            p = pose.copy()
            p[:3, 3] += shift * pose[:3, 2]
            out.append(p)
        return out[0], out[1]

    def tactile(self) -> tuple[TactileFrame, TactileFrame]:
        """Newest available frames of pad 0 (left jaw) and pad 1 (right jaw)."""
        if self._tactile is None:
            raise BackendError("tactile: this GripperSim was built with tactile=False")
        return self._tactile.frames()

    @property
    def gelsight(self) -> GelSightSim | None:
        """The GelSight simulation (None with tactile=False)."""
        return self._tactile

    def pad_normal_forces_n(self) -> tuple[float, float]:
        """Total normal contact force (N) on each gel pad from all its contacts."""
        f, _ = self._pad_contacts()
        return f[0], f[1]

    def _pad_contacts(self) -> tuple[list[float], list[float]]:
        """Per pad: total normal force (N) and deepest MuJoCo overlap (m, >= 0)."""
        force = [0.0, 0.0]
        overlap = [0.0, 0.0]
        f6 = np.zeros(6)
        d = self.data
        for i in range(d.ncon):
            c = d.contact[i]
            for k, g in enumerate(self._gels):
                if g == c.geom1 or g == c.geom2:
                    mujoco.mj_contactForce(self.model, d, i, f6)
                    force[k] += abs(float(f6[0]))
                    overlap[k] = max(overlap[k], -float(c.dist))
        return force, overlap


@dataclass
class GripperGroundTruth:
    """Simulation truth of a :class:`GripperSim` for metrics and tests (never for controllers).

    Observes every control cycle: whether the cable is between the pads
    (``sim.cable.between_pads`` on the two sensor frames, as for the hand), the held arc
    length, the TCP's lateral coordinate (along :func:`lateral_axis_w`) while holding.
    """

    sim: GripperSim
    _held: list[bool] = field(default_factory=list)
    _s: list[float] = field(default_factory=list)
    _lat: list[float] = field(default_factory=list)
    _t: list[float] = field(default_factory=list)
    _vmax: float = 0.0

    def __post_init__(self) -> None:
        self.lateral_w = lateral_axis_w(self.sim.mounting, self.sim.follow_dir_w)
        self.start_tcp_w = self.sim.state().pose_tcp_w[:3, 3].copy()
        self.start_arc_m = self.grasp_arc_length_m()
        self.sim._observers.append(self._observe)

    def cable_vertices_w(self) -> np.ndarray:
        """(N, 3) cable vertex positions in W, m, from the clamped end."""
        return cable_vertices(self.sim.world, self.sim.data)

    def _between(self) -> tuple[bool, np.ndarray, float]:
        return between_pads(self.cable_vertices_w(), self.sim.pad_poses_w(), self.sim.radius_m)

    def cable_between_pads(self) -> bool:
        """True when the cable passes between the two gel pads."""
        return self._between()[0]

    def grasp_arc_length_m(self) -> float | None:
        """Arc length (m) from the clamp to the cable point between the pads, or None."""
        ok, _, s = self._between()
        return s if ok else None

    def _observe(self, t_s: float) -> None:
        ok, _, s = self._between()
        self._held.append(ok)
        self._s.append(s if ok else math.nan)
        p = self.sim.state().pose_tcp_w[:3, 3]
        self._lat.append(float(self.lateral_w @ (p - self.start_tcp_w)))
        self._t.append(t_s)

    def held_in_last(self, n_cycles: int) -> bool | None:
        """Whether the cable was between the pads in any of the last ``n_cycles`` observed
        cycles; None before ``n_cycles`` cycles were observed."""
        if len(self._held) < n_cycles:
            return None
        return any(self._held[-n_cycles:])

    @property
    def last_arc_m(self) -> float:
        """Held arc length (m) at the last observed cycle; NaN when not held."""
        return self._s[-1] if self._s else math.nan

    def first_loss_index(self, grace_s: float = 0.2) -> int | None:
        """Index of the first cycle of the first run of "not between the pads" lasting at
        least ``grace_s`` (the cable is lost), or None."""
        need = max(1, int(round(grace_s / self.sim.control_period_s)))
        run = 0
        for i, ok in enumerate(self._held):
            run = 0 if ok else run + 1
            if run >= need:
                return i - need + 1
        return None

    def metrics(self, max_length_m: float = 1.0, grace_s: float = 0.2) -> dict[str, Any]:
        """Table I metrics of the episode so far.

        ``following_length_m``: arc length slid along the cable while it stayed between the
        pads from the start (up to the loss, if any), capped at ``max_length_m``;
        ``moving_range_m``: max - min of the TCP's lateral coordinate (perpendicular to the
        following direction, horizontal) over the same period; ``lost``: the cable left the
        pads for >= ``grace_s``; ``lost_at_s``; ``travel_m``: TCP travel along the following
        direction over the period.
        """
        loss = self.first_loss_index(grace_s)
        end = len(self._held) if loss is None else loss
        s = np.array(self._s[:end], dtype=float)
        s0 = self.start_arc_m if self.start_arc_m is not None else math.nan
        s_ok = s[np.isfinite(s)]
        length = float(np.clip(s_ok.max() - s0, 0.0, max_length_m)) if s_ok.size else 0.0
        lat = np.array(self._lat[:end]) if end > 0 else np.zeros(1)
        pose = self.sim.state().pose_tcp_w
        d = self.sim.rot_w[:, 0]
        return {
            "following_length_m": length,
            "moving_range_m": float(lat.max() - lat.min()),
            "lost": loss is not None,
            "lost_at_s": None if loss is None else float(self._t[loss]),
            "start_arc_m": s0,
            "max_arc_m": float(s_ok.max()) if s_ok.size else None,
            "travel_m": float(d @ (pose[:3, 3] - self.start_tcp_w)),
            "sim_time_s": self.sim.time_s(),
            "mounting": self.sim.mounting,
            "cable_preset": self.sim.scene.cable.preset,
            "cable_shape": self.sim.scene.cable.shape,
        }
