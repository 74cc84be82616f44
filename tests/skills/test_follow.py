"""FollowWhileHolding in sim, judged from ground truth (cable between the pads, arc length)."""

from __future__ import annotations

import pytest
from py_trees.common import Status

from tests.skills.simtree import TREES, followed_m, run_tree


@pytest.mark.parametrize("speed", [0.05, pytest.param(0.10, marks=pytest.mark.slow)])
def test_follow_while_holding_usb_half_metre(speed, tmp_path):
    text = (TREES / "follow_while_holding.yaml").read_text().replace(
        "speed: 0.05", f"speed: {speed}")
    path = tmp_path / "fwh.yaml"
    path.write_text(text)
    ep = run_tree(path, seed=0, max_sim_s=40.0)
    assert ep.status == Status.SUCCESS, ep.root.tip().feedback_message
    gained, out = followed_m(ep, "FollowWhileHolding")
    assert out == 0  # the cable never left the pads while following
    assert gained >= 0.48  # the pads slid >= ~0.5 m along the cable (a little is dragged)
