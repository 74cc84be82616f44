"""The held grasp: what one skill leaves in the hand and the next one takes, through ports.

A :class:`HeldGrasp` is written by every skill that makes or changes a grasp (output port
``grasp_out``) and read by every skill that continues one (input port ``grasp_in``); both
ports are connected to the tree-wide blackboard key ``held_grasp`` unless the tree maps
them, so ``routing show`` lists the flow and ``routing validate`` rejects a tree whose
skill continues a grasp that no skill makes. The skill adopts the record into the shared
controller when it starts (:meth:`skills.controller.ArmHandController.take_grasp`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from routing.tree.registry import Param, Port, register_port_kind

#: Grip modes: the V (force at the tips' bottoms) or a parallel grasp (at the gel centres).
GRIP_MODES = ("v", "parallel")


def _frozen(a: np.ndarray | None, shape: tuple[int, ...]) -> np.ndarray | None:
    if a is None:
        return None
    out = np.array(a, dtype=float)
    if out.shape != shape or not np.all(np.isfinite(out)):
        raise ValueError(f"held grasp: expected a finite array of shape {shape}, got "
                         f"{np.asarray(a).tolist()}")
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class HeldGrasp:
    """The hand's grasp between skills (frames and units as in skills.controller).

    ``grip_point_w``: the V's bottom ("v") or the gel centres' midpoint ("parallel") in W, m;
    None when the hand was sent to a joint pose (nothing held at a point).
    ``hand_rot_w``: H's orientation in W (3x3). ``theta_rad``: gripping angle of the V.
    ``gap_m``: gel-centre gap of the parallel grasp. ``rx_rad``, ``rz_rad``: R_adjust (the
    tips' rotation about H's X and Z). ``f_grip_n``: grip force, N (0: open, nothing pressed).
    """

    mode: str
    grip_point_w: np.ndarray | None
    hand_rot_w: np.ndarray
    theta_rad: float
    gap_m: float
    rx_rad: float
    rz_rad: float
    f_grip_n: float

    def __post_init__(self) -> None:
        if self.mode not in GRIP_MODES:
            raise ValueError(f"held grasp: mode {self.mode!r}; expected one of "
                             f"{', '.join(GRIP_MODES)}")
        object.__setattr__(self, "grip_point_w", _frozen(self.grip_point_w, (3,)))
        object.__setattr__(self, "hand_rot_w", _frozen(self.hand_rot_w, (3, 3)))
        for name in ("theta_rad", "gap_m", "rx_rad", "rz_rad", "f_grip_n"):
            v = float(getattr(self, name))
            if not np.isfinite(v):
                raise ValueError(f"held grasp: {name} must be finite, got {v}")
            object.__setattr__(self, name, v)

    def to_dict(self) -> dict:
        """JSON-able form (logs, ``log_blackboard``)."""
        return {"mode": self.mode,
                "grip_point_w": None if self.grip_point_w is None else self.grip_point_w.tolist(),
                "hand_rot_w": self.hand_rot_w.tolist(), "theta_rad": self.theta_rad,
                "gap_m": self.gap_m, "rx_rad": self.rx_rad, "rz_rad": self.rz_rad,
                "f_grip_n": self.f_grip_n}


register_port_kind("grasp", HeldGrasp, "the held grasp (skills.held_grasp.HeldGrasp)")

#: The tree-wide blackboard key of the held grasp.
HELD_GRASP_KEY = "held_grasp"

#: Input port of a skill that continues the held grasp (the tree must make one before).
GRASP_IN = Port("grasp_in", "grasp", default_key=HELD_GRASP_KEY,
                doc="the grasp this skill continues (from the skill before)")
#: Input port of a skill that uses the held grasp when there is one.
GRASP_IN_OPTIONAL = Port("grasp_in", "grasp", required=False, default_key=HELD_GRASP_KEY,
                         doc="the held grasp, when a skill before made one")
#: Output port of a skill that makes or changes the held grasp.
GRASP_OUT = Port("grasp_out", "grasp", default_key=HELD_GRASP_KEY,
                 doc="the grasp this skill leaves held")

#: The V's gripping-angle range (paper Sec. III-C: theta, the angle between the gels, in
#: [15, 50] deg), shared by ParallelToV and FollowWhileHolding, with the SkillSpec
#: ``ordered`` pair that checks it.
THETA_RANGE_PARAMS = (
    Param("theta_min_deg", "float", unit="deg", default=15.0, min=0.0, max=100.0,
          doc="smallest gripping angle, the angle between the gels (the paper's 15 deg); a "
              "thin cable whose contact ParallelToV finds ending below it is then held wider "
              "than it is sensed well (docs/skills.md, sessions 11-12)"),
    Param("theta_max_deg", "float", unit="deg", default=50.0, min=15.0, max=100.0,
          doc="largest gripping angle (the paper's 50 deg; up to 100, each tip turned by 50 "
              "deg as in the IK experiment)"),
)
THETA_RANGE_ORDER = (("theta_min_deg", "theta_max_deg"),)
