"""The robot MJCF (sim/models/fanuc_leaphand): kinematics vs pinocchio and the authors' URDF,
gel pads, actuation, and a 1 s hold at home."""

from __future__ import annotations

import subprocess
import sys

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from routing.errors import ModelError
from sim import robot
from sim.robot import (
    ACTUATOR_NAMES,
    GEL_GEOM_NAMES,
    GEL_SIZE_M,
    GEL_THICKNESS_M,
    HAND_JOINT_NAMES,
    HAND_KP_NM_PER_RAD,
    HAND_KV_NM_S_PER_RAD,
    HAND_TORQUE_LIMIT_NM,
    HOME_Q_RAD,
    ROBOT_JOINT_NAMES,
    ROBOT_XML,
    SCENE_XML,
    SITE_NAMES,
)

FRAMES = SITE_NAMES  # palm_lower, finger0_tip_center, thumb_tip_center
LOCKED_URDF_JOINTS = ("4", "5", "6", "7", "8", "9", "10", "11")  # middle and ring fingers


@pytest.fixture(scope="module")
def mj_model() -> mujoco.MjModel:
    return robot.load_model(ROBOT_XML)


@pytest.fixture(scope="module")
def scene_model() -> mujoco.MjModel:
    return robot.load_model(SCENE_XML)


@pytest.fixture(scope="module")
def pin_model() -> pin.Model:
    return pin.buildModelFromMJCF(str(ROBOT_XML))


@pytest.fixture(scope="module")
def urdf_model(reference_urdf) -> pin.Model:
    full = pin.buildModelFromUrdf(str(reference_urdf))
    lock = [full.getJointId(n) for n in LOCKED_URDF_JOINTS]
    return pin.buildReducedModel(full, lock, pin.neutral(full))


def _pin_q(model: pin.Model, q_rad: np.ndarray) -> np.ndarray:
    """ROBOT_JOINT_NAMES-ordered q -> the pinocchio model's configuration vector."""
    out = pin.neutral(model)
    for name, value in zip(ROBOT_JOINT_NAMES, q_rad, strict=True):
        out[model.joints[model.getJointId(name)].idx_q] = value
    return out


def _random_configs(model: mujoco.MjModel, n: int, seed: int = 0) -> np.ndarray:
    idx = robot.robot_index(model)
    lo, hi = model.jnt_range[idx.joint_id].T
    return np.random.default_rng(seed).uniform(lo, hi, size=(n, len(lo)))


def _mj_site_poses(model, data, q_rad) -> dict[str, np.ndarray]:
    idx = robot.robot_index(model)
    data.qpos[idx.qpos_adr] = q_rad
    mujoco.mj_kinematics(model, data)
    poses = {}
    for name, sid in zip(SITE_NAMES, idx.site_id, strict=True):
        pose = np.eye(4)
        pose[:3, :3] = data.site_xmat[sid].reshape(3, 3)
        pose[:3, 3] = data.site_xpos[sid]
        poses[name] = pose
    return poses


def _pin_frame_poses(model: pin.Model, q_rad: np.ndarray) -> dict[str, np.ndarray]:
    data = model.createData()
    pin.framesForwardKinematics(model, data, _pin_q(model, q_rad))
    return {f: data.oMf[model.getFrameId(f)].homogeneous for f in FRAMES}


def _rot_angle_rad(r_a: np.ndarray, r_b: np.ndarray) -> float:
    return float(np.linalg.norm(pin.log3(r_a.T @ r_b)))


# --------------------------------------------------------------------------- structure


def test_mujoco_model_has_the_14_named_joints_actuators_and_sites(mj_model):
    assert mj_model.nq == 14 and mj_model.nv == 14 and mj_model.nu == 14
    names = tuple(mj_model.joint(i).name for i in range(mj_model.njnt))
    assert names == ROBOT_JOINT_NAMES
    assert tuple(mj_model.actuator(i).name for i in range(mj_model.nu)) == ACTUATOR_NAMES
    idx = robot.robot_index(mj_model)
    # actuator i drives joint i, its target range is the joint range
    assert np.array_equal(mj_model.actuator_trnid[idx.actuator_id, 0], idx.joint_id)
    assert np.allclose(mj_model.actuator_ctrlrange[idx.actuator_id],
                       mj_model.jnt_range[idx.joint_id], rtol=0, atol=1e-12)
    assert all(mj_model.site(s).id >= 0 for s in SITE_NAMES)


def test_pinocchio_builds_the_same_14_joints_from_the_mjcf(pin_model):
    assert pin_model.nq == 14 and pin_model.nv == 14
    assert tuple(pin_model.names)[1:] == ROBOT_JOINT_NAMES
    for f in FRAMES:
        assert pin_model.existFrame(f), f
    # inertias are parsed from the same <inertial> elements
    total_kg = sum(inertia.mass for inertia in pin_model.inertias)
    mj = robot.load_model()
    assert total_kg == pytest.approx(float(mj.body_subtreemass[0]), abs=1e-9)


def test_joint_limits_are_the_urdf_limits(reference_urdf, pin_model, urdf_model):
    limits = robot.joint_limits()
    q_u = [urdf_model.joints[urdf_model.getJointId(n)].idx_q for n in ROBOT_JOINT_NAMES]
    assert np.allclose(limits.lower_rad, urdf_model.lowerPositionLimit[q_u], atol=1e-12)
    assert np.allclose(limits.upper_rad, urdf_model.upperPositionLimit[q_u], atol=1e-12)
    q_p = [pin_model.joints[pin_model.getJointId(n)].idx_q for n in ROBOT_JOINT_NAMES]
    assert np.allclose(pin_model.lowerPositionLimit[q_p], limits.lower_rad, atol=1e-12)
    assert np.allclose(pin_model.upperPositionLimit[q_p], limits.upper_rad, atol=1e-12)
    # arm torque limits = URDF efforts; hand = the Dynamixel current limit, below URDF's 0.95
    u_eff = urdf_model.effortLimit[[urdf_model.joints[urdf_model.getJointId(n)].idx_v
                                    for n in ROBOT_JOINT_NAMES]]
    assert np.allclose(limits.torque_nm[:6], u_eff[:6], rtol=1e-4)
    assert np.allclose(limits.torque_nm[6:], HAND_TORQUE_LIMIT_NM)
    assert np.all(limits.torque_nm[6:] < u_eff[6:])
    assert limits.names == ROBOT_JOINT_NAMES
    # pinocchio reads the same torque limits (joint actuatorfrcrange) as effortLimit
    v_p = [pin_model.joints[pin_model.getJointId(n)].idx_v for n in ROBOT_JOINT_NAMES]
    assert np.allclose(pin_model.effortLimit[v_p], limits.torque_nm, atol=1e-12)


def test_home_keyframe_is_the_papers_initial_configuration(mj_model, pin_model):
    key = mj_model.key(robot.HOME_KEY)
    assert np.allclose(key.qpos, HOME_Q_RAD, atol=1e-9)
    assert np.allclose(key.ctrl, HOME_Q_RAD, atol=1e-9)
    # pinocchio reads the keyframe as a reference configuration (for the IK)
    home_pin = pin_model.referenceConfigurations[robot.HOME_KEY]
    assert np.allclose(home_pin, _pin_q(pin_model, HOME_Q_RAD), atol=1e-9)
    limits = robot.joint_limits(mj_model)
    assert np.all(HOME_Q_RAD >= limits.lower_rad) and np.all(HOME_Q_RAD <= limits.upper_rad)


# --------------------------------------------------------------------------- kinematics


def test_mujoco_and_pinocchio_frames_agree_on_100_random_configs(mj_model, pin_model):
    data = mujoco.MjData(mj_model)
    worst_pos, worst_rot = 0.0, 0.0
    for q in _random_configs(mj_model, 100):
        mj = _mj_site_poses(mj_model, data, q)
        pn = _pin_frame_poses(pin_model, q)
        for f in FRAMES:
            worst_pos = max(worst_pos, float(np.abs(mj[f][:3, 3] - pn[f][:3, 3]).max()))
            worst_rot = max(worst_rot, float(np.abs(mj[f][:3, :3] - pn[f][:3, :3]).max()))
    assert worst_pos < 1e-9, worst_pos
    assert worst_rot < 1e-9, worst_rot


def test_frames_match_the_authors_urdf_on_100_random_configs(mj_model, urdf_model):
    data = mujoco.MjData(mj_model)
    worst_m, worst_rad = 0.0, 0.0
    for q in _random_configs(mj_model, 100, seed=1):
        mj = _mj_site_poses(mj_model, data, q)
        ur = _pin_frame_poses(urdf_model, q)
        for f in FRAMES:
            worst_m = max(worst_m, float(np.linalg.norm(mj[f][:3, 3] - ur[f][:3, 3])))
            worst_rad = max(worst_rad, _rot_angle_rad(mj[f][:3, :3], ur[f][:3, :3]))
    assert worst_m < 0.5e-3, worst_m
    assert worst_rad < np.deg2rad(0.5), worst_rad


def test_home_tip_poses_in_world(mj_model):
    """Where the tips are at home (the table is placed from these numbers; README)."""
    data = mujoco.MjData(mj_model)
    poses = _mj_site_poses(mj_model, data, HOME_Q_RAD)
    assert np.allclose(poses["palm_lower"][:3, 3], [0.530, 0.025, 0.647], atol=1e-3)
    assert np.allclose(poses["palm_lower"][:3, :3], np.eye(3), atol=1e-9)
    assert np.allclose(poses["finger0_tip_center"][:3, 3], [0.4948, 0.0228, 0.4998], atol=2e-4)
    assert np.allclose(poses["thumb_tip_center"][:3, 3], [0.4935, 0.0237, 0.5006], atol=2e-4)


# --------------------------------------------------------------------------- gel pads


def _gel_corners_in_sensor(model, data, gel: str, site: str) -> np.ndarray:
    g, s = model.geom(gel).id, model.site(site).id
    half = model.geom_size[g]
    signs = np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)])
    corners_w = data.geom_xpos[g] + (signs * half) @ data.geom_xmat[g].reshape(3, 3).T
    r_ws = data.site_xmat[s].reshape(3, 3)
    return (corners_w - data.site_xpos[s]) @ r_ws


@pytest.mark.parametrize("gel,site", [("index_gel", "finger0_tip_center"),
                                      ("thumb_gel", "thumb_tip_center")])
def test_gel_pad_lies_under_the_sensor_frame(mj_model, gel, site):
    """18.6 mm along y, 14.3 mm along x, surface at z = 0, gel body at z < 0."""
    data = mujoco.MjData(mj_model)
    _mj_site_poses(mj_model, data, HOME_Q_RAD)
    assert mj_model.geom_type[mj_model.geom(gel).id] == mujoco.mjtGeom.mjGEOM_BOX
    c = _gel_corners_in_sensor(mj_model, data, gel, site)
    assert np.allclose([c[:, 0].min(), c[:, 0].max()], [-GEL_SIZE_M[0] / 2, GEL_SIZE_M[0] / 2])
    assert np.allclose([c[:, 1].min(), c[:, 1].max()], [-GEL_SIZE_M[1] / 2, GEL_SIZE_M[1] / 2])
    assert np.allclose([c[:, 2].min(), c[:, 2].max()], [-GEL_THICKNESS_M, 0.0], atol=1e-12)


def test_sensor_z_axes_point_out_of_the_gel_towards_the_other_finger(mj_model):
    """At home the pads face each other: each frame sees the other at small positive z."""
    data = mujoco.MjData(mj_model)
    poses = _mj_site_poses(mj_model, data, HOME_Q_RAD)
    idx_w, thb_w = poses["finger0_tip_center"], poses["thumb_tip_center"]
    thb_in_idx = np.linalg.inv(idx_w) @ thb_w
    idx_in_thb = np.linalg.inv(thb_w) @ idx_w
    assert 0.0 < thb_in_idx[2, 3] < 3e-3 and 0.0 < idx_in_thb[2, 3] < 3e-3
    assert idx_w[:3, 2] @ thb_w[:3, 2] < -0.99  # antiparallel normals
    # the fingertip body (joint 3 axis) is behind the gel, at negative z
    tip_body_in_sensor = np.linalg.inv(idx_w) @ np.r_[data.xpos[mj_model.body("fingertip").id], 1]
    assert tip_body_in_sensor[2] < -0.01


def test_collision_filter_gels_touch_gels_and_world_robot_links_do_not_self_collide(mj_model):
    def collide(a: int, b: int) -> bool:
        ct, ca = mj_model.geom_contype, mj_model.geom_conaffinity
        return bool((ct[a] & ca[b]) or (ct[b] & ca[a]))

    gels = [mj_model.geom(n).id for n in GEL_GEOM_NAMES]
    robot_geoms = [g for g in range(mj_model.ngeom) if g not in gels
                   and (mj_model.geom_contype[g] or mj_model.geom_conaffinity[g])]
    assert len(robot_geoms) > 20
    world_default = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><geom size='1'/></worldbody></mujoco>")
    w_ct, w_ca = int(world_default.geom_contype[0]), int(world_default.geom_conaffinity[0])
    assert collide(gels[0], gels[1])
    for g in gels + robot_geoms:
        assert (mj_model.geom_contype[g] & w_ca) or (w_ct & mj_model.geom_conaffinity[g])
    for a in robot_geoms:
        assert not collide(a, gels[0]) and not collide(a, gels[1])
        assert not any(collide(a, b) for b in robot_geoms)


# --------------------------------------------------------------------------- actuation


def test_hand_actuators_are_the_dynamixel_pd_law_and_saturate(mj_model):
    idx = robot.robot_index(mj_model)
    data = mujoco.MjData(mj_model)
    mujoco.mj_resetDataKeyframe(mj_model, data, mj_model.key(robot.HOME_KEY).id)
    hand = idx.actuator_id[6:]
    dq = np.array([0.02, -0.03, 0.05, -0.01, 0.04, 0.0, -0.02, 0.03])  # small errors
    qdot = np.array([0.1, -0.2, 0.0, 0.3, 0.0, 0.1, -0.1, 0.2])
    data.ctrl[hand] = HOME_Q_RAD[6:] + dq
    data.qvel[idx.dof_adr[6:]] = qdot
    mujoco.mj_forward(mj_model, data)
    kp = np.array(robot.HAND_KP_PER_JOINT_NM_PER_RAD)
    kv = np.array(robot.HAND_KV_PER_JOINT_NM_S_PER_RAD)
    expected = kp * dq - kv * qdot
    assert np.allclose(data.actuator_force[hand], expected, atol=1e-9)
    # large errors: torque clipped at the current limit, both signs
    data.qvel[:] = 0.0
    data.ctrl[hand] = HOME_Q_RAD[6:] + np.array([0.5, -0.5] * 4)
    mujoco.mj_forward(mj_model, data)
    assert np.allclose(data.actuator_force[hand], [HAND_TORQUE_LIMIT_NM, -HAND_TORQUE_LIMIT_NM] * 4)
    # the arm saturates at the URDF effort
    data.ctrl[idx.actuator_id[5]] = HOME_Q_RAD[5] + 0.1
    mujoco.mj_forward(mj_model, data)
    assert data.actuator_force[idx.actuator_id[5]] == pytest.approx(6.861, abs=1e-3)


def test_hand_gains_in_the_mjcf_are_the_exported_constants(mj_model):
    idx = robot.robot_index(mj_model)
    for a, name in zip(idx.actuator_id[6:], robot.HAND_JOINT_NAMES, strict=True):
        scale = 0.75 if name == "0" else 1.0  # the side-to-side joint, as the LEAP API
        assert mj_model.actuator_gainprm[a, 0] == pytest.approx(scale * HAND_KP_NM_PER_RAD, rel=1e-6)
        assert mj_model.actuator_biasprm[a, 1] == pytest.approx(-scale * HAND_KP_NM_PER_RAD, rel=1e-6)
        assert mj_model.actuator_biasprm[a, 2] == pytest.approx(-scale * HAND_KV_NM_S_PER_RAD, rel=1e-6)
    for a, kp in zip(idx.actuator_id[:6], robot.ARM_KP_NM_PER_RAD, strict=True):
        assert mj_model.actuator_gainprm[a, 0] == pytest.approx(kp)


def test_hand_servo_is_the_hardware_drivers():
    """One source: the sim's kp and torque cap are what the LEAP driver's registers make."""
    from routing.hardware.leap_hand import LeapHandSettings

    s = LeapHandSettings()
    assert HAND_KP_NM_PER_RAD == pytest.approx(s.kp_nm_per_rad()) == pytest.approx(1.589, abs=1e-3)
    for name, kp in zip(robot.HAND_JOINT_NAMES, robot.HAND_KP_PER_JOINT_NM_PER_RAD, strict=True):
        assert kp == pytest.approx(s.kp_nm_per_rad(int(name)))
    side = robot.HAND_JOINT_NAMES.index("0")
    assert robot.HAND_KP_PER_JOINT_NM_PER_RAD[side] == pytest.approx(1.192, abs=1e-3)
    assert HAND_TORQUE_LIMIT_NM == pytest.approx(s.torque_limit_nm()) == pytest.approx(0.182)
    assert s.side_ids == (0, 4, 8) and s.kp == 600 and s.goal_current_ma == 350


def _warnings(data) -> dict[str, int]:
    return {mujoco.mjtWarning(i).name: int(w.number) for i, w in enumerate(data.warning)
            if w.number}


def test_scene_holds_home_for_1s_without_warnings(scene_model):
    m = scene_model
    data = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, data, m.key(robot.HOME_KEY).id)
    idx = robot.robot_index(m)
    mujoco.mj_forward(m, data)
    tips0 = data.site_xpos[idx.site_id].copy()
    dev = np.zeros(14)
    for _ in range(int(round(1.0 / m.opt.timestep))):
        mujoco.mj_step(m, data)
        dev = np.maximum(dev, np.abs(data.qpos[idx.qpos_adr] - HOME_Q_RAD))
    assert not _warnings(data), _warnings(data)
    assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))
    assert data.time == pytest.approx(1.0)
    assert dev[:6].max() < 1e-3, dev[:6]
    assert dev[6:].max() < 3e-3, dev[6:]
    tip_drift_m = np.linalg.norm(data.site_xpos[idx.site_id] - tips0, axis=1)
    assert tip_drift_m.max() < 1e-4, tip_drift_m


def test_arm_holds_the_hand_within_0_1_mm_under_a_5_n_push(scene_model):
    m = scene_model
    data = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, data, m.key(robot.HOME_KEY).id)
    mujoco.mj_forward(m, data)
    palm = m.site("palm_lower").id
    p0 = data.site_xpos[palm].copy()
    worst = 0.0
    for direction in np.eye(3):
        mujoco.mj_resetDataKeyframe(m, data, m.key(robot.HOME_KEY).id)
        data.xfrc_applied[m.body("palm").id, :3] = 5.0 * direction
        for _ in range(500):
            mujoco.mj_step(m, data)
        worst = max(worst, float(np.linalg.norm(data.site_xpos[palm] - p0)))
    assert worst < 1e-4, worst


def test_papers_force_control_law_gives_the_commanded_gripping_force(scene_model):
    """q_d = q + kp^-1 J^T F_d on both fingers: the gels touch and press with ~F_d."""
    m = scene_model
    data = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, data, m.key(robot.HOME_KEY).id)
    mujoco.mj_forward(m, data)
    idx = robot.robot_index(m)
    force_n = 1.0
    ctrl = HOME_Q_RAD.copy()
    for site, cols in (("finger0_tip_center", slice(6, 10)), ("thumb_tip_center", slice(10, 14))):
        jac = np.zeros((3, m.nv))
        mujoco.mj_jacSite(m, data, jac, None, m.site(site).id)
        normal_w = data.site(site).xmat.reshape(3, 3)[:, 2]
        ctrl[cols] += jac[:, idx.dof_adr[cols]].T @ (force_n * normal_w) / HAND_KP_NM_PER_RAD
    data.ctrl[idx.actuator_id] = ctrl
    for _ in range(600):
        mujoco.mj_step(m, data)
    gel_ids = set(idx.gel_geom_id.tolist())
    normal_sum = 0.0
    for c in range(data.ncon):
        con = data.contact[c]
        if {int(con.geom1), int(con.geom2)} == gel_ids:
            f6 = np.zeros(6)
            mujoco.mj_contactForce(m, data, c, f6)
            normal_sum += f6[0]
    assert normal_sum == pytest.approx(force_n, rel=0.1)
    assert not _warnings(data)


def test_load_model_and_robot_index_report_bad_input(tmp_path, mj_model):
    with pytest.raises(ModelError, match="not found"):
        robot.load_model(tmp_path / "missing.xml")
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body><joint/></body></worldbody>")
    with pytest.raises(ModelError, match="bad.xml"):
        robot.load_model(bad)
    no_robot = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body><joint name='j'/><geom size='0.1'/></body></worldbody></mujoco>")
    with pytest.raises(ModelError, match=r"no joint 'joint_1'.*valid: j"):
        robot.robot_index(no_robot)


def test_importing_sim_robot_does_not_import_mujoco(repo_root):
    """The hardware backend imports sim.robot for ROBOT_XML and constants only."""
    code = ("import sys; import sim.robot as r; assert r.ROBOT_XML.is_file(); "
            "assert 'mujoco' not in sys.modules, 'mujoco imported'")
    done = subprocess.run([sys.executable, "-c", code], cwd=repo_root, capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0, done.stderr


def test_hand_joint_names_reexported_from_backend():
    from routing import backend

    assert robot.HAND_JOINT_NAMES == backend.HAND_JOINT_NAMES == HAND_JOINT_NAMES
    assert robot.ROBOT_JOINT_NAMES == backend.ROBOT_JOINT_NAMES
    assert robot.TIP_FRAMES == backend.TIP_FRAMES
