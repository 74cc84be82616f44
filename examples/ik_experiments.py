"""The paper's IK experiments (Sec. IV-A, Fig. 6): weighted error per step, SQP vs DLS.

Runs the global-rotation and V-shape-rotation tasks with the three solvers of
``routing.ik`` (fast bounded LM, the paper's SLSQP, the DLS baseline) and writes PNG plots:

- ``ik_weighted_error.png``: weighted error sqrt(2C) per step, both tasks, all methods;
- ``ik_grip_angle.png``: V-shape gripping angle reached vs requested;
- ``ik_global_rotation_split.png``: how the 15..75 deg tip rotation is shared between the
  fingers (tip rotation in the hand frame) and the arm (hand rotation in the world).

Usage: ``python examples/ik_experiments.py [--out out/ik_experiments] [--model PATH]``
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from routing.app import compose  # noqa: E402
from routing.backend import HAND_FRAME, INDEX_TIP_FRAME  # noqa: E402
from routing.errors import RoutingError  # noqa: E402
from routing.ik import RobotKinematics  # noqa: E402
from routing.ik.experiments import (  # noqa: E402
    GLOBAL_ROTATION_ANGLES_DEG,
    INITIAL_Q_RAD,
    V_SHAPE_ANGLES_DEG,
    run_experiment,
)

METHODS = {"slsqp": ("SQP (SLSQP, paper)", "C0", "o-"), "fast": ("fast (bounded LM)", "C2", "s--"),
           "dls": ("DLS (Buss 2004)", "C3", "^-")}
ANGLES = {"global_rotation": GLOBAL_ROTATION_ANGLES_DEG, "v_shape_rotation": V_SHAPE_ANGLES_DEG}
TITLES = {"global_rotation": "(a) global rotation", "v_shape_rotation": "(b) V-shape rotation"}


def _rotation_angle_deg(R: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0))))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/ik_experiments", help="output folder")
    parser.add_argument("--model", default=None, help="robot MJCF or URDF (default: project)")
    args = parser.parse_args(argv)
    compose()  # the project's robot model is the default
    try:
        kin = RobotKinematics(args.model)
    except RoutingError as exc:
        print(f"ik_experiments: error: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    runs = {(t, m): run_experiment(kin, t, m) for t in ANGLES for m in METHODS}

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    for ax, task in zip(axes, ANGLES, strict=True):
        for m, (label, color, style) in METHODS.items():
            ax.plot(ANGLES[task], runs[(task, m)].weighted_error, style, color=color, label=label)
        ax.set_title(TITLES[task])
        ax.set_xlabel("global rotation angle (deg)" if task == "global_rotation"
                      else "requested gripping angle (deg)")
        ax.set_ylabel("weighted error sqrt(2C)")
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend()
    fig.suptitle(f"IK weighted error per step ({kin.path.name})")
    fig.tight_layout()
    fig.savefig(out / "ik_weighted_error.png", dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(5, 4))
    ax.plot(V_SHAPE_ANGLES_DEG, V_SHAPE_ANGLES_DEG, "k:", label="requested")
    for m, (label, color, style) in METHODS.items():
        ax.plot(V_SHAPE_ANGLES_DEG, runs[("v_shape_rotation", m)].grip_angle_deg, style,
                color=color, label=label)
    ax.set_xlabel("requested gripping angle (deg)")
    ax.set_ylabel("reached gripping angle (deg)")
    ax.set_title("V-shape rotation: gripping angle")
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "ik_grip_angle.png", dpi=120)
    plt.close(fig)

    p0 = kin.fk(INITIAL_Q_RAD)
    R_tip_h0 = (np.linalg.inv(p0[HAND_FRAME]) @ p0[INDEX_TIP_FRAME])[:3, :3]
    fig, ax = plt.subplots(figsize=(5, 4))
    for m, (label, color, _) in METHODS.items():
        finger, arm = [], []
        for res in runs[("global_rotation", m)].results:
            p = kin.fk(res.q_rad)
            R_tip_h = (np.linalg.inv(p[HAND_FRAME]) @ p[INDEX_TIP_FRAME])[:3, :3]
            finger.append(_rotation_angle_deg(R_tip_h0.T @ R_tip_h))
            arm.append(_rotation_angle_deg(p0[HAND_FRAME][:3, :3].T @ p[HAND_FRAME][:3, :3]))
        ax.plot(GLOBAL_ROTATION_ANGLES_DEG, finger, "o-", color=color, label=f"{label}: fingers")
        ax.plot(GLOBAL_ROTATION_ANGLES_DEG, arm, "x--", color=color, label=f"{label}: arm")
    ax.set_xlabel("requested tip rotation (deg)")
    ax.set_ylabel("rotation (deg)")
    ax.set_title("Global rotation: fingers first, then the arm")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "ik_global_rotation_split.png", dpi=120)
    plt.close(fig)

    for task in ANGLES:
        print(task)
        for m in METHODS:
            run = runs[(task, m)]
            extra = (f"  grip deg {np.round(run.grip_angle_deg, 2).tolist()}"
                     if run.grip_angle_deg else "")
            print(f"  {m:6s} weighted error {np.round(run.weighted_error, 6).tolist()}{extra}")
    print(f"plots written to {out}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
