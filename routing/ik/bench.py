"""``routing bench ik [--json]``: time the IK solvers on the paper's two experiments.

For every step of both experiments (Sec. IV-A), each method solves the step warm-started
from its own previous solution; ``ms`` is the median wall time of ``--repeats`` solves of
that step from the same warm start (``ms_min``: the fastest of them; ``cpu_ms``: median CPU time of
this process; both less sensitive to other jobs on the machine). JSON output (one object):

    {"method": "fast", "model": "...", "repeats": N,
     "global_rotation": {"ms": [5], "weighted_error": [5], "iterations": [5], ...},
     "v_shape_rotation": {..., "grip_angle_deg": [5]},
     "slsqp": {"global_rotation": {...}, "v_shape_rotation": {...}},
     "dls": {"global_rotation": {...}, "v_shape_rotation": {...}}}

The top-level task entries are those of ``--method`` (default "fast"); the other methods
are listed under their names.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from typing import Any

import numpy as np

from routing.errors import ConfigError
from routing.ik.experiments import (
    EXPERIMENTS,
    GLOBAL_ROTATION_ANGLES_DEG,
    V_SHAPE_ANGLES_DEG,
    ExperimentRun,
    run_experiment,
)
from routing.ik.model import RobotKinematics
from routing.ik.solvers import METHODS

ANGLES = {"global_rotation": GLOBAL_ROTATION_ANGLES_DEG, "v_shape_rotation": V_SHAPE_ANGLES_DEG}


def bench_configure(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``routing bench ik``."""
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--repeats", type=int, default=30,
                        help="solves per step for the median time (default 30)")
    parser.add_argument("--method", default="fast", choices=METHODS,
                        help="method of the top-level entries (default fast)")
    parser.add_argument("--model", default=None,
                        help="robot MJCF or URDF (default: the project MJCF)")
    parser.add_argument("--model-bounds", action="store_true",
                        help="use the model's bound of joint '0' instead of the authors' +-pi/4")


def _entry(run: ExperimentRun) -> dict[str, Any]:
    out: dict[str, Any] = {
        "angle_deg": list(ANGLES[run.experiment]),
        "ms": [round(t, 4) for t in run.ms],
        "ms_min": [round(t, 4) for t in run.ms_min],
        "cpu_ms": [round(t, 4) for t in run.cpu_ms],
        "weighted_error": [float(f"{e:.8g}") for e in run.weighted_error],
        "iterations": run.iterations,
        "converged": [r.converged for r in run.results],
        "relative_tip_error_mm": [round(1e3 * e, 4) for e in run.relative_tip_error_m],
    }
    if run.grip_angle_deg:
        out["grip_angle_deg"] = [round(a, 3) for a in run.grip_angle_deg]
    return out


def run_benchmark(kin: RobotKinematics, repeats: int, method: str = "fast",
                  authors_bounds: bool = True) -> dict[str, Any]:
    """All methods on both tasks; the JSON-ready result described in the module docstring."""
    result: dict[str, Any] = {"method": method, "model": str(kin.path), "repeats": repeats,
                              "authors_bounds": authors_bounds, "cpu_count": os.cpu_count()}
    for t in EXPERIMENTS:  # untimed warm-up pass (caches, CPU clock) before the first timed solve
        run_experiment(kin, t, method, authors_bounds=authors_bounds)
    from routing.progress import progress

    methods = [method, *[x for x in METHODS if x != method]]
    bar = progress(total=len(methods) * len(EXPERIMENTS), desc="bench ik", unit="experiment")
    for m in methods:
        block = {}
        for t in EXPERIMENTS:
            block[t] = _entry(run_experiment(kin, t, m, repeats=repeats, authors_bounds=authors_bounds))
            bar.update(1)
        if m == method:
            result.update(block)
        else:
            result[m] = block
    bar.close()
    return result


def format_table(result: dict[str, Any]) -> str:
    """Readable table of :func:`run_benchmark`'s result."""
    method = result["method"]
    methods = [method, *[m for m in METHODS if m != method]]
    lines = [f"IK benchmark on {result['model']} (median of {result['repeats']} solves per step, "
             f"warm start = previous step's solution)"]
    for task in EXPERIMENTS:
        lines.append("")
        lines.append(task)
        head = f"{'angle':>6}" + "".join(f" | {m + ' ms':>10} {'w.err':>10} {'it':>4}" for m in methods)
        if task == "v_shape_rotation":
            head += " | grip deg (" + method + ")"
        lines.append(head)
        lines.append("-" * len(head))
        for k, angle in enumerate(ANGLES[task]):
            row = f"{angle:>6.0f}"
            for m in methods:
                e = result[task] if m == method else result[m][task]
                ms = e["ms"][k] if e["ms"] else float("nan")
                row += f" | {ms:>10.3f} {e['weighted_error'][k]:>10.6f} {e['iterations'][k]:>4d}"
            if task == "v_shape_rotation":
                row += f" | {result[task]['grip_angle_deg'][k]:.2f}"
            lines.append(row)
        med = []
        for m in methods:
            e = result[task] if m == method else result[m][task]
            if e["ms"]:
                med.append(f"{m} {np.median(e['ms']):.3f} ms (CPU {np.median(e['cpu_ms']):.3f})")
        lines.append("median over steps, wall (CPU): " + ", ".join(med))
    return "\n".join(lines)


def bench_main(args: argparse.Namespace) -> int:
    """Entry point of ``routing bench ik``."""
    repeats = int(args.repeats)
    if repeats < 1:
        raise ConfigError(f"--repeats: expected an integer >= 1, got {repeats}")
    kin = RobotKinematics(args.model)
    result = run_benchmark(kin, repeats, args.method, authors_bounds=not args.model_bounds)
    if args.json:
        json.dump(result, sys.stdout)
        sys.stdout.write("\n")
    else:
        print(format_table(result))
    return 0
