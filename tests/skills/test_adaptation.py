"""ParallelToV and the gripping-angle adaptation of FollowWhileHolding, in sim (paper Sec. III-C).

Runs trees/follow_while_holding.yaml (USB cable, GelSight simulation) for a short follow and
reads the skills' own logs (theta, tactile estimate per new frame) next to ground truth.
"""

from __future__ import annotations

import numpy as np
import pytest
from py_trees.common import Status

from tests.skills.simtree import TREES, run_tree


def _node(ep, name):
    return next(n for n in ep.root.iterate() if n.name == name)


@pytest.fixture(scope="module")
def episode(tmp_path_factory):
    # the set drape (a cable laid down bent, docs/scene.md): the USB cable then drags on the
    # gels with marker shear above the 0.3 mm threshold, which the angle rule must answer;
    # draped elastically its shear stays below it (0.29 mm max) over these 0.12 m
    text = (TREES / "follow_while_holding.yaml").read_text().replace(
        "distance: 0.5", "distance: 0.12").replace("height_m: 0.05}", "height_m: 0.05, drape: set}")
    assert "drape: set" in text
    path = tmp_path_factory.mktemp("adapt") / "fwh.yaml"
    path.write_text(text)
    between = []

    def hook(b, gt, leaf):
        if leaf == "ParallelToV":
            between.append(gt.cable_between_pads())

    ep = run_tree(path, seed=0, max_sim_s=30.0, hook=hook)
    return ep, between


@pytest.mark.slow
def test_parallel_to_v_opens_from_the_parallel_grasp_until_contact_quality_drops(episode):
    ep, between = episode
    assert ep.status == Status.SUCCESS, ep.root.tip().feedback_message
    p2v = _node(ep, "ParallelToV")
    t, theta, gap, good = (np.array([e[k] for e in p2v.trace], dtype=object) for k in range(4))
    theta = theta.astype(float)
    gap = gap.astype(float)
    # starts from the parallel grasp: angle 0, bottoms apart by the cable's gel gap
    assert theta[0] < np.deg2rad(1.0)
    assert gap[0] > 2.5e-3
    # the angle only opens, and the bottoms meet (the V) before the opening ends
    assert np.all(np.diff(theta) >= -1e-12)
    assert gap[-1] <= 1e-4
    # it ended because the contact quality dropped (the last new estimates were not good),
    # with good contact seen on the way, not at theta_max
    frames = [g for g in good if g is not None]
    assert any(frames) and frames[-1] is False
    final = float(np.rad2deg(theta[-1]))
    assert 15.0 <= final < 45.0
    # back at the kept angle, a frame captured there shows good contact again within 0.5 s
    assert p2v.settle_good is True
    # ground truth: the cable stayed between the pads all through the switch
    assert all(between)


@pytest.mark.slow
def test_follow_angle_rises_with_shear_and_falls_with_poor_contact(episode):
    ep, _ = episode
    fol = _node(ep, "FollowWhileHolding")
    log = fol.trace
    thr = fol.params["shear_threshold_mm"]
    rises = [(b, a) for _, b, a, good, shear, *_ in log if good and shear > thr]
    falls = [(b, a) for _, b, a, good, *_ in log if not good]
    holds = [(b, a) for _, b, a, good, shear, *_ in log if good and shear <= thr]
    assert len(rises) >= 3, "shear above the threshold should happen while sliding"
    assert all(a > b or a >= np.deg2rad(50.0) - 1e-9 for b, a in rises)
    assert all(a < b or a <= np.deg2rad(15.0) + 1e-9 for b, a in falls)
    assert all(abs(a - b) < 1e-12 for b, a in holds)
    # the angle left the 15 deg floor: the shear rule does work
    assert max(a for _, _, a, *_ in log) > np.deg2rad(17.0)
    # >= 90 % of the estimates during the follow are good (docs/skills.md)
    assert np.mean([e[3] for e in log]) >= 0.9
