"""``routing tactile record``: a simulated GelSight sequence in the real recordings' format.

A dedicated MuJoCo scene holds a piece of cable (1-D elastic flexcomp, both ends clamped to a
holder body) between two kinematic gel pads: pad 0 is the index sensor frame (the world
frame of the scene), pad 1 the thumb sensor, facing it (rotated 180 deg about y, like
``tactile_1_pose_in_tactile_0`` of the real seq0) at a gap of cable diameter minus twice the
squeeze, with small random misalignments (the fingers are never exactly parallel). The
holder (welded to a mocap target) sweeps the in-hand pose of the cable: rotation about the
sensor normal (z), rotation about the gel's x axis, a lateral (y) and an axial (x) slide; the
cable bends, slides and sticks between the pads through MuJoCo contacts. Frames are
rendered with :class:`sim.gelsight.GelSightSim` at 25 frames/s of simulated time.

Output folder (real format, shared GelSight README): ``tactile_{0,1}_depth_img/{i}.png``
(uint16, value = depth * 1000 + 10000), ``tactile_{0,1}_marker_pos{,_init}/{i}.npy`` (flat
column, row pairs), ``frames.npz`` (``timestamp`` (N,) s, ``tactile_1_pose_in_tactile_0``
(N, 4, 4), the exact pose in the simulation; ``arm_joint_pos`` (N, 6) and
``hand_{curr,target}_joint_pos`` (N, 16) are NaN: there is no robot), and
``ground_truth.jsonl``: per frame ``frame``, ``good_contact``, ``axis`` (unit, axis_x > 0),
``point`` (on the axis at x = 0), ``radius`` (m) of the true cable axis in sensor 0's frame,
plus ``pose`` ([0, py, pz, 0, ry, rz] as in the reference estimates), ``indentation_mm`` and
``stick_shear_mm`` per sensor;
``sequence.json`` records the preset, seed and parameters.
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from routing.backend import TactileFrame
from routing.errors import ConfigError, RoutingError, choices
from routing.geometry import rot_axis
from routing.robot_description import GEL_SIZE_M
from sim.gelsight import GelSightParams, GelSightSim


@dataclass(frozen=True)
class RecordPreset:
    """Scene and sweep of a recording (m, deg, s).

    ``radius_m``: cable radius; ``squeeze_m``: nominal indentation per pad (gap = 2 r - 2
    squeeze); ``yaw_deg``: range of the rotation about the sensor normal; ``roll_deg``: range
    of the rotation about the gel's x axis; ``lateral_m`` / ``axial_m``: amplitudes of the
    slides along sensor y / x; ``misalign_mm`` / ``misalign_deg``: bounds of pad 1's random
    offset (x, y) and rotation (about x, y, z) from the facing pose; ``young_pa``: cable
    Young's modulus; ``friction``: cable-gel friction coefficient.
    """

    radius_m: float = 2.5e-3
    squeeze_m: float = 0.3e-3
    yaw_deg: tuple[float, float] = (-30.0, 25.0)
    roll_deg: tuple[float, float] = (-7.0, 11.0)
    lateral_m: float = 2.5e-3
    axial_m: float = 1.5e-3
    misalign_mm: float = 0.5
    misalign_deg: tuple[float, float, float] = (2.0, 1.0, 3.0)
    young_pa: float = 2e7
    friction: float = 0.8


PRESETS: dict[str, RecordPreset] = {
    "default": RecordPreset(),
    "light": RecordPreset(squeeze_m=0.18e-3),
    "firm": RecordPreset(squeeze_m=0.45e-3),
    "thick": RecordPreset(radius_m=2.9e-3, squeeze_m=0.35e-3),
    "still": RecordPreset(yaw_deg=(0.0, 0.0), roll_deg=(0.0, 0.0), lateral_m=0.0, axial_m=0.0),
}

CABLE_LENGTH_M = 0.066
CABLE_MIN_EDGE_M = 5.5e-3  # edge length of the cable; a 1-D flexcomp needs edges > diameter
TIMESTEP_S = 1e-3
SETTLE_S = 0.4             # pads close and the contact settles before frame 0
SUBFOLDERS = ("tactile_0_depth_img", "tactile_1_depth_img", "tactile_0_marker_pos", "tactile_1_marker_pos",
              "tactile_0_marker_pos_init", "tactile_1_marker_pos_init")


def cable_points(radius_m: float) -> int:
    """Number of cable vertices: edges of at least max(5.5 mm, 2.2 r) over the cable length."""
    edge = max(CABLE_MIN_EDGE_M, 2.2 * radius_m)
    return max(3, int(CABLE_LENGTH_M // edge) + 1)


def _rot(axis: str, deg: float) -> np.ndarray:
    return rot_axis(axis, math.radians(deg))


def _quat(rot: np.ndarray) -> np.ndarray:
    import mujoco

    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(rot).ravel())
    return q


def scene_xml(preset: RecordPreset, gel_thickness_m: float) -> str:
    """MJCF of the record scene: two mocap gel pads and a clamped flexcomp cable."""
    hx, hy, ht = GEL_SIZE_M[0] / 2, GEL_SIZE_M[1] / 2, gel_thickness_m / 2
    r = preset.radius_m
    n = cable_points(r)
    spacing = CABLE_LENGTH_M / (n - 1)
    gel = (f'type="box" size="{hx} {hy} {ht}" pos="0 0 {-ht}" friction="{preset.friction} 0.005 0.0001" '
           f'solref="0.004 1" solimp="0.95 0.99 0.0005"')
    return f"""
<mujoco model="gelsight_record">
  <option timestep="{TIMESTEP_S}" integrator="discrete" gravity="0 0 -9.81"/>
  <worldbody>
    <body name="pad0" mocap="true"><geom name="gel0" {gel}/><site name="sensor0"/></body>
    <body name="pad1" mocap="true" pos="0 0 {2 * r + 2e-3}" quat="0 0 1 0">
      <geom name="gel1" {gel}/><site name="sensor1"/>
    </body>
    <body name="target" mocap="true" pos="0 0 {r}"/>
    <body name="holder" pos="0 0 {r}">
      <freejoint/>
      <inertial pos="0 0 0" mass="0.05" diaginertia="1e-5 1e-5 1e-5"/>
      <flexcomp name="cable" type="grid" dim="1" count="{n} 1 1" spacing="{spacing} 1 1"
                radius="{r}" mass="0.01">
        <elasticity young="{preset.young_pa}" poisson="0.3" damping="0.002"/>
        <edge equality="true"/>
        <contact condim="3" friction="{preset.friction}" solref="0.004 1" solimp="0.95 0.99 0.0005"
                 selfcollide="none"/>
        <pin id="0 1 {n - 2} {n - 1}"/>
      </flexcomp>
    </body>
  </worldbody>
  <equality><weld body1="holder" body2="target" solref="0.005 1"/></equality>
</mujoco>"""


def sweep(t_s: float, duration_s: float, preset: RecordPreset) -> tuple[np.ndarray, np.ndarray]:
    """Holder (cable) pose in sensor 0's frame at ``t_s``: rotation (3x3) and position (m).

    Yaw sweeps its range 1.5 times, roll its range twice (out of phase), the lateral slide
    once and the axial slide three times, all smooth (sinusoidal), starting mid-range.
    """
    u = min(max(t_s / max(duration_s, 1e-9), 0.0), 1.0)
    y0, y1 = preset.yaw_deg
    r0, r1 = preset.roll_deg
    yaw = (y0 + y1) / 2 + (y1 - y0) / 2 * math.sin(2 * math.pi * 1.5 * u)
    roll = (r0 + r1) / 2 + (r1 - r0) / 2 * math.sin(2 * math.pi * 2.0 * u + 1.0)
    lateral = preset.lateral_m * math.sin(2 * math.pi * u)
    axial = preset.axial_m * math.sin(2 * math.pi * 3.0 * u)
    rot = _rot("x", roll) @ _rot("z", yaw)
    gap = 2 * preset.radius_m - 2 * preset.squeeze_m
    pos = np.array([axial, lateral, gap / 2])
    return rot, pos


def pad1_pose(preset: RecordPreset, rng: np.random.Generator) -> np.ndarray:
    """Pose of sensor 1 in sensor 0 (4x4): facing pad at the gap, with random misalignment."""
    gap = 2 * preset.radius_m - 2 * preset.squeeze_m
    dx, dy = rng.uniform(-preset.misalign_mm, preset.misalign_mm, size=2) * 1e-3
    ax, ay, az = (rng.uniform(-b, b) for b in preset.misalign_deg)
    pose = np.eye(4)
    pose[:3, :3] = _rot("z", az) @ _rot("y", ay) @ _rot("x", ax) @ _rot("y", 180.0)
    pose[:3, 3] = [dx, dy, gap]
    return pose


def true_axis_in_sensor0(vertices_s0: np.ndarray, radius_m: float) -> dict[str, Any] | None:
    """Line fitted (SVD) to the cable axis where it lies over pad 0 (|x|, |y| inside the gel),
    sampled every 0.2 mm; None when less than 2 mm of cable is over the pad."""
    v = np.asarray(vertices_s0, dtype=float)
    seg = np.linalg.norm(np.diff(v, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    ss = np.arange(0.0, s[-1], 2e-4)
    pts = np.stack([np.interp(ss, s, v[:, k]) for k in range(3)], axis=1)
    inside = (np.abs(pts[:, 0]) <= GEL_SIZE_M[0] / 2) & (np.abs(pts[:, 1]) <= GEL_SIZE_M[1] / 2)
    pts = pts[inside]
    if pts.shape[0] < 10:
        return None
    centre = pts.mean(axis=0)
    _, _, vt = np.linalg.svd(pts - centre)
    axis = vt[0] / np.linalg.norm(vt[0])
    if axis[0] < 0:
        axis = -axis
    if abs(axis[0]) < 1e-6:
        return None
    point = centre - axis * (centre[0] / axis[0])
    ry = -math.atan2(axis[2], math.hypot(axis[0], axis[1]))
    rz = math.atan2(axis[1], axis[0])
    return {"axis": axis.tolist(), "point": point.tolist(), "radius": float(radius_m),
            "pose": [0.0, float(point[1]), float(point[2]), 0.0, ry, rz]}


def _check_out_dir(out: Path, overwrite: bool) -> None:
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        raise ConfigError(f"--out {out}: folder is not empty (choose a new folder or pass --overwrite)")


def write_depth_png(path: Path, depth: np.ndarray) -> None:
    """Depth (depth units) -> uint16 PNG, value = round(depth * 1000 + 10000), clipped."""
    val = np.clip(np.rint(depth.astype(np.float64) * 1000.0 + 10000.0), 0, 65535).astype(np.uint16)
    if not cv2.imwrite(str(path), val):
        raise RoutingError(f"{path}: cannot write the PNG (disk full or no permission?)")


@dataclass
class RecordedFrame:
    """One frame of a record scene: index, time (s), sensor poses in the scene's world (= sensor
    0's nominal frame), cable vertices (N, 3), the rendered pair and the ground-truth row."""

    index: int
    t_s: float
    poses_w: tuple[np.ndarray, np.ndarray]
    vertices_w: np.ndarray
    pair: tuple[TactileFrame, TactileFrame]
    truth: dict[str, Any]

    @property
    def pose_1_in_0(self) -> np.ndarray:
        return np.linalg.inv(self.poses_w[0]) @ self.poses_w[1]


class RecordScene:
    """The record scene (module docstring) for ``frames`` frames of preset ``preset``."""

    def __init__(self, preset: str = "default", frames: int = 150, seed: int = 0,
                 params: GelSightParams | None = None) -> None:
        import mujoco

        if preset not in PRESETS:
            raise ConfigError(f"--preset {preset!r}: unknown preset; {choices(PRESETS)}")
        if isinstance(frames, bool) or not isinstance(frames, int) or frames < 1:
            raise ConfigError(f"--frames {frames!r}: expected an integer >= 1")
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ConfigError(f"--seed {seed!r}: expected an integer >= 0")
        self._mj = mujoco
        self.preset_name, self.n_frames, self.seed = preset, frames, seed
        self.preset = PRESETS[preset]
        self.params = params or GelSightParams()
        rng = np.random.default_rng(seed)
        self.model = mujoco.MjModel.from_xml_string(scene_xml(self.preset, self.params.gel_thickness_m))
        self.data = mujoco.MjData(self.model)
        self._pad1 = self.model.body("pad1").mocapid[0]
        self._target = self.model.body("target").mocapid[0]
        self._sites = (self.model.site("sensor0").id, self.model.site("sensor1").id)
        self.pose1_nominal = pad1_pose(self.preset, rng)
        self.sim = GelSightSim(self.params, seed=int(rng.integers(2**31)))
        self.duration_s = frames / self.params.fps
        self._open_gap = 2 * self.preset.radius_m + 1.5e-3

    def _set_pads(self, t_rec: float, closing: float) -> None:
        # small slow wobble of the misalignment (finger compliance): +-20 % of the offset
        pose = self.pose1_nominal.copy()
        pose[:2, 3] *= 1.0 + 0.2 * math.sin(2 * math.pi * 0.7 * t_rec)
        gap = self.pose1_nominal[2, 3]
        pose[2, 3] = self._open_gap + (gap - self._open_gap) * closing
        self.data.mocap_pos[self._pad1] = pose[:3, 3]
        self.data.mocap_quat[self._pad1] = _quat(pose[:3, :3])
        rot, pos = sweep(t_rec, self.duration_s, self.preset)
        self.data.mocap_pos[self._target] = pos
        self.data.mocap_quat[self._target] = _quat(rot)

    def run(self) -> Iterator[RecordedFrame]:
        """Settle (pads close), then yield the frames at the capture rate of simulated time."""
        mj, m, d = self._mj, self.model, self.data
        period_steps = max(1, int(round(1.0 / (self.params.fps * TIMESTEP_S))))
        settle_steps = int(round(SETTLE_S / TIMESTEP_S))
        self._set_pads(0.0, 0.0)
        mj.mj_forward(m, d)
        for k in range(settle_steps):
            self._set_pads(0.0, min(1.0, k / (0.6 * settle_steps)))
            mj.mj_step(m, d)
        step = 0
        for i in range(self.n_frames):
            while step < i * period_steps:
                self._set_pads(step * TIMESTEP_S, 1.0)
                mj.mj_step(m, d)
                step += 1
            t = i / self.params.fps
            poses = []
            for sid in self._sites:
                p = np.eye(4)
                p[:3, :3] = d.site_xmat[sid].reshape(3, 3)
                p[:3, 3] = d.site_xpos[sid]
                poses.append(p)
            verts = d.flexvert_xpos.copy()
            pair = self.sim.render_pair(t, poses, [(verts, self.preset.radius_m)])
            verts_s0 = (verts - poses[0][:3, 3]) @ poses[0][:3, :3]
            axis = true_axis_in_sensor0(verts_s0, self.preset.radius_m)
            pen = self.sim.last_indentation_m
            row: dict[str, Any] = {"frame": i, "good_contact": bool(axis is not None and min(pen) >= 0.05e-3)}
            if axis is not None:
                row.update(axis)
            row["indentation_mm"] = [round(v * 1e3, 4) for v in pen]
            row["stick_shear_mm"] = [[round(float(v) * 1e3, 4) for v in sh.stick_m] for sh in self.sim.shear]
            yield RecordedFrame(i, t, (poses[0], poses[1]), verts, pair, row)


def record_sequence(out: Path, preset: str = "default", frames: int = 150, seed: int = 0,
                    overwrite: bool = False, params: GelSightParams | None = None) -> dict[str, Any]:
    """Record ``frames`` frame pairs into ``out``; returns a summary (counts, ranges)."""
    out = Path(out)
    scene = RecordScene(preset, frames, seed, params)
    _check_out_dir(out, overwrite)
    for sub in SUBFOLDERS:
        folder = out / sub
        if folder.is_dir():  # --overwrite: drop the frames of an earlier (maybe longer) recording
            for f in list(folder.glob("*.png")) + list(folder.glob("*.npy")):
                f.unlink()
        folder.mkdir(parents=True, exist_ok=True)
    from routing.progress import progress

    stamps, poses, truth_rows = [], [], []
    for fr in progress(scene.run(), total=frames, desc="tactile record", unit="frame"):
        i = fr.index
        for k, tf in enumerate(fr.pair):
            write_depth_png(out / f"tactile_{k}_depth_img" / f"{i}.png", tf.depth)
            np.save(out / f"tactile_{k}_marker_pos" / f"{i}.npy", tf.marker_px.ravel())
            np.save(out / f"tactile_{k}_marker_pos_init" / f"{i}.npy", tf.marker_init_px.ravel())
        truth_rows.append(fr.truth)
        stamps.append(fr.t_s)
        poses.append(fr.pose_1_in_0)
    n = len(stamps)
    # the record scene has no robot: joint arrays of the real format are present but NaN
    np.savez(out / "frames.npz", timestamp=np.array(stamps), tactile_1_pose_in_tactile_0=np.array(poses),
             arm_joint_pos=np.full((n, 6), np.nan), hand_curr_joint_pos=np.full((n, 16), np.nan),
             hand_target_joint_pos=np.full((n, 16), np.nan))
    with open(out / "ground_truth.jsonl", "w") as fh:
        for row in truth_rows:
            fh.write(json.dumps(row) + "\n")
    pose_arr = np.array([r["pose"] for r in truth_rows if "pose" in r])
    gp = scene.params
    summary: dict[str, Any] = {
        "preset": preset, "frames": frames, "seed": seed,
        "good_contact_frames": sum(int(r["good_contact"]) for r in truth_rows),
        "fps": gp.fps, "preset_params": asdict(scene.preset),
        "gelsight_params": {k: v for k, v in asdict(gp).items() if k != "background"},
        "pose_1_in_0_nominal": scene.pose1_nominal.tolist(),
        "render_ms_per_pair_median": float(np.median(scene.sim.stats.per_pair_s) * 1e3),
        "render_cpu_ms_per_pair_median": float(np.median(scene.sim.stats.per_pair_cpu_s) * 1e3),
    }
    if pose_arr.size:
        yaw, tilt = np.degrees(pose_arr[:, 5]), np.degrees(pose_arr[:, 4])
        summary["yaw_deg_range"] = [float(yaw.min()), float(yaw.max())]
        summary["tilt_deg_range"] = [float(tilt.min()), float(tilt.max())]
        summary["py_mm_range"] = [float(pose_arr[:, 1].min() * 1e3), float(pose_arr[:, 1].max() * 1e3)]
    with open(out / "sequence.json", "w") as fh:
        json.dump(summary, fh, indent=2)
    return summary


def record_configure(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``routing tactile record``."""
    parser.add_argument("--out", required=True, type=Path, metavar="SEQ_DIR",
                        help="sequence folder to write (must be new or empty)")
    parser.add_argument("--preset", default="default", help=f"scene/sweep preset ({', '.join(PRESETS)})")
    parser.add_argument("--frames", type=int, default=150, help="frame pairs at 25 fps (default 150)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--overwrite", action="store_true",
                        help="write into a non-empty folder (earlier frame files there are deleted)")


def record_main(args: argparse.Namespace) -> int:
    """Run ``routing tactile record``."""
    summary = record_sequence(args.out, preset=args.preset, frames=args.frames, seed=args.seed,
                              overwrite=args.overwrite)
    print(f"recorded {summary['frames']} frame pairs ({summary['good_contact_frames']} with the cable "
          f"between the pads) into {args.out}; yaw {summary.get('yaw_deg_range')}, tilt "
          f"{summary.get('tilt_deg_range')} deg, render {summary['render_ms_per_pair_median']:.2f} ms/pair")
    return 0
