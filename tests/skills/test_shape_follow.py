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
