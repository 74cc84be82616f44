"""PlaceOnFixture and the cable-routing demo (paper Fig. 10), judged on simulation ground truth."""

from __future__ import annotations

import pytest
from py_trees.common import Status

from routing.tree.loader import load_tree
from tests.skills.simtree import TREES, run_tree


def _place_node(ep):
    return next(n for n in ep.root.iterate() if n.name == "PlaceOnFixture")


@pytest.mark.parametrize("seed", [0, 1])
def test_place_on_fixture_seats_the_cable_and_the_demo_follows_on(seed):
    """trees/cable_routing.yaml: clip_b is empty until PlaceOnFixture, seated when it ends,
    still seated at the end of the second follow, which gains >= 0.15 m of cable; the
    skill's own seat check (the tactile contact line's slide during the lift) agrees."""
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
    place = _place_node(ep)
    assert place.method == "slip"
    assert place.slide_mm >= place.params["check_slide_mm"], place.feedback_message
    assert place.lifted_m < place.params["retreat_m"]   # stopped once it had slid
    m = gt.metrics()
    assert m["seated_fixtures"] == ["clip_b"]
    assert m["cable_between_pads"]
    assert m["followed_after_seated_m"] >= 0.15


def test_place_on_fixture_fails_from_sensing_when_the_clip_is_not_where_it_presses(tmp_path):
    """The same tree with clip_b 7 cm away from the point the skill presses at: the cable is
    not seated (ground truth) and PlaceOnFixture, which never reads ground truth, fails
    with its sensed reason instead of passing the unseated cable on."""
    text = (TREES / "cable_routing.yaml").read_text()
    moved = text.replace("position_m: [0.47, -0.16], yaw_rad", "position_m: [0.54, -0.16], yaw_rad")
    assert moved != text
    path = tmp_path / "moved_clip.yaml"
    path.write_text(moved)
    load_tree(path)   # still a valid tree
    ep = run_tree(path, seed=0, max_sim_s=40.0)
    place = _place_node(ep)
    assert not ep.bundle.ground_truth.seated_in_fixture("clip_b")
    assert place.status == Status.FAILURE, place.feedback_message
    assert "cable not seated" in place.feedback_message
    assert ep.status == Status.FAILURE


def _variant(tmp_path, old: str, new: str, name: str, *more: tuple[str, str]):
    """The demo tree with ``old`` replaced by ``new`` (and each (old, new) of ``more``),
    written to ``tmp_path / name`` and loaded once (still a valid tree)."""
    text = (TREES / "cable_routing.yaml").read_text()
    for a, b in ((old, new), *more):
        assert a in text, a
        text = text.replace(a, b)
    path = tmp_path / name
    path.write_text(text)
    load_tree(path)
    return path


def test_the_slip_check_reads_a_limp_rope_held_by_the_clip(tmp_path):
    """The demo with the rope (3 mm, nearly limp; its side force when seated is 0.07 N): the
    draw along the slot pulls it into the clip, and during the lift its contact line slides
    >= check_slide_mm towards the fingertips; the skill passes and the rope is seated."""
    path = _variant(tmp_path, "cable: {preset: usb, length_m: 1.0}",
                    "cable: {preset: rope, length_m: 1.0}", "rope.yaml")
    ep = run_tree(path, seed=0, max_sim_s=60.0)
    place = _place_node(ep)
    assert place.method == "slip"
    assert ep.bundle.ground_truth.seated_in_fixture("clip_b")
    assert place.status == Status.SUCCESS, place.feedback_message
    assert place.slide_mm >= place.params["check_slide_mm"]
    assert not place.attempt_log


def test_with_blank_tactile_frames_the_slip_check_falls_back_to_the_servo_forces(tmp_path):
    """`--tactile off` (placeholder frames): the sensors never report contact, so the slip
    check cannot run; PlaceOnFixture checks with the side move's servo forces instead (the
    same tree with the estimate off, not a weaker one)."""
    ep = run_tree(TREES / "cable_routing.yaml", seed=0, max_sim_s=60.0, tactile="placeholder")
    place = _place_node(ep)
    assert place.method == "side_force"
    assert place.attempt_log, "the side move ran"
    assert (place.status == Status.SUCCESS) == (place.side_force_n >= place.params["check_min_n"])


#: the demo tree without VToParallel's narrowing (session 8's first change alone)
NO_NARROWING = ("params: {narrow_deg: 30.0}", "params: {narrow_deg: 0.0}")


def _routing_episode(tmp_path, seed: int, *changes: tuple[str, str]):
    """Episode ``seed`` of the demo tree's randomized distribution, run as `routing sweep`
    runs it (the runner, not the test driver: the limp rope's outcome depends on it), on
    the tree or on a variant with each (old, new) of ``changes`` replaced; returns the
    result dict."""
    from routing.sweep import tree_episode

    path, name = TREES / "cable_routing.yaml", "tree"
    if changes:
        name = f"variant{len(list(tmp_path.glob('variant*.yaml')))}"
        path = _variant(tmp_path, *changes[0], f"{name}.yaml", *changes[1:])
    out = tmp_path / f"episode_{seed}_{name}"
    out.mkdir()
    return tree_episode(out, str(path), seed)


def test_the_second_press_draws_a_rope_lying_on_the_clip_in(tmp_path):
    """Episode 83 (rope): the first press leaves the rope on top of clip_b and the slip
    check says "not seated"; the second press draws the grasp up to 6 cm along the slot
    until the sensed pull reaches 0.6 N, which pulls the rope into the clip: seated and the
    routing succeeds. With the session-6 draw (3 cm, 0.3 N) the rope never gets into the
    clip (ground truth), and the tree even returns SUCCESS: the second check is fooled.
    (Episode 64, this test's case before session 12, now seats on the first press.)"""
    r = _routing_episode(tmp_path, 83)
    assert r["metrics"]["cable_preset"].startswith("rope")
    assert r["success"], r["reason"]
    assert "clip_b" in r["metrics"]["seated_fixtures"]
    assert r["node_durations"]["/sequence/PlaceOnFixture"]["sim_s"] > 10.0   # two presses
    short = _routing_episode(tmp_path, 83,
                             ("pull_m: 0.06, pull_force_n: 0.6", "pull_m: 0.03, pull_force_n: 0.3"))
    assert not short["success"]
    assert "clip_b" not in short["metrics"]["ever_seated_fixtures"], short["reason"]


def test_the_press_holds_at_the_seat_so_the_flaps_close_over_a_rope(tmp_path):
    """Episode 23 (rope): on the way down to the press 13 mm below clip_b's seat the rope is
    pressed in at the seat; going on down, its bend over the clip's end levers it back up
    through the still open flaps. With the hold at the seat's height (dwell_s) the flaps
    close over it first: seated and the routing succeeds. Without the hold ground truth has
    it in the clip on the way and out at the end (7 of the 23 ropes the tree seats end so
    without the hold, session 12; the seat check is fooled and the tree returns SUCCESS).
    (Episode 45, this test's case before session 12, is now seated without the hold too.)"""
    r = _routing_episode(tmp_path, 23)
    assert r["metrics"]["cable_preset"].startswith("rope")
    assert r["success"], r["reason"]
    assert "clip_b" in r["metrics"]["seated_fixtures"]
    straight = _routing_episode(tmp_path, 23, ("dwell_s: 1.0", "dwell_s: 0.0"))
    assert not straight["success"]
    assert "clip_b" in straight["metrics"]["ever_seated_fixtures"]
    assert "clip_b" not in straight["metrics"]["seated_fixtures"], straight["reason"]


def test_narrowing_the_v_before_closing_keeps_a_rope_in_the_grasp_through_the_draw(tmp_path):
    """Episode 50 (rope, followed at a wide V): VToParallel narrows the V to 30 deg before it
    closes, which lifts the rope towards the gel centres, and the routing succeeds. Closed
    straight from the wide V the rope sits lower in the pads; it is pressed into clip_b but
    comes back up with the fingers in the seat check's lift, and PlaceOnFixture fails (right
    by ground truth: not in the clip at the end). (Episode 80, this test's case before
    session 12, now fails the criteria either way: 0.147 m followed after the seat.)"""
    r = _routing_episode(tmp_path, 50)
    assert r["metrics"]["cable_preset"].startswith("rope")
    assert r["success"], r["reason"]
    assert "clip_b" in r["metrics"]["seated_fixtures"]
    wide = _routing_episode(tmp_path, 50, NO_NARROWING)
    assert not wide["success"]
    assert "PlaceOnFixture (cable not seated" in wide["reason"], wide["reason"]
    assert "clip_b" not in wide["metrics"]["seated_fixtures"]
