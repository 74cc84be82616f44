"""Contact quality while following, against the simulation's truth (docs/skills.md, issue 12).

    python examples/tactile_follow_quality.py --preset usb --speed 0.05 --distance 0.15
    python examples/tactile_follow_quality.py --preset rope --theta-min-deg 30   # the demo's V floor
    python examples/tactile_follow_quality.py --table --seeds 0-4 --workers 2   # docs/skills.md

Runs trees/follow_while_holding.yaml with the preset, speed and distance replaced and prints,
for ParallelToV and FollowWhileHolding: good estimates / all new estimates, the reasons of the
others, the estimator's axis-angle error (median, p90) and offset error at x = 0 (median)
against the rod's polyline inside the gel footprint in sensor 0's frame, and the contact area.

``--table`` runs every preset at 0.025, 0.05 and 0.10 m/s (0.1 m at 0.025 m/s, 0.15 m
otherwise) on each seed of ``--seeds`` and prints FollowWhileHolding's good estimates pooled
per cell, then per preset the median over the runs of the axis-angle error median (its p90)
and of the offset error median: the tables of docs/skills.md.
"""

from __future__ import annotations

import argparse
import collections
import multiprocessing
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sim.experiments.paper import PRESETS  # noqa: E402
from sim.tactile_placeholder import sensor_poses_w  # noqa: E402
from skills.controller import controller_for  # noqa: E402
from tests.skills.simtree import follow_tree_text, run_tree  # noqa: E402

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


SPEEDS_M_S = (0.025, 0.05, 0.10)


def measure(preset: str, speed: float, distance: float, seed: int, tactile: str = "gelsight",
            theta_min_deg: float = 15.0, shear_threshold_mm: float = 0.3) -> dict:
    """One run: {"status", "message", "rows": {leaf: [per new estimate]}, "v_final_deg",
    "theta_deg": (min, max, end) of FollowWhileHolding or None}."""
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
        path.write_text(follow_tree_text(preset, speed, distance, theta_min_deg, shear_threshold_mm))
        ep = run_tree(path, seed=seed, tactile=tactile, max_sim_s=60.0, hook=hook)
    by_name = {n.name: n for n in ep.root.iterate()}
    v, f = by_name.get("ParallelToV"), by_name.get("FollowWhileHolding")
    th = np.degrees([row[2] for row in f.trace]) if f is not None and f.trace else None
    return {"status": ep.status.name, "message": ep.root.tip().feedback_message if ep.root.tip() else "",
            "rows": dict(rows),
            "v_final_deg": float(np.degrees(v.final)) if v is not None and v.final is not None else None,
            "theta_deg": None if th is None else (float(th.min()), float(th.max()), float(th[-1]))}


def print_run(a: argparse.Namespace, run: dict) -> None:
    print(f"{a.preset} {a.speed} m/s {a.distance} m seed {a.seed}: Status.{run['status']}, "
          f"{run['message']}")
    if run["v_final_deg"] is not None:
        print(f"  ParallelToV ended at {run['v_final_deg']:.1f} deg")
    if run["theta_deg"] is not None:
        lo, hi, end = run["theta_deg"]
        print(f"  FollowWhileHolding theta {lo:.1f}..{hi:.1f} deg, at the end {end:.1f}")
    for leaf in ("ParallelToV", "FollowWhileHolding"):
        rr = run["rows"].get(leaf, [])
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


def _cell(job: tuple) -> tuple:
    preset, speed, seed, tactile, theta_min_deg, shear = job
    run = measure(preset, speed, 0.1 if speed == 0.025 else 0.15, seed, tactile, theta_min_deg, shear)
    rr = run["rows"].get("FollowWhileHolding", [])
    ang = [r["angle_deg"] for r in rr if "angle_deg" in r]
    off = [r["offset_mm"] for r in rr if "offset_mm" in r]
    return (preset, speed, seed, run["status"], sum(r["good"] for r in rr), len(rr),
            (float(np.median(ang)), float(np.percentile(ang, 90))) if ang else None,
            float(np.median(off)) if off else None)


def print_table(results: list[tuple]) -> None:
    print("| preset | " + " | ".join(f"{v} m/s" for v in SPEEDS_M_S) + " | SUCCESS |")
    print("| --- | " + " | ".join("---" for _ in SPEEDS_M_S) + " | --- |")
    for p in PRESETS:
        cells, ok, n = [], 0, 0
        for v in SPEEDS_M_S:
            rs = [r for r in results if r[0] == p and r[1] == v]
            g, t = sum(r[4] for r in rs), sum(r[5] for r in rs)
            per = [round(100 * r[4] / r[5]) for r in rs if r[5]]
            cells.append(f"{g}/{t} ({100 * g / max(t, 1):.0f} %; {min(per, default=0)}-"
                         f"{max(per, default=0)})")
            ok += sum(r[3] == "SUCCESS" for r in rs)
            n += len(rs)
        print(f"| {p} | " + " | ".join(cells) + f" | {ok}/{n} |")
    print()
    for p in PRESETS:
        errs = [r for r in results if r[0] == p and r[6] is not None]
        if errs:
            print(f"{p}: axis angle error {np.median([r[6][0] for r in errs]):.2f} deg (p90 "
                  f"{np.median([r[6][1] for r in errs]):.1f}), offset error "
                  f"{np.median([r[7] for r in errs]):.2f} mm, medians over {len(errs)} runs")


def _seeds(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        out.extend(range(int(lo), int(hi or lo) + 1))
    return out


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
    ap.add_argument("--table", action="store_true",
                    help="every preset and speed on every seed of --seeds, pooled")
    ap.add_argument("--seeds", default="0-4", help="seeds of --table, e.g. 0-4 or 0,2,5")
    ap.add_argument("--workers", type=int, default=1, help="processes of --table")
    a = ap.parse_args()
    if not a.table:
        print_run(a, measure(a.preset, a.speed, a.distance, a.seed, a.tactile, a.theta_min_deg,
                             a.shear_threshold_mm))
        return 0
    jobs = [(p, v, s, a.tactile, a.theta_min_deg, a.shear_threshold_mm)
            for p in PRESETS for v in SPEEDS_M_S for s in _seeds(a.seeds)]
    if a.workers > 1:
        with multiprocessing.get_context("spawn").Pool(a.workers) as pool:
            results = pool.map(_cell, jobs, chunksize=1)
    else:
        results = [_cell(j) for j in jobs]
    print_table(results)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
