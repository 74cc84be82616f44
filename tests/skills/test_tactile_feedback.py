"""Tactile feedback on vs off on the lifted-cable task (paper Sec. IV-C-4), from ground truth.

The hand lifts the cable and follows it along a direction oblique to the line to the fixed
end (unknown to the controller). Measured from the simulation: the in-plane angle between
the cable's tangent at the pads and the index sensor's x axis, during the follow.
"""

from __future__ import annotations

import numpy as np
import pytest
from py_trees.common import Status

from tests.skills.simtree import TREES, run_tree


def _in_plane_misalignment_deg(b, gt) -> float:
    v = gt.cable_vertices_w()
    sid = b.model.site("finger0_tip_center").id
    R = b.data.site_xmat[sid].reshape(3, 3)
    p = b.data.site_xpos[sid]
    i = int(np.clip(np.argmin(np.linalg.norm(v - p, axis=1)), 1, len(v) - 2))
    t = R.T @ (v[i + 1] - v[i - 1])
    t *= np.sign(t[0]) or 1.0
    return float(np.degrees(abs(np.arctan2(t[1], t[0]))))


def _cable_in_index_pad_m(b, gt) -> np.ndarray:
    """The cable vertex nearest the index sensor, in its frame (y < 0: towards the V's bottom)."""
    v = gt.cable_vertices_w()
    sid = b.model.site("finger0_tip_center").id
    R = b.data.site_xmat[sid].reshape(3, 3)
    p = b.data.site_xpos[sid]
    return R.T @ (v[int(np.argmin(np.linalg.norm(v - p, axis=1)))] - p)


def _run(tmp_path, tactile: bool):
    # the set drape (the cable laid down bent from the clamp): with the default elastic drape
    # the open-loop V keeps this cable too (IV-C-4 5/5 both ways, docs/experiments.md,
    # session 9; open in issue 12), so the contrast below is measured on the bent cable
    text = (TREES / "lifted_follow.yaml").read_text().replace(
        "  tactile: true", f"  tactile: {'true' if tactile else 'false'}").replace(
        "height_m: 0.05}", "height_m: 0.05, drape: set}")
    assert "drape: set" in text
    path = tmp_path / f"lifted_{tactile}.yaml"
    path.write_text(text)
    rows = []  # (misalignment deg, between the pads, cable in the index pad's frame)

    def hook(b, gt, leaf):
        if leaf == "FollowWhileHolding":
            rows.append((_in_plane_misalignment_deg(b, gt), gt.cable_between_pads(),
                         _cable_in_index_pad_m(b, gt)))

    ep = run_tree(path, seed=0, max_sim_s=40.0, hook=hook)
    return ep, rows


@pytest.mark.slow
def test_open_loop_loses_the_lifted_cable_through_the_v_bottom_feedback_keeps_it(tmp_path):
    # paper Sec. IV-C-4: the same tree, the tactile estimate on / off in FollowWhileHolding.
    # Measured (seed 0, hand servos = the LEAP driver's P 600): on, held the whole follow,
    # 0.436 m of arc; off, the oblique tension drags the cable down the V (index pad y
    # +1 -> -9 mm), wedges the bottoms apart (2.5 -> 5.3 mm) and it drops out through the
    # V's bottom 1.7 s into the follow (examples/lifted_openloop_truth.py)
    ep_on, on = _run(tmp_path, True)
    ep_off, off = _run(tmp_path, False)
    gt_on, gt_off = ep_on.bundle.ground_truth, ep_off.bundle.ground_truth
    assert ep_on.status == Status.SUCCESS
    assert all(r[1] for r in on) and gt_on.cable_between_pads()
    assert gt_on.metrics()["grasp_arc_length_max_m"] >= 0.35
    # open loop: the tree does not notice (no estimate), ground truth has lost the cable
    assert not gt_off.cable_between_pads()
    assert gt_off.metrics()["grasp_arc_length_max_m"] < 0.2
    first_out = next(i for i, r in enumerate(off) if not r[1])
    assert first_out > 0  # it was held when the follow started
    # ... and it left through the V's bottom: below the gels' bottom edge (y = -9.3 mm)
    assert off[first_out][2][1] < -0.0093
    held_off = np.array([r[0] for r in off[:first_out]])
    print(f"on: held the whole follow, misalignment mean {np.mean([r[0] for r in on]):.1f} deg; "
          f"off: lost after {first_out} cycles at y = {off[first_out][2][1] * 1e3:.1f} mm "
          f"(misalignment while held {held_off.mean():.1f} deg)")


def _run_source(tmp_path, tactile_source: str, seed: int):
    """lifted_follow.yaml unchanged but for a random curved cable; tactile source switched."""
    text = (TREES / "lifted_follow.yaml").read_text().replace(
        "length_m: 1.0}", f"length_m: 1.0, shape: random, seed: {seed}}}")
    path = tmp_path / f"lifted_random_{seed}.yaml"
    path.write_text(text)
    angles = []

    def hook(b, gt, leaf):
        if leaf == "FollowWhileHolding":
            angles.append(_in_plane_misalignment_deg(b, gt))

    ep = run_tree(path, seed=seed, max_sim_s=40.0, tactile=tactile_source, hook=hook)
    return ep, np.asarray(angles)


@pytest.mark.slow
def test_blank_tactile_frames_do_measurably_worse_on_a_curved_lifted_cable(tmp_path):
    # the SAME tree; only the sensor frames are blank (the estimate is never good, so every
    # skill runs open loop); measured seeds 0-2: mean 5.5 / 6.0 / 5.4 deg with the GelSight
    # sim vs 11.5 / 13.3 / 12.1 deg blank (docs/skills.md "Ablation")
    ep_on, on = _run_source(tmp_path, "gelsight", 1)
    ep_off, off = _run_source(tmp_path, "placeholder", 1)
    assert ep_on.status == Status.SUCCESS
    assert ep_on.bundle.ground_truth.cable_between_pads()
    print(f"in-plane misalignment: gelsight mean {on.mean():.1f} max {on.max():.1f} deg; "
          f"blank mean {off.mean():.1f} max {off.max():.1f} deg")
    assert on.mean() <= 0.6 * off.mean()
    assert on.max() < off.max()
