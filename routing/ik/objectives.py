"""IK objectives of paper eq. (1): each is a target, a diagonal weight, an error and its Jacobian.

Errors follow the paper (and the authors' code): for a pose objective the 6-D error is

    e = [ p_target - p_current ;  log(R_target @ R_current.T) ]     (m ; rad, rotation vector)

where the position is that of an optional point fixed in the frame (``point_*``, m, in that
frame's coordinates) and the rotation is that of the frame itself. The cost of one objective
is ``0.5 * e.T @ diag(weight) @ e``; the solvers minimise the sum over a list of objectives.

Each built-in objective states its error once, as :class:`AffineTerms` of kinematic terms
(:mod:`routing.ik.terms`): :meth:`Objective.evaluate` computes the error and Jacobian from
those terms' definitions, and the solvers evaluate the same terms batched
(:class:`routing.ik.terms.TermBatch`, an accelerator of the same definitions).

To add an objective, subclass :class:`Objective`: declare the frames it reads, its
dimension and weight, and either describe its error by :meth:`Objective.affine_terms` or
implement :meth:`Objective.evaluate`. The solvers need nothing else.

Frames: W = model world; H = the hand frame ``palm_lower``. Jacobians are derivatives of the
error with respect to the model's joint vector (pinocchio order, see ``RobotKinematics``).
"""

from __future__ import annotations

from abc import ABC

import numpy as np
from numpy.typing import ArrayLike

from routing.backend import HAND_FRAME, INDEX_TIP_FRAME, THUMB_TIP_FRAME, TIP_FRAMES
from routing.errors import IKError, choices
from routing.ik.model import KinematicState
from routing.ik.terms import (  # noqa: F401 - rotation_error*: re-exported (they lived here)
    KinematicTerm,
    PointTerm,
    RotationErrorTerm,
    rotation_error,
    rotation_error_jacobian,
)

#: Short names accepted wherever a fingertip frame is expected.
TIP_ALIASES: dict[str, str] = {"index": INDEX_TIP_FRAME, "thumb": THUMB_TIP_FRAME}


# ---------------------------------------------------------------------------------------
# validation helpers (raise IKError naming the field)
# ---------------------------------------------------------------------------------------
def _as_float_array(value: object, field: str) -> np.ndarray:
    try:
        return np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise IKError(f"{field}: expected numbers, got {value!r}") from exc


def check_vector(value: object, n: int, field: str) -> np.ndarray:
    """A finite float vector of shape (n,)."""
    v = _as_float_array(value, field)
    if v.shape != (n,):
        raise IKError(f"{field}: expected shape ({n},), got shape {v.shape}")
    if not np.isfinite(v).all():
        raise IKError(f"{field}: contains NaN or inf: {v.tolist()}")
    return v


def check_weight(value: object, n: int, field: str) -> np.ndarray:
    """A diagonal weight: finite, >= 0, shape (n,) (for 6-D: pos xyz then rot xyz)."""
    w = _as_float_array(value, field)
    if w.shape != (n,):
        parts = "(pos x, y, z, rot x, y, z)" if n == 6 else "(x, y, z)"
        raise IKError(f"{field}: expected {n} diagonal weights {parts}, got shape {w.shape}")
    if not (np.isfinite(w).all() and (w >= 0.0).all()):
        raise IKError(f"{field}: weights must be finite and >= 0, got {w.tolist()}")
    return w


def check_pose(value: object, field: str) -> np.ndarray:
    """A 4x4 homogeneous transform with a proper rotation (orthonormal to 1e-6, det +1)."""
    T = _as_float_array(value, field)
    if T.shape != (4, 4):
        raise IKError(f"{field}: expected a 4x4 homogeneous matrix, got shape {T.shape}")
    if not np.isfinite(T).all():
        raise IKError(f"{field}: contains NaN or inf")
    if T[3, 3] != 1.0 or T[3, :3].any():
        raise IKError(f"{field}: last row must be [0, 0, 0, 1], got {T[3].tolist()}")
    R = T[:3, :3]
    RtR = R.T.dot(R)
    RtR.flat[::4] -= 1.0
    (a, b, c), (d, e, f), (g, h, i) = R.tolist()
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    if np.abs(RtR).max() > 1e-6 or det < 0.0:
        raise IKError(f"{field}: the 3x3 block is not a rotation matrix (orthonormal, det +1)")
    return T


def resolve_tip(tip: object, field: str = "tip") -> str:
    """A fingertip frame name from a frame name or an alias ("index", "thumb")."""
    if isinstance(tip, str):
        if tip in TIP_FRAMES:
            return tip
        if tip in TIP_ALIASES:
            return TIP_ALIASES[tip]
    raise IKError(f"{field}: unknown fingertip {tip!r}; {choices([*TIP_FRAMES, *TIP_ALIASES])}")


def _check_frame_name(frame: object, field: str) -> str:
    if not isinstance(frame, str) or not frame:
        raise IKError(f"{field}: expected a frame name (str), got {frame!r}")
    return frame


# ---------------------------------------------------------------------------------------
# objectives
# ---------------------------------------------------------------------------------------
class AffineTerms:
    """An objective's error as an affine function of kinematic terms (the solvers' batched
    path): ``e = offset``, then ``e[row:row + 3] += coef * value(term)`` for every
    ``(row, coef, term)`` in ``terms`` (terms: :class:`routing.ik.terms.PointTerm`,
    :class:`routing.ik.terms.RotationErrorTerm`): the one statement of the error, from which
    :meth:`Objective.evaluate` and the solvers' batch both compute it. Treat as immutable
    (objectives build a new one when their target changes); ``solver_info`` is the
    solvers' cache of what they derive from it."""

    __slots__ = ("offset", "terms", "solver_info")

    def __init__(self, offset: np.ndarray,
                 terms: tuple[tuple[int, float, KinematicTerm], ...]) -> None:
        self.offset = offset
        self.terms = tuple(terms)
        self.solver_info: object = None


class Objective(ABC):
    """One weighted term 0.5 * e^T diag(weight) e of the IK cost.

    Subclasses set ``frames`` (frame names read: the solver checks they exist), ``dim`` and
    ``weight`` (shape (dim,)), and implement :meth:`affine_terms` or :meth:`evaluate`.
    ``name`` labels the objective in results and messages.
    """

    frames: tuple[str, ...] = ()
    dim: int = 0
    name: str = "objective"
    _weight: np.ndarray

    @property
    def weight(self) -> np.ndarray:
        """Diagonal weight, shape (dim,), >= 0."""
        return self._weight

    @weight.setter
    def weight(self, value: object) -> None:
        self._weight = check_weight(value, self.dim, f"{self.name}.weight")
        self._weight_changed()

    def _weight_changed(self) -> None:  # noqa: B027 - optional hook
        """Hook for subclasses (e.g. to skip Jacobian blocks of zero weight)."""

    def evaluate(self, state: KinematicState, jacobian: bool
                 ) -> tuple[np.ndarray, np.ndarray | None]:
        """Error e (dim,) and, if ``jacobian``, de/dq (dim, n); else (e, None).

        ``state`` gives poses, points and Jacobians at one configuration
        (:class:`routing.ik.model.KinematicState`; ``state.q`` is the joint vector in the
        model's order, rad). Do not modify arrays obtained from it.

        Default: from :meth:`affine_terms`, each term by its own definition
        (``term.evaluate``); a term whose rows all have zero weight gets no Jacobian (left
        at zero: it does not enter the cost), the error is always complete. Objectives
        without affine terms override this.
        """
        form = self.affine_terms()
        if form is None:
            raise NotImplementedError(f"{type(self).__name__}: implement evaluate() or "
                                      "affine_terms()")
        e = np.array(form.offset, dtype=float)
        J = np.zeros((self.dim, state.q.shape[0])) if jacobian else None
        w = self._weight
        for row, coef, term in form.terms:
            rows = slice(row, row + 3)
            value, dvalue = term.evaluate(state, J is not None and bool(np.count_nonzero(w[rows])))
            e[rows] += coef * value
            if dvalue is not None and J is not None:
                J[rows] += coef * dvalue
        return e, J

    def affine_terms(self) -> AffineTerms | None:
        """Optional: the error as :class:`AffineTerms` of kinematic terms, which lets the
        solvers evaluate it batched with the other objectives; None (default): the solvers
        call :meth:`evaluate`. Do not modify the returned arrays."""
        return None

    def cost(self, error: np.ndarray) -> float:
        """0.5 * e^T diag(weight) e."""
        return 0.5 * float(error @ (self._weight * error))

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r}, weight={self._weight.tolist()})"


class _PoseObjective(Objective):
    """Shared part of the 6-D pose objectives: e = [p_target - p ; log(R_target R^T)] as a
    point term and a rotation-error term (:meth:`affine_terms`); Jacobian blocks of zero
    weight are skipped (left at zero; they do not enter the cost), the error is always
    complete."""

    dim = 6
    frame: str
    _affine: AffineTerms | None = None

    @property
    def target(self) -> np.ndarray:
        """Target pose, 4x4 (m): in W, or in the reference frame for pose-in-frame objectives."""
        return self._target

    @target.setter
    def target(self, value: object) -> None:
        self._target = check_pose(value, f"{self.name}.target")
        self._tp = self._target[:3, 3]
        self._tR = self._target[:3, :3]
        self._affine = None

    @property
    def point(self) -> np.ndarray | None:
        """Point of the frame whose position is controlled (m, frame axes); None = origin."""
        return self._point

    @point.setter
    def point(self, value: object) -> None:
        self._point = None if value is None else check_vector(value, 3, f"{self.name}.point")
        self._affine = None

    _ref: str | None = None  # reference frame of the pose (None = W)

    def affine_terms(self) -> AffineTerms:
        """e = [p_target - p ; log(R_target R^T)]."""
        if self._affine is None:
            offset = np.zeros(6)
            offset[:3] = self._tp
            self._affine = AffineTerms(offset, (
                (0, -1.0, PointTerm(self.frame, self._ref, self._point)),
                (3, 1.0, RotationErrorTerm(self.frame, self._ref, self._tR))))
        return self._affine


class FramePoseInWorld(_PoseObjective):
    """Pose of a frame (position taken at ``point_in_frame``) in W; 6-D error."""

    def __init__(
        self,
        frame: str,
        target: np.ndarray,
        weight: ArrayLike,
        point_in_frame: np.ndarray | None = None,
        name: str | None = None,
    ) -> None:
        self.frame = _check_frame_name(frame, "frame")
        self.frames = (self.frame,)
        self.name = name or f"pose_{self.frame}_in_world"
        self.target = target
        self.weight = weight
        self.point = point_in_frame


class TipPoseInWorld(FramePoseInWorld):
    """Pose of a fingertip frame in W (W_fw,i): ``tip`` is a tip frame name or alias."""

    def __init__(self, tip: str, target: np.ndarray, weight: ArrayLike,
                 point_in_tip: np.ndarray | None = None, name: str | None = None) -> None:
        frame = resolve_tip(tip)
        super().__init__(frame, target, weight, point_in_tip, name or f"tip_in_world[{frame}]")


class HandPoseInWorld(FramePoseInWorld):
    """Pose of the hand frame (``palm_lower``) in W (W_hw)."""

    def __init__(self, target: np.ndarray, weight: ArrayLike, hand: str = HAND_FRAME,
                 name: str | None = None) -> None:
        super().__init__(hand, target, weight, None, name or "hand_in_world")


class FramePoseInFrame(_PoseObjective):
    """Pose of ``frame`` (position at ``point_in_frame``) expressed in frame ``reference``."""

    def __init__(
        self,
        frame: str,
        reference: str,
        target: np.ndarray,
        weight: ArrayLike,
        point_in_frame: np.ndarray | None = None,
        name: str | None = None,
    ) -> None:
        self.frame = _check_frame_name(frame, "frame")
        self.reference = _check_frame_name(reference, "reference")
        if self.frame == self.reference:
            raise IKError(f"reference: must differ from frame {frame!r}")
        self.frames = (self.frame, self.reference)
        self._ref = self.reference
        self.name = name or f"pose_{self.frame}_in_{self.reference}"
        self.target = target
        self.weight = weight
        self.point = point_in_frame


class TipPoseInHand(FramePoseInFrame):
    """Pose of a fingertip frame in the hand frame H (W_fh,i)."""

    def __init__(self, tip: str, target: np.ndarray, weight: ArrayLike,
                 point_in_tip: np.ndarray | None = None, hand: str = HAND_FRAME,
                 name: str | None = None) -> None:
        frame = resolve_tip(tip)
        super().__init__(frame, hand, target, weight, point_in_tip, name or f"tip_in_hand[{frame}]")


class RelativeTipPositionInHand(Objective):
    """Relative position of two fingertips in H: ^h p_tip_a - ^h p_tip_b (W_rfh, 3-D, m).

    Default tips: a = index, b = thumb (the paper's ^h p_f,1 - ^h p_f,2). Each position is
    taken at that tip's optional point (``points``, m, in the tip frame).
    """

    dim = 3
    _affine: AffineTerms | None = None

    def __init__(
        self,
        target: np.ndarray,
        weight: ArrayLike,
        tips: tuple[str, str] = (INDEX_TIP_FRAME, THUMB_TIP_FRAME),
        points: tuple[np.ndarray | None, np.ndarray | None] = (None, None),
        hand: str = HAND_FRAME,
        name: str | None = None,
    ) -> None:
        if not isinstance(tips, (tuple, list)) or len(tips) != 2:
            raise IKError(f"tips: expected two fingertip names, got {tips!r}")
        a = resolve_tip(tips[0], "tips[0]")
        b = resolve_tip(tips[1], "tips[1]")
        if a == b:
            raise IKError(f"tips: the two tips must differ, got {a!r} twice")
        self.tips = (a, b)
        self.hand = _check_frame_name(hand, "hand")
        self.frames = (a, b, self.hand)
        self.name = name or "relative_tip_position_in_hand"
        self.points = points
        self.target = target
        self.weight = weight

    @property
    def points(self) -> tuple[np.ndarray | None, np.ndarray | None]:
        """Point of each tip (m, that tip's axes; None = origin)."""
        return self._points

    @points.setter
    def points(self, value: object) -> None:
        if not isinstance(value, (tuple, list)) or len(value) != 2:
            raise IKError(f"{self.name}.points: expected (point_a or None, point_b or None)")
        pa, pb = (None if pt is None else check_vector(pt, 3, f"{self.name}.points[{i}]")
                  for i, pt in enumerate(value))
        self._points = (pa, pb)
        self._affine = None

    @property
    def target(self) -> np.ndarray:
        """Target relative position in H, (3,) m."""
        return self._target

    @target.setter
    def target(self, value: object) -> None:
        self._target = check_vector(value, 3, f"{self.name}.target")
        self._affine = None

    def affine_terms(self) -> AffineTerms:
        """e = target - p_a + p_b (both in H)."""
        if self._affine is None:
            (a, b), h, (pa, pb) = self.tips, self.hand, self.points
            self._affine = AffineTerms(self._target.copy(), (
                (0, -1.0, PointTerm(a, h, pa)), (0, 1.0, PointTerm(b, h, pb))))
        return self._affine
