"""The cable: flex rod in MuJoCo, its initial shapes, and the V-drag test of the contacts."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from routing.scene import DLO_PRESETS, parse_scene
from sim.cable import (
    arc_lengths,
    between_pads,
    cable_points_w,
    cable_rest_points_w,
    closest_point,
    drape_length_m,
    v_pads_frames,
    v_pads_poses_w,
    v_pads_xml,
)
from sim.world import DEFAULT_TIMESTEP_S, build_world, cable_vertices


def _scene(**cable):
    return parse_scene({"cable": cable, "clamp": {"position_m": [0.2, -0.5], "yaw_rad": math.pi / 2}})


def test_straight_points_have_equal_edges_and_follow_yaw():
    scene = _scene(length_m=0.8)
    pts = cable_points_w(scene)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    assert len(pts) == 41
    assert np.allclose(seg, 0.02, atol=1e-9)
    assert np.allclose(pts[:, 0], 0.2, atol=1e-9)  # along +y of W
    assert pts[-1, 1] == pytest.approx(-0.5 + 0.8)
    assert np.allclose(pts[:, 2], DLO_PRESETS["usb"].radius_m + 2e-4)


def test_random_shape_is_seeded_smooth_and_on_the_table():
    a = cable_points_w(_scene(shape="random", seed=7))
    b = cable_points_w(_scene(shape="random", seed=7))
    c = cable_points_w(_scene(shape="random", seed=8))
    assert np.array_equal(a, b)
    assert np.abs(a - c).max() > 0.01
    seg = np.linalg.norm(np.diff(a, axis=0), axis=1)
    assert np.allclose(seg, 0.02, atol=1e-9)  # inextensible: same total length
    # turning angle per vertex bounded by max curvature * segment (smooth)
    d = np.diff(a[:, :2], axis=0)
    turn = np.abs(np.angle(np.exp(1j * np.diff(np.arctan2(d[:, 1], d[:, 0])))))
    assert turn.max() <= 6.0 * 0.02 + 1e-6
    assert turn.max() > 0.01  # actually curved
    # the clamped lead is straight along the clamp yaw
    assert np.allclose(a[:3, 0], 0.2, atol=1e-9)


def _raised(preset: str, shape: str = "straight") -> object:
    return parse_scene({"cable": {"preset": preset, "shape": shape, "seed": 3},
                        "clamp": {"position_m": [0.4, -0.45], "yaw_rad": math.pi / 2,
                                  "height_m": 0.05}})


@pytest.mark.parametrize("preset, length_m", [("usb", 0.288), ("power", 0.463),
                                              ("rope", 0.148), ("wire", 0.777), ("tube", 0.217)])
def test_drape_from_a_raised_clamp_is_as_long_as_the_heavy_beams(preset, length_m):
    # L = (72 EI h / w)^(1/4), worked by hand from the presets' EI and weight per length
    assert drape_length_m(_raised(preset)) == pytest.approx(length_m, abs=0.002)
    scene = _raised(preset, "random")
    pts, rest = cable_points_w(scene), cable_rest_points_w(scene)
    # every edge keeps its rest length (to 0.05 mm: the plan view is interpolated along the
    # polyline, whose chords are shorter across its corners), the rest shape is level
    assert np.allclose(np.linalg.norm(np.diff(pts, axis=0), axis=1),
                       np.linalg.norm(np.diff(rest, axis=0), axis=1), atol=5e-5)
    assert np.ptp(rest[:, 2]) == 0.0 and rest[0, 2] == pytest.approx(pts[0, 2])
    s = arc_lengths(pts)
    lying = pts[-1, 2]
    assert pts[s > 0.02 + length_m + 0.005, 2] == pytest.approx(lying, abs=1e-9)
    # half-way down the drape: h (4 v^3 - 3 v^4) at v = 0.5 is 0.31 h
    assert pts[np.argmin(abs(s - (0.02 + 0.5 * length_m))), 2] - lying > 0.012


@pytest.mark.parametrize("preset", ["wire", "usb"])
def test_draped_cable_starts_at_rest_and_is_bent_by_its_weight(preset):
    """The initial drape is the cable's equilibrium under gravity (it stays), and it is
    elastic: without gravity the cable straightens towards its level rest shape."""
    world = build_world(_raised(preset), robot=False)
    m = world.model
    data = world.make_data()
    p0 = cable_vertices(world, data)
    assert np.abs(p0 - cable_points_w(world.scene)).max() < 1e-9
    for _ in range(int(1.0 / m.opt.timestep)):
        mujoco.mj_step(m, data)
    assert np.abs(cable_vertices(world, data) - p0).max() < 0.003
    data = world.make_data()
    m.opt.gravity[:] = 0.0
    for _ in range(int(0.5 / m.opt.timestep)):
        mujoco.mj_step(m, data)
    i = int(round((0.02 + 0.5 * drape_length_m(world.scene)) / 0.02))
    assert cable_vertices(world, data)[i, 2] - p0[i, 2] > 0.005


def test_polyline_closest_point_and_arc_length():
    pts = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0]], float)
    assert np.allclose(arc_lengths(pts), [0, 1, 2])
    p, s, dist = closest_point(pts, np.array([1.2, 0.5, 0.0]))
    assert np.allclose(p, [1, 0.5, 0]) and s == pytest.approx(1.5) and dist == pytest.approx(0.2)


@pytest.mark.parametrize("preset", sorted(DLO_PRESETS))
def test_every_preset_steps_one_second_clamped_and_finite(preset):
    world = build_world(parse_scene({"cable": {"preset": preset, "shape": "random", "seed": 2}}),
                        robot=False)
    model, data = world.model, world.make_data()
    p0 = cable_vertices(world, data)
    for _ in range(int(round(1.0 / model.opt.timestep))):
        mujoco.mj_step(model, data)
    p1 = cable_vertices(world, data)
    assert np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()
    assert int(data.warning.number.sum()) == 0
    assert np.abs(p1[:2] - p0[:2]).max() < 1e-9  # the clamped edge stays put
    # lies on the table: no vertex below the table top, none jumped more than 5 mm
    r = DLO_PRESETS[preset].radius_m
    assert p1[:, 2].min() > r - 1e-3
    assert np.abs(p1 - p0).max() < 5e-3
    # inextensible within 0.5 %
    assert arc_lengths(p1)[-1] == pytest.approx(world.scene.cable.length_m, rel=5e-3)


def _drag(speed_m_s: float, preset: str = "usb", distance_m: float = 0.3, settle_s: float = 0.4,
          timestep_s: float = DEFAULT_TIMESTEP_S, direction=(1.0, 0.0, 0.0)):
    """Hold the cable in a fixed V of two mocap gel pads and pull the V along it.

    The 1 m cable is clamped at x = -0.2 m and lies along +x; the V holds it 3 cm above the
    table at x = 0 and moves ``distance_m`` along ``direction`` (default +x) at
    ``speed_m_s``. Checked at every physics step: the cable is between the pads; returned:
    the number of steps it was not, the largest vertex speed after the first 0.1 s of
    motion, and the arc length between the pads at the start and at the end of the motion.
    """
    height = 0.03
    start = np.array([0.0, 0.0, height])
    r = DLO_PRESETS[preset].radius_m
    poses = v_pads_frames(start, math.radians(30.0), r)
    scene = parse_scene({"cable": {"preset": preset, "length_m": 1.0},
                         "clamp": {"position_m": [-0.2, 0.0], "yaw_rad": 0.0}})
    world = build_world(scene, robot=False, extra_worldbody=v_pads_xml(poses),
                        timestep_s=timestep_s)
    model, data = world.model, world.make_data()
    # start with the cable raised to the pads' height (it sags to the table as it settles)
    z_rest = data.flexvert_xpos[:, 2].copy()
    base = [p[:3, 3].copy() for p in poses]
    for body, pose in enumerate(poses):
        data.mocap_pos[body] = pose[:3, 3]
    vert_jnt = []  # z slide joint of every free vertex
    for j in range(model.njnt):
        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE and model.jnt_axis[j][2] == 1.0:
            vert_jnt.append(j)
    for j in vert_jnt:
        data.qpos[model.jnt_qposadr[j]] = height - z_rest.max()
    mujoco.mj_forward(model, data)
    slide_dofs = [model.jnt_dofadr[j] for j in range(model.njnt)
                  if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE]
    n_settle = int(settle_s / model.opt.timestep)
    n_drag = int(round(distance_m / speed_m_s / model.opt.timestep))
    outside, vmax, s_hist = 0, 0.0, []
    for k in range(n_settle + n_drag):
        dx = max(0, k - n_settle) * model.opt.timestep * speed_m_s
        for body in range(2):
            data.mocap_pos[body] = base[body] + dx * np.asarray(direction)
        mujoco.mj_step(model, data)
        ok, _, s = between_pads(cable_vertices(world, data), v_pads_poses_w(model, data), r)
        outside += 0 if ok else 1
        vert_v = np.abs(data.qvel[slide_dofs]).max()
        if k >= n_settle + int(0.1 / model.opt.timestep):  # after the first 0.1 s of drag
            vmax = max(vmax, float(vert_v))
        s_hist.append(s)
    return dict(outside=outside, vmax=vmax, s_start=s_hist[n_settle], s_end=s_hist[-1],
                finite=bool(np.isfinite(data.qpos).all()), steps=n_settle + n_drag,
                warnings=int(data.warning.number.sum()))


@pytest.mark.parametrize("speed, preset", [(0.025, "usb"), (0.10, "usb"), (0.10, "power"),
                                           (0.10, "rope"), (0.10, "wire"), (0.10, "tube")])
def test_v_drag_keeps_the_cable_between_the_pads(speed, preset):
    res = _drag(speed, preset)
    assert res["finite"] and res["warnings"] == 0
    assert res["outside"] == 0, res
    # the pads slid along the cable by the dragged distance (within 2 cm: some cable is
    # pulled along by friction)
    assert res["s_end"] - res["s_start"] == pytest.approx(0.3, abs=0.02), res
    # no vertex velocity explosion: a vertex moves at most ten times the drag speed (the
    # light rope stick-slips in the pads with torsional friction: 0.56 m/s peak at 0.1 m/s;
    # the other presets stay under 0.06 m/s)
    assert res["vmax"] < max(10 * speed, 0.25), res


@pytest.mark.parametrize("speed", [0.025, 0.05, 0.10])
def test_v_drag_at_1ms(speed):
    res = _drag(speed, timestep_s=0.001)
    assert res["outside"] == 0 and res["finite"], res
    assert res["s_end"] - res["s_start"] == pytest.approx(0.3, abs=0.02), res
    assert res["vmax"] < max(5 * speed, 0.25), res


def test_v_drag_detects_a_cable_that_leaves_the_pads():
    # the V moving down through the table (mocap pads do not touch it) leaves the cable
    # lying on the table above the pads: the check must see it
    res = _drag(0.10, distance_m=0.06, direction=(0.0, 0.0, -1.0))
    assert res["outside"] > 0, res


@pytest.mark.parametrize("preset", sorted(DLO_PRESETS))
def test_gel_indentation_under_load_is_like_a_gelsight(preset):
    """A 20 g gel pad on a vertical slide pressed onto the lying cable: indentation
    (contact penetration) grows with the force and is ~0.5 mm at 1.2 N for every preset
    (the contact stiffness does not depend on the vertex mass; docs/scene.md)."""
    z = 2 * DLO_PRESETS[preset].radius_m + 0.002
    pad = (f'<body name="pad" pos="0.4 -0.25 {z}"><joint name="pz" type="slide" axis="0 0 1"/>'
           '<geom name="gel" type="box" size="0.00715 0.0093 0.0015" mass="0.02"/></body>')
    world = build_world(parse_scene({"cable": {"length_m": 0.6, "preset": preset}}),
                        robot=False, extra_worldbody=pad)
    model, data = world.model, world.make_data()
    body, gel = model.body("pad").id, model.geom("gel").id
    depth_mm = []
    for force in (0.5, 1.0, 2.0):  # + the pad's weight 0.196 N
        data.xfrc_applied[body, 2] = -force
        for _ in range(int(0.6 / model.opt.timestep)):
            mujoco.mj_step(model, data)
        depth_mm.append(1e3 * max(-c.dist for c in data.contact[:data.ncon]
                                  if gel in (c.geom[0], c.geom[1])))
    assert depth_mm[0] < depth_mm[1] < depth_mm[2]
    assert 0.3 <= depth_mm[1] <= 0.8, depth_mm  # 1.2 N
    assert depth_mm[2] < 1.2, depth_mm  # far from the 3 mm gel / 2 mm radius: no tunnelling
