"""Reproduce the paper's remaining hand experiments in simulation (Sec. IV-B, IV-C-2..4, Fig. 10).

Each experiment runs a tree of trees/ (written by the skills engineer, not changed here)
through ``routing.tree.runner`` on the sim backend, with per-trial overrides of the scene,
``data:`` constants, top-level ``params:`` and skill parameters (see :data:`EXPERIMENTS`),
and judges every trial on ground truth (``sim.experiments.common.TruthRecorder``):

- ``shape``: Sec. IV-B shape following, both ends fixed, random planar curve per trial,
  thick power cable and thin USB cable (trees/shape_follow.yaml);
- ``dlos``: Sec. IV-C-2, the five DLO presets, random curved shape per trial
  (trees/follow_while_holding.yaml);
- ``speeds``: Sec. IV-C-3, USB at 0.025 / 0.05 / 0.10 m/s (trees/follow_while_holding.yaml);
- ``lifted``: Sec. IV-C-4, lifted cable, tactile feedback on vs off, clamp yaw random per
  trial (trees/lifted_follow.yaml, ``params.tactile``);
- ``routing``: Fig. 10, the simplified cable routing, grasp guess perturbed per trial
  (trees/cable_routing.yaml).

A trial succeeds when the tree's root returns SUCCESS and every ``success:`` criterion
holds (listed per experiment in the output): the harness's instead of the tree's for
``shape``, ``dlos`` and ``speeds`` (the trees' criteria are tuned to their own scene, e.g.
``fraction_between_pads`` counts the grasping time, which is most of a 0.10 m/s run); the
tree's own plus the harness's for ``tactile`` and ``routing``. ``dlos_straight`` (not in
the paper) is a diagnostic: the five presets on the tree's straight cable; so is
``lifted_presets``: IV-C-4's two cells on each of the five presets.
Every trial is one task of the sweep engines (``routing.sweep.run_tasks``: local process
pool or Ray). Usage::

    routing experiment dlos --trials 5 --workers 2 --out results/dlos
    routing experiment all --workers 2 --out results/paper      # table1 and these five

Writes per experiment ``results.json`` (set-up, criteria, every trial, ``rows`` with the
success rate and its Wilson 95 % interval), ``table.md`` (ours next to the paper's),
``NAME.md`` (the per-trial table), ``NAME.png`` and the trial folders
``NAME/CELL/seed_N/`` (``result.json`` = the trial record; ``run/`` = the tree actually run,
its result.json, ticks.jsonl, run.log). A trial with a record is reused when its
``run/tree.yaml`` is the tree this run would write, else run again.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from routing.errors import ConfigError, RoutingError, choices
from sim.experiments import common

REPO = common.REPO
TREES = REPO / "trees"
PRESETS = ("usb", "power", "rope", "wire", "tube")
SPEEDS_M_S = (0.025, 0.05, 0.10)
#: Following distance (m) of the follow-while-holding cells (the tree's own 0.5 m; Table I
#: used 1.0 m: see docs/experiments.md).
FOLLOW_DISTANCE_M = 0.5
#: Harness criteria of the follow-while-holding cells (ground truth, TruthRecorder).
FOLLOW_CRITERIA = ["cable_between_pads == true", "hand_held_fraction >= 0.9",
                   f"hand_followed_arc_m >= {0.9 * FOLLOW_DISTANCE_M:g}"]
#: Shape following: "reached the other end" = the pads' midpoint came within this distance
#: (m) of the far end's initial position while holding the cable.
SHAPE_END_TOL_M = 0.06
SHAPE_CRITERIA = [f"hand_far_end_min_dist_m <= {SHAPE_END_TOL_M:g}", "hand_held_fraction >= 0.9"]
LIFTED_CRITERIA = ["cable_between_pads == true", "hand_held_fraction >= 0.9"]
ROUTING_CRITERIA: list[str] = []  # the tree's own: seated in clip_b, between pads, 0.5 m
#: Clamp yaw spread (deg) of the lifted-cable trials (the fixed end's direction is unknown).
LIFTED_YAW_SPREAD_DEG = 10.0
#: Grasp-guess error (m, each of x and y, uniform) of the routing trials.
ROUTING_GUESS_ERR_M = 0.008


@dataclass
class Cell:
    """One row of an experiment: a label and ``make(seed) -> (tree dict, info)``."""

    label: str
    paper: str
    make: Callable[[int], tuple[dict[str, Any], dict[str, Any]]]


@dataclass
class Experiment:
    """One of the paper's experiments: cells run ``trials`` times each."""

    name: str
    title: str
    tree: Path
    criteria: list[str]
    setup: str
    cells: list[Cell] = field(default_factory=list)


def _rng(seed: int, salt: int):
    import numpy as np

    return np.random.default_rng([int(seed), salt])


def _with_criteria(doc: dict[str, Any], extra: list[str], keep_tree_criteria: bool) -> dict[str, Any]:
    """Set the harness criteria ``extra`` after (or instead of) the tree's own."""
    doc["success"] = (list(doc.get("success") or []) if keep_tree_criteria else []) + list(extra)
    return doc


# ---------------------------------------------------------------------------- cells
def _shape_cell(preset: str, cable_extra: dict[str, Any] | None = None,
                max_time_s: float | None = None) -> Cell:
    tree = TREES / "shape_follow.yaml"

    def make(seed: int) -> tuple[dict[str, Any], dict[str, Any]]:
        from routing.scene import DLO_PRESETS

        cable = {"preset": preset, "shape": "random", "seed": int(seed), **(cable_extra or {})}
        doc = common.tree_with_overrides(tree, scene={"cable": cable})
        pts = common.initial_cable_points_w(doc, seed)
        end = [float(v) for v in pts[-1]]
        gap = DLO_PRESETS[preset].diameter_m + 0.001
        doc = common.tree_with_overrides(
            tree, scene={"cable": cable}, max_time_s=max_time_s,
            skill_params={"ShapeFollow": {"end_m": end, "gap_m": gap}})
        return _with_criteria(doc, SHAPE_CRITERIA, False), {
            "end_m": end, "gap_m": gap, "shape_max_offset_m": common.max_offset_from_chord_m(pts)}

    return Cell(preset, "5/5", make)


def _follow_cell(label: str, preset: str, speed_m_s: float, curved: bool, paper: str) -> Cell:
    tree = TREES / "follow_while_holding.yaml"

    def make(seed: int) -> tuple[dict[str, Any], dict[str, Any]]:
        cable: dict[str, Any] = {"preset": preset}
        if curved:
            cable.update(shape="random", seed=int(seed), max_curvature_1_m=4.0)
        doc = common.tree_with_overrides(
            tree, scene={"cable": cable},
            data={"constants": {"speed": speed_m_s, "distance": FOLLOW_DISTANCE_M}},
            max_time_s=15.0 + FOLLOW_DISTANCE_M / speed_m_s + 10.0)
        pts = common.initial_cable_points_w(doc, seed)
        return _with_criteria(doc, FOLLOW_CRITERIA, False), {
            "preset": preset, "speed_m_s": speed_m_s, "curved": curved,
            "shape_max_offset_m": common.max_offset_from_chord_m(pts)}

    return Cell(label, paper, make)


def _tactile_cell(on: bool, preset: str | None = None) -> Cell:
    """IV-C-4's cell (tactile ``on`` or off); ``preset`` replaces the tree's cable (the
    ``lifted_presets`` diagnostic), None keeps it."""
    tree = TREES / "lifted_follow.yaml"

    def make(seed: int) -> tuple[dict[str, Any], dict[str, Any]]:
        yaw_deg = 90.0 + float(_rng(seed, 4).uniform(-1, 1)) * LIFTED_YAW_SPREAD_DEG
        scene: dict[str, Any] = {"clamp": {"yaw_rad": math.radians(yaw_deg)}}
        if preset is not None:
            scene["cable"] = {"preset": preset}
        doc = common.tree_with_overrides(tree, params={"tactile": on}, scene=scene)
        info = {"tactile": on, "clamp_yaw_deg": yaw_deg}
        if preset is not None:
            info["preset"] = preset
        return _with_criteria(doc, LIFTED_CRITERIA, True), info

    label = "tactile on" if on else "tactile off"
    if preset is None:
        return Cell(label, "5/5" if on else "fails", make)
    return Cell(f"{preset} {label}", "-", make)


def _routing_cell() -> Cell:
    tree = TREES / "cable_routing.yaml"

    def make(seed: int) -> tuple[dict[str, Any], dict[str, Any]]:
        base = common.tree_with_overrides(tree)
        guess = list(base["data"]["points"]["grasp_guess"])
        err = _rng(seed, 5).uniform(-1, 1, size=2) * ROUTING_GUESS_ERR_M
        guess = [guess[0] + float(err[0]), guess[1] + float(err[1]), guess[2]]
        doc = common.tree_with_overrides(tree, data={"points": {"grasp_guess": guess}})
        return _with_criteria(doc, ROUTING_CRITERIA, True), {"grasp_guess_m": guess,
                                                       "guess_error_m": err.tolist()}

    return Cell("routing", "5/5", make)


EXPERIMENTS: dict[str, Experiment] = {
    "shape": Experiment(
        "shape", "Sec. IV-B shape following (both ends fixed)", TREES / "shape_follow.yaml",
        SHAPE_CRITERIA,
        "trees/shape_follow.yaml: 0.3 m cable, both ends clamped at 5 cm, random planar curve "
        "(peak curvature 6 1/m) from the trial seed; ShapeFollow end_m = the far end's initial "
        "position, gap_m = diameter + 1 mm", [_shape_cell("power"), _shape_cell("usb")]),
    "shape_curved": Experiment(
        "shape_curved", "Diagnostic (not in the paper): shape following on stronger curves",
        TREES / "shape_follow.yaml", SHAPE_CRITERIA,
        "as shape but a 0.5 m cable with peak curvature 10 1/m (3-7 cm from the chord "
        "instead of 0.6-1.6 cm), time limit 60 s",
        [_shape_cell(p, {"length_m": 0.5, "max_curvature_1_m": 10.0}, 60.0)
         for p in ("power", "usb")]),
    "dlos": Experiment(
        "dlos", "Sec. IV-C-2 generalisation to five DLOs", TREES / "follow_while_holding.yaml",
        FOLLOW_CRITERIA,
        f"trees/follow_while_holding.yaml: 1.0 m cable, random curved shape from the trial seed "
        f"(peak curvature 4 1/m), +y of W at 0.025 m/s for {FOLLOW_DISTANCE_M:g} m",
        [_follow_cell(p, p, 0.025, True, "5/5") for p in PRESETS]),
    "dlos_straight": Experiment(
        "dlos_straight", "Diagnostic (not in the paper): five DLOs on a straight cable",
        TREES / "follow_while_holding.yaml", FOLLOW_CRITERIA,
        f"as dlos but the tree's straight 1.0 m cable (the seed sets the GelSight noise), "
        f"0.025 m/s for {FOLLOW_DISTANCE_M:g} m", [_follow_cell(p, p, 0.025, False, "-") for p in PRESETS]),
    "speeds": Experiment(
        "speeds", "Sec. IV-C-3 following speeds (USB)", TREES / "follow_while_holding.yaml",
        FOLLOW_CRITERIA,
        f"trees/follow_while_holding.yaml: USB, 1.0 m straight cable (the tree's scene; the seed "
        f"sets the GelSight noise), +y of W for {FOLLOW_DISTANCE_M:g} m",
        [_follow_cell(f"{v:g} m/s", "usb", v, False, "5/5") for v in SPEEDS_M_S]),
    "lifted": Experiment(
        "lifted", "Sec. IV-C-4 tactile feedback on vs off (lifted cable)",
        TREES / "lifted_follow.yaml", LIFTED_CRITERIA,
        f"trees/lifted_follow.yaml (its direction, speed and distance), clamp yaw 90 deg + "
        f"U(-{LIFTED_YAW_SPREAD_DEG:g}, {LIFTED_YAW_SPREAD_DEG:g}) deg from the trial seed (the "
        f"controller does not know the fixed end)", [_tactile_cell(True), _tactile_cell(False)]),
    "lifted_presets": Experiment(
        "lifted_presets", "Diagnostic (not in the paper): IV-C-4 on every preset",
        TREES / "lifted_follow.yaml", LIFTED_CRITERIA,
        "as lifted, with the cable's preset replaced by each of the five",
        [_tactile_cell(on, p) for p in PRESETS for on in (True, False)]),
    "routing": Experiment(
        "routing", "Fig. 10 simplified cable routing", TREES / "cable_routing.yaml",
        ROUTING_CRITERIA,
        f"trees/cable_routing.yaml, grasp guess off by U(-{ROUTING_GUESS_ERR_M * 1e3:g}, "
        f"{ROUTING_GUESS_ERR_M * 1e3:g}) mm in x and y from the trial seed", [_routing_cell()]),
}

#: Ground-truth metrics copied into every trial record.
TRIAL_METRICS = ("hand_followed_arc_m", "hand_held_fraction", "hand_start_arc_m",
                 "hand_lateral_range_m", "hand_far_end_min_dist_m", "cable_between_pads",
                 "grasp_arc_length_max_m", "fraction_between_pads", "seated_fixtures",
                 "ever_seated_fixtures", "follow_in_plane_misalign_deg_mean",
                 "follow_in_plane_misalign_deg_max", "follow_out_of_plane_misalign_deg_mean",
                 "follow_out_of_plane_misalign_deg_max", "hand_first_held_s", "hand_last_held_s",
                 "follow_windows_s")


# ---------------------------------------------------------------------------- trials
def trial_record(result: dict[str, Any], info: dict[str, Any], seed: int) -> dict[str, Any]:
    """The JSON record of one trial from the runner's result dict."""
    m = result.get("metrics") or {}
    failed = [f"{c['metric']} {c['op']} {c['value']!r} (actual {c.get('actual')!r})"
              for c in result.get("criteria") or [] if not c.get("passed")]
    return {"seed": seed, "success": bool(result.get("success")), "status": result.get("status"),
            "reason": result.get("reason"), "failed_criteria": failed,
            "sim_time_s": result.get("sim_time_s"), "wall_time_s": result.get("wall_time_s"),
            "realtime_factor": result.get("realtime_factor"),
            "metrics": {k: m.get(k) for k in TRIAL_METRICS}, "overrides": info}


def _cell_dir(out: Path, exp: Experiment, cell: Cell, seed: int) -> Path:
    return out / exp.name / cell.label.replace(" ", "_").replace("/", "_") / f"seed_{seed}"


def _cell(name: str, label: str) -> tuple[Experiment, Cell]:
    exp = EXPERIMENTS[name]
    return exp, next(c for c in exp.cells if c.label == label)


def trial_task(out_dir: Path, experiment: str, cell: str, seed: int,
               code: dict[str, Any] | None = None) -> dict[str, Any]:
    """One trial (a task of routing.sweep): make the cell's tree for ``seed``, run it in
    ``out_dir/run`` and return the trial record (:func:`trial_record`)."""
    _, c = _cell(experiment, cell)
    doc, info = c.make(int(seed))
    result = common.run_tree_trial(doc, Path(out_dir) / "run", int(seed))
    rec = trial_record(result, info, int(seed))
    rec["code"] = dict(code or {})
    return rec


def experiment_tasks(names: list[str], seeds: list[int], out: Path,
                     code: dict[str, Any]) -> list[Any]:
    """The tasks of every cell and seed of the experiments ``names``; a stale record (its
    ``run/tree.yaml`` is not the tree this code makes) is removed so that it runs again."""
    import yaml

    from routing.sweep import Task

    tasks = []
    for name in names:
        exp = EXPERIMENTS[name]
        for cell in exp.cells:
            for seed in seeds:
                tdir = _cell_dir(out, exp, cell, seed)
                ran = tdir / "run" / "tree.yaml"
                if (tdir / "result.json").is_file():
                    doc, _ = cell.make(seed)
                    if not ran.is_file() or ran.read_text(encoding="utf-8") != yaml.safe_dump(
                            doc, sort_keys=False):
                        (tdir / "result.json").unlink()
                tasks.append(Task(f"{name}/{cell.label}/{seed}", tdir,
                                  "sim.experiments.paper:trial_task",
                                  {"experiment": name, "cell": cell.label, "seed": int(seed),
                                   "code": code}))
    return tasks


def summarise(trials: list[dict[str, Any]]) -> dict[str, Any]:
    """Successes, and mean/min/max of the followed arc length and held fraction."""
    out: dict[str, Any] = {"n": len(trials), "successes": sum(t["success"] for t in trials),
                           "root_successes": sum(t["status"] == "SUCCESS" for t in trials)}
    for key in ("hand_followed_arc_m", "hand_held_fraction", "hand_far_end_min_dist_m",
                "follow_in_plane_misalign_deg_mean", "follow_in_plane_misalign_deg_max"):
        vals = [t["metrics"][key] for t in trials if isinstance(t["metrics"].get(key), (int, float))]
        out[key] = ({"mean": sum(vals) / len(vals), "min": min(vals), "max": max(vals)}
                    if vals else None)
    return out


def _fmt(v: Any, nd: int = 3) -> str:
    if isinstance(v, dict):
        return f"{v['mean']:.{nd}f} ({v['min']:.{nd}f}..{v['max']:.{nd}f})"
    if isinstance(v, float):
        return f"{v:.{nd}f}"
    return "-" if v is None else str(v)


def _code_text(code: dict[str, Any]) -> str:
    dirty = code.get("dirty") or []
    return (f"{code.get('commit')}" + (f" + uncommitted {', '.join(dirty)}" if dirty else "")
            + (f" ({code['date']})" if code.get("date") else ""))


def markdown(exp: Experiment, cells: dict[str, dict[str, Any]], state: dict[str, Any],
             n_requested: int) -> str:
    """The experiment's table (successes next to the paper's) and the per-trial list."""
    lines = [f"# {exp.title} (simulation)", "",
             "Code of the trials (commit, uncommitted files, when the process started): "
             + "; ".join(sorted({_code_text(t.get("code") or {}) for c in cells.values()
                                 for t in c["trials"]})) + ".", "", f"Set-up: {exp.setup}.", "",
             "Success = tree root SUCCESS and all criteria: "
             + "; ".join(f"`{c}`" for c in cells[next(iter(cells))]["criteria"]) + ".", ""]
    short = [lab for lab, c in cells.items() if c["summary"]["n"] < n_requested]
    if short:
        lines += [f"**Fewer trials than requested ({n_requested}) in: {', '.join(short)}.**", ""]
    far = exp.name.startswith("shape")  # the far-end distance means something there only
    lines += ["| cell | success (sim) | paper | tree root SUCCESS | followed arc m, mean (min..max) | "
              "held fraction | " + ("closest to far end m | " if far else "")
              + "in-plane misalign. deg: mean of means / max of maxes |",
              "| --- | --- | --- | --- | --- | --- | " + ("--- | " if far else "") + "--- |"]
    for lab, c in cells.items():
        s = c["summary"]
        mis_mean, mis_max = s["follow_in_plane_misalign_deg_mean"], s["follow_in_plane_misalign_deg_max"]
        mis = "-" if mis_mean is None or mis_max is None else \
            f"{mis_mean['mean']:.1f} / {mis_max['max']:.1f}"
        lines.append(f"| {lab} | {s['successes']}/{s['n']} | {c['paper']} | "
                     f"{s['root_successes']}/{s['n']} | {_fmt(s['hand_followed_arc_m'])} | "
                     f"{_fmt(s['hand_held_fraction'], 2)} | "
                     + (f"{_fmt(s['hand_far_end_min_dist_m'])} | " if far else "") + f"{mis} |")
    lines += ["", "| cell | seed | result | status | followed m | held | note |",
              "| --- | --- | --- | --- | --- | --- | --- |"]
    for lab, c in cells.items():
        for t in c["trials"]:
            m = t["metrics"]
            why = t["reason"] if t["status"] != "SUCCESS" else "; ".join(t["failed_criteria"])
            note = "" if t["success"] else str(why or "").replace("|", "/")[:200]
            if exp.name == "routing":
                note += f" (ever seated: {', '.join(m.get('ever_seated_fixtures') or []) or 'none'})"
            lines.append(f"| {lab} | {t['seed']} | {'ok' if t['success'] else 'FAIL'} | "
                         f"{t['status']} | {_fmt(m.get('hand_followed_arc_m'))} | "
                         f"{_fmt(m.get('hand_held_fraction'), 2)} | {note} |")
    return "\n".join(lines) + "\n"


def code_state() -> dict[str, Any]:
    """The commit and uncommitted files now, with the UTC time (call it at process start:
    the modules are loaded then)."""
    return dict(common.git_state(), date=time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()))


def results_rows(cells: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per cell: successes, rate and Wilson 95 % interval, the paper's result."""
    from routing.sweep import wilson95

    rows = []
    for lab, c in cells.items():
        s = c["summary"]
        lo, hi = wilson95(s["successes"], s["n"])
        rows.append({"cell": lab, "trials": s["n"], "successes": s["successes"],
                     "success_rate": s["successes"] / s["n"] if s["n"] else None,
                     "wilson95": [lo, hi], "paper": c["paper"],
                     "followed_arc_m": [t["metrics"].get("hand_followed_arc_m")
                                        for t in c["trials"]]})
    return rows


def table_md(exp: Experiment, rows: list[dict[str, Any]]) -> str:
    """table.md: our success rate with its Wilson 95 % interval and the paper's result."""
    from sim.experiments.table1 import mean_ci95

    lines = [f"# {exp.title} (simulation)", "",
             "| cell | success (sim) | rate [Wilson 95 %] | paper | followed arc m: mean [95 %] |",
             "| --- | --- | --- | --- | --- |"]
    for r in rows:
        ci = mean_ci95([v for v in r["followed_arc_m"] if isinstance(v, (int, float))])
        arc = "-" if ci is None else f"{ci[0]:.3f} [{ci[1]:.3f}, {ci[2]:.3f}]"
        rate = "-" if r["success_rate"] is None else (
            f"{100 * r['success_rate']:.0f} % [{100 * r['wilson95'][0]:.0f}, "
            f"{100 * r['wilson95'][1]:.0f}]")
        lines.append(f"| {r['cell']} | {r['successes']}/{r['trials']} | {rate} | {r['paper']} "
                     f"| {arc} |")
    return "\n".join(lines) + f"\n\nSet-up: {exp.setup}.\n"


def rows_png(exp: Experiment, rows: list[dict[str, Any]], path: Path) -> None:
    """Success rate per cell with Wilson 95 % bars."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(max(4.0, 1.3 * len(rows)), 3.2))
    rates = [r["success_rate"] or 0.0 for r in rows]
    err = [[r - row["wilson95"][0] for r, row in zip(rates, rows, strict=True)],
           [row["wilson95"][1] - r for r, row in zip(rates, rows, strict=True)]]
    ax.bar(range(len(rows)), rates, yerr=err, capsize=4, color="#6aa0d8")
    ax.set_xticks(range(len(rows)), [f"{r['cell']}\n(paper {r['paper']})" for r in rows],
                  fontsize=7)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("success rate")
    ax.set_title(exp.title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def write_experiment(exp: Experiment, results: dict[str, dict[str, Any]], seeds: list[int],
                     out: Path, state: dict[str, Any], wall_s: float) -> dict[str, Any]:
    """Write ``out/results.json``, ``table.md``, ``NAME.md`` and ``NAME.png`` of ``exp``
    from the trial records ``results`` (keys ``NAME/CELL/SEED``); return the doc."""
    cells: dict[str, dict[str, Any]] = {}
    for cell in exp.cells:
        trials = [results[f"{exp.name}/{cell.label}/{seed}"] for seed in seeds]
        for t, seed in zip(trials, seeds, strict=True):  # a crashed/hung trial: an empty record
            t.setdefault("seed", seed)
            t.setdefault("metrics", {})
            t.setdefault("failed_criteria", [])
            t.setdefault("wall_time_s", t.get("task_wall_s"))
            t["success"] = bool(t.get("success"))
        doc, _ = cell.make(seeds[0])
        cells[cell.label] = {"paper": cell.paper, "criteria": list(doc.get("success") or []),
                             "trials": trials, "summary": summarise(trials)}
    rows = results_rows(cells)
    doc = {"experiment": exp.name, "title": exp.title, "tree": str(exp.tree.relative_to(REPO)),
           "setup": exp.setup, "seeds": seeds, "process_code": state, "rows": rows,
           "cells": cells, "wall_s": wall_s}
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(json.dumps(doc, indent=2, default=str) + "\n",
                                      encoding="utf-8")
    (out / "table.md").write_text(table_md(exp, rows), encoding="utf-8")
    (out / f"{exp.name}.md").write_text(markdown(exp, cells, state, len(seeds)), encoding="utf-8")
    rows_png(exp, rows, out / f"{exp.name}.png")
    for r in rows:
        print(f"{exp.name:8s} {r['cell']:12s} {r['successes']}/{r['trials']} (paper "
              f"{r['paper']})", flush=True)
    return doc


def run_experiments(names: list[str], seeds: list[int], out: Path, *, workers: int = 1,
                    engine: str = "local", ray_address: str | None = None,
                    per_experiment_dirs: bool = False) -> dict[str, dict[str, Any]]:
    """Run the experiments ``names`` (every cell and seed, one task each) on the sweep
    engine and write their outputs into ``out`` (``out/NAME/`` with ``per_experiment_dirs``)."""
    from routing.sweep import Progress, run_tasks

    state = code_state()
    tasks = experiment_tasks(names, seeds, out, state)
    bar = Progress(len(tasks), ",".join(names))
    t0 = time.perf_counter()
    try:
        results = run_tasks(tasks, workers=workers, engine=engine, ray_address=ray_address,
                            wall_limit_s=1200.0, progress=bar)
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    return {n: write_experiment(EXPERIMENTS[n], results, seeds, out / n if per_experiment_dirs
                                else out, state, wall) for n in names}


# ---------------------------------------------------------------------------- main
def build_parser() -> argparse.ArgumentParser:
    """Command-line options of the stand-alone script."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--only", nargs="+", default=None, metavar="NAME",
                   help=f"experiments to run (default: all): {', '.join(EXPERIMENTS)}")
    p.add_argument("--trials", type=int, default=5, help="trials per cell (seeds 0..N-1), default 5")
    p.add_argument("--seeds", default=None, help="comma-separated seeds (overrides --trials)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--workers", type=int, default=1, help="parallel workers (1)")
    p.add_argument("--engine", default="local", help="local (default) or ray")
    return p


def main(argv: list[str] | None = None) -> int:
    """Run the experiments; 0 when they ran (whatever the successes), 2 on bad input."""
    args = build_parser().parse_args(argv)
    try:
        names = args.only or list(EXPERIMENTS)
        bad = [n for n in names if n not in EXPERIMENTS]
        if bad:
            raise ConfigError(f"--only: {', '.join(bad)} not an experiment; {choices(EXPERIMENTS)}")
        seeds = common.parse_seeds(args.seeds, args.trials)
        if args.out.exists() and not args.out.is_dir():
            raise ConfigError(f"--out: {args.out} exists and is not a folder; valid: a folder path")
        run_experiments(names, seeds, args.out, workers=args.workers, engine=args.engine,
                        per_experiment_dirs=True)
    except RoutingError as exc:
        print(f"paper: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
