"""ShapeFollow on a cable with both ends fixed: reaches the far end (ground truth)."""

from __future__ import annotations

from py_trees.common import Status

from tests.skills.simtree import TREES, run_tree


def test_shape_follow_reaches_the_far_end():
    ep = run_tree(TREES / "shape_follow.yaml", seed=0, max_sim_s=40.0)
    assert ep.status == Status.SUCCESS, ep.root.tip().feedback_message
    steps = ep.leaf_steps("ShapeFollow")
    s = [e[3] for e in steps if e[3] is not None]
    between = sum(1 for e in steps if e[2]) / len(steps)
    assert between >= 0.9  # the fingers stay on the cable
    assert max(s) >= 0.24  # within 6 cm of the far end of the 0.3 m cable
    assert max(s) - s[0] >= 0.18


def _curved(min_height_m: float | None, seed: int = 0, preset: str = "usb",
            grasp: dict | None = None, **params: float):
    """The shape_curved diagnostic's cell ``preset`` (the 0.5 m USB sags from 48 mm at the
    clamps to 10-16 mm mid-span), with ShapeFollow's floor and ``params`` replaced when given;
    returns the episode and the sim times (s) at which a fingertip housing touched the
    table."""
    import tempfile
    from pathlib import Path

    import mujoco
    import yaml

    from sim.experiments import paper

    cell = next(c for c in paper.EXPERIMENTS["shape_curved"].cells if c.label == preset)
    doc, _ = cell.make(seed)
    for node in doc["tree"]["sequence"]:
        if node.get("skill") == "RobustGrasp" and grasp:
            node.setdefault("params", {}).update(grasp)
        if node.get("skill") == "ShapeFollow":
            node["params"].update(params)
            if min_height_m is not None:
                node["params"]["min_height_m"] = min_height_m
    touches: list[float] = []

    def hook(b, gt, leaf):
        m, d = b.model, b.data
        table = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "table")
        tips = {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n)
                for n in ("fingertip", "thumb_fingertip")}
        for g1, g2 in d.contact.geom[:d.ncon]:
            other = g2 if g1 == table else g1 if g2 == table else -1
            if other >= 0 and int(m.geom_bodyid[other]) in tips:
                touches.append(b.time_s())
                return

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"shape_curved_{preset}.yaml"
        path.write_text(yaml.safe_dump(doc))
        ep = run_tree(path, seed=seed, max_sim_s=60.0, hook=hook)
    return ep, touches


def test_shape_follow_keeps_the_fingertips_off_the_table_on_a_sagging_cable():
    ep, touches = _curved(None)   # the default floor, min_height_m 0.024
    assert ep.status == Status.SUCCESS, ep.root.tip().feedback_message
    assert touches == []
    steps = ep.leaf_steps("ShapeFollow")
    assert sum(1 for e in steps if e[2]) / len(steps) >= 0.9   # the cable between the pads


def test_shape_follow_without_the_floor_lands_on_the_table_and_loses_the_cable():
    ep, touches = _curved(0.0)
    assert touches, "the housings never touched the table"
    assert ep.status == Status.FAILURE
    assert "cable lost" in ep.root.tip().feedback_message


def test_shape_follow_says_when_the_cable_runs_below_the_lowest_grasp():
    ep, touches = _curved(None, seed=1)   # sags to ~10 mm: below the gels at the floor
    assert touches == []
    assert ep.status == Status.FAILURE
    msg = ep.root.tip().feedback_message
    assert "below the lowest grasp height (min_height_m 0.023 m" in msg, msg


def test_shape_follow_keeps_going_while_the_estimate_blinks_with_the_cable_on_a_pad():
    """The 8 mm power cord lies mostly against one pad; its wide one-pad contact is often "not
    elongated" for up to ~1.5 s while the pad still touches it. Lost means no contact at
    all for lost_timeout_s (0.5 s); without a good estimate the follow goes on for up to
    estimate_timeout_s (2 s). With the old rule (0.5 s without a good estimate) it fails.
    Both runs without RobustGrasp's re-centring: it senses this cord 6.9 mm from the gel
    centre, re-grasps it there, and then the follow succeeds with either timeout."""
    no_recentre = {"recentre_mm": 0.0}
    ep, touches = _curved(None, seed=0, preset="power", grasp=no_recentre)
    assert ep.status == Status.SUCCESS, ep.root.tip().feedback_message
    assert touches == []
    ep, _ = _curved(None, seed=0, preset="power", grasp=no_recentre, estimate_timeout_s=0.5)
    assert ep.status == Status.FAILURE
    assert "no good tactile estimate for 0.5" in ep.root.tip().feedback_message
