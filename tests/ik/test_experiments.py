"""The paper's two IK experiments (Sec. IV-A) on the project model."""

from __future__ import annotations

import numpy as np
import pytest

from routing.errors import IKError
from routing.ik import RobotKinematics
from routing.ik.experiments import (
    AUTHORS_BOUND_OVERRIDES,
    INITIAL_Q_RAD,
    global_rotation_steps,
    run_experiment,
    v_shape_steps,
)


@pytest.fixture(scope="module")
def kin() -> RobotKinematics:
    return RobotKinematics()


@pytest.fixture(scope="module")
def runs(kin):
    return {(t, m): run_experiment(kin, t, m) for t in ("global_rotation", "v_shape_rotation")
            for m in ("fast", "slsqp", "dls")}


@pytest.mark.parametrize("method", ["fast", "slsqp"])
def test_v_shape_reaches_45_of_50_deg_with_tips_together(runs, method):
    run = runs[("v_shape_rotation", method)]
    assert run.grip_angle_deg[-1] >= 45.0, run.grip_angle_deg
    # every step within 3 deg of the request, increasing
    np.testing.assert_allclose(run.grip_angle_deg, [10, 20, 30, 40, 50], atol=3.0)
    assert np.all(np.diff(run.grip_angle_deg) > 5.0)
    assert max(run.relative_tip_error_m) < 1e-3, run.relative_tip_error_m


@pytest.mark.parametrize("task", ["global_rotation", "v_shape_rotation"])
def test_sqp_not_worse_than_dls(runs, task):
    sqp = np.array(runs[(task, "slsqp")].weighted_error)
    dls = np.array(runs[(task, "dls")].weighted_error)
    assert np.all(sqp <= dls + 1e-6), (sqp, dls)


def test_dls_clearly_worse_on_global_rotation(runs):
    """The paper's point: DLS with clipping gets stuck at the finger bounds."""
    sqp = np.array(runs[("global_rotation", "slsqp")].weighted_error)
    dls = np.array(runs[("global_rotation", "dls")].weighted_error)
    assert np.all(dls > 2.0 * sqp)


@pytest.mark.parametrize("task", ["global_rotation", "v_shape_rotation"])
def test_fast_reaches_sqp_error(runs, task):
    fast = np.array(runs[(task, "fast")].weighted_error)
    sqp = np.array(runs[(task, "slsqp")].weighted_error)
    assert np.all(fast <= sqp * (1 + 1e-6) + 1e-9), (fast, sqp)


def test_global_rotation_keeps_index_tip_and_turns_it(kin, runs):
    """The index tip stays within 2 mm of its start and turns about its own z."""
    p0 = kin.fk(INITIAL_Q_RAD)["finger0_tip_center"]
    run = runs[("global_rotation", "fast")]
    for k, res in enumerate(run.results):
        T = kin.fk(res.q_rad)["finger0_tip_center"]
        assert np.linalg.norm(T[:3, 3] - p0[:3, 3]) < 2e-3
        R_rel = p0[:3, :3].T @ T[:3, :3]
        angle_about_z = -np.degrees(np.arctan2(R_rel[1, 0], R_rel[0, 0]))
        assert angle_about_z == pytest.approx(15.0 * (k + 1), abs=3.0)


def test_solutions_within_the_authors_bounds(kin, runs):
    lo, hi = kin.bounds_with(AUTHORS_BOUND_OVERRIDES)
    for run in runs.values():
        for res in run.results:
            assert np.all(res.q_rad >= lo) and np.all(res.q_rad <= hi)


def test_step_targets(kin):
    gr = global_rotation_steps(kin)
    vs = v_shape_steps(kin)
    assert len(gr) == len(vs) == 5
    # global rotation: index world target rotated by -15 deg per step about its own z
    R0 = kin.fk(INITIAL_Q_RAD)["finger0_tip_center"][:3, :3]
    R5 = gr[4][1].target[:3, :3]
    c, s = np.cos(np.radians(-75)), np.sin(np.radians(-75))
    np.testing.assert_allclose(R5, R0 @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]), atol=1e-12)


def test_unknown_experiment(kin):
    with pytest.raises(IKError, match=r"experiment: unknown IK experiment 'spin'.*global_rotation"):
        run_experiment(kin, "spin")
