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
    from skills.controller import controller_for

    b = grasped.bundle.backend
    ctl = controller_for(b)
    centre = ctl.grip_point_w.copy()
    gap = ctl.gap_m
    errors = {}
    for f_d in (1.0, 2.0, 3.0):
        samples = []
        for k in range(int(1.0 / b.control_period_s)):
            ctl.command_parallel(centre, gap, f_d)
            b.step()
            if k * b.control_period_s > 0.6:
                samples.append((pad_cable_normal_force_n(b.model, b.data, "index_gel"),
                                pad_cable_normal_force_n(b.model, b.data, "thumb_gel")))
        f = np.mean(samples, axis=0)
        errors[f_d] = (f - f_d) / f_d
        assert grasped.bundle.ground_truth.cable_between_pads()
    print("relative force errors (index, thumb):", errors)
    for f_d, err in errors.items():
        assert np.all(np.abs(err) <= 0.20), (f_d, err)
