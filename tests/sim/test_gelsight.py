"""Simulated GelSight Mini (sim/gelsight/) and `routing tactile record` (sim/gelsight_record.py)."""

from __future__ import annotations

import json
import math

import cv2
import mujoco
import numpy as np
import pytest

from routing.backend import TACTILE_SHAPE
from routing.errors import ConfigError, TactileError
from sim.gelsight import (
    DEPTH_UNIT_M,
    GEL_SIZE_M,
    REAL_SEQ0_BACKGROUND,
    GelSightParams,
    GelSightSim,
    MujocoGelSight,
    Solid,
    background_stats,
    contact_depth,
    indentation_m,
    marker_grid_px,
)
from sim.gelsight_record import PRESETS, RecordScene, record_sequence, scene_xml

R = 2.5e-3
GAP = 2 * R - 0.6e-3  # 0.3 mm squeeze per pad


def facing_poses(gap: float = GAP) -> tuple[np.ndarray, np.ndarray]:
    """Sensor 0 at the origin; sensor 1 facing it at z = gap (180 deg about y)."""
    p1 = np.diag([-1.0, 1.0, -1.0, 1.0])
    p1[2, 3] = gap
    return np.eye(4), p1


def straight_cable(yaw_deg: float = 0.0, y0: float = 0.0, z: float = GAP / 2, x0: float = 0.0,
                   n: int = 13, half_len: float = 0.033) -> np.ndarray:
    xs = np.linspace(-half_len, half_len, n)
    a = math.radians(yaw_deg)
    return np.stack([x0 + xs * math.cos(a), y0 + xs * math.sin(a), np.full_like(xs, z)], axis=1)


def pixel_xy(rows: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return (0.5 - rows / 240) * GEL_SIZE_M[0], (-0.5 + cols / 320) * GEL_SIZE_M[1]


# ------------------------------------------------------------------------------ geometry
def test_horizontal_cylinder_matches_closed_form():
    h = R - 0.3e-3
    pen = indentation_m(np.eye(4), [(straight_cable(z=h), R)], stride=1)
    assert pen.shape == TACTILE_SHAPE and pen.dtype == np.float32
    _, y = pixel_xy(np.zeros(1), np.arange(320))
    expect = np.clip(np.sqrt(np.clip(R**2 - y**2, 0, None)) - h, 0, None)
    assert np.abs(pen[120] - expect).max() < 1e-7
    assert pen.max() == pytest.approx(0.3e-3, abs=2e-6)
    # the stripe is the same on every row (cable along x)
    assert np.abs(pen - pen[120]).max() < 1e-7


def test_pixel_convention_rows_cols_and_sign():
    """A cable along x at y = +3 mm lies at column (0.5 + y / 18.6 mm) * 320; a sphere-ended
    stub at x = +5 mm reaches row (0.5 - x / 14.3 mm) * 240 (rows grow towards -x)."""
    depth = contact_depth(np.eye(4), [(straight_cable(y0=3e-3), R)], GelSightParams(render_stride=1))
    col = int(np.argmax(depth[120]))
    assert abs(col - (0.5 + 3e-3 / GEL_SIZE_M[1]) * 320) <= 1.0
    stub = np.array([[0.005, 0.0, R - 0.3e-3], [0.005, 0.0, R + 0.02]])  # vertical: only its sphere
    d2 = contact_depth(np.eye(4), [(stub, R)], GelSightParams(render_stride=1, spread_gain=0.0))
    r, c = np.unravel_index(np.argmax(d2), d2.shape)
    assert abs(r - (0.5 - 0.005 / GEL_SIZE_M[0]) * 240) <= 1 and abs(c - 160) <= 1
    assert d2.max() == pytest.approx(3.0, abs=0.02)  # 0.3 mm = 3 depth units


def test_gel_thickness_limits_indentation():
    deep = straight_cable(z=R - 5e-3)
    pen = indentation_m(np.eye(4), [(deep, R)], gel_thickness_m=1.5e-3, stride=2)
    assert pen.max() == pytest.approx(1.5e-3, abs=1e-9)
    assert np.count_nonzero(pen == np.float32(1.5e-3)) > 500


def test_sensor_pose_is_applied():
    """The same cable seen from a sensor shifted by +2 mm in y appears 2 mm lower in y."""
    pose = np.eye(4)
    pose[1, 3] = 2e-3
    a = indentation_m(np.eye(4), [(straight_cable(y0=2e-3), R)], stride=1)
    b = indentation_m(pose, [(straight_cable(y0=4e-3), R)], stride=1)
    assert np.abs(a - b).max() < 1e-7


def _ray_cast_flex(m, d, pose0: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Indentation (m) from MuJoCo's ray casting against the flex, rays along the sensor +z."""
    ray = np.zeros((x.size, y.size))
    rot, pos = pose0[:3, :3], pose0[:3, 3]
    up = rot @ np.array([0.0, 0.0, 1.0])
    for i in range(x.size):
        for j in range(y.size):
            start = pos + rot @ np.array([x[i], y[j], -0.01])
            dist = mujoco.mj_rayFlex(m, d, 0, True, True, False, False, 0, start, up)
            if dist >= 0:
                ray[i, j] = np.clip(0.01 - dist, 0, 3e-3)
    return ray


def test_bent_cable_matches_mujoco_flex_ray_casting(monkeypatch):
    """Analytic capsule-chain depth = MuJoCo's own ray casting against the flex (mj_rayFlex):
    exact with a sphere at every joint, and within the documented bound r (1/cos(b/2) - 1)
    (< 0.06 units for bends b < 10 deg) with the faster joint extension."""
    import sim.gelsight.geometry as gs

    scene = RecordScene("default", frames=3, seed=3)
    frames = list(scene.run())
    m, d = scene.model, scene.data
    verts = d.flexvert_xpos.copy()
    assert np.ptp(verts[:, 2]) > 1e-4  # the clamped cable is bent by the pads
    pose0 = frames[-1].poses_w[0]
    x, y = gs._axes(4)
    ray = _ray_cast_flex(m, d, pose0, x, y)
    assert ray.max() > 2e-4
    pen = indentation_m(pose0, [(verts, m.flex_radius[0])], gel_thickness_m=3e-3, stride=4)
    assert np.abs(pen - ray).max() < 6e-6 and np.abs(pen - ray).mean() < 1e-7
    monkeypatch.setattr(gs, "_SPHERE_BEND_RAD", 0.0)
    exact = indentation_m(pose0, [(verts, m.flex_radius[0])], gel_thickness_m=3e-3, stride=4)
    assert np.abs(exact - ray).max() < 1e-7  # float32 precision


def test_stride_two_is_close_to_full_resolution():
    p1 = GelSightParams(render_stride=1, noise=False)
    p2 = GelSightParams(render_stride=2, noise=False)
    cab = [(straight_cable(yaw_deg=20, y0=1e-3), R)]
    d1, d2 = contact_depth(np.eye(4), cab, p1), contact_depth(np.eye(4), cab, p2)
    assert d2.shape == TACTILE_SHAPE
    assert np.abs(d1 - d2).max() < 0.15 and np.abs(d1 - d2).mean() < 0.005


def test_elastic_spread_keeps_contact_and_adds_a_skirt():
    cab = [(straight_cable(), R)]
    raw = contact_depth(np.eye(4), cab, GelSightParams(render_stride=1, spread_gain=0.0))
    spread = contact_depth(np.eye(4), cab, GelSightParams(render_stride=1))
    inside = raw > 1.0
    assert np.abs(spread[inside] - raw[inside]).max() < 0.05
    outside = (raw == 0) & (spread > 0.05)
    assert outside.any()
    # skirt width ~ the spread sigma (0.5 mm = 8.6 px): beyond the raw contact edge + 3 sigma, ~0
    cols = np.nonzero(raw[120] > 0)[0]
    far = cols.max() + 30
    assert spread[120, far] < 0.05 < spread[120, cols.max() + 3]


def _pose(rot: np.ndarray | None = None, pos=(0.0, 0.0, 0.0)) -> np.ndarray:
    p = np.eye(4)
    if rot is not None:
        p[:3, :3] = rot
    p[:3, 3] = pos
    return p


def test_flat_box_presses_a_uniform_patch_and_a_tilted_edge_a_v():
    # a 10 mm box covering x > 0 (image rows < 120), 0.4 mm into the gel
    box = Solid("box", _pose(pos=(0.005, 0.0, 0.005 - 0.4e-3)), (0.005, 0.02, 0.005))
    pen = indentation_m(np.eye(4), [], solids=[box], stride=1)
    rows, _ = pixel_xy(np.arange(240), np.zeros(1))
    assert np.allclose(pen[rows > 1e-4], 0.4e-3, atol=1e-8)
    assert np.all(pen[rows < -1e-4] == 0)
    # the same box turned 45 deg about y, its edge 0.4 mm deep at x = 0: depth = 0.4 mm - |x|
    c, s_ = math.cos(math.pi / 4), math.sin(math.pi / 4)
    rot = np.array([[c, 0, s_], [0, 1, 0], [-s_, 0, c]])
    edge = Solid("box", _pose(rot, (0.0, 0.0, 0.005 * math.sqrt(2) - 0.4e-3)), (0.005, 0.02, 0.005))
    pen = indentation_m(np.eye(4), [], solids=[edge], stride=1)
    expect = np.clip(0.4e-3 - np.abs(rows), 0, None)
    assert np.abs(pen[:, 160] - expect).max() < 1e-7


def test_sphere_and_plane_solids():
    ball = Solid("sphere", _pose(pos=(-0.003, 0.002, 0.004 - 0.25e-3)), (0.004, 0, 0))
    d = contact_depth(np.eye(4), [], GelSightParams(render_stride=1, spread_gain=0.0), solids=[ball])
    r, c = np.unravel_index(np.argmax(d), d.shape)
    assert d.max() == pytest.approx(2.5, abs=0.01)
    assert abs(r - (0.5 + 0.003 / GEL_SIZE_M[0]) * 240) <= 1
    assert abs(c - (0.5 + 0.002 / GEL_SIZE_M[1]) * 320) <= 1
    # a plane whose solid side is above the gel (normal -z), tilted 1 deg about y: the solid is
    # z >= -0.1 mm - x tan(1 deg), i.e. indentation 0.1 mm + x tan(1 deg)
    a = math.radians(1.0)
    rot = np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]]) @ np.diag(
        [1.0, -1.0, -1.0])
    plane = Solid("plane", _pose(rot, (0.0, 0.0, -0.1e-3)))
    pen = indentation_m(np.eye(4), [], solids=[plane], stride=1)
    rows, _ = pixel_xy(np.arange(240), np.zeros(1))
    expect = np.clip(0.1e-3 + rows * math.tan(a), 0, 3e-3)
    assert pen[:, 100].max() > 0.1e-3 and pen[:, 100].min() == 0.0
    assert np.abs(pen - expect[:, None]).max() < 1e-7
    with pytest.raises(TactileError, match="unknown kind 'cone'; valid: box, plane, sphere"):
        indentation_m(np.eye(4), [], solids=[Solid("cone", np.eye(4), (1, 1, 1))])


def test_mujoco_source_renders_geoms_touching_the_gel():
    xml = """<mujoco><option timestep="0.001" integrator="discrete"/><worldbody>
      <body name="pad0" pos="0 0 0"><geom name="index_gel" type="box" size="0.00715 0.0093 0.0015"
        pos="0 0 -0.0015"/><site name="finger0_tip_center"/></body>
      <body name="pad1" pos="0 0.2 0"><geom name="thumb_gel" type="box" size="0.00715 0.0093 0.0015"
        pos="0 0 -0.0015"/><site name="thumb_tip_center"/></body>
      <body name="block" pos="0.003 -0.004 0.0036"><freejoint/>
        <geom name="block" type="box" size="0.004 0.004 0.004"/></body>
      <body name="holder" pos="0 0.1 0.05">
        <flexcomp name="cable" type="grid" dim="1" count="5 1 1" spacing="0.006 1 1" radius="0.002"
                  mass="0.01"><edge equality="true"/><pin id="0 4"/></flexcomp>
      </body></worldbody></mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    src = MujocoGelSight(GelSightParams(noise=False, latency_s=0.0), seed=0)
    src.update(m, d, 0.0)
    f0, f1 = src.frames(m, d, 0.0)
    # the block's bottom is 0.4 mm below the gel surface over x in [-1, 7] mm, y in [-8, 0] mm
    r, c = int((0.5 - 0.003 / GEL_SIZE_M[0]) * 240), int((0.5 - 0.004 / GEL_SIZE_M[1]) * 320)
    assert f0.depth[r, c] == pytest.approx(4.0, abs=0.01)
    assert float(f0.depth[:, 300].max()) < 0.05  # y = +8.8 mm: outside the block (and its skirt)
    assert float(f1.depth.max()) == 0.0


# ------------------------------------------------------------------------------ background
def test_background_reproduces_seq0_statistics_without_real_data():
    sim = GelSightSim(seed=5)
    for sensor in (0, 1):
        target = REAL_SEQ0_BACKGROUND[sensor]
        st = [background_stats(sim.backgrounds[sensor].sample(0.04 * k)) for k in range(5)]
        noise = np.median([s["noise_std"] for s in st])
        drift = np.median([s["drift_std"] for s in st])
        assert noise == pytest.approx(target.noise_std, rel=0.15)
        assert drift == pytest.approx(target.drift_std, rel=0.25)
        assert abs(np.median([s["level"] for s in st]) - target.level) < 0.35


def test_background_noise_within_1_5x_of_real_seq0(gelsight_seq0):
    real = {0: [], 1: []}
    for i in range(0, 173, 12):
        for s in (0, 1):
            img = cv2.imread(str(gelsight_seq0 / f"tactile_{s}_depth_img" / f"{i}.png"), cv2.IMREAD_UNCHANGED)
            real[s].append(background_stats((img.astype(np.float64) - 10000) / 1000)["noise_std"])
    sims = [GelSightSim(seed=k) for k in range(3)]
    for s in (0, 1):
        sim_noise = np.median([background_stats(g.backgrounds[s].sample(0.1))["noise_std"] for g in sims])
        ratio = sim_noise / np.median(real[s])
        assert 1 / 1.5 <= ratio <= 1.5, (s, sim_noise, np.median(real[s]))


def test_background_changes_between_frames_but_not_its_statistics():
    g = GelSightSim(seed=2).backgrounds[0]
    a, b = g.sample(0.0), g.sample(0.04)
    diff = (a - b) - np.median(a - b)
    assert 0.02 < float(diff.std()) < 0.15


# ------------------------------------------------------------------------------ timing
def test_capture_rate_and_latency():
    sim = GelSightSim(GelSightParams(latency_s=0.07), seed=0)
    calls = []
    poses = facing_poses()
    cab = [(straight_cable(), R)]

    def geometry():
        calls.append(1)
        return poses, cab

    dt = 1 / 90
    t = 0.0
    lags = []
    for _ in range(int(2.0 / dt)):
        t += dt
        sim.step(t, geometry)
        f0, f1 = sim.frames()
        assert f0.stamp_s == f1.stamp_s
        lags.append(t - f0.stamp_s)
    assert 49 <= len(calls) <= 51  # 25 frames/s over 2 s: geometry only read when due
    lags = np.array(lags[20:])
    assert lags.min() >= 0.07 - 1e-9
    assert lags.max() <= 0.07 + 0.04 + dt + 1e-9


def test_latency_is_configurable_and_zero_gives_the_current_capture():
    sim = GelSightSim(GelSightParams(latency_s=0.0), seed=0)
    sim.update(0.5, facing_poses(), [(straight_cable(), R)])
    assert sim.frames()[0].stamp_s == pytest.approx(0.5)
    slow = GelSightSim(GelSightParams(latency_s=0.2), seed=0)
    for k in range(1, 31):
        slow.update(k * 0.01, facing_poses(), [(straight_cable(), R)])
    assert slow.frames()[0].stamp_s <= 0.3 - 0.2 + 1e-9


def test_clock_reset_restarts_the_capture_schedule():
    sim = GelSightSim(seed=0)
    for k in range(1, 101):
        sim.update(k * 0.01, facing_poses(), [(straight_cable(), R)])
    assert sim.frames()[0].stamp_s > 0.8
    sim.update(0.01, facing_poses(), [(straight_cable(), R)])  # new episode: clock back at 0
    assert sim.frames()[0].stamp_s == pytest.approx(0.01 - 0.07)
    for k in range(2, 20):
        sim.update(k * 0.01, facing_poses(), [(straight_cable(), R)])
    assert 0.05 <= sim.frames()[0].stamp_s <= 0.12


def test_frames_before_first_step_is_an_error():
    with pytest.raises(TactileError, match="before the first step"):
        GelSightSim().frames()


# ------------------------------------------------------------------------------ markers / shear
def test_marker_layout_like_the_real_sensor():
    m = marker_grid_px((7, 9))
    assert m.shape == (63, 2)
    assert m[:, 0].min() == pytest.approx(25) and m[:, 0].max() == pytest.approx(290)
    assert m[:, 1].min() == pytest.approx(21) and m[:, 1].max() == pytest.approx(213)


def test_shear_sticks_then_slips_and_moves_markers_with_the_cable():
    params = GelSightParams(marker_noise_px=0.0, noise=False)
    sim = GelSightSim(params, seed=0)
    poses = facing_poses()
    stick = []
    for k in range(12):  # slide the cable along +x by 0.05 mm per frame
        pair = sim.render_pair(k * 0.04, poses, [(straight_cable(x0=0.05e-3 * k), R)])
        stick.append(sim.shear[0].stick_m.copy())
    stick = np.array(stick)
    # stick phase: displacement follows the cable exactly
    assert stick[3, 0] == pytest.approx(0.15e-3, abs=1e-9) and abs(stick[3, 1]) < 1e-9
    # slip phase: saturated at shear_gain * peak indentation (0.8 * 0.3 mm)
    limit = params.shear_gain * sim.last_indentation_m[0]
    assert np.linalg.norm(stick[-1]) == pytest.approx(limit, rel=1e-6)
    assert limit < 0.55e-3 < 12 * 0.05e-3
    f0 = pair[0]
    disp = f0.marker_px - f0.marker_init_px
    near = np.abs(f0.marker_init_px[:, 0] - 160) < 10  # markers on the cable (column 160)
    far = np.abs(f0.marker_init_px[:, 0] - 160) > 60
    # sensor +x is image -row: markers under the cable moved up the image by limit / pixel pitch
    assert np.allclose(disp[near, 1], -limit / GEL_SIZE_M[0] * 240, atol=0.3)
    assert np.abs(disp[near, 0]).max() < 1e-6
    assert np.abs(disp[far]).max() < 1e-6
    # release: no contact -> markers back at rest
    sim.render_pair(1.0, poses, [(straight_cable(z=0.02), R)])
    assert np.allclose(sim.shear[0].stick_m, 0.0)


# ------------------------------------------------------------------------------ validation
def test_bad_inputs_raise_clear_errors():
    with pytest.raises(ConfigError, match="GelSightParams.fps"):
        GelSightParams(fps=0)
    with pytest.raises(ConfigError, match="GelSightParams.latency_s"):
        GelSightParams(latency_s=-0.1)
    with pytest.raises(ConfigError, match="render_stride.*1, 2, 4"):
        GelSightParams(render_stride=3)
    with pytest.raises(ConfigError, match="unknown GelSight parameter.*valid:"):
        GelSightParams.from_dict({"fsp": 25})
    with pytest.raises(ConfigError, match=r"marker_grid = 5: expected \[rows, cols\]"):
        GelSightParams.from_dict({"marker_grid": 5})
    with pytest.raises(ConfigError, match="GelSightParams.noise = 'yes'"):
        GelSightParams(noise="yes")
    with pytest.raises(ConfigError, match="GelSightParams.fps = True"):
        GelSightParams(fps=True)
    with pytest.raises(ConfigError, match="seed -2: expected an integer >= 0"):
        GelSightSim(seed=-2)
    with pytest.raises(TactileError, match="4x4"):
        indentation_m(np.eye(3), [(straight_cable(), R)])
    with pytest.raises(TactileError, match=r"cable 0: vertices must be a finite \(N >= 2, 3\)"):
        indentation_m(np.eye(4), [(np.zeros((1, 3)), R)])
    with pytest.raises(TactileError, match="radius must be a finite number > 0"):
        indentation_m(np.eye(4), [(straight_cable(), -1.0)])
    bad = straight_cable()
    bad[2, 1] = np.nan
    with pytest.raises(TactileError, match="finite"):
        GelSightSim().render_pair(0.0, facing_poses(), [(bad, R)])
    with pytest.raises(TactileError, match="expected 2 sensor poses"):
        GelSightSim().render_pair(0.0, (np.eye(4),), [])


# ------------------------------------------------------------------------------ backend seam
def test_mujoco_source_in_the_record_scene_sees_the_held_cable():
    scene = RecordScene("still", frames=2, seed=1)
    list(scene.run())
    src = MujocoGelSight(seed=0, sites=("sensor0", "sensor1"))
    assert src.name == "gelsight"
    m, d = scene.model, scene.data
    for k in range(12):
        src.update(m, d, 0.01 * k)
    f0, f1 = src.frames(m, d, 0.11)
    assert f0.stamp_s <= 0.11 - 0.07 + 1e-9
    for f in (f0, f1):
        assert f.depth.shape == TACTILE_SHAPE and f.depth.dtype == np.float32
        assert not f.depth.flags.writeable
        assert float(f.depth.max()) - float(np.median(f.depth)) > 2.0
        assert f.marker_px.shape == (63, 2) and f.marker_init_px.shape == (63, 2)
    with pytest.raises(TactileError, match="no flex named 'rope' in the model; valid: cable"):
        MujocoGelSight(cable_flex="rope", sites=("sensor0", "sensor1")).update(m, d, 0.0)
    with pytest.raises(TactileError, match="lacks the sensor sites"):
        MujocoGelSight().update(m, d, 0.0)


def test_sim_backend_uses_the_gelsight_by_default():
    from sim.backend import create

    bundle = create()
    assert bundle.info["tactile"] == "gelsight"
    be = bundle.backend
    for _ in range(12):
        be.step()
    f0, f1 = be.tactile()
    assert be.time_s() - f0.stamp_s >= 0.07 - 1e-9
    assert f0.marker_px is not None and f0.depth.shape == TACTILE_SHAPE
    # the robot's gel geoms (3 mm thick) set the indentation limit
    assert be.tactile_source.sim.params.gel_thickness_m == pytest.approx(3e-3)


# ------------------------------------------------------------------------------ record
@pytest.fixture(scope="module")
def short_sequence(tmp_path_factory):
    out = tmp_path_factory.mktemp("gelsight") / "seq"
    summary = record_sequence(out, frames=40, seed=4)
    return out, summary


def test_record_writes_the_real_format(short_sequence):
    out, summary = short_sequence
    assert summary["frames"] == 40 and summary["good_contact_frames"] == 40
    for k in (0, 1):
        img = cv2.imread(str(out / f"tactile_{k}_depth_img" / "7.png"), cv2.IMREAD_UNCHANGED)
        assert img.dtype == np.uint16 and img.shape == TACTILE_SHAPE
        depth = (img.astype(np.float64) - 10000) / 1000
        assert 2.0 < depth.max() - np.median(depth) < 6.0  # ~0.3 mm indentation, like seq0
        mk = np.load(out / f"tactile_{k}_marker_pos" / "7.npy")
        mk0 = np.load(out / f"tactile_{k}_marker_pos_init" / "7.npy")
        assert mk.shape == mk0.shape == (126,)
    with np.load(out / "frames.npz") as npz:
        poses = npz["tactile_1_pose_in_tactile_0"]
        assert poses.shape == (40, 4, 4) and npz["timestamp"].shape == (40,)
        assert npz["hand_curr_joint_pos"].shape == (40, 16) and np.isnan(npz["arm_joint_pos"]).all()
        assert np.allclose(np.diff(npz["timestamp"]), 0.04)
    # sensor 1 faces sensor 0 across the cable: z axis flipped, gap in the 4-6 mm window
    assert poses[0][2, 2] < -0.99 and 0.004 <= poses[0][2, 3] <= 0.006
    rows = [json.loads(line) for line in (out / "ground_truth.jsonl").read_text().splitlines()]
    assert [r["frame"] for r in rows] == list(range(40))
    for r in rows:
        assert set(r) >= {"frame", "good_contact", "axis", "point", "radius"}
        assert abs(np.linalg.norm(r["axis"]) - 1) < 1e-9 and r["axis"][0] > 0
        assert abs(r["point"][0]) < 1e-12 and r["radius"] == pytest.approx(R)
        # the true axis lies between the pads: ~ half the gap above sensor 0
        assert 1.8e-3 < r["point"][2] < 2.6e-3
    yaw = np.degrees([r["pose"][5] for r in rows])
    assert yaw.min() < -20 and yaw.max() > 15  # the sweep rotates about the sensor normal


def test_record_refuses_a_non_empty_folder_and_bad_options(tmp_path):
    (tmp_path / "x.txt").write_text("keep me")
    with pytest.raises(ConfigError, match="not empty.*--overwrite"):
        record_sequence(tmp_path, frames=1)
    with pytest.raises(ConfigError, match="unknown preset; valid: default, firm, light, still, thick"):
        record_sequence(tmp_path / "a", preset="hard", frames=1)
    with pytest.raises(ConfigError, match="--frames 0"):
        record_sequence(tmp_path / "b", frames=0)
    with pytest.raises(ConfigError, match="--seed -1: expected an integer >= 0"):
        record_sequence(tmp_path / "c", frames=1, seed=-1)
    assert (tmp_path / "x.txt").read_text() == "keep me"
    record_sequence(tmp_path, frames=3, overwrite=True)
    record_sequence(tmp_path, frames=2, overwrite=True)  # shorter: no stale frame 2 left behind
    assert sorted(p.name for p in (tmp_path / "tactile_0_depth_img").iterdir()) == ["0.png", "1.png"]
    assert (tmp_path / "x.txt").read_text() == "keep me"


def test_presets_compile():
    for name, pre in PRESETS.items():
        m = mujoco.MjModel.from_xml_string(scene_xml(pre, 3e-3))
        assert m.nflex == 1, name
        assert 2 * pre.radius_m - 2 * pre.squeeze_m >= 0.004  # inside the estimator's gap window


def _estimator():
    est_mod = pytest.importorskip("routing.tactile.estimator", reason="tactile estimator not available")
    io_mod = pytest.importorskip("routing.tactile.io", reason="tactile sequence reader not available")
    return est_mod.TactileEstimator, io_mod.Sequence


def _estimate_errors(seq_dir) -> tuple[np.ndarray, np.ndarray, int, int]:
    TactileEstimator, Sequence = _estimator()
    seq = Sequence(seq_dir)
    rows = [json.loads(line) for line in (seq_dir / "ground_truth.jsonl").read_text().splitlines()]
    est = TactileEstimator()  # default parameters: the ones used on real data
    ang, off, agree = [], [], 0
    for i in range(len(seq)):
        f = seq.frame(i)
        e = est.estimate(f.depth0, f.depth1, f.pose_1_in_0, f.markers0, f.markers1)
        g = rows[i]
        agree += int(e.good_contact == g["good_contact"])
        if e.good_contact and g["good_contact"]:
            ang.append(math.degrees(math.acos(min(1.0, abs(float(np.dot(e.axis, g["axis"])))))))
            off.append(math.hypot(e.pose[1] - g["pose"][1], e.pose[2] - g["pose"][2]) * 1e3)
    return np.array(ang), np.array(off), agree, len(seq)


def test_project_estimator_recovers_the_simulated_truth(short_sequence):
    out, _ = short_sequence
    ang, off, agree, n = _estimate_errors(out)
    assert agree == n and ang.size == n
    assert np.median(ang) <= 2.0
    assert np.median(off) <= 0.3


@pytest.mark.slow
@pytest.mark.parametrize("preset", ["default", "firm", "thick"])
def test_project_estimator_on_full_default_length_sequences(tmp_path, preset):
    record_sequence(tmp_path / preset, preset=preset, seed=11)
    ang, off, agree, n = _estimate_errors(tmp_path / preset)
    assert agree >= 0.95 * n
    assert np.median(ang) <= 2.0 and np.median(off) <= 0.3


def test_depth_units_constant():
    assert DEPTH_UNIT_M == 1e-4


def test_backend_frames_show_the_cable_when_the_sensor_frames_press_it():
    """Robot world: move both sensor sites into a 30 deg V around the cable, 0.3 mm into it (the
    physics does not see sites, the renderer does): both images show a ~3-unit stripe along the
    image rows (the cable runs along the pads' x axis)."""
    from routing.backend import TIP_FRAMES
    from sim.backend import create
    from sim.cable import v_pads_frames

    be = create().backend
    m, d = be.model, be.data
    fid = be.world.flex_id
    verts = d.flexvert_xpos[m.flex_vertadr[fid]:m.flex_vertadr[fid] + m.flex_vertnum[fid]]
    i = len(verts) // 2
    tangent = verts[i + 1] - verts[i - 1]
    radius = float(m.flex_radius[fid])
    poses = v_pads_frames(verts[i], math.radians(30), radius, axis_yaw_rad=math.atan2(tangent[1], tangent[0]))
    for name, pose in zip(TIP_FRAMES, poses, strict=True):
        sid = m.site(name).id
        body = m.site_bodyid[sid]
        rb, pb = d.xmat[body].reshape(3, 3), d.xpos[body]
        target = pose[:3, 3] + pose[:3, 2] * 0.3e-3  # gel surface 0.3 mm into the cable
        m.site_pos[sid] = rb.T @ (target - pb)
        q = np.zeros(4)
        mujoco.mju_mat2Quat(q, (rb.T @ pose[:3, :3]).ravel())
        m.site_quat[sid] = q
    mujoco.mj_forward(m, d)
    for _ in range(12):
        be.step()
    for f in be.tactile():
        depth = f.depth
        assert float(depth.max() - np.median(depth)) == pytest.approx(3.0, abs=0.8)
        cols = np.argmax(depth[40:200:20], axis=1)
        assert np.ptp(cols) <= 12  # a stripe along the rows, not across them


# ---------------------------------------------------------------- force-based indentation
def test_foundation_offset_carries_the_force_exactly():
    from sim.gelsight import foundation_offset_m

    rng = np.random.default_rng(0)
    z = rng.uniform(-2e-4, 8e-4, size=(60, 80)).astype(np.float32)
    z[:10] = np.inf  # no surface over these pixels
    k, area = 8e7, 1e-8
    for force in (0.05, 0.3, 1.5):
        c = foundation_offset_m(z, force, k, area)
        zf = z[np.isfinite(z)].astype(np.float64)
        assert k * area * np.maximum(c - zf, 0.0).sum() == pytest.approx(force, rel=1e-6)
    assert foundation_offset_m(z, 0.0, k, area) is None
    assert foundation_offset_m(np.full((4, 4), np.inf, np.float32), 1.0, k, area) is None


def test_force_mode_matches_the_gel_calibration_and_spreads_a_tilted_cable():
    """An aligned 4 mm cable pressed with 0.45 N: ~0.28 mm (the calibration). A cable tilted
    by 3 deg whose low end overlaps the gel by 0.1 mm: the geometric image touches only near
    that end; with 0.3 N on an elastic foundation the stripe runs along most of the gel
    (measured 74 of 120 rows, ~10 mm)."""
    from sim.gelsight import GEL_FOUNDATION_N_M3, _indentation_grid

    r = 0.002
    pose = np.eye(4)
    xs = np.linspace(-0.02, 0.02, 9)
    straight = np.stack([xs, np.zeros_like(xs), np.full_like(xs, r + 1e-4)], axis=1)
    pen, *_ = _indentation_grid(pose, [(straight, r)], 2, 3e-3, (), 0.45, GEL_FOUNDATION_N_M3)
    assert float(pen.max()) == pytest.approx(0.28e-3, rel=0.15)
    tilt = math.radians(3.0)
    z0 = r - 1e-4
    tilted = np.stack([xs, np.zeros_like(xs), z0 + (xs + 0.00715) * math.tan(tilt)], axis=1)
    geo, *_ = _indentation_grid(pose, [(tilted, r)], 2, 3e-3)
    fnd, *_ = _indentation_grid(pose, [(tilted, r)], 2, 3e-3, (), 0.3, GEL_FOUNDATION_N_M3)
    rows_geo = int(np.count_nonzero((geo > 0.05e-3).any(axis=1)))
    rows_fnd = int(np.count_nonzero((fnd > 0.05e-3).any(axis=1)))
    print(f"rows with contact: geometric {rows_geo}, foundation {rows_fnd} of {geo.shape[0]}")
    assert rows_geo < 0.3 * geo.shape[0]
    assert rows_fnd > 0.5 * fnd.shape[0] and rows_fnd > 2 * rows_geo
    assert np.all(fnd >= geo - 1e-9)  # never shallower than the geometric overlap
