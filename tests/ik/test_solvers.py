"""Solvers: reach reachable targets, stay within bounds, survive unreachable ones, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from routing.backend import HAND_FRAME, INDEX_TIP_FRAME, THUMB_TIP_FRAME
from routing.errors import IKError, ModelError
from routing.ik import (
    HandPoseInWorld,
    RelativeTipPositionInHand,
    RobotKinematics,
    TipPoseInHand,
    TipPoseInWorld,
    solve,
)
from routing.ik.experiments import INITIAL_Q_RAD
from routing.ik.solvers import box_qp
from tests.ik.test_objectives import JointPosture

METHODS = ("fast", "slsqp", "dls")


@pytest.fixture(scope="module")
def kin() -> RobotKinematics:
    return RobotKinematics()


def _targets_from(kin, q):
    """Objectives whose exact solution is q (poses from FK at q)."""
    poses = kin.fk(q)
    Th_inv = np.linalg.inv(poses[HAND_FRAME])
    return [
        TipPoseInWorld("index", poses[INDEX_TIP_FRAME], [100, 100, 100, 1, 1, 1]),
        TipPoseInWorld("thumb", poses[THUMB_TIP_FRAME], [100, 100, 100, 1, 1, 1]),
        HandPoseInWorld(poses[HAND_FRAME], [10, 10, 10, 1, 1, 1]),
    ], Th_inv


@pytest.mark.parametrize("method", ["fast", "slsqp"])
def test_reaches_a_reachable_target(kin, method):
    rng = np.random.default_rng(3)
    q_goal = INITIAL_Q_RAD + rng.normal(scale=0.15, size=14)
    q_goal = np.clip(q_goal, kin.lower_rad + 0.05, kin.upper_rad - 0.05)
    objs, _ = _targets_from(kin, q_goal)
    res = solve(kin, INITIAL_Q_RAD, objs, method=method, tol=1e-12 if method == "slsqp" else None)
    assert res.converged, res.status
    assert res.weighted_error < 1e-4
    got = kin.fk(res.q_rad)
    want = kin.fk(q_goal)
    for f in (INDEX_TIP_FRAME, THUMB_TIP_FRAME):
        assert np.linalg.norm(got[f][:3, 3] - want[f][:3, 3]) < 1e-5


@pytest.mark.parametrize("method", METHODS)
def test_unreachable_target_returns_best_solution_within_bounds(kin, method):
    far = np.eye(4)
    far[:3, 3] = [3.0, 2.0, 1.0]  # 3.7 m away: beyond the arm's reach
    objs = [TipPoseInWorld("index", far, [1, 1, 1, 0, 0, 0]),
            TipPoseInHand("thumb", np.eye(4), [1, 1, 1, 1, 1, 1])]  # also unreachable
    res = solve(kin, INITIAL_Q_RAD, objs, method=method)
    start = solve(kin, INITIAL_Q_RAD, objs, method=method, max_iter=0)
    assert start.iterations == 0
    assert np.all(res.q_rad >= kin.lower_rad) and np.all(res.q_rad <= kin.upper_rad)
    assert np.isfinite(res.weighted_error) and res.weighted_error > 0.5
    if method == "dls":  # the baseline returns its last iterate, which clipping can spoil
        return
    assert res.weighted_error < start.weighted_error
    # the index tip got as close as the arm allows (reach ~ 1.1 m from the shoulder)
    p = kin.fk(res.q_rad)[INDEX_TIP_FRAME][:3, 3]
    assert np.linalg.norm(p - far[:3, 3]) < np.linalg.norm(
        kin.fk(INITIAL_Q_RAD)[INDEX_TIP_FRAME][:3, 3] - far[:3, 3]) - 0.3


@pytest.mark.parametrize("method", METHODS)
def test_solutions_always_within_bounds(kin, method):
    """Targets that push fingers into their limits: every joint stays within bounds."""
    rng = np.random.default_rng(11)
    lo, hi = kin.lower_rad, kin.upper_rad
    for _ in range(3):
        q_goal = rng.uniform(lo, hi)
        q_goal[6:] = np.where(rng.random(8) < 0.5, lo[6:] - 0.5, hi[6:] + 0.5)  # beyond limits
        poses = kin.fk(np.clip(q_goal, lo, hi))
        objs = [TipPoseInHand("index", poses[INDEX_TIP_FRAME], np.ones(6)),
                RelativeTipPositionInHand([0.05, 0.05, 0.05], np.ones(3) * 100)]
        res = solve(kin, rng.uniform(lo, hi), objs, method=method)
        assert np.all(res.q_rad >= lo) and np.all(res.q_rad <= hi), res.q_rad
    # custom, tighter bounds are honoured too
    blo, bhi = kin.bounds_with({"1": (0.5, 0.6), "12": (1.0, 1.1)})
    res = solve(kin, INITIAL_Q_RAD, objs, method=method, bounds=(blo, bhi))
    assert blo[6] <= res.q_rad[6] <= bhi[6] and blo[10] <= res.q_rad[10] <= bhi[10]


def test_result_fields_and_weighted_error(kin):
    objs, _ = _targets_from(kin, INITIAL_Q_RAD)
    q0 = INITIAL_Q_RAD.copy()
    q0[0] += 0.2
    res = solve(kin, q0, objs, method="fast")
    assert res.method == "fast" and isinstance(res.status, str) and res.iterations >= 1
    assert res.q_rad.shape == (14,) and len(res.errors) == 3
    # weighted_error = sqrt(2 C) = sqrt(sum e^T W e)
    c2 = sum(float(e @ (o.weight * e)) for o, e in zip(objs, res.errors, strict=True))
    assert res.weighted_error == pytest.approx(np.sqrt(c2), rel=1e-12)


def test_box_qp_matches_brute_force():
    rng = np.random.default_rng(2)
    for _ in range(20):
        A = rng.normal(size=(8, 5))
        H = A.T @ A + 0.1 * np.eye(5)
        g = rng.normal(size=5) * 3
        lo = -rng.uniform(0, 0.5, 5)
        hi = rng.uniform(0, 0.5, 5)
        lo[0] = 0.0  # a variable sitting at its bound
        x = box_qp(H, g, lo, hi)
        assert np.all(x >= lo) and np.all(x <= hi)
        # KKT: projected gradient is zero
        grad = H @ x + g
        pg = np.where(x <= lo + 1e-12, np.minimum(grad, 0), np.where(x >= hi - 1e-12,
                                                                     np.maximum(grad, 0), grad))
        assert np.abs(pg).max() < 1e-9


# --- bad input -------------------------------------------------------------------------
def test_bad_q0_and_method(kin):
    objs, _ = _targets_from(kin, INITIAL_Q_RAD)
    with pytest.raises(ModelError, match=r"q0: expected shape \(14,\)"):
        solve(kin, np.zeros(13), objs)
    q = INITIAL_Q_RAD.copy()
    q[7] = np.nan
    with pytest.raises(ModelError, match=r"q0: non-finite values for joints \['0'\]"):
        solve(kin, q, objs)
    with pytest.raises(IKError, match=r"method: unknown IK method 'newton'.*dls, fast, slsqp"):
        solve(kin, INITIAL_Q_RAD, objs, method="newton")
    with pytest.raises(IKError, match="objectives: expected a non-empty list"):
        solve(kin, INITIAL_Q_RAD, [])
    with pytest.raises(IKError, match=r"objectives\[1\]: expected an Objective, got dict"):
        solve(kin, INITIAL_Q_RAD, [objs[0], {"tip": "index"}])
    with pytest.raises(IKError, match=r"bounds: expected two arrays of shape \(14,\)"):
        solve(kin, INITIAL_Q_RAD, objs, bounds=(np.zeros(3), np.ones(3)))


def test_fast_solutions_are_local_optima_on_random_problems(kin):
    """Random conflicting objective sets from random starts: the fast solver stops at a
    first-order optimum on the box (projected gradient ~ 0) that SLSQP cannot improve."""
    from routing.ik.solvers import Problem

    rng = np.random.default_rng(42)
    lo, hi = kin.lower_rad, kin.upper_rad
    lo_m, hi_m = kin.model_bounds()
    for _ in range(15):
        q_goal = np.clip(INITIAL_Q_RAD + rng.normal(scale=0.4, size=14), lo, hi)
        poses = kin.fk(q_goal)
        h_inv = np.linalg.inv(poses[HAND_FRAME])
        objs = [
            TipPoseInWorld("index", poses[INDEX_TIP_FRAME], rng.uniform(0, 100, 6)),
            TipPoseInHand("index", h_inv @ poses[INDEX_TIP_FRAME], rng.uniform(0, 1, 6),
                          point_in_tip=[0, -0.012, 0]),
            TipPoseInHand("thumb", h_inv @ poses[THUMB_TIP_FRAME] @ np.diag([1, -1, -1, 1]),
                          rng.uniform(0, 1, 6)),
            RelativeTipPositionInHand(rng.normal(scale=0.03, size=3), rng.uniform(0, 100, 3)),
            HandPoseInWorld(np.eye(4), [0, 0, 0, *rng.uniform(0, 1, 3)]),
        ]
        q0 = np.clip(INITIAL_Q_RAD + rng.normal(scale=0.2, size=14), lo, hi)
        res = solve(kin, q0, objs, method="fast")
        assert res.converged, res.status
        problem = Problem(kin, objs)
        r0, a0 = problem.residual_jacobian(kin.to_model_q(q0))
        qm = kin.to_model_q(res.q_rad)
        r, a = problem.residual_jacobian(qm)
        g = a.T @ r
        pg = np.where((qm <= lo_m) & (g > 0), 0, np.where((qm >= hi_m) & (g < 0), 0, g))
        assert np.abs(pg).max() < 1e-3 * np.abs(a0.T @ r0).max()
        polished = solve(kin, res.q_rad, objs, method="slsqp", tol=1e-12)
        assert polished.weighted_error >= res.weighted_error * (1 - 1e-5)


@pytest.mark.parametrize("method", ["fast", "slsqp"])
def test_batched_and_plain_objectives_solved_together(kin, method):
    """Tip poses (batched) plus an arm posture (plain evaluate): the solver reaches the
    configuration that satisfies all of them, and reports each objective's error."""
    rng = np.random.default_rng(8)
    q_goal = np.clip(INITIAL_Q_RAD + rng.normal(scale=0.15, size=14),
                     kin.lower_rad + 0.05, kin.upper_rad - 0.05)
    objs, _ = _targets_from(kin, q_goal)
    objs.append(JointPosture(q_goal[:6], np.ones(6)))  # no affine_terms: evaluated apart
    res = solve(kin, INITIAL_Q_RAD, objs, method=method, tol=1e-12 if method == "slsqp" else None)
    assert res.weighted_error < 1e-4, res.weighted_error
    np.testing.assert_allclose(res.q_rad[:6], q_goal[:6], atol=1e-4)
    np.testing.assert_allclose(res.errors[-1], q_goal[:6] - res.q_rad[:6], atol=1e-12)
    assert len(res.errors) == 4 and res.errors[0].shape == (6,)
