"""Contact quality while following, against the simulation's truth (docs/skills.md, issue 12).

    python examples/tactile_follow_quality.py --preset usb --speed 0.05 --distance 0.15
    python examples/tactile_follow_quality.py --preset rope --theta-min-deg 8 --shear-threshold-mm 0.5

Runs trees/follow_while_holding.yaml with the preset, speed and distance replaced and prints,
for ParallelToV and FollowWhileHolding: good estimates / all new estimates, the reasons of the
others, the estimator's axis-angle error (median, p90) and offset error at x = 0 (median)
against the rod's polyline inside the gel footprint in sensor 0's frame, and the contact area.
"""

from __future__ import annotations

import argparse
import collections
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sim.tactile_placeholder import sensor_poses_w  # noqa: E402
from skills.controller import controller_for  # noqa: E402
from tests.skills.simtree import TREES, run_tree  # noqa: E402

HALF_GEL_M = (0.00715, 0.0093)


def true_axis_in_sensor0(b, gt) -> tuple[np.ndarray, np.ndarray] | None:
    """(unit axis, point at x = 0) of the rod inside sensor 0's gel footprint, or None."""
    T = sensor_poses_w(b.model, b.data)[0]
    loc = (gt.cable_vertices_w() - T[:3, 3]) @ T[:3, :3]
    u = np.linspace(0.0, 1.0, 8)[None, :, None]
    pts = (loc[:-1, None] * (1 - u) + loc[1:, None] * u).reshape(-1, 3)
    pts = pts[(abs(pts[:, 0]) < HALF_GEL_M[0]) & (abs(pts[:, 1]) < HALF_GEL_M[1])]
    if len(pts) < 3:
        return None
    c = pts.mean(0)
    a = np.linalg.svd(pts - c)[2][0]
    a *= np.sign(a[0]) or 1.0
    return a, c - a * c[0] / a[0]


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--preset", default="usb")
    ap.add_argument("--speed", type=float, default=0.05)
    ap.add_argument("--distance", type=float, default=0.15)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tactile", default="gelsight")
    ap.add_argument("--theta-min-deg", type=float, default=15.0,
                    help="gripping-angle floor of ParallelToV and FollowWhileHolding (paper: 15)")
    ap.add_argument("--shear-threshold-mm", type=float, default=0.3,
                    help="FollowWhileHolding's shear_threshold_mm (default 0.3)")
    a = ap.parse_args()
    text = (TREES / "follow_while_holding.yaml").read_text().replace(
        "speed: 0.05", f"speed: {a.speed}").replace("distance: 0.5", f"distance: {a.distance}").replace(
        "preset: usb", f"preset: {a.preset}").replace(
        "- skill: ParallelToV", f"- skill: ParallelToV\n      params: {{theta_min_deg: {a.theta_min_deg}}}"
    ).replace("speed_m_s: $constants.speed,",
              f"speed_m_s: $constants.speed, theta_min_deg: {a.theta_min_deg}, "
              f"shear_threshold_mm: {a.shear_threshold_mm},")
    rows: dict[str, list] = collections.defaultdict(list)
    last = {"stamp": None}

    def hook(b, gt, leaf):
        ctl = controller_for(b)
        e, st = ctl._last_estimate, ctl._last_estimate_stamp
        if e is None or st == last["stamp"]:
            return
        last["stamp"] = st
        row = {"good": bool(e.good_contact), "reason": (e.reason or "")[:30],
               "area": sum(e.n_points) * ctl.estimator.params.pixel_area_mm2
               * ctl.estimator.params.point_stride_px ** 2}
        truth = true_axis_in_sensor0(b, gt) if e.good_contact else None
        if truth is not None:
            axis, p0 = truth
            row["angle_deg"] = float(np.degrees(np.arccos(min(1.0, abs(float(axis @ e.axis))))))
            row["offset_mm"] = float(np.linalg.norm((p0 - e.pose[:3])[1:]) * 1e3)
        rows[leaf].append(row)

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "fwh.yaml"
        path.write_text(text)
        ep = run_tree(path, seed=a.seed, tactile=a.tactile, max_sim_s=60.0, hook=hook)
    print(f"{a.preset} {a.speed} m/s {a.distance} m seed {a.seed}: {ep.status}, "
          f"{ep.root.tip().feedback_message if ep.root.tip() else ''}")
    by_name = {n.name: n for n in ep.root.iterate()}
    v, f = by_name.get("ParallelToV"), by_name.get("FollowWhileHolding")
    if v is not None and v.final is not None:
        print(f"  ParallelToV ended at {np.degrees(v.final):.1f} deg")
    if f is not None and f.trace:
        th = np.degrees([row[2] for row in f.trace])
        print(f"  FollowWhileHolding theta {th.min():.1f}..{th.max():.1f} deg, at the end {th[-1]:.1f}")
    for leaf in ("ParallelToV", "FollowWhileHolding"):
        rr = rows.get(leaf, [])
        if not rr:
            continue
        good = sum(r["good"] for r in rr)
        why = collections.Counter(r["reason"] for r in rr if not r["good"])
        ang = [r["angle_deg"] for r in rr if "angle_deg" in r]
        off = [r["offset_mm"] for r in rr if "offset_mm" in r]
        area = [r["area"] for r in rr]
        print(f"  {leaf}: good {good}/{len(rr)} ({good / len(rr):.0%}); others: {dict(why)}")
        if ang:
            print(f"    axis angle error median {np.median(ang):.2f} p90 {np.percentile(ang, 90):.2f} deg, "
                  f"offset error median {np.median(off):.2f} mm; contact area median "
                  f"{np.median(area):.1f} p10 {np.percentile(area, 10):.1f} mm^2")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
