"""PlaceOnFixture and the cable-routing demo (paper Fig. 10), judged on simulation ground truth."""

from __future__ import annotations

import pytest
from py_trees.common import Status

from tests.skills.simtree import TREES, run_tree


@pytest.mark.parametrize("seed", [0, 1])
def test_place_on_fixture_seats_the_cable_and_the_demo_follows_on(seed):
    """trees/cable_routing.yaml: clip_b is empty until PlaceOnFixture, seated when it ends,
    still seated at the end of the second follow, which gains >= 0.15 m of cable."""
    seated_during: dict[str, list[bool]] = {}

    def hook(b, gt, leaf):
        seated_during.setdefault(leaf, []).append(gt.seated_in_fixture("clip_b"))

    ep = run_tree(TREES / "cable_routing.yaml", seed=seed, max_sim_s=60.0, hook=hook)
    gt = ep.bundle.ground_truth
    assert ep.status == Status.SUCCESS, ep.root.tip().feedback_message
    for leaf in ("RobustGrasp", "ParallelToV", "follow_to_position", "VToParallel"):
        assert not any(seated_during[leaf]), leaf  # nothing in the clip before placing
    assert seated_during["PlaceOnFixture"][-1]       # seated when the press ends
    assert all(seated_during["follow_second_direction"])  # and it stays seated
    m = gt.metrics()
    assert m["seated_fixtures"] == ["clip_b"]
    assert m["cable_between_pads"]
    assert m["followed_after_seated_m"] >= 0.15
