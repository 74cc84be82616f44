"""Figure of a replay: angles and offsets over the sequence, and one frame's points and line."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from routing.errors import TactileError
from routing.tactile.estimator import TactileEstimate
from routing.tactile.linefit import pca_line


def plot_replay(rows: list[dict[str, Any]], estimates: dict[int, TactileEstimate], out: Path,
                reference: list[dict[str, Any]] | None = None, frame: int | None = None) -> int | None:
    """Write a PNG; returns the frame drawn in 3-D (None when no frame had good contact).

    Top: ry, rz (deg) and py, pz (mm) of the estimates (and of ``reference`` when given).
    Bottom: the contact points of both sensors of ``frame`` (default: the middle good
    frame) in sensor 0's frame with the fitted axis, and the 3-D PCA line for comparison.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    good = [r for r in rows if r["good_contact"]]
    if frame is None:
        cand = [r["frame"] for r in good if r["frame"] in estimates]
        frame = cand[len(cand) // 2] if cand else None
    elif frame not in estimates or not estimates[frame].good_contact:
        raise TactileError(f"--plot-frame {frame}: no good-contact estimate for that frame")

    fig = plt.figure(figsize=(12, 8))
    ax_ang = fig.add_subplot(2, 2, 1)
    ax_off = fig.add_subplot(2, 2, 2)
    f = np.array([r["frame"] for r in good])
    if good:
        pose = np.array([r["pose"] for r in good])
        ax_ang.plot(f, np.degrees(pose[:, 4]), label="ry (ours)")
        ax_ang.plot(f, np.degrees(pose[:, 5]), label="rz (ours)")
        ax_off.plot(f, pose[:, 1] * 1e3, label="py (ours)")
        ax_off.plot(f, pose[:, 2] * 1e3, label="pz (ours)")
    if reference:
        rg = [r for r in reference if r.get("good_contact")]
        if rg:
            fr = np.array([r["frame"] for r in rg])
            rp = np.array([r["pose"] for r in rg])
            ax_ang.plot(fr, np.degrees(rp[:, 4]), "k:", lw=1, label="ry (reference)")
            ax_ang.plot(fr, np.degrees(rp[:, 5]), "k--", lw=1, label="rz (reference)")
            ax_off.plot(fr, rp[:, 1] * 1e3, "k:", lw=1, label="py (reference)")
            ax_off.plot(fr, rp[:, 2] * 1e3, "k--", lw=1, label="pz (reference)")
    bad = [r["frame"] for r in rows if not r["good_contact"]]
    for b in bad:
        ax_ang.axvline(b, color="0.85", lw=0.5)
    ax_ang.set(xlabel="frame", ylabel="angle (deg)", title="cable axis angles in sensor 0's frame")
    ax_off.set(xlabel="frame", ylabel="offset at x = 0 (mm)", title="where the axis crosses x = 0")
    ax_ang.legend(fontsize=7)
    ax_off.legend(fontsize=7)

    e = estimates[frame] if frame is not None else None
    # a good estimate has its points and line (the checks narrow the Optional fields)
    if e is not None and e.points0_m is not None and e.points1_in_0_m is not None \
            and e.axis is not None and e.point is not None and e.radius_m is not None:
        p0 = e.points0_m * 1e3
        p1 = e.points1_in_0_m * 1e3
        ax3 = fig.add_subplot(2, 2, 3, projection="3d")
        ax3.scatter(p0[:, 0], p0[:, 1], p0[:, 2], s=2, c="tab:blue", label="index (sensor 0)")
        ax3.scatter(p1[:, 0], p1[:, 1], p1[:, 2], s=2, c="tab:red", label="thumb (sensor 1)")
        t = np.linspace(-8, 8, 2)
        line = e.point * 1e3 + t[:, None] * e.axis
        ax3.plot(line[:, 0], line[:, 1], line[:, 2], "k-", lw=2, label="eq. (3) axis")
        a_pca, c_pca, _ = pca_line(np.vstack([e.points0_m, e.points1_in_0_m]))
        lp = c_pca * 1e3 + t[:, None] * a_pca
        ax3.plot(lp[:, 0], lp[:, 1], lp[:, 2], "g--", lw=1.5, label="3-D PCA")
        ax3.set(xlabel="x (mm)", ylabel="y (mm)", zlabel="z (mm)", title=f"frame {frame}: contact points")
        ax3.legend(fontsize=7)
        # cross-section along the fitted axis
        ax_cs = fig.add_subplot(2, 2, 4)
        a = e.axis
        u = np.cross(a, [0.0, 0.0, 1.0])
        u /= np.linalg.norm(u)
        w = np.cross(u, a)
        for pts, col in ((p0, "tab:blue"), (p1, "tab:red")):
            rel = pts - e.point * 1e3
            ax_cs.scatter(rel @ u, rel @ w, s=2, c=col)
        th = np.linspace(0, 2 * np.pi, 200)
        r = e.radius_m * 1e3
        ax_cs.plot(r * np.cos(th), r * np.sin(th), "k-", lw=1, label=f"fitted r = {r:.2f} mm")
        ax_cs.set_aspect("equal")
        ax_cs.set(xlabel="across the axis (mm)", ylabel="towards sensor 1 (mm)",
                  title="points projected along the fitted axis")
        ax_cs.legend(fontsize=7)
    fig.tight_layout()
    try:
        fig.savefig(out, dpi=110)
    except OSError as exc:
        raise TactileError(f"{out}: cannot write the plot ({exc})") from exc
    finally:
        plt.close(fig)
    return frame


def plot_adaptation(p2v_log: list[tuple], follow_log: list[tuple], out: Path,
                    shear_threshold_mm: float, title: str = "") -> None:
    """PNG of the paper's adaptation over one episode (skills' logs, backend time s).

    ``p2v_log``: ParallelToV's (t, theta rad, bottoms gap m, good or None) per tick;
    ``follow_log``: FollowWhileHolding's (t, theta before, theta after rad, good, max shear
    mm, contact area mm^2, rz rad or None, ry rad or None, R_adjust rx rad) per new estimate.
    Panels: gripping angle; marker shear with its threshold; contact area and good flags;
    estimated in-plane (rz) / out-of-plane (ry) angles and the commanded rotation about H's X.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    if p2v_log:
        ax[0].plot([e[0] for e in p2v_log], np.degrees([e[1] for e in p2v_log]), "C1",
                   label="ParallelToV")
    if follow_log:
        t = np.array([e[0] for e in follow_log])
        ax[0].plot(t, np.degrees([e[2] for e in follow_log]), "C0", label="FollowWhileHolding")
        ax[1].plot(t, [e[4] for e in follow_log], "C2", label="max marker shear")
        ax[1].axhline(shear_threshold_mm, color="k", ls="--", lw=0.8, label="threshold")
        good = np.array([e[3] for e in follow_log], dtype=bool)
        area = np.array([e[5] for e in follow_log])
        ax[2].plot(t, area, "C4", label="contact area")
        ax[2].plot(t[~good], area[~good], "rx", label="not good")
        rz = np.array([np.nan if e[6] is None else np.degrees(e[6]) for e in follow_log])
        ry = np.array([np.nan if e[7] is None else np.degrees(e[7]) for e in follow_log])
        ax[3].plot(t, rz, "C0.-", ms=3, label="in-plane rz (estimate)")
        ax[3].plot(t, ry, "C3.-", ms=3, label="out-of-plane ry (estimate)")
        ax[3].plot(t, np.degrees([e[8] for e in follow_log]), "k", lw=1, label="R_adjust about H's X")
    for a, lab in zip(ax, ("theta (deg)", "shear (mm)", "area (mm^2)", "angle (deg)"), strict=True):
        a.set_ylabel(lab)
        a.legend(fontsize=7, loc="upper right")
        a.grid(alpha=0.3)
    ax[0].axhline(15, color="k", ls=":", lw=0.8)
    ax[-1].set_xlabel("sim time (s)")
    if title:
        ax[0].set_title(title)
    fig.tight_layout()
    try:
        fig.savefig(out, dpi=90)
    except OSError as exc:
        raise TactileError(f"{out}: cannot write the plot ({exc.strerror})") from exc
    finally:
        plt.close(fig)
