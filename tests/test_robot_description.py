"""The robot's description (routing/robot_description.py): one home for names and the home pose."""

from __future__ import annotations

import numpy as np
import pytest

from routing import backend
from routing import robot_description as rd
from routing.app import robot_model_path
from routing.errors import ModelError
from routing.ik.experiments import INITIAL_Q_RAD


def test_the_home_pose_is_the_model_keyframe():
    q = rd.home_q_rad(robot_model_path())
    assert q.shape == (14,)
    np.testing.assert_array_equal(q[:6], [0, 0, 0, 0, -np.pi / 2, 0])
    np.testing.assert_allclose(q, rd.HOME_Q_RAD, atol=1e-9)
    np.testing.assert_array_equal(INITIAL_Q_RAD, rd.HOME_Q_RAD)
    assert INITIAL_Q_RAD.flags.writeable and not rd.HOME_Q_RAD.flags.writeable


def test_the_backend_and_the_sim_re_export_the_same_names():
    from sim import robot

    for name in ("ROBOT_JOINT_NAMES", "HAND_FRAME", "TIP_FRAMES", "TACTILE_SHAPE", "HAND_KP_NM_PER_RAD"):
        assert getattr(backend, name) is getattr(rd, name)
    for name in ("GEL_SIZE_M", "GEL_THICKNESS_M", "HOME_Q_RAD", "HOME_KEY", "ROBOT_JOINT_NAMES"):
        assert getattr(robot, name) is getattr(rd, name)


def test_a_bad_keyframe_is_a_clear_error(tmp_path):
    p = tmp_path / "robot.xml"
    p.write_text('<mujoco><keyframe><key name="home" qpos="0 1 2"/></keyframe></mujoco>')
    with pytest.raises(ModelError, match=r"keyframe 'home': expected 14 qpos values"):
        rd.home_q_rad(p)
    with pytest.raises(ModelError, match="no keyframe named 'rest'"):
        rd.home_q_rad(p, "rest")
    with pytest.raises(ModelError, match="cannot read the robot MJCF"):
        rd.home_q_rad(tmp_path / "missing.xml")
