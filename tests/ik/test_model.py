"""The kinematics loader: project MJCF, reference URDF, joint orders, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from routing.backend import ROBOT_JOINT_NAMES
from routing.errors import ModelError
from routing.ik import RobotKinematics, TipPoseInWorld, default_model_path, solve
from routing.ik.experiments import INITIAL_Q_RAD


def test_default_is_the_project_mjcf(repo_root):
    """The default model is the one the application layer registers (tests/conftest.py composes)."""
    path = default_model_path()
    assert path == repo_root / "sim" / "models" / "fanuc_leaphand" / "fanuc_leaphand.xml"
    kin = RobotKinematics()
    assert kin.joint_names == ROBOT_JOINT_NAMES and kin.nq == 14
    assert np.all(kin.lower_rad < kin.upper_rad)


def test_mjcf_and_reference_urdf_agree(reference_urdf):
    mjcf, urdf = RobotKinematics(), RobotKinematics(reference_urdf)
    np.testing.assert_array_equal(mjcf.lower_rad, urdf.lower_rad)
    np.testing.assert_array_equal(mjcf.upper_rad, urdf.upper_rad)
    rng = np.random.default_rng(0)
    for q in [INITIAL_Q_RAD, *rng.uniform(urdf.lower_rad, urdf.upper_rad, size=(5, 14))]:
        a, b = mjcf.fk(q), urdf.fk(q)
        for frame in a:
            np.testing.assert_allclose(a[frame], b[frame], atol=1e-9)


def test_other_joint_order_is_honoured():
    """Joint vectors follow joint_names, whatever the model's internal order."""
    order = ROBOT_JOINT_NAMES[10:] + ROBOT_JOINT_NAMES[:10]  # thumb first
    kin, ref = RobotKinematics(joint_names=order), RobotKinematics()
    perm = [ROBOT_JOINT_NAMES.index(n) for n in order]
    q = INITIAL_Q_RAD[perm]
    for frame, T in kin.fk(q).items():
        np.testing.assert_allclose(T, ref.fk(INITIAL_Q_RAD)[frame], atol=1e-12)
    np.testing.assert_array_equal(kin.lower_rad, ref.lower_rad[perm])
    target = ref.fk(INITIAL_Q_RAD)["finger0_tip_center"]
    target[:3, 3] += [0.0, 0.01, 0.0]
    res = solve(kin, q, [TipPoseInWorld("index", target, np.ones(6))])
    res_ref = solve(ref, INITIAL_Q_RAD, [TipPoseInWorld("index", target, np.ones(6))])
    np.testing.assert_allclose(res.q_rad, res_ref.q_rad[perm], atol=1e-9)


def test_bad_model_inputs(tmp_path):
    with pytest.raises(ModelError, match="robot model file not found"):
        RobotKinematics(tmp_path / "nope.xml")
    bad = tmp_path / "robot.obj"
    bad.write_text("x")
    with pytest.raises(ModelError, match=r"unknown robot model type '\.obj'; valid: \.urdf"):
        RobotKinematics(bad)
    with pytest.raises(ModelError, match=r"joint_names \['joint_9'\] not in the model.*joint_1"):
        RobotKinematics(joint_names=("joint_9",))
    broken = tmp_path / "broken.urdf"
    broken.write_text("<robot name='x'><link name='a'/>")
    with pytest.raises(ModelError, match="pinocchio cannot load this model"):
        RobotKinematics(broken)


def test_frame_lookup_and_fk_input():
    kin = RobotKinematics()
    with pytest.raises(ModelError, match=r"frame: unknown frame 'tip9'.*palm_lower"):
        kin.frame_id("tip9")
    with pytest.raises(ModelError, match=r"q_rad: expected shape \(14,\)"):
        kin.fk(np.zeros(3))
    T = kin.frame_pose(INITIAL_Q_RAD, "finger0_tip_center", relative_to="palm_lower")
    W = kin.fk(INITIAL_Q_RAD)
    np.testing.assert_allclose(T, np.linalg.inv(W["palm_lower"]) @ W["finger0_tip_center"])


def test_ik_imports_neither_mujoco_nor_sim():
    import subprocess
    import sys

    model = default_model_path()  # the project MJCF, given as a path: the IK never looks for it
    code = ("import sys, routing.ik, routing.ik.bench, routing.ik.experiments; "
            f"from routing.ik import RobotKinematics; RobotKinematics({str(model)!r}); "
            "bad = [m for m in sys.modules if m == 'mujoco' or m == 'sim' or m.startswith('sim.')]; "
            "print(bad)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


def test_without_a_registered_model_the_default_is_the_reference_urdf_or_a_clear_error(monkeypatch):
    from routing import robot_description as rd
    from routing.errors import ModelError

    monkeypatch.setattr(rd, "_default_model_path", None)
    ref = rd.reference_urdf_path()
    if ref is not None:
        assert default_model_path() == ref
    else:
        with pytest.raises(ModelError, match="no robot model found"):
            default_model_path()
