"""The held grasp passed between skills through ports: the record, the tree check, the flow."""

from __future__ import annotations

import numpy as np
import pytest
from py_trees.common import Status

from routing.cli import main
from routing.errors import ConfigError
from routing.tree.loader import load_tree
from routing.tree.registry import get_skill, load_skills
from skills.held_grasp import HELD_GRASP_KEY, HeldGrasp
from tests.skills.simtree import TREES, run_tree

load_skills()

CONTINUING = ("ParallelToV", "FollowWhileHolding", "VToParallel", "PlaceOnFixture")
MAKING = ("RobustGrasp", "ShapeFollow", "MoveTo", "OpenHand")


def _grasp(**kw) -> HeldGrasp:
    args = dict(mode="v", grip_point_w=[0.4, -0.4, 0.04], hand_rot_w=np.eye(3), theta_rad=0.5,
                gap_m=0.0, rx_rad=0.01, rz_rad=0.0, f_grip_n=1.0)
    args.update(kw)
    return HeldGrasp(**args)


def _write(tmp_path, body: str):
    path = tmp_path / "t.yaml"
    path.write_text("version: 1\nname: t\ntree:\n" + body)
    return path


def test_the_record_is_checked_and_cannot_be_changed_through_its_arrays():
    point = np.array([0.4, -0.4, 0.04])
    g = _grasp(grip_point_w=point)
    point[0] = 9.0  # the record copied it
    assert g.grip_point_w[0] == pytest.approx(0.4)
    with pytest.raises(ValueError):
        g.grip_point_w[0] = 1.0
    with pytest.raises(ValueError, match="mode"):
        _grasp(mode="pinch")
    with pytest.raises(ValueError, match="shape"):
        _grasp(hand_rot_w=np.eye(4))
    with pytest.raises(ValueError, match="theta_rad"):
        _grasp(theta_rad=float("nan"))
    assert _grasp(grip_point_w=None).to_dict()["grip_point_w"] is None


def test_the_skills_declare_what_they_continue_and_what_they_leave():
    for name in CONTINUING:
        spec = get_skill(name).SPEC
        port = spec.port("grasp_in")
        assert port is not None and port.required and port.default_key == HELD_GRASP_KEY, name
        assert spec.port("grasp_out").default_key == HELD_GRASP_KEY, name
    for name in MAKING:
        spec = get_skill(name).SPEC
        assert spec.port("grasp_out").default_key == HELD_GRASP_KEY, name
        port = spec.port("grasp_in")
        assert port is None or not port.required, name


def test_the_demo_tree_passes_the_grasp_from_skill_to_skill(capsys):
    tf = load_tree(TREES / "cable_routing.yaml")
    skills = [n for n in tf.root.iterate() if n.keyword == "skill"]
    assert [n.skill for n in skills][:2] == ["RobustGrasp", "ParallelToV"]
    assert "grasp_in" not in skills[0].ports
    for n in skills:
        assert n.ports["grasp_out"] == "/held_grasp", n.path
    for n in skills[1:]:
        assert n.ports["grasp_in"] == "/held_grasp", n.path
    assert main(["show", str(TREES / "cable_routing.yaml")]) == 0
    out = capsys.readouterr().out
    follow = next(line for line in out.splitlines() if "follow_to_position" in line)
    assert "/held_grasp -> grasp_in" in follow and "grasp_out -> /held_grasp" in follow
    assert main(["skills", "FollowWhileHolding"]) == 0
    assert "grasp_in: grasp  (required; key {held_grasp} unless mapped)" in capsys.readouterr().out


@pytest.mark.parametrize("body, line", [
    ("  skill: FollowWhileHolding\n", 4),
    ("  sequence:\n    - skill: Wait\n    - skill: ParallelToV\n"
     "    - skill: RobustGrasp\n", 6),
])
def test_a_tree_that_continues_a_grasp_nobody_made_is_rejected(tmp_path, capsys, body, line):
    path = _write(tmp_path, body)
    with pytest.raises(ConfigError) as exc:
        load_tree(path)
    text = str(exc.value)
    assert text.startswith(f"{path}:{line}:")
    assert "reads {held_grasp} before any node of the tree writes it" in text
    assert "skills that make one: MoveTo, OpenHand, RobustGrasp, ShapeFollow" in text
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "held_grasp" in err


def test_a_tree_may_keep_a_grasp_under_its_own_key(tmp_path):
    body = ("  sequence:\n    - skill: RobustGrasp\n      ports: {grasp_out: '{first}'}\n"
            "    - skill: ParallelToV\n      ports: {grasp_in: '{first}'}\n")
    tf = load_tree(_write(tmp_path, body))
    a, b = [n for n in tf.root.iterate() if n.keyword == "skill"]
    assert a.ports["grasp_out"] == "/first" and b.ports["grasp_in"] == "/first"
    assert b.ports["grasp_out"] == "/held_grasp"
    bad = body.replace("grasp_in: '{first}'", "grasp_in: '{frist}'")
    with pytest.raises(ConfigError, match="never written"):
        load_tree(_write(tmp_path, bad))


def test_a_skill_whose_grasp_was_never_made_at_run_time_fails_with_the_reason(tmp_path):
    """The tree check sees RobustGrasp before ParallelToV, but the selector's first branch
    fails before RobustGrasp runs: ParallelToV must fail, not continue a grasp from nothing."""
    body = ("  selector:\n    - sequence:\n        - inverter: {skill: Wait, params: "
            "{duration_s: 0.0}}\n        - skill: RobustGrasp\n    - skill: ParallelToV\n")
    path = tmp_path / "t.yaml"
    path.write_text("version: 1\nname: t\nscene:\n  cable: {preset: usb, length_m: 1.0}\n"
                    "tree:\n" + body)
    ep = run_tree(path, max_sim_s=2.0)
    assert ep.status == Status.FAILURE
    node = next(n for n in ep.root.iterate() if n.name == "ParallelToV")
    assert node.status == Status.FAILURE
    assert "no held grasp on its port grasp_in (key /held_grasp)" in node.error
