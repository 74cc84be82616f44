"""Scene composition (robot + table + cable + clips) and the clips' holding."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

import sim.fixtures as fixtures_mod
from routing.scene import DLO_PRESETS, parse_scene
from sim.fixtures import clip_geometry, seated
from sim.world import build_world, cable_vertices

SCENES = {
    "default": {},
    "random_power_with_clips": {
        "cable": {"preset": "power", "shape": "random", "seed": 5},
        "fixtures": [{"name": "a", "position_m": [0.6, 0.2], "yaw_rad": 0.3},
                     {"name": "b", "position_m": [0.2, 0.3]}],
    },
    "rope_short": {"cable": {"preset": "rope", "length_m": 0.5}},
    "raised_clamp": {"clamp": {"position_m": [0.4, -0.45], "yaw_rad": 1.5708, "height_m": 0.05}},
    **{f"{p}_random": {"cable": {"preset": p, "shape": "random", "seed": 11}}
       for p in ("usb", "wire", "tube")},
}


@pytest.mark.parametrize("name", sorted(SCENES))
def test_scene_with_robot_steps_one_second_without_warnings(name):
    world = build_world(parse_scene(SCENES[name]), robot=True)
    model, data = world.model, world.make_data()
    from sim.robot import robot_index

    idx = robot_index(model)
    data.ctrl[idx.actuator_id] = data.qpos[idx.qpos_adr]
    q0 = data.qpos[idx.qpos_adr].copy()
    p0 = cable_vertices(world, data)
    for _ in range(int(round(1.0 / model.opt.timestep))):
        mujoco.mj_step(model, data)
    assert np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()
    assert int(data.warning.number.sum()) == 0, data.warning.number
    p1 = cable_vertices(world, data)
    assert np.abs(p1[:2] - p0[:2]).max() < 1e-9  # clamped end stays put
    assert np.abs(p1 - p0).max() < 5e-3  # the cable rests on the table
    assert np.abs(data.qpos[idx.qpos_adr] - q0).max() < 1e-3  # robot holds home
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "joint_1") >= 0
    for f in world.scene.fixtures:
        assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"fixture_{f.name}") >= 0


def _press_scene(**fixture):
    scene = parse_scene({
        "cable": {"preset": "usb", "length_m": 0.6},
        "clamp": {"position_m": [0.2, -0.5], "yaw_rad": math.pi / 2},
        "fixtures": [{"name": "c1", "position_m": [0.2, -0.25], "yaw_rad": math.pi / 2,
                      **fixture}],
    })
    presser = ('<body name="presser" mocap="true" pos="0.2 -0.25 0.05">'
               '<geom type="box" size="0.004 0.012 0.003" rgba="1 0 0 1"/></body>')
    world = build_world(scene, robot=False, extra_worldbody=presser)
    return world


PULLS_1N = (("pull_sideways", (1.0, 0.0, 0.0)), ("pull_up", (0.0, 0.0, 1.0)),
            ("pull_along", (0.0, 1.0, 0.0)))


def _press_and_pull(world, pulls=PULLS_1N, ramp_s=0.0):
    """Lift the cable 1 cm, press it into clip c1 with a mocap presser, retract, then pull
    the cable next to the clip with 1 N sideways, up and along the slot (1 s each; or the
    ``pulls`` given as (name, force N in W), each ramped up over ``ramp_s`` then held).
    Returns the seated state after each phase."""
    model, data = world.model, world.make_data()
    d = world.scene.cable.material.diameter_m
    for j in range(model.njnt):  # lift the free vertices 1 cm
        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE and model.jnt_axis[j][2] == 1.0:
            data.qpos[model.jnt_qposadr[j]] = 0.01
    mujoco.mj_forward(model, data)
    clip = world.clips["c1"]
    ts = model.opt.timestep
    z_high, z_low = 0.01 + d + 0.013, 0.003 + 0.9 * d
    vert_body = model.flex_vertbodyid[model.flex_vertadr[world.flex_id]:][
        :model.flex_vertnum[world.flex_id]]

    def run(seconds, z=None, force=None):
        for k in range(int(round(seconds / ts))):
            if z is not None:
                data.mocap_pos[0][2] = z(k * ts / seconds)
            data.xfrc_applied[:] = 0
            if force is not None:
                p = cable_vertices(world, data)
                i = int(np.argmin(np.linalg.norm(p[:, :2] - [0.2, -0.25], axis=1)))
                scale = min(1.0, k * ts / ramp_s) if ramp_s > 0 else 1.0
                data.xfrc_applied[vert_body[i], :3] = scale * np.asarray(force)
            mujoco.mj_step(model, data)
        data.xfrc_applied[:] = 0
        return seated(clip, cable_vertices(world, data), 0.5 * d)

    out = {"before": run(0.3, z=lambda u: z_high)}
    out["pressed"] = run(1.0, z=lambda u: z_high + u * (z_low - z_high))
    out["released"] = run(0.5, z=lambda u: z_low + u * 0.05)
    for name, force in pulls:
        out[name] = run(ramp_s + 1.0, force=force)
    out["finite"] = bool(np.isfinite(data.qpos).all())
    return out


def test_cable_pressed_into_a_clip_stays_seated_under_1n_pulls():
    res = _press_and_pull(_press_scene())
    assert res["finite"]
    assert not res["before"]
    assert all(res[k] for k in ("pressed", "released", "pull_sideways", "pull_up",
                                "pull_along")), res


def test_a_clip_without_lips_loses_the_cable_under_an_upward_pull(monkeypatch):
    monkeypatch.setattr(fixtures_mod, "LIP_RATIO", 1.3)  # entrance wider than the slot
    res = _press_and_pull(_press_scene(slot_width_m=1.1 * DLO_PRESETS["usb"].diameter_m))
    assert res["released"]
    assert not res["pull_up"], res


def test_seated_geometry():
    scene = parse_scene({"fixtures": [{"name": "c", "position_m": [0.5, 0.0], "yaw_rad": 0.0}]})
    clip = clip_geometry(scene.fixture("c"), scene)
    r = DLO_PRESETS["usb"].radius_m
    along = np.array([[0.4, 0.0, r], [0.6, 0.0, r]])
    assert seated(clip, along, r)
    assert not seated(clip, along + [0, 0.004, 0], r)  # beside the slot
    assert not seated(clip, along + [0, 0, 0.01], r)  # above the lips
    across = np.array([[0.5, -0.1, r], [0.5, 0.1, r]])  # crosses the slot at right angles
    assert seated(clip, across, r)  # it passes through the slot region (walls would stop it)
    assert clip.slot_width_m == pytest.approx(0.9 * 0.004)
    assert clip.entrance_m == pytest.approx(0.75 * 0.004)


def test_robot_gels_collide_with_the_cable():
    world = build_world(parse_scene({}), robot=True)
    model, data = world.model, world.make_data()
    adr = model.flex_vertadr[world.flex_id]
    k = 25  # move vertex 25 (via its slide joints) onto each gel's surface centre
    body = model.flex_vertbodyid[adr + k]
    jnts = [j for j in range(model.njnt) if model.jnt_bodyid[j] == body]
    assert len(jnts) == 3
    q_rest = data.qpos.copy()
    for geom_name in ("index_gel", "thumb_gel"):
        gid = model.geom(geom_name).id
        data.qpos[:] = q_rest
        mujoco.mj_forward(model, data)
        target = data.geom_xpos[gid]
        start = cable_vertices(world, data)[k]
        for j in jnts:
            data.qpos[model.jnt_qposadr[j]] += (target - start) @ data.xaxis[j]
        mujoco.mj_forward(model, data)
        assert np.allclose(cable_vertices(world, data)[k], target, atol=1e-9)
        hits = [c for c in data.contact[:data.ncon] if gid in (c.geom[0], c.geom[1])]
        assert hits, f"{geom_name} does not touch the cable"
        # the cable's contact parameters win (priority): its preset friction
        assert hits[0].friction[0] == pytest.approx(DLO_PRESETS["usb"].friction)


def test_a_fixture_across_the_initial_cable_is_a_clear_error():
    from routing.errors import ConfigError

    aligned = parse_scene({"fixtures": [{"name": "ok", "position_m": [0.4, -0.2],
                                         "yaw_rad": math.pi / 2}]})
    assert "ok" in build_world(aligned, robot=False).clips
    across = parse_scene({"fixtures": [{"name": "ok", "position_m": [0.6, 0.0]},
                                       {"name": "x", "position_m": [0.4, -0.2], "yaw_rad": 0.0}]})
    with pytest.raises(ConfigError, match=r"scene.fixtures.1.position_m: fixture 'x' .* cuts the "
                                          r"cable's initial shape; valid:"):
        build_world(across, robot=False)


def _tree_files():
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    files = sorted((root / "trees").glob("**/*.yaml")) + sorted((root / "examples").glob("**/*.yaml"))
    return files or [None]


@pytest.mark.parametrize("path", _tree_files(), ids=lambda p: p.name if p else "none")
def test_every_tree_scene_compiles_and_steps_one_second(path):
    if path is None:
        pytest.skip("no tree files with scenes yet under trees/ or examples/")
    import yaml

    data = yaml.safe_load(path.read_text())
    if not isinstance(data, dict) or "scene" not in data:
        pytest.skip(f"{path.name} has no scene: section")
    scene = parse_scene(data["scene"] or {}, source=str(path))
    world = build_world(scene, robot=True)
    model, data_ = world.model, world.make_data()
    from sim.robot import robot_index

    idx = robot_index(model)
    data_.ctrl[idx.actuator_id] = data_.qpos[idx.qpos_adr]
    p0 = cable_vertices(world, data_)
    for _ in range(int(round(1.0 / model.opt.timestep))):
        mujoco.mj_step(model, data_)
    assert np.isfinite(data_.qpos).all() and int(data_.warning.number.sum()) == 0
    assert np.abs(cable_vertices(world, data_)[:2] - p0[:2]).max() < 1e-9


def test_cable_stays_seated_while_a_v_follows_away_along_it():
    from sim.cable import between_pads, v_pads_frames, v_pads_poses_w, v_pads_xml

    r = DLO_PRESETS["usb"].radius_m
    poses = v_pads_frames(np.array([0.2, -0.15, 0.03]), math.radians(30), r,
                          axis_yaw_rad=math.pi / 2)
    scene = parse_scene({
        "cable": {"preset": "usb", "length_m": 0.8},
        "clamp": {"position_m": [0.2, -0.5], "yaw_rad": math.pi / 2},
        "fixtures": [{"name": "c1", "position_m": [0.2, -0.3], "yaw_rad": math.pi / 2}],
    })
    world = build_world(scene, robot=False, extra_worldbody=v_pads_xml(poses))
    model, data = world.model, world.make_data()
    clip = world.clips["c1"]
    assert seated(clip, cable_vertices(world, data), r)  # lies in the aligned slot
    # raise the cable beyond the clip into the V (vertices with y > -0.25)
    verts = cable_vertices(world, data)
    adr = model.flex_vertadr[world.flex_id]
    for k in np.flatnonzero(verts[:, 1] > -0.25):
        body = model.flex_vertbodyid[adr + k]
        for j in range(model.njnt):
            if model.jnt_bodyid[j] == body and abs(data.xaxis[j][2]) == 1.0:
                data.qpos[model.jnt_qposadr[j]] += 0.03 * min(1.0, (verts[k, 1] + 0.25) / 0.1)
    mujoco.mj_forward(model, data)
    base = data.mocap_pos.copy()
    ts = model.opt.timestep
    n_settle, n_move = int(0.3 / ts), int(0.2 / 0.05 / ts)
    lost_clip = lost_v = 0
    for k in range(n_settle + n_move):
        data.mocap_pos[:] = base + [0.0, 0.05 * max(0, k - n_settle) * ts, 0.0]
        mujoco.mj_step(model, data)
        if k % 10 == 0:
            verts = cable_vertices(world, data)
            lost_clip += not seated(clip, verts, r)
            lost_v += not between_pads(verts, v_pads_poses_w(model, data), r)[0]
    assert np.isfinite(data.qpos).all()
    assert lost_clip == 0 and lost_v == 0, (lost_clip, lost_v)


def test_a_flap_clip_keeps_the_cable_under_1n_pulls_and_its_flaps_open_downwards_only():
    """entrance: flaps (V lead-in over two spring flaps): pressed in, the cable stays seated
    under 1 N sideways, up and along; the flap hinges are limited to 0 .. 90 deg (rad)."""
    world = _press_scene(entrance="flaps")
    model = world.model
    ranges = [model.jnt_range[j] for j in range(model.njnt)
              if "flap" in (mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or "")]
    assert len(ranges) == 2
    for r in ranges:
        assert r[0] == pytest.approx(0.0) and r[1] == pytest.approx(math.pi / 2)
    res = _press_and_pull(world)
    assert res["finite"] and not res["before"]
    assert all(res[k] for k in ("pressed", "released", "pull_sideways", "pull_up",
                                "pull_along")), res


def test_flap_hinges_are_the_same_with_and_without_the_robot():
    """The flaps' range (0 .. 90 deg) and spring preload (FLAP_PRELOAD_RAD) are radians in
    both worlds: the robot's MJCF compiles with angle="radian", and the clip's degrees were
    once read as radians there (preload 28.6 rad: 57x the closing torque, no 90 deg stop)."""
    from sim.fixtures import FLAP_PRELOAD_RAD

    scene = parse_scene({"fixtures": [{"name": "c1", "position_m": [0.45, 0.05],
                                       "entrance": "flaps", "height_m": 0.035}]})
    for robot in (False, True):
        model = build_world(scene, robot=robot).model
        flaps = [j for j in range(model.njnt)
                 if "flap" in (mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or "")]
        assert len(flaps) == 2, robot
        for j in flaps:
            assert model.jnt_range[j] == pytest.approx([0.0, math.pi / 2]), robot
            assert model.qpos_spring[model.jnt_qposadr[j]] == pytest.approx(-FLAP_PRELOAD_RAD)


def test_followed_after_seated_metric_counts_arc_length_gained_after_the_first_seating():
    """SimGroundTruth.metrics()['followed_after_seated_m']: None until a clip is seated with
    the cable between the pads; then max arc length between the pads - the first one."""
    from sim.backend import create

    scene = parse_scene({"cable": {"length_m": 0.6},
                         "fixtures": [{"name": "off", "position_m": [0.7, 0.3]}]})
    bundle = create(scene, tactile="placeholder", settle_s=0.0)
    gt = bundle.ground_truth
    state = {"seated": False, "arc": 0.0}
    gt.seated_in_fixture = lambda name: state["seated"]
    gt._between = lambda: (True, state["arc"])

    def observe(arc_m: float, seated_now: bool) -> None:
        state["arc"], state["seated"] = arc_m, seated_now
        gt._observe(0.0)

    observe(0.10, False)
    observe(0.12, False)
    assert gt.metrics()["followed_after_seated_m"] is None
    for arc in (0.30, 0.35, 0.32):  # 0.30 at the first seated cycle
        observe(arc, True)
    for arc in (0.50, 0.41):  # leaving the clip later does not reset it
        observe(arc, False)
    assert gt.metrics()["followed_after_seated_m"] == pytest.approx(0.50 - 0.30)
    assert gt.metrics()["ever_seated_fixtures"] == ["off"]


def test_flap_stiffness_option_sets_the_hinges_and_a_weak_clip_still_takes_a_pressed_cable():
    """fixtures[].flap_stiffness_nm_rad (N m/rad) is the flap hinges' stiffness (default
    FLAP_STIFFNESS_NM_RAD); a 2e-6 clip takes the cable under its own weight (a 2 cm
    segment weighs ~4 mN) and, since the hinge stops and not the springs hold a seated
    cable, still keeps it under the 1 N pulls (docs/scene.md)."""
    def flap_stiffness(world):
        m = world.model
        return [float(m.jnt_stiffness[j]) for j in range(m.njnt)
                if "flap" in (mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) or "")]

    assert flap_stiffness(_press_scene(entrance="flaps")) == pytest.approx(
        [fixtures_mod.FLAP_STIFFNESS_NM_RAD] * 2)
    world = _press_scene(entrance="flaps", flap_stiffness_nm_rad=2e-6)
    assert flap_stiffness(world) == pytest.approx([2e-6, 2e-6])
    res = _press_and_pull(world)
    assert res["finite"] and res["before"]
    assert all(res[k] for k in ("pressed", "released", "pull_sideways", "pull_up",
                                "pull_along")), res


@pytest.mark.parametrize("stiffness", [None, 3e-5])   # the default clip, the demo's
@pytest.mark.parametrize("direction", ["sideways", "up", "along"])
def test_a_seated_flap_clip_holds_a_1n_pull_in_each_direction_alone(direction, stiffness):
    """Each 1 N pull on its own (ramped up over 0.3 s, then held 1 s) keeps the cable
    seated (the negative control: test_a_pull_above_the_pull_out_force_releases_the_cable)."""
    force = {"sideways": (1.0, 0.0, 0.0), "up": (0.0, 0.0, 1.0), "along": (0.0, 1.0, 0.0)}
    extra = {} if stiffness is None else {"flap_stiffness_nm_rad": stiffness}
    res = _press_and_pull(_press_scene(entrance="flaps", **extra),
                          pulls=((direction, force[direction]),), ramp_s=0.3)
    assert res["finite"] and not res["before"] and res["released"], res
    assert res[direction], res


def test_a_pull_above_the_pull_out_force_releases_the_cable(monkeypatch):
    """Upwards the clip held every ramped pull up to 5 N (docs/scene.md) and 3 N here;
    what holds is the flaps' stop: flaps free to swing up (hinge range -90 .. 90 deg) let
    a 1 N upward pull take the cable out."""
    res = _press_and_pull(_press_scene(entrance="flaps"),
                          pulls=(("up_3n", (0.0, 0.0, 3.0)), ), ramp_s=0.3)
    assert res["released"] and res["up_3n"], res
    monkeypatch.setattr(fixtures_mod, "FLAP_RANGE_DEG", (-90.0, 90.0))
    res = _press_and_pull(_press_scene(entrance="flaps"),
                          pulls=(("up_1n", (0.0, 0.0, 1.0)), ), ramp_s=0.3)
    assert res["released"] and not res["up_1n"], res


def _insertion_force_n(world, max_force_n: float = 0.5, ramp_s: float = 2.5) -> float | None:
    """Ramp a downward force on the cable vertex nearest the clip (the cable lifted 1 cm
    and dropped on the flaps first); the force (N) at which it is first seated, or None."""
    model, data = world.model, world.make_data()
    for j in range(model.njnt):
        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE and model.jnt_axis[j][2] == 1.0:
            data.qpos[model.jnt_qposadr[j]] = 0.01
    mujoco.mj_forward(model, data)
    data.mocap_pos[0][2] = 0.2   # presser out of the way
    vert_body = model.flex_vertbodyid[model.flex_vertadr[world.flex_id]:][
        :model.flex_vertnum[world.flex_id]]
    clip, ts = world.clips["c1"], model.opt.timestep
    for _ in range(int(0.5 / ts)):
        mujoco.mj_step(model, data)
    if seated(clip, cable_vertices(world, data), 0.002):
        return 0.0
    for k in range(int(ramp_s / ts)):
        force = max_force_n * k * ts / ramp_s
        p = cable_vertices(world, data)
        i = int(np.argmin(np.linalg.norm(p[:, :2] - [0.2, -0.25], axis=1)))
        data.xfrc_applied[:] = 0
        data.xfrc_applied[vert_body[i], 2] = -force
        mujoco.mj_step(model, data)
        if seated(clip, cable_vertices(world, data), 0.002):
            return force
    return None


def test_the_flap_clip_takes_the_cable_at_about_0p2n_and_not_under_its_weight():
    """Insertion force of the default flap clip (docs/scene.md: 0.21 N): more than the
    cable's weight, far less than the 1 N it holds."""
    f = _insertion_force_n(_press_scene(entrance="flaps"))
    assert f is not None and 0.06 < f < 0.25, f
