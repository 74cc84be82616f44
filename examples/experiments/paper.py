"""Reproduce the paper's remaining hand experiments in simulation (Sec. IV-B, IV-C-2..4, Fig. 10).

Each experiment runs a tree of trees/ (written by the skills engineer, not changed here)
through ``routing.tree.runner`` on the sim backend, with per-trial overrides of the scene,
``data:`` constants, top-level ``params:`` and skill parameters (see :data:`EXPERIMENTS`),
and judges every trial on ground truth (``examples/experiments/common.TruthRecorder``):

- ``shape``: Sec. IV-B shape following, both ends fixed, random planar curve per trial,
  thick power cable and thin USB cable (trees/shape_follow.yaml);
- ``dlos``: Sec. IV-C-2, the five DLO presets, random curved shape per trial
  (trees/follow_while_holding.yaml);
- ``speeds``: Sec. IV-C-3, USB at 0.025 / 0.05 / 0.10 m/s (trees/follow_while_holding.yaml);
- ``tactile``: Sec. IV-C-4, lifted cable, tactile feedback on vs off, clamp yaw random per
  trial (trees/lifted_follow.yaml, ``params.tactile``);
- ``routing``: Fig. 10, the simplified cable routing, grasp guess perturbed per trial
  (trees/cable_routing.yaml).

A trial succeeds when the tree's root returns SUCCESS and every ``success:`` criterion
holds (listed per experiment in the output): the harness's instead of the tree's for
``shape``, ``dlos`` and ``speeds`` (the trees' criteria are tuned to their own scene, e.g.
``fraction_between_pads`` counts the grasping time, which is most of a 0.10 m/s run); the
tree's own plus the harness's for ``tactile`` and ``routing``. ``dlos_straight`` (not in
the paper) is a diagnostic: the five presets on the tree's straight cable.
Usage::

    python examples/experiments/paper.py --out results/paper                 # everything, 5 trials
    python examples/experiments/paper.py --only speeds tactile --trials 1 --out /tmp/p
    python examples/experiments/paper.py --out results/paper --resume        # reuse finished trials

Writes ``NAME.json`` (set-up, criteria, every trial) and ``NAME.md`` (the table) per
experiment into ``--out``, and the trial folders (tree.yaml, result.json, ticks.jsonl).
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

REPO = Path(__file__).resolve().parents[2]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from examples.experiments import common  # noqa: E402
from routing.errors import ConfigError, RoutingError, choices  # noqa: E402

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


def _tactile_cell(on: bool) -> Cell:
    tree = TREES / "lifted_follow.yaml"

    def make(seed: int) -> tuple[dict[str, Any], dict[str, Any]]:
        yaw_deg = 90.0 + float(_rng(seed, 4).uniform(-1, 1)) * LIFTED_YAW_SPREAD_DEG
        doc = common.tree_with_overrides(
            tree, params={"tactile": on},
            scene={"clamp": {"yaw_rad": math.radians(yaw_deg)}})
        return _with_criteria(doc, LIFTED_CRITERIA, True), {"tactile": on, "clamp_yaw_deg": yaw_deg}

    return Cell("tactile on" if on else "tactile off", "5/5" if on else "fails", make)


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
    "tactile": Experiment(
        "tactile", "Sec. IV-C-4 tactile feedback on vs off (lifted cable)",
        TREES / "lifted_follow.yaml", LIFTED_CRITERIA,
        f"trees/lifted_follow.yaml (its direction, speed and distance), clamp yaw 90 deg + "
        f"U(-{LIFTED_YAW_SPREAD_DEG:g}, {LIFTED_YAW_SPREAD_DEG:g}) deg from the trial seed (the "
        f"controller does not know the fixed end)", [_tactile_cell(True), _tactile_cell(False)]),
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


def run_cell(exp: Experiment, cell: Cell, seeds: list[int], out: Path, resume: bool,
             log: Callable[[str], None] = print, state: dict[str, Any] | None = None
             ) -> list[dict[str, Any]]:
    """Run every seed of one cell; with ``resume``, reuse a trial of ``out`` whose tree.yaml
    is exactly the one this run would write."""
    import yaml

    trials = []
    for seed in seeds:
        tdir = out / exp.name / cell.label.replace(" ", "_").replace("/", "_") / f"seed_{seed}"
        doc, info = cell.make(seed)
        cached = tdir / "result.json"
        same_tree = (tdir / "tree.yaml").is_file() and (tdir / "tree.yaml").read_text(
            encoding="utf-8") == yaml.safe_dump(doc, sort_keys=False)
        if resume and cached.is_file() and same_tree:
            result = json.loads(cached.read_text(encoding="utf-8"))
            how = "reused"
            code = (json.loads((tdir / "code.json").read_text(encoding="utf-8"))
                    if (tdir / "code.json").is_file() else {"commit": "unknown", "dirty": []})
        else:
            result = common.run_tree_trial(doc, tdir, seed)
            how = "ran"
            code = dict(state or code_state())
            (tdir / "code.json").write_text(json.dumps(code) + "\n", encoding="utf-8")
        rec = trial_record(result, info, seed)
        rec["code"] = code
        trials.append(rec)
        m = rec["metrics"]
        arc = m.get("hand_followed_arc_m")
        log(f"{exp.name:8s} {cell.label:12s} seed {seed:2d}: {'OK  ' if rec['success'] else 'FAIL'} "
            f"{rec['status']}, followed {arc if arc is None else round(arc, 3)} m, held "
            f"{m.get('hand_held_fraction') or 0:.2f} ({how}, "
            f"{rec['wall_time_s'] or 0:.0f} s wall)"
            + ("" if rec["success"] else f" - {rec['reason']}"))
    return trials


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


def run_experiment(exp: Experiment, seeds: list[int], out: Path, resume: bool,
                   state: dict[str, Any] | None = None) -> dict[str, Any]:
    """Run every cell of ``exp``; write ``out/NAME.json`` and ``out/NAME.md``; return the doc.
    ``state``: :func:`code_state` at process start (default: now)."""
    t0 = time.perf_counter()
    state = state or code_state()
    cells: dict[str, dict[str, Any]] = {}
    for cell in exp.cells:
        trials = run_cell(exp, cell, seeds, out, resume, state=state)
        crit = [] if not trials else None
        if trials:
            doc, _ = cell.make(seeds[0])
            crit = list(doc.get("success") or [])
        cells[cell.label] = {"paper": cell.paper, "criteria": crit, "trials": trials,
                             "summary": summarise(trials)}
    doc = {"experiment": exp.name, "title": exp.title, "tree": str(exp.tree.relative_to(REPO)),
           "setup": exp.setup, "seeds": seeds, "process_code": state, "cells": cells,
           "wall_s": time.perf_counter() - t0}
    (out / f"{exp.name}.json").write_text(json.dumps(doc, indent=2, default=str) + "\n",
                                          encoding="utf-8")
    (out / f"{exp.name}.md").write_text(markdown(exp, cells, state, len(seeds)), encoding="utf-8")
    print(f"wrote {out / (exp.name + '.json')} and {out / (exp.name + '.md')} "
          f"({doc['wall_s']:.0f} s)", flush=True)
    return doc


# ---------------------------------------------------------------------------- main
def build_parser() -> argparse.ArgumentParser:
    """Command-line options."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--only", nargs="+", default=None, metavar="NAME",
                   help=f"experiments to run (default: all): {', '.join(EXPERIMENTS)}")
    p.add_argument("--trials", type=int, default=5, help="trials per cell (seeds 0..N-1), default 5")
    p.add_argument("--seeds", default=None, help="comma-separated seeds (overrides --trials)")
    p.add_argument("--out", type=Path, required=True, help="folder for NAME.json / NAME.md")
    p.add_argument("--resume", action="store_true",
                   help="reuse trials of --out that ran exactly the same tree.yaml")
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
        args.out.mkdir(parents=True, exist_ok=True)
        state = code_state()
        for n in names:
            run_experiment(EXPERIMENTS[n], seeds, args.out, args.resume, state)
    except RoutingError as exc:
        print(f"paper: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
