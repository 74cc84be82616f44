"""Eq. (2) of the paper on synthetic Jacobians: offsets, torque scaling, clipping, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from routing.errors import ConfigError
from routing.force import force_offset_rad, grip_forces_n, grip_joint_targets

RNG = np.random.default_rng(0)


def test_offset_is_kp_inverse_jt_f():
    jac = RNG.normal(scale=0.05, size=(3, 4))
    force = np.array([0.5, -1.0, 2.0])
    offset, scaled = force_offset_rad(jac, force, kp_nm_per_rad=2.0, torque_limit_nm=10.0)
    assert not scaled
    np.testing.assert_allclose(2.0 * offset, jac.T @ force, atol=1e-12)


def test_offset_scaled_to_torque_limit_keeps_direction():
    jac = np.eye(3, 4) * 0.1
    force = np.array([10.0, 5.0, 0.0])  # tau = (1.0, 0.5, 0, 0) N m
    offset, scaled = force_offset_rad(jac, force, kp_nm_per_rad=2.0, torque_limit_nm=0.4)
    assert scaled
    tau = 2.0 * offset
    assert np.max(np.abs(tau)) == pytest.approx(0.4)
    assert tau[1] / tau[0] == pytest.approx(0.5)


def test_grip_forces_point_at_each_other():
    f_i, f_t = grip_forces_n(np.zeros(3), np.array([0.0, 0.02, 0.0]), 2.0)
    np.testing.assert_allclose(f_i, [0, 2.0, 0])
    np.testing.assert_allclose(f_t, [0, -2.0, 0])
    f_i, f_t = grip_forces_n(np.zeros(3), np.zeros(3), 2.0)
    assert not f_i.any() and not f_t.any()


def test_grip_joint_targets_clips_to_limits_and_reports():
    jac = np.eye(3, 4) * 0.05
    lo, hi = -np.ones(8) * 0.2, np.ones(8) * 0.2
    cmd = grip_joint_targets(np.full(4, 0.19), np.zeros(4), jac, jac, np.zeros(3),
                             np.array([0.03, 0, 0]), f_grip_n=3.0, kp_nm_per_rad=1.0,
                             torque_limit_nm=1.0, lower_rad=lo, upper_rad=hi)
    q = np.concatenate([cmd.q_index_rad, cmd.q_thumb_rad])
    assert np.all(q >= lo) and np.all(q <= hi)
    assert cmd.joint_limited
    assert cmd.q_index_rad[0] == pytest.approx(0.2)
    assert cmd.q_thumb_rad[0] == pytest.approx(-0.15)  # 0 - 0.05 * 3 / 1


@pytest.mark.parametrize("kwargs, field", [
    ({"f_grip_n": -1.0}, "f_grip_n"),
    ({"f_grip_n": float("nan")}, "f_grip_n"),
    ({"jac_index": np.zeros((4, 3))}, "jac_index"),
    ({"q_thumb_t_rad": np.array([0, 0, np.nan, 0])}, "q_thumb_t_rad"),
])
def test_bad_input_names_the_field(kwargs, field):
    args = dict(q_index_t_rad=np.zeros(4), q_thumb_t_rad=np.zeros(4), jac_index=np.eye(3, 4),
                jac_thumb=np.eye(3, 4), p_index=np.zeros(3), p_thumb=np.ones(3), f_grip_n=1.0,
                kp_nm_per_rad=1.0, torque_limit_nm=1.0, lower_rad=-np.ones(8),
                upper_rad=np.ones(8))
    args.update(kwargs)
    with pytest.raises(ConfigError, match=field):
        grip_joint_targets(**args)
