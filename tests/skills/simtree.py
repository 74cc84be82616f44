"""Run a YAML tree on the sim backend tick by tick and record ground truth at every step."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import py_trees
from py_trees.common import Status

from routing.app import compose
from routing.backend import create_backend
from routing.tree.loader import load_tree

compose()  # the "sim" backend and the skills, also for the examples that use this module

TREES = Path(__file__).resolve().parents[2] / "trees"


def routing_v_params() -> tuple[dict[str, float], dict[str, float]]:
    """The routing demo's V (trees/cable_routing.yaml ``data.constants``: 30-100 deg between
    the gels): (ParallelToV params, FollowWhileHolding params)."""
    import yaml

    c = yaml.safe_load((TREES / "cable_routing.yaml").read_text())["data"]["constants"]
    v = {"theta_min_deg": c["v_min_deg"], "theta_max_deg": c["v_max_deg"]}
    return ({**v, "default_theta_deg": c["v_default_deg"], "rate_deg_s": c["v_open_rate_deg_s"]},
            {**v, "theta_rate_deg_s": c["v_adapt_rate_deg_s"]})


def follow_tree_text(preset: str = "usb", speed: float = 0.05, distance: float = 0.5,
                     theta_min_deg: float | None = None,
                     shear_threshold_mm: float | None = None) -> str:
    """trees/follow_while_holding.yaml with the preset, speed and distance replaced and,
    when given, both skills' gripping-angle floor and the follow's shear threshold set."""
    text = (TREES / "follow_while_holding.yaml").read_text().replace(
        "speed: 0.05", f"speed: {speed}").replace("distance: 0.5", f"distance: {distance}").replace(
        "preset: usb", f"preset: {preset}")
    if theta_min_deg is not None:
        text = text.replace("- skill: ParallelToV",
                            f"- skill: ParallelToV\n      params: {{theta_min_deg: {theta_min_deg}}}")
    extra = [f"{k}: {v}" for k, v in (("theta_min_deg", theta_min_deg),
                                      ("shear_threshold_mm", shear_threshold_mm)) if v is not None]
    if extra:
        text = text.replace("speed_m_s: $constants.speed,",
                            "speed_m_s: $constants.speed, " + ", ".join(extra) + ",")
    return text


@dataclass
class Episode:
    status: Status
    leaf_log: list = field(default_factory=list)  # (t_s, leaf name, between, arc length)
    bundle: object = None
    root: object = None

    def leaf_steps(self, name: str) -> list:
        return [e for e in self.leaf_log if e[1] == name]


def run_tree(path: Path, seed: int = 0, max_sim_s: float = 60.0, tactile: str = "gelsight",
             scene=None, hook=None) -> Episode:
    """``hook(backend, ground_truth, leaf_name)`` is called before every step (disturbances)."""
    tf = load_tree(path)
    bundle = create_backend("sim", scene=scene or tf.scene, seed=seed, tactile=tactile)
    b, gt = bundle.backend, bundle.ground_truth
    py_trees.blackboard.Blackboard.clear()
    built = tf.build()
    tf.seed_blackboard()
    root = built.root
    for node in root.iterate():
        node.setup(backend=b)
    tree = py_trees.trees.BehaviourTree(root)
    ep = Episode(Status.INVALID, bundle=bundle, root=root)
    while b.time_s() < max_sim_s:
        tree.tick()
        tip = root.tip()
        if root.status in (Status.SUCCESS, Status.FAILURE):
            break
        if hook is not None:
            hook(b, gt, tip.name if tip else None)
        b.step()
        ep.leaf_log.append((b.time_s(), tip.name if tip else None, gt.cable_between_pads(),
                            gt.grasp_arc_length_m()))
    ep.status = root.status
    return ep


def followed_m(ep: Episode, leaf: str) -> tuple[float, int]:
    """Arc length gained between the pads during a leaf, and its steps with the cable out."""
    steps = ep.leaf_steps(leaf)
    s = [e[3] for e in steps if e[3] is not None]
    out = sum(1 for e in steps if not e[2])
    return (float(np.max(s) - s[0]) if s else 0.0), out
