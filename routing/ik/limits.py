"""Joint position limits of an IK solve, as one small object (the way mink keeps its limits).

:class:`ConfigurationLimit` holds ``lower <= q <= upper`` (rad, in the model's joint order,
see :class:`routing.ik.model.RobotKinematics`) and gives the solvers what they need of it:
the projection of a joint vector into the box (:meth:`ConfigurationLimit.clip`), the bound
rows of a step ``dq`` from ``q`` (:meth:`ConfigurationLimit.step_box`:
``lower - q <= dq <= upper - q``), which joints sit at a bound
(:meth:`ConfigurationLimit.at_bounds`) and scipy's ``Bounds`` for SLSQP. Every solver
(:mod:`routing.ik.solvers`: "fast", "slsqp" and the DLS baseline) keeps its iterates in the
box through this object.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from scipy.optimize import Bounds

from routing.errors import IKError

if TYPE_CHECKING:
    from routing.ik.model import RobotKinematics


class ConfigurationLimit:
    """``lower <= q <= upper``, rad, model joint order (arrays of shape (nq,), lower <= upper).

    Build it with :meth:`from_model` (the model's bounds, or bounds given in
    ``kin.joint_names`` order). The arrays are read only.
    """

    __slots__ = ("lower", "upper")

    def __init__(self, lower: np.ndarray, upper: np.ndarray) -> None:
        self.lower = np.array(lower, dtype=float)
        self.upper = np.array(upper, dtype=float)
        if self.lower.shape != self.upper.shape or self.lower.ndim != 1:
            raise IKError(f"joint limits: expected two vectors of one shape, got "
                          f"{self.lower.shape} and {self.upper.shape}")
        if not (self.lower <= self.upper).all():  # also False for NaN
            raise IKError("joint limits: need lower <= upper for every joint, no NaN")
        self.lower.flags.writeable = False
        self.upper.flags.writeable = False

    @classmethod
    def from_model(cls, kin: RobotKinematics,
                   bounds: tuple[np.ndarray, np.ndarray] | None = None) -> ConfigurationLimit:
        """The limits of a solve on ``kin``: its model's joint bounds, or ``bounds`` =
        (lower_rad, upper_rad) in ``kin.joint_names`` order replacing them (checked: shapes
        (nq,), lower <= upper, no NaN; an IKError names what is wrong)."""
        if bounds is None:
            return cls(*kin.model_bounds())
        if not isinstance(bounds, (tuple, list)) or len(bounds) != 2:
            raise IKError("bounds: expected (lower_rad, upper_rad), each of shape "
                          f"({kin.nq},) in joint_names order")
        lo_p = np.array(bounds[0], dtype=float)
        hi_p = np.array(bounds[1], dtype=float)
        if lo_p.shape != (kin.nq,) or hi_p.shape != (kin.nq,):
            raise IKError(f"bounds: expected two arrays of shape ({kin.nq},), got "
                          f"{lo_p.shape} and {hi_p.shape}")
        if not (lo_p <= hi_p).all():  # also False for NaN
            raise IKError("bounds: need lower <= upper for every joint, no NaN")
        return cls(kin.to_model_q(lo_p), kin.to_model_q(hi_p))

    def clip(self, q: np.ndarray) -> np.ndarray:
        """``q`` projected into the box (a new array; np.clip without its Python overhead)."""
        return np.minimum(np.maximum(q, self.lower), self.upper)

    def step_box(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The bound rows of a step from ``q``: (lower - q, upper - q), so that
        ``lower <= q + dq <= upper`` is ``lo <= dq <= hi``."""
        return self.lower - q, self.upper - q

    def at_bounds(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Masks of the joints of ``q`` at (or beyond) the lower and the upper bound."""
        return q <= self.lower, q >= self.upper

    def outside(self, q: np.ndarray) -> bool:
        """True if a joint of ``q`` is strictly outside the box."""
        return bool(np.count_nonzero(q < self.lower) or np.count_nonzero(q > self.upper))

    def scipy_bounds(self) -> Bounds:
        """The box as ``scipy.optimize.Bounds`` (for SLSQP)."""
        return Bounds(self.lower, self.upper)

    def __repr__(self) -> str:
        return f"ConfigurationLimit(lower={self.lower.tolist()}, upper={self.upper.tolist()})"
