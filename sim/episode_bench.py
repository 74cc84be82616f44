"""``routing bench episode TREE [--seed N] [--nominal] [--json]``: where an episode's wall
time goes, beside the bare physics of the same scene (wired in routing/cli.py).

One episode of the tree runs as ``routing run`` runs it (sim backend, the same seed
semantics: the seed samples the file's ``randomize:`` unless ``--nominal``, and seeds the
cable shape and the GelSight noise; ``result.json``, ``ticks.jsonl`` and ``samples.jsonl``
are written to a temporary folder, or to ``--out``) with a :class:`routing.profiling.Profiler`
active. Its tick loop's wall time is split into the sections of :mod:`routing.profiling`
(``runner`` is the rest of the loop: status checks, node durations). Then, in the same
process, a freshly built copy of the same scene is stepped with the robot's controls held
at home for as many physics steps as the episode took (``mj_step`` alone, timed around the
loop): ``physics_only_wall_s``. ``overhead_ratio = wall_s / physics_only_wall_s``; 1 would
mean that the controller, the sensors, the tree and the logs cost nothing.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from routing.errors import ConfigError


def bench_episode_configure(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``routing bench episode``."""
    parser.add_argument("file", metavar="TREE", help="YAML tree file (sim backend)")
    parser.add_argument("--seed", type=int, default=0, help="random seed of the episode (0)")
    parser.add_argument("--nominal", action="store_true",
                        help="ignore the file's randomize: section (as routing run --nominal)")
    parser.add_argument("--max-time", type=float, default=None, metavar="S",
                        help="time limit in backend seconds (default: the file's)")
    parser.add_argument("--out", type=Path, default=None, metavar="DIR",
                        help="keep the run's files there (default: a temporary folder, "
                             "deleted); must be new or empty")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def physics_only_wall_s(tree_file: Any, seed: int, n_steps: int) -> tuple[float, float, float]:
    """(wall s, CPU s, sim s) of ``n_steps`` bare ``mj_step`` calls on a freshly built copy of the
    tree's scene (same seed and backend options, flat tactile source, robot controls held
    at the settled home posture)."""
    import mujoco

    from sim.backend import create

    options = dict(getattr(tree_file, "backend_options", None) or {})
    options.pop("tactile", None)
    options.pop("tactile_noise_scale", None)
    bundle = create(tree_file.scene, seed=seed, tactile="placeholder", **options)
    be = bundle.backend
    try:
        model, data = be.model, be.data
        t0_sim = float(data.time)
        step = mujoco.mj_step
        c0 = time.process_time()
        t0 = time.perf_counter()
        for _ in range(n_steps):
            step(model, data)
        wall = time.perf_counter() - t0
        cpu = time.process_time() - c0
        return wall, cpu, float(data.time) - t0_sim
    finally:
        be.close()


def bench_episode(tree_path: str | Path, seed: int = 0, nominal: bool = False,
                  max_time_s: float | None = None, out_dir: Path | None = None) -> dict[str, Any]:
    """Run one episode with the profiler and the bare physics after it; see the module doc.

    Returns ``{"sim_s", "wall_s", "physics_only_wall_s", "overhead_ratio", "split_s", ...}``
    (seconds; ``split_s`` holds the exclusive wall time of each section, summing to
    ``wall_s``)."""
    from routing import profiling
    from routing.tree.loader import load_tree
    from routing.tree.runner import RunConfig, run_tree

    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"--seed must be an integer >= 0, got {seed!r}")
    if max_time_s is not None and not (0 < max_time_s < 1e6):
        raise ConfigError(f"--max-time must be a number of seconds > 0, got {max_time_s}")
    tf = load_tree(tree_path, seed=None if nominal else seed)
    prof = profiling.Profiler()
    tmp = None
    if out_dir is None:
        tmp = tempfile.TemporaryDirectory(prefix="routing-bench-episode-")
        out_dir = Path(tmp.name)
    try:
        cfg = RunConfig(backend="sim", seed=seed, out_dir=out_dir, max_time_s=max_time_s,
                        log_stream=sys.stderr)
        with profiling.use(prof):
            result = run_tree(tf, cfg)
    finally:
        if tmp is not None:
            tmp.cleanup()
    wall = float(prof.window_s)
    split = prof.split_s()
    split["runner"] = max(0.0, wall - sum(v for k, v in split.items() if k != "runner"))
    n_steps = int(result["ticks"]) * int(result["backend_info"].get("n_substeps", 1))
    phys_wall, phys_cpu, phys_sim = physics_only_wall_s(tf, seed, n_steps)
    sim_s = float(result["sim_time_s"])
    try:
        load = [round(v, 2) for v in os.getloadavg()]
    except OSError:
        load = None
    return {
        "tree": str(tree_path), "seed": seed, "nominal": nominal,
        "status": result["status"], "success": result["success"],
        "sim_s": sim_s, "wall_s": wall,
        "physics_only_wall_s": phys_wall, "physics_only_sim_s": phys_sim,
        "overhead_ratio": wall / phys_wall if phys_wall > 0 else None,
        # the same ratio in CPU time of this process (less sensitive to a loaded machine),
        # and against the episode's own mj_step time (contacts and motion make those steps
        # dearer than the bare scene's)
        "cpu_s": prof.window_cpu_s, "physics_only_cpu_s": phys_cpu,
        "overhead_ratio_cpu": prof.window_cpu_s / phys_cpu if phys_cpu > 0 else None,
        "overhead_ratio_vs_episode_physics": (wall / split["physics"] if split["physics"] > 0
                                              else None),
        "realtime_factor": sim_s / wall if wall > 0 else None,
        "physics_only_realtime_factor": phys_sim / phys_wall if phys_wall > 0 else None,
        "split_s": split, "calls": dict(prof.calls),
        "ticks": result["ticks"], "physics_steps": n_steps,
        "load_average": load, "metrics": result.get("metrics"),
    }


def bench_episode_main(args: argparse.Namespace) -> int:
    """Print the split of one episode's wall time and the overhead ratio."""
    if args.out is not None:
        from routing.outpaths import prepare_out_dir

        prepare_out_dir(args.out)
    res = bench_episode(args.file, args.seed, args.nominal, args.max_time, args.out)
    if args.json:
        print(json.dumps(res))
        return 0
    print(f"{res['tree']} seed {res['seed']}: {res['status']}, sim {res['sim_s']:.2f} s in "
          f"{res['wall_s']:.2f} s wall ({res['realtime_factor']:.2f}x real time); bare physics "
          f"{res['physics_only_wall_s']:.2f} s ({res['physics_only_realtime_factor']:.2f}x); "
          f"overhead ratio {res['overhead_ratio']:.2f} (CPU time {res['overhead_ratio_cpu']:.2f}; "
          f"vs the episode's own mj_step time {res['overhead_ratio_vs_episode_physics']:.2f})")
    for name, sec in res["split_s"].items():
        share = 100.0 * sec / res["wall_s"] if res["wall_s"] > 0 else 0.0
        print(f"  {name:9s} {sec:7.3f} s  {share:5.1f} %  ({res['calls'].get(name, '-')} calls)")
    if res["load_average"] is not None:
        print(f"  load average {res['load_average'][0]:.2f} (1 min)")
    return 0
