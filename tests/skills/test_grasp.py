"""RobustGrasp / ParallelToV / VToParallel / conditions in sim, judged from ground truth."""

from __future__ import annotations

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from tests.skills.simtree import routing_v_params, run_tree

SCENE = """
scene:
  cable: {preset: usb, length_m: 1.0}
  clamp: {position_m: [0.40, -0.45], yaw_rad: 1.5708, height_m: 0.05}
run:
  max_time_s: 30
"""


def _tree(tmp_path, body: str):
    path = tmp_path / "t.yaml"
    path.write_text("version: 1\n" + SCENE + "tree:\n" + body)
    return path


@pytest.mark.parametrize("dx, dz", [(0.0, 0.0), (0.012, 0.0), (-0.012, 0.004)])
def test_robust_grasp_under_position_uncertainty(tmp_path, dx, dz):
    # the cable beside the clamp is at about (0.40, -0.41, 0.050); the guess is off by dx, dz
    p = [0.40 + dx, -0.41, 0.048 + dz]
    ep = run_tree(_tree(tmp_path, f"  skill: RobustGrasp\n  params: {{point_m: {p}}}\n"),
                  max_sim_s=15)
    assert ep.status == Status.SUCCESS, ep.root.feedback_message
    gt = ep.bundle.ground_truth
    assert gt.cable_between_pads()
    # re-centred: the grasp centre is on the cable (within 2 mm laterally)
    from skills.controller import controller_for

    ctl = controller_for(ep.bundle.backend)
    v = gt.cable_vertices_w()
    c = ctl.centre_w()
    i = int(np.argmin(np.linalg.norm(v - c, axis=1)))
    assert abs(c[0] - v[i, 0]) < 0.002


def test_robust_grasp_fails_when_no_cable_is_there(tmp_path):
    """70 mm beside the cable: the guess and the five search points (8 mm lower; 15 and
    30 mm to either side along the closing direction) miss."""
    ep = run_tree(_tree(tmp_path, "  skill: RobustGrasp\n  params: {point_m: [0.47, -0.41, 0.048]}\n"),
                  max_sim_s=40)
    assert ep.status == Status.FAILURE
    assert not ep.bundle.ground_truth.cable_between_pads()
    assert ep.root.closes == 6
    assert ep.root.feedback_message.startswith("no cable found: 6 closes")


def test_robust_grasp_searches_when_the_first_close_misses(tmp_path):
    """30 mm beside the cable (outside the open fingers' reach): the first close feels
    nothing; the search (8 mm lower, +1, -1, +2 steps of 15 mm) finds it at +2 steps, back
    over the cable, and grasps it. Without the search the grasp fails there."""
    body = "  skill: RobustGrasp\n  params: {point_m: [0.43, -0.41, 0.048]%s}\n"
    ep = run_tree(_tree(tmp_path, body % ""), max_sim_s=30)
    assert ep.status == Status.SUCCESS, ep.root.feedback_message
    assert ep.root.closes == 5
    assert ep.bundle.ground_truth.cable_between_pads()
    ep = run_tree(_tree(tmp_path, body % ", search_tries: 0"), max_sim_s=15)
    assert ep.status == Status.FAILURE
    assert "no good contact on both pads" in ep.root.feedback_message
    assert not ep.bundle.ground_truth.cable_between_pads()


def test_robust_grasp_searches_lower_for_a_sagging_rope(tmp_path):
    """A limp rope sags below the guess (here 8 mm too high, as the randomized routing's
    ropes on seeds 69 and 81): the close passes above it; the first search point, 8 mm
    lower, holds it."""
    scene = SCENE.replace("preset: usb", "preset: rope")
    body = "  skill: RobustGrasp\n  params: {point_m: [0.40, -0.41, 0.056]%s}\n"
    path = tmp_path / "rope.yaml"
    path.write_text("version: 1\n" + scene + "tree:\n" + body % ", search_tries: 0")
    ep = run_tree(path, max_sim_s=15)
    assert ep.status == Status.FAILURE
    assert not ep.bundle.ground_truth.cable_between_pads()
    path.write_text("version: 1\n" + scene + "tree:\n" + body % "")
    ep = run_tree(path, max_sim_s=20)
    assert ep.status == Status.SUCCESS, ep.root.feedback_message
    assert ep.root.closes == 2
    assert ep.bundle.ground_truth.cable_between_pads()


def test_robust_grasp_is_not_fooled_by_the_gels_touching_each_other(tmp_path):
    """45 mm beside the cable the fingers close on nothing: the bare gels touch (1.0 mm
    gap) and the estimate says "good" from one pad alone (1226 and 0 points). That is no
    cable: a grasp needs contact on both pads (it used to return SUCCESS here)."""
    body = "  skill: RobustGrasp\n  params: {point_m: [0.355, -0.41, 0.048], search_tries: 0}\n"
    ep = run_tree(_tree(tmp_path, body), max_sim_s=15)
    assert ep.status == Status.FAILURE, ep.root.feedback_message
    assert not ep.bundle.ground_truth.cable_between_pads()


def test_parallel_to_v_then_rigid_grasp_holds_the_cable(tmp_path):
    body = """  sequence:
    - skill: RobustGrasp
      params: {point_m: [0.40, -0.41, 0.048]}
    - skill: ParallelToV
    - skill: FollowWhileHolding
      params: {speed_m_s: 0.05, distance_m: 0.1}
    - skill: VToParallel
"""
    ep = run_tree(_tree(tmp_path, body), max_sim_s=25)
    assert ep.status == Status.SUCCESS, ep.root.tip().feedback_message
    from skills.controller import controller_for

    b, gt = ep.bundle.backend, ep.bundle.ground_truth
    ctl = controller_for(b)
    assert ctl.mode == "parallel" and ctl.f_grip_n == pytest.approx(1.2)  # f_rigid_n default
    # the grasp the skills passed on through their ports: VToParallel's record on the
    # tree-wide key is the rigid grasp the controller holds
    held = py_trees.blackboard.Blackboard.get("/held_grasp")
    assert held.mode == "parallel" and held.f_grip_n == pytest.approx(1.2)
    assert np.allclose(held.grip_point_w, ctl.grip_point_w)
    assert held.gap_m == pytest.approx(0.004)  # cable_diameter_m default
    # rigid: carrying the hand 4 cm sideways and back towards the clamp (the cable behind is
    # slack) moves the cable with it; the grasp arc length barely changes
    s0 = gt.grasp_arc_length_m()
    p0 = ctl.grip_point_w.copy()
    for k in range(90):
        ctl.command_parallel(p0 + np.array([0.03, -0.03, 0.0]) * (k + 1) / 90, ctl.gap_m)
        b.step()
    for _ in range(30):
        ctl.hold()
        b.step()
    assert gt.cable_between_pads()
    # the sim's soft friction lets the pinched cable creep: < 2 cm of the 4.2 cm hand motion
    # 1.2 N (f_rigid_n, under the servos' 0.182 N m cap): 0.022 m of the 4 cm carry slides
    assert abs(gt.grasp_arc_length_m() - s0) < 0.025


def test_parallel_to_v_angle_is_within_the_paper_range_and_is_the_angle_between_the_gels(tmp_path):
    """theta is the V's opening (paper Sec. III-C, "the angle of the V shape"): each tip turns
    by theta / 2. Until session 12 each tip turned by theta, which opened the gels to ~2 theta
    while ParallelToV's geometry (bottoms gap, VToParallel's cable height) took theta as the
    opening."""
    from sim.tactile_placeholder import sensor_poses_w
    from skills.controller import controller_for

    body = """  sequence:
    - skill: RobustGrasp
      params: {point_m: [0.40, -0.41, 0.048]}
    - skill: ParallelToV
"""
    ep = run_tree(_tree(tmp_path, body), max_sim_s=15)
    assert ep.status == Status.SUCCESS
    assert ep.bundle.ground_truth.cable_between_pads()
    b = ep.bundle.backend
    theta_deg = float(np.rad2deg(next(n for n in ep.root.iterate() if n.name == "ParallelToV").final))
    t0, t1 = sensor_poses_w(b.model, b.data)  # the sim's gel frames (z = gel normal)
    between_gels_deg = float(np.rad2deg(np.arccos(np.clip(-t0[:3, 2] @ t1[:3, 2], -1.0, 1.0))))
    assert 15.0 <= theta_deg <= 50.0
    assert abs(between_gels_deg - theta_deg) < 4.0, (between_gels_deg, theta_deg)
    # the controller's read-out from the finger joints says the same, to the 3-4 deg by which
    # the reference configuration's gels are not parallel (28.4 against 25.4 deg measured)
    assert abs(np.rad2deg(controller_for(b).grip_angle_rad()) - between_gels_deg) < 4.5


ROPE_AT_THE_EDGE = """
scene:
  cable: {preset: rope, length_m: 1.0}
  clamp: {position_m: [0.40, -0.45], yaw_rad: 1.5708, height_m: 0.05, drape: set}
run:
  max_time_s: 30
"""


def _cable_below_centre_m(b, gt) -> float:
    """Ground truth: how far the cable lies below the gel centres' midpoint (m, W z), at
    the cable's closest point to it."""
    from sim.cable import closest_point
    from skills.controller import controller_for

    c = controller_for(b).centre_w()
    q, _, _ = closest_point(gt.cable_vertices_w(), c)
    return float(c[2] - q[2])


@pytest.mark.parametrize("recentre_mm", [0.0, 5.0])
def test_robust_grasp_recentres_a_cable_caught_by_the_gels_edge(tmp_path, recentre_mm):
    """The rope beside the clamp lower than the guess (as in the randomized routing's rope
    seeds 4, 21, 83, 92, which failed later): the gels' lower edge catches it, 7.0 mm below
    the gel centres (ground truth; sensed 8.3 mm). Re-centred (open, move by the sensed
    offset, close again) it lies 0.3 mm from them, and the V forms around it at the floor
    and holds it; without the re-centring the V opens wide above it and it leaves the pads.
    With the routing demo's V (`routing_v_params`: 30-100 deg between the gels, the opening the
    controller gave before session 12). In the paper's narrower V (15-50 deg) the rope
    caught at the edge stays between the pads without the re-centring too."""
    path = tmp_path / "edge.yaml"
    path.write_text("version: 1\n" + ROPE_AT_THE_EDGE + "tree:\n  sequence:\n"
                    "    - skill: RobustGrasp\n"
                    f"      params: {{point_m: [0.40, -0.41, 0.051], recentre_mm: {recentre_mm}}}\n"
                    "    - skill: ParallelToV\n"
                    f"      params: {routing_v_params()[0]}\n")
    after_grasp: list[float] = []

    def hook(b, gt, leaf):
        if leaf == "ParallelToV" and not after_grasp:
            after_grasp.append(_cable_below_centre_m(b, gt))

    ep = run_tree(path, max_sim_s=25, hook=hook)
    assert ep.status == Status.SUCCESS, ep.root.tip().feedback_message
    grasp = ep.root.children[0]
    assert grasp.closes == 1
    gt = ep.bundle.ground_truth
    from skills.controller import controller_for

    theta_deg = float(np.rad2deg(controller_for(ep.bundle.backend).theta_rad))
    if recentre_mm == 0.0:
        assert grasp.recentred_m is None
        assert after_grasp[0] > 0.006          # held by the gels' lower edge
        assert not gt.cable_between_pads()     # lost while the V formed
    else:
        assert grasp.recentred_m is not None and grasp.recentred_m < -0.006  # sensed offset
        assert abs(after_grasp[0]) < 0.003     # the cable near the gel centres
        assert gt.cable_between_pads()
        assert theta_deg < 40.0


class _ThumbLosesContact:
    """The simulated GelSight, but from ``blank_after_s`` on sensor 1 (thumb) shows the
    frame it captured at the start (no cable: a sensor that lost contact) while sensor 0
    (index) keeps showing its frame of that moment (the cable still on its pad)."""

    def __init__(self, source, blank_after_s: float) -> None:
        self.source, self.blank_after_s = source, blank_after_s
        self.rest = None
        self.index_frame = None

    def update(self, model, data, t_s):
        self.source.update(model, data, t_s)

    def frames(self, model, data, t_s):
        import dataclasses

        f0, f1 = self.source.frames(model, data, t_s)
        if self.rest is None:
            self.rest = f1
        if t_s < self.blank_after_s:
            return f0, f1
        if self.index_frame is None:
            self.index_frame = f0
        return (dataclasses.replace(self.index_frame, stamp_s=f0.stamp_s),
                dataclasses.replace(self.rest, stamp_s=f1.stamp_s))


def test_parallel_to_v_stops_opening_when_one_sensor_loses_contact(tmp_path):
    """Paper Sec. III-C: the angle grows "until any tactile sensor loses contact". From
    0.3 s into the opening (~6 deg) the thumb's frames show no cable while the index keeps
    a good line contact: the opening stops once the bottoms meet, at the 15 deg floor.
    (When a good estimate from one pad counted as contact it opened to 50 deg: rope seed
    92 of the randomized routing lost its cable that way.)"""
    from sim.gelsight import MujocoGelSight
    from skills.controller import controller_for

    body = """  sequence:
    - skill: RobustGrasp
      params: {point_m: [0.40, -0.41, 0.048]}
    - skill: ParallelToV
"""
    path = _tree(tmp_path, body)
    source = _ThumbLosesContact(MujocoGelSight(seed=0), blank_after_s=1e9)

    def hook(b, gt, leaf):
        if leaf == "ParallelToV" and source.blank_after_s > 1e8:
            source.blank_after_s = b.time_s() + 0.3

    ep = run_tree(path, max_sim_s=25, tactile=source, hook=hook)
    assert ep.status == Status.SUCCESS, ep.root.tip().feedback_message
    ctl = controller_for(ep.bundle.backend)
    r = ctl.tactile()
    assert r is not None and r.estimate.good_contact and not r.estimate.on_both_pads
    assert float(np.rad2deg(ctl.theta_rad)) == pytest.approx(15.0, abs=1e-6)
