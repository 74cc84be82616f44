"""Reproduce the paper's Table I (Sec. IV-C-1, "Comparison with Parallel Grippers") in sim.

Three settings x two cable shapes x N trials:

- "Parallel (vertical)": sim.baselines, fingers down, open loop, constant grip force;
- "Parallel (horizontal)": sim.baselines, jaws vertical, 2-D PCA + LQR + grip controller;
- "Dexterous hand": the tree trees/follow_while_holding.yaml run on the hand's sim backend
  (:func:`run_hand_trial`); "pending" while the FollowWhileHolding skill or the tree is
  missing.

Metrics per trial (ground truth): following length along the cable (m, max 1.0) and the
moving range perpendicular to the following direction (m). The table shows means over the
trials (and the spread in the JSON). Usage::

    python examples/experiments/table1.py --out results/table1            # 5 trials each
    python examples/experiments/table1.py --trials 2 --settings vertical --shapes straight
    python examples/experiments/table1.py --identify --out results/lqr    # re-fit the LQR model

Writes ``table1.json`` (every trial, the set-up, the LQR model) and ``table1.md`` (the table
next to the paper's numbers) into ``--out``.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import sys
import tempfile
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[2]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from examples.experiments import common  # noqa: E402
from routing.errors import ConfigError, RoutingError, choices  # noqa: E402

SETTINGS = ("vertical", "horizontal", "hand")
#: Settings the harness can run: the paper's three and the diagnostic "horizontal_open"
#: (horizontal mounting, no LQR), shown only when asked for.
ALL_SETTINGS = ("vertical", "horizontal", "horizontal_open", "hand")
SHAPES = ("straight", "curved")
COLUMN = {"vertical": "Parallel (vertical)", "horizontal": "Parallel (horizontal)",
          "horizontal_open": "Horizontal, no LQR", "hand": "Dexterous hand"}
#: Table I of the paper: (following length m, moving range m) per shape and setting.
PAPER = {
    "straight": {"vertical": (0.08, 0.0), "horizontal": (0.98, 0.21), "hand": (1.0, 0.0),
                 "horizontal_open": (math.nan, math.nan)},
    "curved": {"vertical": (0.07, 0.0), "horizontal": (0.27, 0.11), "hand": (1.0, 0.0),
               "horizontal_open": (math.nan, math.nan)},
}
HAND_TREE = REPO / "trees" / "follow_while_holding.yaml"


# ---------------------------------------------------------------------------- the hand column
def hand_pending_reason(tree: Path = HAND_TREE) -> str | None:
    """Why the hand column cannot run yet (None when it can)."""
    if not tree.is_file():
        return f"tree {tree.relative_to(REPO) if tree.is_relative_to(REPO) else tree} not found"
    if importlib.util.find_spec("skills.follow") is None:
        return "skills.follow (FollowWhileHolding) not written yet"
    try:
        from routing.tree.registry import get_skill, load_skills

        load_skills()
        if get_skill("FollowWhileHolding") is None:
            return "the skill FollowWhileHolding is not registered"
    except Exception as exc:  # noqa: BLE001 - someone else's module: report, do not crash
        return f"the skills do not load ({type(exc).__name__}: {exc})"
    return None


def _hand_tree_text(tree: Path, shape: str, seed: int, speed_m_s: float, length_m: float) -> str:
    """The hand tree with Table I's scene (cable shape, seed) and following speed/length."""
    import yaml

    data = yaml.safe_load(tree.read_text(encoding="utf-8"))
    scene = data.setdefault("scene", {})
    cable = scene.setdefault("cable", {})
    cable["shape"] = "straight" if shape == "straight" else "random"
    cable["seed"] = int(seed)
    cable["length_m"] = max(float(cable.get("length_m", 1.0)), length_m + 0.2)
    if shape == "curved":
        cable.setdefault("max_curvature_1_m", 4.0)
    consts = data.setdefault("data", {}).setdefault("constants", {})
    if "speed" in consts:
        consts["speed"] = speed_m_s
    if "distance" in consts:
        consts["distance"] = length_m
    run = data.setdefault("run", {})
    run["max_time_s"] = max(float(run.get("max_time_s", 0.0)), length_m / speed_m_s + 30.0)
    return yaml.safe_dump(data, sort_keys=False)


#: Backend name under which the hand runs' recorder backend is registered
#: (``examples.experiments.common.truth_factory``: sim.backend.create with
#: :class:`~examples.experiments.common.TruthRecorder` around its ground truth, which adds
#: ``hand_start_arc_m``, ``hand_lateral_range_m``, ``hand_held_cycles`` and more).
HAND_BACKEND = common.TRUTH_BACKEND
hand_sim_factory = common.truth_factory


def run_hand_trial(shape: str, seed: int, out_dir: Path, *, tree: Path = HAND_TREE,
                   speed_m_s: float = 0.025, length_m: float = 1.0) -> dict[str, Any]:
    """One "Dexterous hand" trial: run the hand tree on the sim backend and read the metrics
    of its result.json. Returns {"status": "pending", "reason": ...} while the skill or the
    tree does not exist, {"status": "error", ...} when the run fails."""
    reason = hand_pending_reason(tree)
    if reason is not None:
        return {"status": "pending", "reason": reason, "shape": shape, "seed": seed}
    from routing.tree.loader import load_tree
    from routing.tree.runner import RunConfig, run_tree

    common.register_truth_backend()
    trial_dir = out_dir / f"hand_{shape}_{seed}"
    trial_dir.mkdir(parents=True, exist_ok=True)
    tree_file = trial_dir / "tree.yaml"
    try:
        tree_file.write_text(_hand_tree_text(tree, shape, seed, speed_m_s, length_m), encoding="utf-8")
        result = run_tree(load_tree(tree_file), RunConfig(backend=HAND_BACKEND, seed=seed,
                                                          out_dir=trial_dir))
    except Exception as exc:  # noqa: BLE001 - someone else's skill: report, do not crash
        return {"status": "error", "reason": f"{type(exc).__name__}: {exc}", "shape": shape,
                "seed": seed}
    return hand_metrics(result, shape, seed, length_m)


def hand_metrics(result: dict[str, Any], shape: str, seed: int, length_m: float = 1.0,
                 rc: int | None = None) -> dict[str, Any]:
    """Table I metrics from a hand run's result.json: following length = growth of the
    arc length held between the pads (max - first held, or max - min without
    ``hand_start_arc_m``; m, capped at ``length_m``); moving range = ``hand_lateral_range_m``
    (recorded by :func:`hand_sim_factory`), else None."""
    m = result.get("metrics") or {}
    s_max = m.get("grasp_arc_length_max_m")
    s_min = m.get("hand_start_arc_m", m.get("grasp_arc_length_min_m"))
    length = None
    if isinstance(s_max, (int, float)) and isinstance(s_min, (int, float)):
        length = float(min(max(s_max - s_min, 0.0), length_m))
    return {"status": "ok", "setting": "hand", "shape": shape, "seed": seed,
            "following_length_m": length, "moving_range_m": m.get("hand_lateral_range_m"),
            "lost": not bool(m.get("cable_between_pads", False)), "returncode": rc,
            "tree_status": result.get("status"), "tree_success": result.get("success"),
            "fraction_between_pads": m.get("fraction_between_pads")}


# ---------------------------------------------------------------------------- table
def summarise(trials: list[dict[str, Any]]) -> dict[str, Any]:
    """Mean/min/max of the two metrics over the trials with numbers; status otherwise."""
    ok = [t for t in trials if t.get("status", "ok") == "ok"]
    out: dict[str, Any] = {"n": len(ok), "n_requested": len(trials)}
    if not ok:
        out["status"] = trials[0].get("status", "pending") if trials else "pending"
        out["reason"] = trials[0].get("reason") if trials else None
        return out
    out["status"] = "ok"
    for key in ("following_length_m", "moving_range_m"):
        vals = [t[key] for t in ok if isinstance(t.get(key), (int, float))]
        out[key] = ({"mean": sum(vals) / len(vals), "min": min(vals), "max": max(vals)}
                    if vals else None)
    out["lost"] = sum(bool(t.get("lost")) for t in ok)
    return out


def _cell(summary: dict[str, Any] | None, key: str) -> str:
    if summary is None:
        return "-"
    if summary.get("status") != "ok":
        return str(summary.get("status", "pending"))
    v = summary.get(key)
    return "n/a" if v is None else f"{v['mean']:.2f}"


def _paper(shape: str, setting: str, idx: int) -> str:
    v = PAPER[shape][setting][idx]
    return "(-)" if math.isnan(v) else f"({v:g})"


def table_markdown(summaries: dict[str, dict[str, dict[str, Any]]], settings: tuple[str, ...],
                   shapes: tuple[str, ...]) -> str:
    """Table I as markdown: sim means, with the paper's numbers in parentheses."""
    head = "| DLO shape | Metric | " + " | ".join(COLUMN[s] for s in settings) + " |"
    sep = "| --- | --- | " + " | ".join("---" for _ in settings) + " |"
    rows = [head, sep]
    for shape in shapes:
        for key, label in (("following_length_m", "Follow. length (m) ↑"),
                           ("moving_range_m", "Mov. range (m) ↓")):
            idx = 0 if key == "following_length_m" else 1
            cells = [f"{_cell(summaries.get(shape, {}).get(s), key)} {_paper(shape, s, idx)}"
                     for s in settings]
            rows.append(f"| {shape.capitalize()} | {label} | " + " | ".join(cells) + " |")
    return "\n".join(rows) + "\n\nCells: simulation mean over the trials (paper's value).\n"


def table_text(summaries: dict[str, dict[str, dict[str, Any]]], settings: tuple[str, ...],
               shapes: tuple[str, ...]) -> str:
    """Table I as plain text in the paper's layout."""
    w = 24
    lines = ["Table I (simulation; paper in parentheses)",
             f"{'DLO shape':<10}{'Metric':<22}" + "".join(f"{COLUMN[s]:>{w}}" for s in settings)]
    for shape in shapes:
        for key, label in (("following_length_m", "Follow. length (m)"),
                           ("moving_range_m", "Mov. range (m)")):
            idx = 0 if key == "following_length_m" else 1
            texts = [f"{_cell(summaries.get(shape, {}).get(s), key)} {_paper(shape, s, idx)}"
                     for s in settings]
            cells = "".join(f"{t:>{w}}" for t in texts)
            lines.append(f"{shape.capitalize():<10}{label:<22}{cells}")
    return "\n".join(lines)


# ---------------------------------------------------------------------------- main
def _parse_names(text: str, valid: tuple[str, ...], what: str) -> tuple[str, ...]:
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    bad = [n for n in names if n not in valid]
    if bad or not names:
        raise ConfigError(f"--{what}: {', '.join(bad) or '(empty)'} not valid; {choices(valid)}")
    return names


def build_parser() -> argparse.ArgumentParser:
    """Command-line options."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--trials", type=int, default=5, help="trials per cell (seeds 0..N-1), default 5")
    p.add_argument("--seeds", default=None, help="comma-separated seeds (overrides --trials)")
    p.add_argument("--settings", default=",".join(SETTINGS),
                   help=f"subset of {','.join(ALL_SETTINGS)} (default: the paper's three)")
    p.add_argument("--shapes", default=",".join(SHAPES), help=f"subset of {','.join(SHAPES)}")
    p.add_argument("--length-m", type=float, default=1.0, help="maximum following length (1.0 m)")
    p.add_argument("--out", type=Path, default=None, help="folder for table1.json and table1.md")
    p.add_argument("--model", default="prior", help="LQR model: prior (kinematic, default) or "
                                                    "identified (sim.baselines.IDENTIFIED_MODEL)")
    p.add_argument("--identify", action="store_true",
                   help="re-identify the LQR model from sim rollouts and use it")
    return p


def main(argv: list[str] | None = None) -> int:
    """Run the experiment; 0 on success, 2 on bad input."""
    args = build_parser().parse_args(argv)
    try:
        return _run(args)
    except RoutingError as exc:
        print(f"table1: error: {exc}", file=sys.stderr)
        return 2


def _run(args: argparse.Namespace) -> int:
    from sim import baselines

    if args.trials < 1:
        raise ConfigError(f"--trials: {args.trials}; valid: an integer >= 1")
    if not (0.05 <= args.length_m <= 1.0):
        raise ConfigError(f"--length-m: {args.length_m:g}; valid: 0.05 .. 1.0 m")
    settings = _parse_names(args.settings, ALL_SETTINGS, "settings")
    shapes = _parse_names(args.shapes, SHAPES, "shapes")
    seeds = common.parse_seeds(args.seeds, args.trials)
    if args.out is not None:
        if args.out.exists() and not args.out.is_dir():
            raise ConfigError(f"--out: {args.out} exists and is not a folder; valid: a folder path")
        args.out.mkdir(parents=True, exist_ok=True)
    setup = baselines.TrialSetup(max_length_m=args.length_m)
    models = {"prior": baselines.DEFAULT_MODEL, "identified": baselines.IDENTIFIED_MODEL}
    if args.model not in models:
        raise ConfigError(f"--model: {args.model!r}; {choices(models)}")
    model = models[args.model]
    if args.identify:
        print("identifying the LQR model ...", flush=True)
        model = baselines.identify_model(setup=setup)
        print(json.dumps(model.to_json()), flush=True)
    trials: dict[str, dict[str, list[dict[str, Any]]]] = {sh: {s: [] for s in settings} for sh in shapes}
    hand_dir = args.out or Path(tempfile.mkdtemp(prefix="table1_hand_"))
    t_start = time.perf_counter()
    for shape in shapes:
        for setting in settings:
            for seed in seeds:
                t0 = time.perf_counter()
                if setting == "hand":
                    r = run_hand_trial(shape, seed, hand_dir, speed_m_s=setup.speed_m_s,
                                       length_m=args.length_m)
                else:
                    r = baselines.run_trial(setting, shape, seed, setup, model=model)
                    r["status"] = "ok"
                r["wall_s"] = time.perf_counter() - t0
                trials[shape][setting].append(r)
                fl = r.get("following_length_m")
                mr = r.get("moving_range_m")
                if isinstance(fl, float):
                    what = (f"length {fl:.3f} m, range "
                            + (f"{mr:.3f} m" if isinstance(mr, float) else "n/a")
                            + f", stop {r.get('stop', r.get('tree_status'))}")
                else:
                    what = f"{r.get('status')}: {r.get('reason', '')}"
                print(f"{shape:9s} {setting:10s} seed {seed:3d}: {what} ({r['wall_s']:.0f} s)",
                      flush=True)
                if setting == "hand" and r.get("status") == "pending":
                    trials[shape][setting].extend(
                        {"status": "pending", "reason": r["reason"], "seed": s} for s in seeds[1:])
                    break
    summaries = {sh: {s: summarise(trials[sh][s]) for s in settings} for sh in shapes}
    text = table_text(summaries, settings, shapes)
    print()
    print(text)
    pending = {s for sh in shapes for s in settings if summaries[sh][s].get("status") == "pending"}
    for s in sorted(pending):
        print(f"{COLUMN[s]}: pending ({summaries[shapes[0]][s].get('reason')})")
    if args.out is not None:
        doc = {"paper": PAPER, "setup": asdict(setup), "seeds": seeds,
               "lqr_model": model.to_json(), "lqr_weights": asdict(baselines.LQRWeights()),
               "summary": summaries, "trials": trials,
               "wall_s": time.perf_counter() - t_start}
        (args.out / "table1.json").write_text(json.dumps(doc, indent=2, default=_json_default) + "\n",
                                              encoding="utf-8")
        (args.out / "table1.md").write_text(
            "# Table I in simulation\n\n" + table_markdown(summaries, settings, shapes)
            + f"\nSeeds: {', '.join(map(str, seeds))}.\n", encoding="utf-8")
        print(f"wrote {args.out / 'table1.json'} and {args.out / 'table1.md'}")
    return 0


def _json_default(obj: Any) -> Any:
    if isinstance(obj, float) and math.isnan(obj):
        return None
    if hasattr(obj, "tolist"):
        return obj.tolist()
    return str(obj)


if __name__ == "__main__":
    sys.exit(main())
