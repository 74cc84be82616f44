"""Kinematic terms of the IK objectives: each term's definition, and their batched accelerator.

An objective that describes its error as :class:`routing.ik.objectives.AffineTerms`
(``e = offset + sum coef * value(term)``) has its math in one place, its terms. A term is

- :class:`PointTerm`: the position of a point fixed in a frame, in a reference frame (m);
- :class:`RotationErrorTerm`: the rotation vector log(R_target R^T) of a frame's rotation
  R in a reference frame (rad), the rotation error of the pose objectives.

Each term evaluates itself on a :class:`routing.ik.model.KinematicState`
(:meth:`PointTerm.evaluate`, :meth:`RotationErrorTerm.evaluate`: the definition, used by
:meth:`routing.ik.objectives.Objective.evaluate`); :class:`TermBatch` evaluates many terms
at once with the same values and exact Jacobians (the solvers' fast path, an accelerator
checked against the definitions by tests/ik/test_objectives.py). Jacobians are with respect
to the model's joint vector (pinocchio order).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

if TYPE_CHECKING:
    from routing.ik.model import KinematicState, RobotKinematics


def rotation_error(R_target: np.ndarray, R_current: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation vector of E = R_target @ R_current.T (rad), and E."""
    E = R_target.dot(R_current.T)
    return pin.log3(E), E


def rotation_error_jacobian(E: np.ndarray, Jw: np.ndarray) -> np.ndarray:
    """d log(R_t R_c^T)/dq from the angular Jacobian ``Jw`` of R_c (axes of R_t's frame).

    With R_c' = [w]x R_c, E = R_t R_c^T moves as E exp(-[w]x dt), so de = -Jlog3(E) w.
    """
    return (-pin.Jlog3(E)).dot(Jw)


class PointTerm:
    """3-D term: position of ``point`` (m, ``frame`` axes; None = origin) fixed in
    ``frame``, relative to the origin of ``ref`` and in ``ref``'s axes (ref None = W)."""

    __slots__ = ("frame", "ref", "point", "skey", "_given_point")

    def __init__(self, frame: str, ref: str | None = None, point: np.ndarray | None = None
                 ) -> None:
        self.frame, self.ref = frame, ref
        self._given_point = point  # as given (None = origin): the state's origin fast path
        self.point = np.zeros(3) if point is None else np.array(point, dtype=float).reshape(3)
        #: structure key: equal keys, equal values (terms are shared within a problem)
        self.skey = ("p", frame, ref, self.point.tobytes())

    def evaluate(self, state: KinematicState, jacobian: bool
                 ) -> tuple[np.ndarray, np.ndarray | None]:
        """The definition: value (3,) m and, if ``jacobian``, its Jacobian (3, n) at
        ``state`` (shared arrays of the state: do not modify)."""
        f, r, c = self.frame, self.ref, self._given_point
        if r is None:
            return state.point(f, c), state.point_jacobian(f, c) if jacobian else None
        return state.point_in(f, r, c), state.point_jacobian_in(f, r, c) if jacobian else None


class RotationErrorTerm:
    """3-D term: rotation vector log(``target_R`` R^T) (rad), R the rotation of ``frame``
    in ``ref`` (ref None = W): the rotation error of the pose objectives."""

    __slots__ = ("frame", "ref", "target_R", "skey")

    def __init__(self, frame: str, ref: str | None, target_R: np.ndarray) -> None:
        self.frame, self.ref = frame, ref
        self.target_R = np.array(target_R, dtype=float).reshape(3, 3)
        #: structure key (without the target, which is passed at evaluation)
        self.skey = ("r", frame, ref)

    def evaluate(self, state: KinematicState, jacobian: bool
                 ) -> tuple[np.ndarray, np.ndarray | None]:
        """The definition: value (3,) rad and, if ``jacobian``, its Jacobian (3, n) at
        ``state``: :func:`rotation_error` and :func:`rotation_error_jacobian`."""
        f, r = self.frame, self.ref
        e, E = rotation_error(self.target_R, state.R[f] if r is None else state.rotation_in(f, r))
        if not jacobian:
            return e, None
        return e, rotation_error_jacobian(
            E, state.J[f][3:] if r is None else state.angular_jacobian_in(f, r))


KinematicTerm = PointTerm | RotationErrorTerm


#: (a @ _NEG_SKEW).reshape(3, 3) = -[a]x (minus the cross-product matrix of a).
_NEG_SKEW = np.zeros((3, 9))
for _i, _j, _k, _s in ((0, 1, 2, 1), (0, 2, 1, -1), (1, 0, 2, -1), (1, 2, 0, 1),
                       (2, 0, 1, 1), (2, 1, 0, -1)):
    _NEG_SKEW[_k, 3 * _i + _j] = _s
#: E.reshape(9) @ _VEE_TRACE = [vee(E - E^T) / 2, trace(E) / 2] = [sin(a) u, cos(a) + 1/2].
_VEE_TRACE = np.zeros((9, 4))
for _r, (_a, _b) in enumerate(((7, 5), (2, 6), (3, 1))):
    _VEE_TRACE[_a, _r], _VEE_TRACE[_b, _r] = 0.5, -0.5
_VEE_TRACE[[0, 4, 8], 3] = 0.5
#: Rotation errors whose angle's cosine is below this use pinocchio's log3/Jlog3 (angle
#: within 2.6 deg of pi, where the axis from the skew part loses precision).
_COS_NEAR_PI = -0.999
#: Below this angle (rad) the Jlog3 coefficient is taken from its series.
_SMALL_ANGLE = 1e-2


def _log3_rows(rows: list[list[float]], r_out: np.ndarray, mjl_out: np.ndarray | None
               ) -> list[int]:
    """From rows [sin(a) u, cos(a) + 1/2] (u the rotation axis, a its angle): writes the
    rotation vectors r = a u into ``r_out`` (Q, 3) and, if given, -Jlog3 into ``mjl_out``
    (Q, 3, 3), Jlog3 = (1 - k a^2) I + [r]x / 2 + k r r^T, k = 1/a^2 - (1 + cos a) /
    (2 a sin a) (series below _SMALL_ANGLE); returns the indices of the rows too close to
    a = pi for the axis to be accurate (left to pinocchio)."""
    out, mjl, near = [], [], []
    for i, (vx, vy, vz, c) in enumerate(rows):
        c -= 0.5
        s = math.hypot(vx, vy, vz)
        a = math.atan2(s, c)
        f = a / s if s > 0.0 else 1.0
        x, y, z = vx * f, vy * f, vz * f
        out.append((x, y, z))
        near_pi = c < _COS_NEAR_PI and a >= _SMALL_ANGLE
        if near_pi:
            near.append(i)
        if mjl_out is None:
            continue
        if a < _SMALL_ANGLE:
            a2 = a * a
            k = 1.0 / 12.0 + a2 * (1.0 / 720.0 + a2 / 30240.0)
        elif near_pi:
            k = 0.0  # replaced by pinocchio's Jlog3
        else:
            k = 1.0 / (a * a) - (1.0 + c) / (2.0 * a * s)
        d = k * a * a - 1.0  # -(1 - k a^2)
        kx, ky, kz = k * x, k * y, k * z
        hx, hy, hz = 0.5 * x, 0.5 * y, 0.5 * z
        mjl.append(((d - kx * x, hz - kx * y, -hy - kx * z),
                    (-hz - ky * x, d - ky * y, hx - ky * z),
                    (hy - kz * x, -hx - kz * y, d - kz * z)))
    r_out[...] = out
    if mjl_out is not None:
        mjl_out[...] = mjl
    return near


class TermBatch:
    """Values and exact Jacobians of P point terms and Q rotation-error terms at once.

    ``points``: (frame, ref, point) of the point terms, ``rotations``: (frame, ref) of the
    rotation terms (ref None = W); the rotation targets are passed to :meth:`evaluate`, so
    that one batch serves all problems of the same structure (the solvers cache them in
    ``kin.solver_cache``). One ``computeJointJacobians`` and a fixed number of batched
    numpy operations on preallocated buffers per evaluation, whatever P and Q.

    With the world-frame (spatial) joint Jacobian J of pinocchio (``data.J``) and 0/1
    masks m_f of the joints supporting each frame, the relative twist of ``frame`` with
    respect to ``ref`` is J diag(m_f - m_ref) (joints moving both cancel exactly), and

    - point x = p_f + R_f c in ``ref``: value R_r^T (x - p_r), Jacobian
      R_r^T [I, -[x]x] J diag(m_f - m_r);
    - rotation error log(E), E = R_t (R_r^T R_f)^T: Jacobian -Jlog3(E) R_r^T [0, I] J
      diag(m_f - m_r), Jlog3(E) = I + [r]x / 2 + (1/a^2 - (1 + cos a) / (2 a sin a)) [r]x^2
      (a = |r|); near a = pi pinocchio's ``log3``/``Jlog3``.
    """

    def __init__(self, kin: RobotKinematics, points: Sequence[tuple[str, str | None, np.ndarray]],
                 rotations: Sequence[tuple[str, str | None]]) -> None:
        model = kin.model
        n = kin.nq
        self.kin = kin
        self.P, self.Q = P, Q = len(points), len(rotations)
        self.K = K = P + Q
        pairs = [(f, r) for f, r, _ in points] + list(rotations)
        fids: list[list[int]] = [[], []]
        masks = []
        for f, r in pairs:
            row = []
            for side, name in enumerate((f, r)):
                fid = 0 if name is None else kin.frame_id(name, "term frame")  # 0: universe
                fids[side].append(fid)
                mask = np.zeros(n)
                for s in model.supports[model.frames[fid].parentJoint]:
                    if s > 0:
                        mask[model.joints[s].idx_v] = 1.0
                row.append(mask)
            masks.append(row[0] - row[1])
        self._fidx = np.array(fids[0] + fids[1], dtype=np.intp)  # frames (K), then refs (K)
        used = sorted(set(self._fidx.tolist()))
        self._fallback_fids = used  # for the copy path (no live frame table)
        self._fallback_idx = np.array([used.index(i) for i in self._fidx.tolist()], dtype=np.intp)
        self._fallback_table = np.zeros((len(used), 12))
        self._M = np.repeat(np.array(masks).reshape(K, n), 3, axis=0)
        # buffers and their views (all evaluations write into them)
        self._F = F = np.empty((2 * K, 12))  # rows [R^T row-major, p]
        RT = F[:, :9].reshape(2 * K, 3, 3)
        pos = F[:, 9:]
        self.values = np.empty(3 * K + 1)  # term values, then a constant 1 (for offsets)
        self.values[-1] = 1.0
        val = self.values[:3 * K].reshape(K, 3, 1)
        self._G = G = np.zeros((K, 3, 6))
        self._G2 = G.reshape(3 * K, 6)
        self._GJ = np.empty((3 * K, n))
        if P:
            self._c_row = np.array([c for _, _, c in points], dtype=float).reshape(P, 1, 3)
            self._RfT_p, self._RrT_p = RT[:P], RT[K:K + P]
            self._pf_p, self._pr_p = pos[:P], pos[K:K + P]
            self._x3 = np.empty((P, 1, 3))
            self._x = self._x3[:, 0]
            self._d = np.empty((P, 3, 1))
            self._d2 = self._d[:, :, 0]
            self._val_p = val[:P]
            self._xs = np.empty((P, 9))
            self._xs3 = self._xs.reshape(P, 3, 3)
            self._G_pv, self._G_pw = G[:P, :, :3], G[:P, :, 3:]
        if Q:
            self._RfT_q, self._RrT_q = RT[P:K], RT[K + P:]
            self._Rr_q = self._RrT_q.transpose(0, 2, 1)
            self._tmp_q = np.empty((Q, 3, 3))
            self._E = np.empty((Q, 3, 3))
            self._E9 = self._E.reshape(Q, 9)
            self._vc = np.empty((Q, 4))
            self._r = val[P:, :, 0]
            self._mJ = np.empty((Q, 3, 3))
            self._G_qw = G[P:, :, 3:]
        kin.frame_table()  # its check FK runs now, not in the middle of a solve

    def _load_frames_by_copy(self) -> None:
        """Fill ``_F`` frame by frame (when there is no live frame table), after FK."""
        kin = self.kin
        T = self._fallback_table
        for k, fid in enumerate(self._fallback_fids):
            M = pin.updateFramePlacement(kin.model, kin.data, fid)
            T[k, :9] = M.rotation.T.reshape(9)
            T[k, 9:] = M.translation
        T.take(self._fallback_idx, axis=0, out=self._F)

    def evaluate(self, q_model: np.ndarray, jacobian: bool, target_R: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray | None]:
        """FK (and joint Jacobians) at ``q_model`` (pinocchio order, rad).

        Returns the term values stacked (3K + 1,: points, then rotations, then a constant
        1) and, if ``jacobian``, d values/dq (3K, n) (without the constant). ``target_R``:
        (Q, 3, 3) the rotation terms' targets. Both arrays are buffers that the next call
        overwrites."""
        kin = self.kin
        model, data = kin.model, kin.data
        table = kin.frame_table()  # before FK: its first call runs a check FK
        if jacobian:
            pin.computeJointJacobians(model, data, q_model)
        else:
            pin.forwardKinematics(model, data, q_model)
        # F (2K, 12): rows [R^T row-major, p] of the terms' frames, then of their references
        if table is not None:
            pin.updateFramePlacements(model, data)
            table.take(self._fidx, axis=0, out=self._F)
        else:
            self._load_frames_by_copy()
        if self.P:
            x = self._x
            np.matmul(self._c_row, self._RfT_p, out=self._x3)  # (R_f c)^T
            x += self._pf_p  # world points
            np.subtract(x, self._pr_p, out=self._d2)
            np.matmul(self._RrT_p, self._d, out=self._val_p)
            if jacobian:
                self._G_pv[...] = self._RrT_p
                np.dot(x, _NEG_SKEW, out=self._xs)
                np.matmul(self._RrT_p, self._xs3, out=self._G_pw)
        if self.Q:
            # E = R_t R^T with R = R_ref^T R_f:  E = R_t R_f^T R_ref
            E = self._E
            np.matmul(target_R, self._RfT_q, out=self._tmp_q)
            np.matmul(self._tmp_q, self._Rr_q, out=E)
            np.dot(self._E9, _VEE_TRACE, out=self._vc)
            mJ = self._mJ if jacobian else None
            near_pi = _log3_rows(self._vc.tolist(), self._r, mJ)
            if mJ is not None:  # = jacobian
                np.matmul(mJ, self._RrT_q, out=self._G_qw)
            for k in near_pi:  # pinocchio's exact branch
                Ek = E[k]
                self._r[k] = pin.log3(Ek)
                if jacobian:
                    self._G_qw[k] = -pin.Jlog3(Ek).dot(self._RrT_q[k])
        if not jacobian:
            return self.values, None
        GJ = np.dot(self._G2, data.J, out=self._GJ)
        GJ *= self._M
        return self.values, GJ
