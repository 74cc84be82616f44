"""Every objective's error Jacobian against central finite differences, and bad input."""

from __future__ import annotations

import numpy as np
import pytest

from routing.backend import HAND_FRAME, INDEX_TIP_FRAME, THUMB_TIP_FRAME
from routing.errors import IKError
from routing.ik import (
    AffineTerms,
    FramePoseInFrame,
    HandPoseInWorld,
    Objective,
    RelativeTipPositionInHand,
    RobotKinematics,
    TipPoseInHand,
    TipPoseInWorld,
    solve,
)
from routing.ik.experiments import INITIAL_Q_RAD
from routing.ik.solvers import Problem

POINT = np.array([0.003, -0.012, 0.002])


@pytest.fixture(scope="module")
def kin() -> RobotKinematics:
    return RobotKinematics()


def _random_pose(rng: np.random.Generator) -> np.ndarray:
    a = rng.normal(size=3)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    th = np.linalg.norm(a)
    R = np.eye(3) + np.sin(th) / th * K + (1 - np.cos(th)) / th**2 * K @ K
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = rng.normal(scale=0.3, size=3)
    return T


def _objectives(rng):
    w6, w3 = np.ones(6), np.ones(3)
    return [
        TipPoseInWorld("index", _random_pose(rng), w6),
        TipPoseInWorld("thumb", _random_pose(rng), w6, point_in_tip=POINT),
        HandPoseInWorld(_random_pose(rng), w6),
        TipPoseInHand(INDEX_TIP_FRAME, _random_pose(rng), w6, point_in_tip=POINT),
        TipPoseInHand(THUMB_TIP_FRAME, _random_pose(rng), w6),
        RelativeTipPositionInHand(rng.normal(scale=0.02, size=3), w3, points=(POINT, None)),
        RelativeTipPositionInHand(np.zeros(3), w3, points=(POINT, POINT)),
        # a frame pair where the reference moves with joints the frame does not depend on
        FramePoseInFrame(HAND_FRAME, INDEX_TIP_FRAME, _random_pose(rng), w6),
    ]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_every_objective_jacobian_matches_finite_differences(kin, seed):
    rng = np.random.default_rng(seed)
    q = rng.uniform(np.maximum(kin.lower_rad, -2.5), np.minimum(kin.upper_rad, 2.5))
    qm = kin.to_model_q(q)
    h = 1e-6
    for obj in _objectives(rng):
        state = kin.state(qm, True)
        e0, J = obj.evaluate(state, True)
        J = J.copy()
        assert J.shape == (obj.dim, kin.nq)
        fd = np.empty_like(J)
        for i in range(kin.nq):
            dq = np.zeros(kin.nq)
            dq[i] = h
            ep = obj.evaluate(kin.state(qm + dq, False), False)[0].copy()
            em = obj.evaluate(kin.state(qm - dq, False), False)[0].copy()
            fd[:, i] = (ep - em) / (2 * h)
        err = np.abs(J - fd).max()
        assert err < 1e-6 * max(1.0, np.abs(fd).max()), f"{obj.name}: |J - FD| = {err:.2e}"
        # the error itself at q is consistent with the state-free evaluation
        np.testing.assert_allclose(e0, obj.evaluate(kin.state(qm, False), False)[0], atol=1e-12)


def test_pose_error_definition_matches_paper(kin):
    """e = [p_t - p ; rotvec(R_t R^T)]: a target rotated by 0.1 rad about z gives 0.1 on z."""
    poses = kin.fk(INITIAL_Q_RAD)
    T = poses[INDEX_TIP_FRAME].copy()
    c, s = np.cos(0.1), np.sin(0.1)
    Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    target = T.copy()
    target[:3, :3] = Rz @ T[:3, :3]
    target[:3, 3] += [0.01, -0.02, 0.03]
    obj = TipPoseInWorld("index", target, np.ones(6))
    e, _ = obj.evaluate(kin.state(kin.to_model_q(INITIAL_Q_RAD), False), False)
    np.testing.assert_allclose(e, [0.01, -0.02, 0.03, 0, 0, 0.1], atol=1e-12)


def test_zero_weight_blocks_skip_jacobian_not_error(kin):
    """A zero-weight block has zero Jacobian rows (it is not in the cost), but the error
    reported for it is still the true one."""
    qm = kin.to_model_q(INITIAL_Q_RAD)
    T = _random_pose(np.random.default_rng(9))
    full = TipPoseInHand("index", T, np.ones(6)).evaluate(kin.state(qm, True), True)
    pos_only = TipPoseInHand("index", T, [1, 1, 1, 0, 0, 0]).evaluate(kin.state(qm, True), True)
    np.testing.assert_allclose(pos_only[0], full[0])
    assert np.all(pos_only[1][3:] == 0.0) and np.abs(full[1][3:]).max() > 0.1
    np.testing.assert_allclose(pos_only[1][:3], full[1][:3])
    obj = TipPoseInWorld("thumb", T, [0, 0, 0, 1, 1, 1])
    e, J = obj.evaluate(kin.state(qm, True), True)
    assert np.all(J[:3] == 0.0) and np.abs(e[:3]).max() > 0.01
    obj.weight = np.ones(6)  # re-weighting turns the block back on
    assert np.abs(obj.evaluate(kin.state(qm, True), True)[1][:3]).max() > 0.01


def test_hand_frame_objectives_ignore_the_arm(kin):
    """Tip poses in H and the relative tip position depend on finger joints only."""
    rng = np.random.default_rng(5)
    q = INITIAL_Q_RAD.copy()
    for obj in _objectives(rng)[3:7]:
        _, J = obj.evaluate(kin.state(kin.to_model_q(q), True), True)
        assert np.abs(J[:, :6]).max() < 1e-12, obj.name


class JointPosture(Objective):
    """A new objective written outside the package: q - q_ref on the arm joints."""

    frames = ()
    dim = 6
    name = "arm_posture"

    def __init__(self, q_ref, weight):
        self.q_ref = np.asarray(q_ref, dtype=float)
        self.weight = weight

    def evaluate(self, state, jacobian):
        e = self.q_ref - state.q[:6]
        if not jacobian:
            return e, None
        J = np.zeros((6, state.q.shape[0]))
        J[:, :6] = -np.eye(6)
        return e, J


def test_new_objective_needs_no_solver_change(kin):
    q_ref = np.array([0.3, -0.2, 0.1, 0.4, -1.2, 0.5])
    res = solve(kin, INITIAL_Q_RAD, [JointPosture(q_ref, np.ones(6))], method="fast")
    np.testing.assert_allclose(res.q_rad[:6], q_ref, atol=1e-6)
    assert res.weighted_error < 1e-6


# --- bad input -------------------------------------------------------------------------
def test_unknown_tip_lists_valid_choices():
    with pytest.raises(IKError, match=r"tip: unknown fingertip 'pinky'.*finger0_tip_center"):
        TipPoseInWorld("pinky", np.eye(4), np.ones(6))


def test_frame_missing_from_model_is_named(kin):
    obj = FramePoseInFrame("no_such_frame", HAND_FRAME, np.eye(4), np.ones(6))
    with pytest.raises(IKError, match=r"frame 'no_such_frame' is not in the robot model.*palm_lower"):
        Problem(kin, [obj])


@pytest.mark.parametrize("weight", [np.ones(3), np.ones((6, 6)), [1, 1, 1, 1, 1, np.nan],
                                    [1, 1, 1, 1, 1, -1], "heavy"])
def test_bad_weight_named(weight):
    with pytest.raises(IKError, match=r"tip_in_world\[finger0_tip_center\]\.weight"):
        TipPoseInWorld("index", np.eye(4), weight)


def test_bad_relative_weight_shape():
    with pytest.raises(IKError, match=r"relative_tip_position_in_hand\.weight: expected 3"):
        RelativeTipPositionInHand(np.zeros(3), np.ones(6))


def test_nan_target_named():
    T = np.eye(4)
    T[0, 3] = np.nan
    with pytest.raises(IKError, match=r"tip_in_hand\[thumb_tip_center\]\.target: contains NaN"):
        TipPoseInHand("thumb", T, np.ones(6))
    with pytest.raises(IKError, match=r"relative_tip_position_in_hand\.target: contains NaN"):
        RelativeTipPositionInHand([0, np.nan, 0], np.ones(3))


def test_non_rotation_target_rejected():
    T = np.eye(4)
    T[:3, :3] *= 2.0
    with pytest.raises(IKError, match=r"hand_in_world\.target: the 3x3 block is not a rotation"):
        HandPoseInWorld(T, np.ones(6))
    with pytest.raises(IKError, match=r"expected a 4x4 homogeneous matrix, got shape \(3, 3\)"):
        HandPoseInWorld(np.eye(3), np.ones(6))
    mirror = np.diag([1.0, 1.0, -1.0, 1.0])  # orthonormal but det -1
    with pytest.raises(IKError, match="not a rotation"):
        HandPoseInWorld(mirror, np.ones(6))
    bottom = np.eye(4)
    bottom[3, 0] = 0.1
    with pytest.raises(IKError, match=r"last row must be \[0, 0, 0, 1\]"):
        HandPoseInWorld(bottom, np.ones(6))


def test_target_setter_validates():
    obj = TipPoseInWorld("index", np.eye(4), np.ones(6))
    with pytest.raises(IKError, match="target"):
        obj.target = np.full((4, 4), np.inf)


def test_bad_point_and_same_tips():
    with pytest.raises(IKError, match=r"\.point: expected shape \(3,\)"):
        TipPoseInWorld("index", np.eye(4), np.ones(6), point_in_tip=[0, 0])
    with pytest.raises(IKError, match="the two tips must differ"):
        RelativeTipPositionInHand(np.zeros(3), np.ones(3), tips=("index", INDEX_TIP_FRAME))


def test_batched_problem_matches_evaluate_and_finite_differences(kin):
    """The solvers' batched path (Objective.affine_terms + TermBatch) gives the same
    residual and Jacobian as evaluate(), also at rotation errors of exactly 0, tiny, and
    within 1e-4 rad of pi; and its Jacobian matches central finite differences."""
    rng = np.random.default_rng(7)
    q = rng.uniform(np.maximum(kin.lower_rad, -2.5), np.minimum(kin.upper_rad, 2.5))
    qm = kin.to_model_q(q)
    poses = kin.fk(q)
    T_i, T_h = poses[INDEX_TIP_FRAME], poses[HAND_FRAME]
    T_i_in_h = np.linalg.inv(T_h) @ T_i

    def turned(T, angle):
        out = T.copy()
        c, s = np.cos(angle), np.sin(angle)
        out[:3, :3] = np.array([[1, 0, 0], [0, c, -s], [0, s, c]]) @ T[:3, :3]
        return out

    objs = [*_objectives(rng),
            TipPoseInWorld("index", T_i, np.ones(6)),  # rotation error exactly 0
            TipPoseInWorld("index", turned(T_i, 1e-7), np.ones(6), point_in_tip=POINT),
            TipPoseInHand("index", turned(T_i_in_h, 3e-3), np.ones(6)),
            HandPoseInWorld(turned(T_h, np.pi - 1e-4), np.ones(6)),
            TipPoseInHand("thumb", turned(T_i_in_h, -(np.pi - 0.02)), np.ones(6)),
            JointPosture(np.zeros(6), np.ones(6))]  # no affine terms: evaluated apart
    problem = Problem(kin, objs)
    assert problem._batch is not None and len(problem._others) == 1
    r, A = problem.residual_jacobian(qm)
    state = kin.state(qm, True)
    for obj, rows in problem._rows:
        e, J = obj.evaluate(state, True)
        w = np.sqrt(obj.weight)
        np.testing.assert_allclose(r[rows], w * e, atol=1e-12, err_msg=obj.name)
        np.testing.assert_allclose(A[rows], w[:, None] * J, atol=1e-10, err_msg=obj.name)
    h = 1e-6
    fd = np.empty_like(A)
    for i in range(kin.nq):
        dq = np.zeros(kin.nq)
        dq[i] = h
        fd[:, i] = (problem.residual(qm + dq) - problem.residual(qm - dq)) / (2 * h)
    assert np.abs(A - fd).max() < 1e-6 * max(1.0, np.abs(fd).max())
    errors = problem.errors(qm)
    for (obj, _), e in zip(problem._rows, errors, strict=True):
        np.testing.assert_allclose(e, obj.evaluate(state, False)[0], atol=1e-12)


def test_batched_problem_without_live_frame_table_gives_the_same(kin):
    """If pinocchio's frame placements cannot be viewed in place, the batch copies them
    frame by frame: same residual and Jacobian."""
    rng = np.random.default_rng(3)
    q = kin.to_model_q(rng.uniform(np.maximum(kin.lower_rad, -2.5),
                                   np.minimum(kin.upper_rad, 2.5)))
    objs = _objectives(rng)
    assert kin.frame_table() is not None  # this pinocchio: the live view is used
    r, A = Problem(kin, objs).residual_jacobian(q)
    other = RobotKinematics()
    other._frame_table = (other.data, None)  # as if the layout check had failed
    problem = Problem(other, objs)
    assert other.frame_table() is None
    r2, A2 = problem.residual_jacobian(q)
    np.testing.assert_allclose(r2, r, atol=1e-13)
    np.testing.assert_allclose(A2, A, atol=1e-12)


def test_live_frame_table_follows_a_copied_model(kin):
    """A deep copy of the kinematics gets its own view (not a stale copy of the values)."""
    import copy

    rng = np.random.default_rng(4)
    objs = _objectives(rng)
    twin = copy.deepcopy(kin)
    for _ in range(2):
        q = kin.to_model_q(rng.uniform(np.maximum(kin.lower_rad, -2.5),
                                       np.minimum(kin.upper_rad, 2.5)))
        r, A = Problem(kin, objs).residual_jacobian(q)
        r2, A2 = Problem(twin, objs).residual_jacobian(q)
        np.testing.assert_allclose(r2, r, atol=1e-13)
        np.testing.assert_allclose(A2, A, atol=1e-12)
    assert twin.frame_table().ctypes.data != kin.frame_table().ctypes.data


class TipPositionInWorld(Objective):
    """A new objective written outside the package by its affine terms only (no evaluate):
    p_target - p_tip in W."""

    dim = 3
    name = "tip_position_in_world"

    def __init__(self, target, weight):
        from routing.ik import PointTerm

        self.frames = (INDEX_TIP_FRAME,)
        self.weight = weight
        self._form = AffineTerms(np.asarray(target, dtype=float),
                                 ((0, -1.0, PointTerm(INDEX_TIP_FRAME, None, POINT)),))

    def affine_terms(self):
        return self._form


def test_an_objective_stated_by_its_terms_is_evaluated_from_them(kin):
    """Objective.evaluate derives error and Jacobian from the affine terms' definitions: it
    matches finite differences, the solvers' batch, and a solve reaches the target."""
    rng = np.random.default_rng(11)
    qm = kin.to_model_q(rng.uniform(np.maximum(kin.lower_rad, -2.5), np.minimum(kin.upper_rad, 2.5)))
    T = kin.fk(INITIAL_Q_RAD)[INDEX_TIP_FRAME]
    target = T[:3, :3] @ POINT + T[:3, 3] + [0.01, 0.0, -0.01]  # reachable: 1.4 cm away
    obj = TipPositionInWorld(target, np.ones(3))
    e, J = obj.evaluate(kin.state(qm, True), True)
    h = 1e-6
    fd = np.empty_like(J)
    for i in range(kin.nq):
        dq = np.zeros(kin.nq)
        dq[i] = h
        fd[:, i] = (obj.evaluate(kin.state(qm + dq, False), False)[0]
                    - obj.evaluate(kin.state(qm - dq, False), False)[0]) / (2 * h)
    assert np.abs(J - fd).max() < 1e-6
    r, A = Problem(kin, [obj]).residual_jacobian(qm)
    np.testing.assert_allclose(r, e, atol=1e-12)
    np.testing.assert_allclose(A, J, atol=1e-10)
    res = solve(kin, INITIAL_Q_RAD, [obj], method="fast")
    assert res.weighted_error < 1e-6 and np.abs(res.errors[0]).max() < 1e-6


def test_an_objective_with_neither_terms_nor_evaluate_is_named(kin):
    class Empty(Objective):
        dim = 3
        name = "empty"

        def __init__(self):
            self.weight = np.ones(3)

    with pytest.raises(IKError, match=r"objectives\[0\] \(empty\): Empty implements neither"):
        Problem(kin, [Empty()])
    with pytest.raises(NotImplementedError, match="implement evaluate"):
        Empty().evaluate(kin.state(kin.to_model_q(INITIAL_Q_RAD), False), False)
