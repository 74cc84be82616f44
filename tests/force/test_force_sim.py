"""Eq. (2) in sim: the measured pad-cable contact force tracks the commanded grip force."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from py_trees.common import Status

from tests.skills.simtree import TREES, run_tree


def pad_cable_normal_force_n(model, data, gel: str) -> float:
    """Sum of the normal contact forces (N) between geom ``gel`` and the cable flex."""
    gid = model.geom(gel).id
    total = 0.0
    f6 = np.zeros(6)
    for i in range(data.ncon):
        c = data.contact[i]
        geoms = (int(c.geom[0]), int(c.geom[1]))
        flexes = (int(c.flex[0]), int(c.flex[1]))
        if gid in geoms and max(flexes) >= 0:
            mujoco.mj_contactForce(model, data, i, f6)
            total += abs(f6[0])
    return total


@pytest.fixture(scope="module")
def grasped(tmp_path_factory):
    path = tmp_path_factory.mktemp("force") / "grasp.yaml"
    text = (TREES / "follow_while_holding.yaml").read_text()
    path.write_text(text.split("    - skill: ParallelToV")[0])
    ep = run_tree(path, seed=0, max_sim_s=20.0)
    assert ep.status == Status.SUCCESS, ep.root.tip().feedback_message
    return ep


def test_grip_force_tracks_the_command_within_20_percent(grasped):
    # up to what the servos can give: with the hardware driver's Goal Current (350 mA ->
    # 0.182 N m, routing/hand_servo.py) the index's joint "1" saturates at about 1.45 N in
    # this grasp (measured 0.51 / 1.00 / 1.43 N index for 0.5 / 1 / 1.5 N commanded)
    from sim.robot import HAND_TORQUE_LIMIT_NM, robot_index
    from skills.controller import controller_for

    b = grasped.bundle.backend
    ctl = controller_for(b)
    centre = ctl.grip_point_w.copy()
    gap = ctl.gap_m
    hand_act = robot_index(b.model).actuator_id[6:]
    errors, forces, tau_max = {}, {}, {}
    for f_d in (0.5, 1.0, 1.5, 3.0):
        samples, taus = [], []
        for k in range(int(1.0 / b.control_period_s)):
            ctl.command_parallel(centre, gap, f_d)
            b.step()
            if k * b.control_period_s > 0.6:
                samples.append((pad_cable_normal_force_n(b.model, b.data, "index_gel"),
                                pad_cable_normal_force_n(b.model, b.data, "thumb_gel")))
                taus.append(np.abs(b.data.actuator_force[hand_act]).max())
        f = np.mean(samples, axis=0)
        forces[f_d], errors[f_d], tau_max[f_d] = f, (f - f_d) / f_d, max(taus)
        assert grasped.bundle.ground_truth.cable_between_pads()
    print("relative force errors (index, thumb):", errors, "largest servo torque:", tau_max)
    for f_d in (0.5, 1.0, 1.5):
        assert np.all(np.abs(errors[f_d]) <= 0.20), (f_d, errors[f_d])
    # 3 N asks for more than the current cap: a servo saturates, the force stops growing
    assert tau_max[3.0] == pytest.approx(HAND_TORQUE_LIMIT_NM, rel=1e-3)
    assert tau_max[1.0] < HAND_TORQUE_LIMIT_NM
    assert forces[3.0][0] < 0.6 * 3.0
