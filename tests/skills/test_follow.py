"""FollowWhileHolding in sim, judged from ground truth (cable between the pads, arc length)."""

from __future__ import annotations

import numpy as np
import pytest
from py_trees.common import Status

from tests.skills.simtree import TREES, follow_tree_text, followed_m, routing_v_params, run_tree


@pytest.mark.parametrize("speed", [0.05, 0.10])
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


def _lift(tmp_path, distance_m: float):
    """follow_while_holding.yaml with the follow turned into a lift (0, 0.2, 1) of
    ``distance_m``, run on seed 0."""
    text = (TREES / "follow_while_holding.yaml").read_text().replace(
        "direction: [0, 1, 0]", "direction: [0, 0.2, 1]").replace(
        "distance: 0.5", f"distance: {distance_m}")
    path = tmp_path / "lift.yaml"
    path.write_text(text)
    return run_tree(path, seed=0, max_sim_s=30.0)


def test_follow_fails_with_a_reason_when_the_cable_is_really_lost(tmp_path):
    # lifting straight up pulls the cable out of the V's bottom (ground truth: not between
    # the pads); the skill must notice from touch alone and fail with "cable lost"
    ep = _lift(tmp_path, 0.3)
    steps = ep.leaf_steps("FollowWhileHolding")
    out_t = [t for t, _, between, _ in steps if not between]
    assert out_t, "the scenario should lose the cable"
    assert ep.status == Status.FAILURE
    assert "cable lost" in ep.root.tip().feedback_message
    # noticed within a few seconds: the pad edges keep touching the leaving cable for a while
    # (measured 3.9 s after ground truth says "not between the pads"; timeout 2 s)
    assert steps[-1][0] - out_t[0] < 5.0


def test_a_follow_that_ends_with_the_cable_out_of_the_grasp_fails(tmp_path):
    """The lift of the test above, stopped after 0.15 m (3 s at 0.05 m/s): the cable is out
    of the V (ground truth) while the pad edges still touch it, so the 2 s "lost" timer has
    not fired; the end-of-motion check (good contact on both pads) must still fail it, not
    return SUCCESS with nothing held."""
    ep = _lift(tmp_path, 0.15)
    steps = ep.leaf_steps("FollowWhileHolding")
    assert not steps[-1][2], "the scenario should end with the cable out of the pads"
    assert ep.status == Status.FAILURE, ep.root.tip().feedback_message
    assert "cable" in ep.root.tip().feedback_message


@pytest.mark.parametrize("drape", ["elastic", "set"])
def test_the_stiff_wire_stays_in_the_v_when_it_drapes_as_an_elastic_beam(drape, tmp_path):
    """The solid-core wire (EI 0.02 N m^2), straight, followed 0.15 m at 0.05 m/s. Draped
    from the raised clamp as the elastic beam it is (straight at rest, on the table 0.78 m
    out), it stays between the pads to the end. Born with the set 15 cm drop instead, which
    the hand keeps straightening as it holds the wire level with the clamp, it is pushed out
    through the V's bottom within the first centimetres (docs/skills.md, Known limits)."""
    text = (TREES / "follow_while_holding.yaml").read_text().replace(
        "distance: 0.5", "distance: 0.15").replace(
        "preset: usb", "preset: wire").replace(
        "height_m: 0.05}", f"height_m: 0.05, drape: {drape}}}")
    assert f"drape: {drape}" in text
    path = tmp_path / "wire.yaml"
    path.write_text(text)
    ep = run_tree(path, seed=0, max_sim_s=40.0)
    gained, out = followed_m(ep, "FollowWhileHolding")
    if drape == "elastic":
        assert ep.status == Status.SUCCESS, ep.root.tip().feedback_message
        assert out == 0 and gained >= 0.13
    else:
        assert ep.status == Status.FAILURE
        assert out > 0 and gained < 0.06
        assert "cable" in ep.root.tip().feedback_message


def _wire_dlos_trial(tmp_path, close_below_mm: float):
    """IV-C-2's wire trial of seed 0 (curved, 0.5 m at 0.025 m/s) with FollowWhileHolding's
    close_below_mm set (7 mm is the default); returns the episode."""
    import yaml

    from sim.experiments import paper

    cell = next(c for c in paper.EXPERIMENTS["dlos"].cells if c.label == "wire")
    doc, _ = cell.make(0)
    node = next(n for n in doc["tree"]["sequence"] if n.get("skill") == "FollowWhileHolding")
    node["params"]["close_below_mm"] = close_below_mm
    # the routing demo's V, as wide as the controller held it before session 12 (each tip
    # turned by theta)
    v_params, follow_params = routing_v_params()
    node["params"].update(follow_params)
    v = next(n for n in doc["tree"]["sequence"] if n.get("skill") == "ParallelToV")
    v.setdefault("params", {}).update(v_params)
    path = tmp_path / f"wire_{close_below_mm:g}.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return run_tree(path, seed=0, max_sim_s=60.0)


@pytest.mark.parametrize("close_below_mm", [0.0, 7.0])
def test_the_v_closes_when_the_sensed_cable_nears_the_gels_bottom(close_below_mm, tmp_path):
    """The stiff wire dragged round a curve keeps the marker shear high, so the shear rule
    alone opens the V to its limit and the wire slides down the gels and out (ground
    truth); closing the V while the sensed line is more than 7 mm below the gel centre keeps
    it in the pads to the end (docs/experiments.md, session 9). In a V allowed to open to
    100 deg between the gels, as the controller's 50 deg was before session 12; in the
    paper's 50 deg the wire stays in the pads with the rule off too."""
    ep = _wire_dlos_trial(tmp_path, close_below_mm)
    gained, out = followed_m(ep, "FollowWhileHolding")
    follow = next(n for n in ep.root.iterate() if n.name == "FollowWhileHolding")
    theta_max = max(np.rad2deg(row[2]) for row in follow.trace)
    if close_below_mm == 0.0:
        # out of the pads by ground truth; the tree's status is not asserted: since session 12
        # the follow's end check misses this one (a tree SUCCESS, docs/skills.md session 12)
        assert out > 0 and not ep.bundle.ground_truth.cable_between_pads()
        assert theta_max > 98.0
    else:
        assert ep.status == Status.SUCCESS, ep.root.tip().feedback_message
        assert out == 0 and gained >= 0.45
        assert theta_max < 92.0


def _rope_follow(tmp_path, theta_min_deg: float, shear_threshold_mm: float):
    """follow_while_holding.yaml on the 3 mm rope, 0.15 m at 0.05 m/s, seed 0, with the
    gripping-angle floor of ParallelToV and FollowWhileHolding and the shear threshold set."""
    text = follow_tree_text("rope", 0.05, 0.15, theta_min_deg, shear_threshold_mm)
    assert text.count(f"theta_min_deg: {theta_min_deg}") == 2
    path = tmp_path / f"rope_{theta_min_deg:g}.yaml"
    path.write_text(text)
    return run_tree(path, seed=0, max_sim_s=40.0)


@pytest.mark.parametrize("theta_min_deg", [15.0, 30.0])
def test_a_thin_rope_is_sensed_in_the_papers_v_not_in_one_twice_as_wide(theta_min_deg, tmp_path):
    """The 6 g/m rope loads the V with little more than its weight, so it is sensed well only
    where the V is narrow enough to press it. At the paper's floor (15 deg between the gels)
    ParallelToV's rule leaves the V at 18-25 deg and >= 88 % of the estimates are good
    (90.7 % measured). With a 30 deg floor, the opening the controller gave at "15 deg"
    until session 12 (it turned each tip by theta), 79 % are good (docs/skills.md,
    session 12). Ground truth: the rope stays between the pads either way."""
    ep = _rope_follow(tmp_path, theta_min_deg, 0.3)
    assert ep.status == Status.SUCCESS, ep.root.tip().feedback_message
    gained, out = followed_m(ep, "FollowWhileHolding")
    assert out == 0 and gained >= 0.13
    assert ep.bundle.ground_truth.cable_between_pads()
    follow = next(n for n in ep.root.iterate() if n.name == "FollowWhileHolding")
    good = float(np.mean([row[3] for row in follow.trace]))
    theta = np.rad2deg([row[2] for row in follow.trace])
    assert theta.min() >= theta_min_deg - 1e-9
    if theta_min_deg == 15.0:
        assert theta.max() < 30.0
        assert good >= 0.88, good
    else:
        assert good < 0.85, good


def test_a_gripping_angle_floor_above_the_ceiling_is_refused_where_it_is_written(tmp_path):
    from routing.errors import ConfigError
    from routing.tree.loader import load_tree

    text = (TREES / "follow_while_holding.yaml").read_text().replace(
        "speed_m_s: $constants.speed,",
        "speed_m_s: $constants.speed, theta_min_deg: 40, theta_max_deg: 30,").replace(
        "- skill: ParallelToV", "- skill: ParallelToV\n      params: {theta_min_deg: 20}")
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    line = next(i for i, t in enumerate(text.splitlines(), 1) if "theta_min_deg: 40" in t)
    with pytest.raises(ConfigError, match=rf"bad.yaml:{line}:\d+: FollowWhileHolding.theta_min_deg = "
                                          r"40.0 is above FollowWhileHolding.theta_max_deg = 30.0: "
                                          r"expected theta_min_deg <= theta_max_deg"):
        load_tree(path)
    text = text.replace("theta_min_deg: 40, theta_max_deg: 30,", "").replace(
        "{theta_min_deg: 20}", "{theta_min_deg: 20, theta_max_deg: 18}")
    path.write_text(text)
    with pytest.raises(ConfigError, match=r"ParallelToV.theta_min_deg = 20.0 is above "
                                          r"ParallelToV.theta_max_deg = 18.0"):
        load_tree(path)
