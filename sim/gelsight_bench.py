"""``routing bench tactile-sim``: time the simulated GelSight Mini (ms per pair of frames).

Two parts: the renderer alone (:class:`sim.gelsight.GelSightSim`, warm caches) and inside the
MuJoCo record scene (:class:`sim.gelsight_record.RecordScene`, physics between frames).
Results and the budget: docs/gelsight.md.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from routing.errors import ConfigError
from sim.gelsight import GelSightParams, GelSightSim
from sim.gelsight_record import RecordScene


def bench_tactile_configure(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``routing bench tactile-sim``."""
    parser.add_argument("--pairs", type=int, default=150, help="pairs of frames per part (default 150)")
    parser.add_argument("--stride", type=int, default=None, help="render stride in px (1, 2, 4; default 2)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--target-ms", type=float, default=3.0, help="budget per pair, ms (default 3)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def bench_tactile(pairs: int = 150, stride: int | None = None, seed: int = 0) -> dict:
    """Time the rendering of frame pairs (ms): ``loop`` renders a cable squeezed between two
    pads at random in-hand poses back to back (warm caches); ``scene`` renders inside the
    MuJoCo record scene, physics stepping between frames (cold caches, as in a backend).
    Wall-clock and CPU (process) times; medians and 90th percentiles."""
    if isinstance(pairs, bool) or not isinstance(pairs, int) or pairs < 1:
        raise ConfigError(f"--pairs {pairs!r}: expected an integer >= 1")
    kw = {} if stride is None else {"render_stride": stride}
    params = GelSightParams(**kw)
    sim = GelSightSim(params, seed=seed)
    rng = np.random.default_rng(seed)
    radius = 2.5e-3
    gap = 2 * radius - 0.6e-3
    pose0 = np.eye(4)
    pose1 = np.diag([-1.0, 1.0, -1.0, 1.0])
    pose1[2, 3] = gap
    xs = np.linspace(-0.033, 0.033, 13)
    from routing.progress import progress

    for k in progress(range(pairs + 5), desc="bench tactile-sim", unit="pair"):
        yaw = math.radians(-30 + 55 * rng.random())
        off = rng.uniform(-3e-3, 3e-3)
        verts = np.stack([xs * math.cos(yaw), off + xs * math.sin(yaw), np.full_like(xs, gap / 2)], axis=1)
        sim.render_pair(k / params.fps, (pose0, pose1), [(verts, radius)])
    loop_wall = np.array(sim.stats.per_pair_s)[5:] * 1e3
    loop_cpu = np.array(sim.stats.per_pair_cpu_s)[5:] * 1e3
    scene = RecordScene("default", pairs, seed, params)
    for _ in progress(scene.run(), total=pairs, desc="bench tactile-sim (scene)", unit="pair"):
        pass
    sc_wall = np.array(scene.sim.stats.per_pair_s) * 1e3
    sc_cpu = np.array(scene.sim.stats.per_pair_cpu_s) * 1e3

    def summary(a: np.ndarray) -> dict:
        return {"median_ms": float(np.median(a)), "p90_ms": float(np.percentile(a, 90)),
                "max_ms": float(a.max())}

    return {"pairs": pairs, "render_stride": params.render_stride,
            "loop_wall": summary(loop_wall), "loop_cpu": summary(loop_cpu),
            "scene_wall": summary(sc_wall), "scene_cpu": summary(sc_cpu)}


def bench_tactile_main(args: argparse.Namespace) -> int:
    """Print the per-pair rendering times; exit 1 when a CPU-time median exceeds the budget
    (CPU time: the machine may be shared; wall times are printed too)."""
    res = bench_tactile(args.pairs, args.stride, args.seed)
    worst = max(res["loop_cpu"]["median_ms"], res["scene_cpu"]["median_ms"])
    res["target_ms"] = args.target_ms
    res["ok"] = worst <= args.target_ms
    if args.json:
        import json

        print(json.dumps(res))
    else:
        for part in ("loop", "scene"):
            w, c = res[f"{part}_wall"], res[f"{part}_cpu"]
            print(f"tactile-sim {part:5s}: {res['pairs']} pairs, stride {res['render_stride']}: CPU median "
                  f"{c['median_ms']:.2f} ms/pair (p90 {c['p90_ms']:.2f}), wall median {w['median_ms']:.2f} "
                  f"(p90 {w['p90_ms']:.2f}, max {w['max_ms']:.2f})")
        print(f"budget {args.target_ms:.1f} ms per pair: {'ok' if res['ok'] else 'EXCEEDED'}")
    return 0 if res["ok"] else 1
