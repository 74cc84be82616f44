"""Robot kinematics for the IK: pinocchio on the project MJCF (or any MJCF/URDF).

The model is reduced to the 14 IK variables (:data:`routing.backend.ROBOT_JOINT_NAMES`:
6 arm, 4 index, 4 thumb); every other joint is locked at 0. Joint vectors passed to and
returned from this module are always in ``joint_names`` order, rad. World frame W is the
model's root frame; frame poses are 4x4 homogeneous matrices (m, rad).

This module never imports MuJoCo or a backend. Without a ``path``, the model is
:func:`routing.robot_description.default_model_path` (the project MJCF registered by the
application layer, else the authors' reference URDF).
"""

from __future__ import annotations

import ctypes
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from routing.backend import HAND_FRAME, ROBOT_JOINT_NAMES, TIP_FRAMES
from routing.errors import ModelError, choices
from routing.ik.terms import (  # noqa: F401 - re-exported: they lived here
    KinematicTerm,
    PointTerm,
    RotationErrorTerm,
    TermBatch,
)
from routing.robot_description import (  # noqa: F401 - re-exported
    default_model_path,
    reference_urdf_path,
)

#: Frames every model used by the IK must have.
REQUIRED_FRAMES: tuple[str, ...] = (HAND_FRAME, *TIP_FRAMES)


def _load_full_model(path: Path) -> pin.Model:
    suffix = path.suffix.lower()
    try:
        if suffix == ".urdf":
            return pin.buildModelFromUrdf(str(path))
        if suffix in (".xml", ".mjcf"):
            return pin.buildModelFromMJCF(str(path))
    except (RuntimeError, ValueError) as exc:
        raise ModelError(f"{path}: pinocchio cannot load this model: {exc}") from exc
    raise ModelError(f"{path}: unknown robot model type {suffix!r}; valid: .urdf, .xml, .mjcf")


class RobotKinematics:
    """Forward kinematics and frame Jacobians of the 14-joint arm-hand model.

    ``path``: MJCF (.xml) or URDF (.urdf); default :func:`default_model_path`.
    ``joint_names``: the active joints, in the order of every joint vector of this class.

    Attributes: ``joint_names``, ``nq`` (14), ``lower_rad``/``upper_rad`` (joint bounds,
    ``joint_names`` order), ``path``, ``frame_names`` (all frames of the reduced model).

    One instance owns one pinocchio ``Data``: it is not thread-safe; create one per thread.
    """

    def __init__(
        self,
        path: str | Path | None = None,
        joint_names: Sequence[str] = ROBOT_JOINT_NAMES,
        required_frames: Sequence[str] = REQUIRED_FRAMES,
    ) -> None:
        self.path = Path(path) if path is not None else default_model_path()
        if not self.path.is_file():
            raise ModelError(f"robot model file not found: {self.path}")
        full = _load_full_model(self.path)
        names = [str(n) for n in joint_names]
        if len(set(names)) != len(names):
            raise ModelError(f"joint_names has duplicates: {names}")
        model_joints = [n for n in full.names[1:]]
        missing = [n for n in names if not full.existJointName(n)]
        if missing:
            raise ModelError(
                f"{self.path}: joint_names {missing} not in the model; {choices(model_joints)}"
            )
        lock_ids = [full.getJointId(n) for n in model_joints if n not in names]
        if lock_ids:
            q_lock = pin.neutral(full)
            self.model = pin.buildReducedModel(full, lock_ids, q_lock)
        else:
            self.model = full
        model = self.model
        for n in names:
            joint = model.joints[model.getJointId(n)]
            if joint.nq != 1 or joint.nv != 1:
                raise ModelError(
                    f"{self.path}: joint {n!r} has nq={joint.nq}, nv={joint.nv}; the IK supports "
                    "only 1-DoF revolute or prismatic joints"
                )
        if model.nq != len(names):
            raise ModelError(f"{self.path}: reduced model has nq={model.nq}, expected {len(names)}")
        self.data = model.createData()
        self.joint_names: tuple[str, ...] = tuple(names)
        self.nq = len(names)
        # public index i  <->  pinocchio q index perm[i]
        self._perm = np.array([model.joints[model.getJointId(n)].idx_q for n in names])
        self._identity = bool(np.all(self._perm == np.arange(self.nq)))
        lo = np.asarray(model.lowerPositionLimit, dtype=float)[self._perm]
        hi = np.asarray(model.upperPositionLimit, dtype=float)[self._perm]
        # Unlimited joints come out as +-max float; keep them, but bounds must be ordered.
        bad = [n for n, a, b in zip(names, lo, hi, strict=True) if not a <= b]
        if bad:
            raise ModelError(f"{self.path}: joints {bad} have lower limit > upper limit")
        self.lower_rad: np.ndarray = lo
        self.upper_rad: np.ndarray = hi
        self.frame_names: tuple[str, ...] = tuple(f.name for f in model.frames)
        #: frame name -> pinocchio frame id (first frame of that name, as getFrameId).
        self.frame_ids: dict[str, int] = {
            n: int(model.getFrameId(n)) for n in dict.fromkeys(self.frame_names)}
        for frame in required_frames:
            self.frame_id(frame)  # raises if absent
        self._ref_columns: dict[tuple[str, str], np.ndarray | None] = {}
        #: for the solvers: problem structure -> precomputed evaluation (TermBatch, ...)
        self.solver_cache: dict[tuple, object] = {}
        self._frame_table: tuple[object, np.ndarray | None] = (None, None)

    def __getstate__(self) -> dict:
        """Copies and pickles drop the solvers' caches (their buffers are views of each
        other, and of this object's pinocchio Data, which a copy does not preserve)."""
        state = self.__dict__.copy()
        state["solver_cache"] = {}
        state["_frame_table"] = (None, None)
        return state

    # -- frames ---------------------------------------------------------------------------
    def frame_id(self, name: str, field: str = "frame") -> int:
        """Pinocchio frame id of ``name``; ModelError naming ``field`` if absent."""
        fid = self.frame_ids.get(name) if isinstance(name, str) else None
        if fid is None:
            raise ModelError(
                f"{field}: unknown frame {name!r} in {self.path.name}; {choices(self.frame_ids)}"
            )
        return fid

    def ancestor_columns(self, frame: str, ref: str) -> np.ndarray | None:
        """If ``ref`` is rigidly attached to an ancestor of ``frame``'s parent joint, the
        joint (v) indices that move ``ref`` (their columns of any ``frame``-in-``ref``
        Jacobian are exactly zero); else None. Cached."""
        key = (frame, ref)
        if key not in self._ref_columns:
            model = self.model
            j_frame = model.frames[self.frame_ids[frame]].parentJoint
            j_ref = model.frames[self.frame_ids[ref]].parentJoint
            support = list(model.supports[j_frame])
            cols = None
            if j_ref in support:
                cols = np.array([model.joints[j].idx_v for j in model.supports[j_ref] if j > 0],
                                dtype=int)
            self._ref_columns[key] = cols
        return self._ref_columns[key]

    def frame_table(self) -> np.ndarray | None:
        """Live (nframes, 12) view of pinocchio's frame placements ``data.oMf`` (row i:
        R_i^T row-major, i.e. R_i column-major as Eigen stores it, then p_i), valid after
        ``updateFramePlacements``; None if this pinocchio build lays them out differently
        (checked once against ``data.oMf``, then the solvers copy frame by frame)."""
        data, table = self._frame_table
        if data is not self.data or (table is not None and table.flags.owndata):
            # first call, a new Data, or a copy of this object (copies own their memory)
            self._frame_table = (self.data, _live_frame_table(self.model, self.data))
        return self._frame_table[1]

    # -- joint vectors --------------------------------------------------------------------
    def to_model_q(self, q_rad: np.ndarray) -> np.ndarray:
        """Joint vector in ``joint_names`` order -> pinocchio q order."""
        if self._identity:
            return np.array(q_rad, dtype=float)
        out = np.empty(self.nq)
        out[self._perm] = q_rad
        return out

    def from_model_q(self, q_model: np.ndarray) -> np.ndarray:
        """Pinocchio q order -> ``joint_names`` order."""
        if self._identity:
            return np.array(q_model, dtype=float)
        return np.asarray(q_model, dtype=float)[self._perm]

    def model_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) joint bounds in pinocchio q order, rad."""
        lo = np.empty(self.nq)
        hi = np.empty(self.nq)
        lo[self._perm] = self.lower_rad
        hi[self._perm] = self.upper_rad
        return lo, hi

    def bounds_with(self, overrides: dict[str, tuple[float, float]]) -> tuple[np.ndarray, np.ndarray]:
        """Model bounds with some joints' bounds replaced, ``joint_names`` order, rad."""
        lo, hi = self.lower_rad.copy(), self.upper_rad.copy()
        for name, (a, b) in overrides.items():
            if name not in self.joint_names:
                raise ModelError(f"bound override: unknown joint {name!r}; {choices(self.joint_names)}")
            if not (np.isfinite(a) and np.isfinite(b) and a <= b):
                raise ModelError(f"bound override of joint {name!r}: need finite lower <= upper, "
                                 f"got ({a}, {b})")
            i = self.joint_names.index(name)
            lo[i], hi[i] = a, b
        return lo, hi

    def check_q(self, q_rad: object, field: str = "q_rad") -> np.ndarray:
        """Validate a joint vector: shape (nq,), finite; returns a float copy."""
        try:
            q = np.array(q_rad, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ModelError(f"{field}: expected {self.nq} numbers (rad), got {q_rad!r}") from exc
        if q.shape != (self.nq,):
            raise ModelError(
                f"{field}: expected shape ({self.nq},) in order {', '.join(self.joint_names)}; "
                f"got shape {q.shape}"
            )
        if not np.all(np.isfinite(q)):
            bad = [self.joint_names[i] for i in np.flatnonzero(~np.isfinite(q))]
            raise ModelError(f"{field}: non-finite values for joints {bad}")
        return q

    # -- kinematics (pinocchio order, internal hot path) ------------------------------------
    def compute(self, q_model: np.ndarray, jacobians: bool) -> None:
        """Run FK (and joint Jacobians if ``jacobians``) at ``q_model`` (pinocchio order)."""
        if jacobians:
            pin.computeJointJacobians(self.model, self.data, q_model)
        else:
            pin.forwardKinematics(self.model, self.data, q_model)

    def placement(self, fid: int) -> np.ndarray:
        """4x4 world pose of frame ``fid`` after :meth:`compute` (updates that frame)."""
        return pin.updateFramePlacement(self.model, self.data, fid).homogeneous

    def jacobian(self, fid: int) -> np.ndarray:
        """6 x nq LOCAL_WORLD_ALIGNED Jacobian [v; w] of frame ``fid`` (pinocchio order),
        valid after ``compute(q, jacobians=True)`` and :meth:`placement` of that frame."""
        return pin.getFrameJacobian(self.model, self.data, fid, pin.LOCAL_WORLD_ALIGNED)

    def state(self, q_model: np.ndarray, jacobians: bool, frames: tuple[str, ...] = ()
              ) -> KinematicState:
        """Run FK at ``q_model`` (pinocchio order) and return its lazy, cached view;
        ``frames`` are loaded at once (the others on first use)."""
        return KinematicState(self, q_model, jacobians, frames)

    # -- public conveniences --------------------------------------------------------------
    def fk(self, q_rad: np.ndarray, frames: Sequence[str] = REQUIRED_FRAMES) -> dict[str, np.ndarray]:
        """World poses (4x4, m) of ``frames`` at joints ``q_rad`` (``joint_names`` order)."""
        q = self.to_model_q(self.check_q(q_rad))
        ids = [(f, self.frame_id(f)) for f in frames]
        self.compute(q, jacobians=False)
        return {f: self.placement(i).copy() for f, i in ids}

    def frame_pose(self, q_rad: np.ndarray, frame: str, relative_to: str | None = None) -> np.ndarray:
        """4x4 pose of ``frame`` in W, or in frame ``relative_to`` if given, at ``q_rad``."""
        if relative_to is None:
            return self.fk(q_rad, (frame,))[frame]
        poses = self.fk(q_rad, (frame, relative_to))
        return np.linalg.inv(poses[relative_to]) @ poses[frame]


def _live_frame_table(model: pin.Model, data: pin.Data) -> np.ndarray | None:
    """A numpy view on the memory of ``data.oMf`` (an aligned vector of SE3: 9 doubles of
    column-major rotation, 3 of translation, 96 bytes each), or None if the layout is not
    exactly that. The view does not own the memory: the caller keeps ``data`` alive."""
    n = model.nframes
    try:
        base = data.oMf[0].rotation.ctypes.data
        for i in range(n):
            M = data.oMf[i]
            if (M.rotation.ctypes.data != base + 96 * i or M.rotation.strides != (8, 24)
                    or M.translation.ctypes.data != base + 96 * i + 72):
                return None
        table = np.ctypeslib.as_array((ctypes.c_double * (12 * n)).from_address(base))
        table = table.reshape(n, 12)
    except (AttributeError, TypeError, ValueError):
        return None
    rng = np.random.default_rng(0)
    q = np.clip(rng.uniform(-1.0, 1.0, model.nq), model.lowerPositionLimit,
                model.upperPositionLimit)
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    for i in range(n):
        M = data.oMf[i]
        if not (np.array_equal(table[i, :9], M.rotation.T.reshape(9))
                and np.array_equal(table[i, 9:], M.translation)):
            return None
    return table


def fk(kin: RobotKinematics, q_rad: np.ndarray) -> dict[str, np.ndarray]:
    """World poses (4x4, m) of the hand frame and both tip frames at ``q_rad``."""
    return kin.fk(q_rad)


class _LazyFrames(dict):
    """frame name -> value, filled by ``load(frame)`` on first access."""

    __slots__ = ("_load",)

    def __init__(self, load) -> None:
        super().__init__()
        self._load = load

    def __missing__(self, frame: str):
        self._load(frame)
        return dict.__getitem__(self, frame)


class KinematicState:
    """Poses, points and Jacobians at one configuration, computed lazily and cached.

    Created by :meth:`RobotKinematics.state`; valid until the next FK on the same
    ``RobotKinematics``. World quantities use W axes; ``*_in(frame, ref)`` quantities are
    expressed in frame ``ref``. ``point`` is an optional (3,) offset in ``frame``'s axes (m).
    Jacobians are n columns in the model's joint order and exist only if the state was
    created with ``jacobians=True``. Returned arrays are shared: do not modify them.
    ``T``, ``R``, ``p``, ``J``: per-frame 4x4 pose, rotation, position and 6 x n
    LOCAL_WORLD_ALIGNED Jacobian, as lazily filled mappings.
    """

    __slots__ = ("kin", "q", "has_jacobians", "T", "R", "p", "J", "_c")

    def __init__(self, kin: RobotKinematics, q_model: np.ndarray, jacobians: bool,
                 frames: tuple[str, ...] = ()) -> None:
        kin.compute(q_model, jacobians)
        self.kin = kin
        self.q = q_model
        self.has_jacobians = jacobians
        self.T = _LazyFrames(self._load)
        self.R = _LazyFrames(self._load)
        self.p = _LazyFrames(self._load)
        self.J = _LazyFrames(self._load_jacobian)
        self._c: dict[tuple, np.ndarray] = {}
        for f in frames:
            self._load(f)
            if jacobians:
                self._load_jacobian(f)

    def _load(self, frame: str) -> None:
        T = self.kin.placement(self.kin.frame_ids[frame])
        dict.__setitem__(self.T, frame, T)
        dict.__setitem__(self.R, frame, T[:3, :3])
        dict.__setitem__(self.p, frame, T[:3, 3])

    def _load_jacobian(self, frame: str) -> None:
        if not self.has_jacobians:
            raise RuntimeError("KinematicState created with jacobians=False")
        if frame not in self.T:
            self._load(frame)
        dict.__setitem__(self.J, frame, self.kin.jacobian(self.kin.frame_ids[frame]))

    # world ---------------------------------------------------------------------------
    def pose(self, frame: str) -> np.ndarray:
        """4x4 pose of ``frame`` in W."""
        return self.T[frame]

    def jacobian(self, frame: str) -> np.ndarray:
        """6 x n LOCAL_WORLD_ALIGNED Jacobian [v; w] of ``frame`` (origin at the frame)."""
        return self.J[frame]

    def point(self, frame: str, point: np.ndarray | None = None) -> np.ndarray:
        """World position of ``point`` (frame axes, m) fixed in ``frame``; origin if None."""
        if point is None:
            return self.p[frame]
        k = ("pt", frame, point.tobytes())
        v = self._c.get(k)
        if v is None:
            arm = self.R[frame].dot(point)
            self._c[("arm", frame, k[2])] = arm
            v = self._c[k] = self.p[frame] + arm
        return v

    def point_jacobian(self, frame: str, point: np.ndarray | None = None) -> np.ndarray:
        """3 x n linear Jacobian (W axes) of that point: v - [R point]x w."""
        J = self.J[frame]
        if point is None:
            return J[:3]
        key = point.tobytes()
        k = ("pj", frame, key)
        v = self._c.get(k)
        if v is None:
            arm = self._c.get(("arm", frame, key))
            if arm is None:
                self.point(frame, point)
                arm = self._c[("arm", frame, key)]
            v = self._c[k] = J[:3] - pin.skew(arm).dot(J[3:])
        return v

    # relative to a reference frame -------------------------------------------------
    def rotation_in(self, frame: str, ref: str) -> np.ndarray:
        """Rotation of ``frame`` in ``ref``: R_ref^T R."""
        k = ("R", frame, ref)
        v = self._c.get(k)
        if v is None:
            v = self._c[k] = self.R[ref].T.dot(self.R[frame])
        return v

    def _delta(self, frame: str, ref: str, point: np.ndarray | None, key) -> np.ndarray:
        k = ("d", frame, ref, key)
        v = self._c.get(k)
        if v is None:
            v = self._c[k] = self.point(frame, point) - self.p[ref]
        return v

    def point_in(self, frame: str, ref: str, point: np.ndarray | None = None) -> np.ndarray:
        """Position of the point in ``ref``: R_ref^T (p - p_ref)."""
        key = None if point is None else point.tobytes()
        k = ("p", frame, ref, key)
        v = self._c.get(k)
        if v is None:
            v = self._c[k] = self.R[ref].T.dot(self._delta(frame, ref, point, key))
        return v

    def point_jacobian_in(self, frame: str, ref: str, point: np.ndarray | None = None
                          ) -> np.ndarray:
        """3 x n Jacobian of :meth:`point_in`: R_ref^T (v_p - v_ref + [p - p_ref]x w_ref)."""
        key = None if point is None else point.tobytes()
        k = ("pJ", frame, ref, key)
        v = self._c.get(k)
        if v is None:
            RrT = self.R[ref].T
            cols = self.kin.ancestor_columns(frame, ref)
            if cols is not None:  # ref moves only with joints that move frame rigidly with it
                v = RrT.dot(self.point_jacobian(frame, point))
                v[:, cols] = 0.0
            else:
                Jr = self.J[ref]
                X = self.point_jacobian(frame, point) - Jr[:3]
                X += pin.skew(self._delta(frame, ref, point, key)).dot(Jr[3:])
                v = RrT.dot(X)
            self._c[k] = v
        return v

    def angular_jacobian_in(self, frame: str, ref: str) -> np.ndarray:
        """3 x n angular Jacobian of ``frame`` relative to ``ref``, in ``ref``'s axes."""
        k = ("wJ", frame, ref)
        v = self._c.get(k)
        if v is None:
            RrT = self.R[ref].T
            cols = self.kin.ancestor_columns(frame, ref)
            if cols is not None:
                v = RrT.dot(self.J[frame][3:])
                v[:, cols] = 0.0
            else:
                v = RrT.dot(self.J[frame][3:] - self.J[ref][3:])
            self._c[k] = v
        return v
