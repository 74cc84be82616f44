"""Accuracy on the real GelSight recording seq0 against the authors' reference estimates."""

from __future__ import annotations

import numpy as np
import pytest

from routing.tactile.commands import replay
from routing.tactile.evaluate import THRESHOLDS, axis_angle_deg, compare
from routing.tactile.geometry import pose_at_x0
from routing.tactile.io import Sequence
from routing.tactile.linefit import pca_line


@pytest.fixture(scope="module")
def seq0_replay(gelsight_seq0):
    rows, estimates = replay(gelsight_seq0)
    ref = Sequence(gelsight_seq0).reference()
    if ref is None:
        pytest.skip(f"{gelsight_seq0}/reference_estimates.jsonl not found")
    return rows, estimates, ref


def test_seq0_agrees_with_the_reference_within_the_issue_thresholds(seq0_replay):
    rows, _, ref = seq0_replay
    c = compare(rows, ref)
    assert c["frames"] == len(ref) == 173
    assert c["flag_agreement"] >= THRESHOLDS["flag_agreement_min"]
    assert c["angle_median_deg"] <= THRESHOLDS["angle_median_deg_max"]
    assert c["angle_p90_deg"] <= THRESHOLDS["angle_p90_deg_max"]
    assert c["offset_median_mm"] <= THRESHOLDS["offset_median_mm_max"]
    assert c["pass"]


def test_seq0_rows_have_the_replay_keys_and_sane_values(seq0_replay):
    rows, _, _ = seq0_replay
    for r in rows:
        for key in ("frame", "good_contact", "axis", "point", "radius", "pose", "delta_p", "time_ms"):
            assert key in r
        if r["good_contact"]:
            assert np.linalg.norm(r["axis"]) == pytest.approx(1.0)
            assert r["pose"][0] == 0.0
            assert 0.0005 < r["radius"] < 0.006          # a cable a few mm thick
            assert r["time_ms"] > 0
    assert [r["frame"] for r in rows] == list(range(173))


def test_seq0_normal_and_shear_proxies_are_physical(seq0_replay):
    rows, _, _ = seq0_replay
    normal = np.array([r["normal_proxy_mm"] for r in rows if r["good_contact"]])
    assert np.all(normal >= 0.0) and np.median(normal) > 0.05 and normal.max() < 1.0  # ~0.1-0.5 mm
    shear = [r["shear_mm"] for r in rows]
    assert all(s[0] is not None and len(s[0]) == 2 for s in shear)  # markers exist in seq0


def test_3d_pca_baseline_is_far_off_on_real_data(seq0_replay):
    """Fig. 5(c): PCA of both sensors' points does not find the cable axis."""
    _, estimates, ref = seq0_replay
    pca_err, fit_err = [], []
    for i, e in estimates.items():
        if not e.good_contact or not ref[i]["good_contact"]:
            continue
        a, c, _ = pca_line(np.vstack([e.points0_m, e.points1_in_0_m]))
        pca_err.append(axis_angle_deg(a, ref[i]["axis"]))
        fit_err.append(axis_angle_deg(e.axis, ref[i]["axis"]))
        assert pose_at_x0(a, c)[0] == 0.0
    assert np.median(pca_err) > 10.0
    assert np.median(pca_err) > 10 * np.median(fit_err)
