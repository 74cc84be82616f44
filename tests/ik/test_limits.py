"""ConfigurationLimit: the joint box of a solve, its bound rows, and bad bounds named."""

from __future__ import annotations

import numpy as np
import pytest

from routing.errors import IKError
from routing.ik import RobotKinematics, TipPoseInWorld, solve
from routing.ik.experiments import INITIAL_Q_RAD
from routing.ik.limits import ConfigurationLimit


@pytest.fixture(scope="module")
def kin() -> RobotKinematics:
    return RobotKinematics()


def test_from_model_reads_the_model_bounds_or_the_given_ones_in_model_order(kin):
    limit = ConfigurationLimit.from_model(kin)
    lo, hi = kin.model_bounds()
    np.testing.assert_array_equal(limit.lower, lo)
    np.testing.assert_array_equal(limit.upper, hi)
    blo, bhi = kin.bounds_with({"1": (0.5, 0.6), "joint_2": (-0.1, 0.2)})
    limit = ConfigurationLimit.from_model(kin, (blo, bhi))
    np.testing.assert_array_equal(kin.from_model_q(limit.lower), blo)
    np.testing.assert_array_equal(kin.from_model_q(limit.upper), bhi)
    with pytest.raises(ValueError):  # read only: a solve cannot move its own box
        limit.lower[0] = 0.0


def test_clip_step_box_and_bound_masks():
    limit = ConfigurationLimit(np.array([-1.0, 0.0, 2.0]), np.array([1.0, 0.0, 3.0]))
    q = np.array([1.5, 0.0, 2.5])
    np.testing.assert_array_equal(limit.clip(q), [1.0, 0.0, 2.5])
    lo, hi = limit.step_box(q)
    np.testing.assert_array_equal(lo, [-2.5, 0.0, -0.5])
    np.testing.assert_array_equal(hi, [-0.5, 0.0, 0.5])
    at_lo, at_hi = limit.at_bounds(q)
    assert at_lo.tolist() == [False, True, False] and at_hi.tolist() == [True, True, False]
    assert limit.outside(q) and not limit.outside(limit.clip(q))
    b = limit.scipy_bounds()
    np.testing.assert_array_equal(b.lb, limit.lower)
    np.testing.assert_array_equal(b.ub, limit.upper)


@pytest.mark.parametrize("bounds, message", [
    ((np.zeros(3), np.ones(3)), r"bounds: expected two arrays of shape \(14,\)"),
    ("wide", r"bounds: expected \(lower_rad, upper_rad\)"),
    ((np.ones(14), np.zeros(14)), "bounds: need lower <= upper"),
    ((np.full(14, np.nan), np.ones(14)), "no NaN"),
])
def test_bad_bounds_are_named(kin, bounds, message):
    with pytest.raises(IKError, match=message):
        ConfigurationLimit.from_model(kin, bounds)


def test_bad_direct_limits_are_named():
    with pytest.raises(IKError, match="lower <= upper"):
        ConfigurationLimit(np.array([1.0]), np.array([0.0]))
    with pytest.raises(IKError, match="one shape"):
        ConfigurationLimit(np.zeros(2), np.zeros(3))


@pytest.mark.parametrize("method", ["fast", "slsqp", "dls"])
def test_every_method_keeps_the_solution_in_the_limit_from_a_start_outside(kin, method):
    """A warm start outside narrow bounds is clipped in, and the answer stays in the box."""
    blo, bhi = kin.bounds_with({"joint_1": (0.2, 0.3), "1": (0.5, 0.6), "12": (1.0, 1.1)})
    far = kin.fk(INITIAL_Q_RAD)["finger0_tip_center"].copy()
    far[:3, 3] += [0.3, -0.3, 0.2]  # out of reach: the solver pushes on the bounds
    res = solve(kin, INITIAL_Q_RAD, [TipPoseInWorld("index", far, np.ones(6))],
                method=method, bounds=(blo, bhi))
    assert np.all(res.q_rad >= blo) and np.all(res.q_rad <= bhi)
    i = kin.joint_names.index("joint_1")
    assert INITIAL_Q_RAD[i] < 0.2 or INITIAL_Q_RAD[i] > 0.3  # the start is outside
