"""Pixels -> sensor-frame points, frame changes, pose at x = 0, pose validation."""

from __future__ import annotations

import numpy as np
import pytest

from routing.errors import TactileError
from routing.tactile.geometry import check_pose, depth_to_points, pose_at_x0, transform_points
from routing.tactile.params import TactileParams


def test_pixel_mapping_follows_the_shared_readme():
    prm = TactileParams()
    depth = np.zeros(prm.image_shape, np.float32)
    mask = np.zeros(prm.image_shape, bool)
    depth[0, 0] = 2.0
    depth[120, 160] = 5.0
    depth[236, 316] = 1.0
    mask[[0, 120, 236], [0, 160, 316]] = True
    pts = depth_to_points(depth, mask, prm, stride=4)
    expected = np.array([
        [0.5 * 0.0143, -0.5 * 0.0186, -2.0e-4],
        [0.0, 0.0, -5.0e-4],
        [(0.5 - 236 / 240) * 0.0143, (-0.5 + 316 / 320) * 0.0186, -1.0e-4],
    ])
    assert np.allclose(pts, expected, atol=1e-12)


def test_stride_subsamples_the_mask():
    prm = TactileParams()
    mask = np.ones(prm.image_shape, bool)
    depth = np.zeros(prm.image_shape, np.float32)
    assert depth_to_points(depth, mask, prm).shape == (60 * 80, 3)
    assert depth_to_points(depth, mask, prm, stride=1).shape == (240 * 320, 3)


def test_transform_points_applies_rotation_then_translation():
    pose = np.diag([-1.0, 1.0, -1.0, 1.0])
    pose[:3, 3] = [0.001, 0.002, 0.004]
    p = np.array([[0.001, 0.0, -0.0002]])
    assert np.allclose(transform_points(p, pose), [[0.0, 0.002, 0.0042]])


def test_pose_at_x0_matches_the_convention():
    axis = np.array([0.9, 0.3, -0.1])
    axis /= np.linalg.norm(axis)
    point = np.array([0.002, 0.001, 0.0025]) + 0.003 * axis
    pose = pose_at_x0(-axis, point)  # sign of the direction does not matter
    t = -point[0] / axis[0]
    cross = point + t * axis
    assert pose[0] == 0.0 and pose[3] == 0.0
    assert pose[1] == pytest.approx(cross[1]) and pose[2] == pytest.approx(cross[2])
    assert pose[4] == pytest.approx(-np.arctan2(axis[2], np.hypot(axis[0], axis[1])))
    assert pose[5] == pytest.approx(np.arctan2(axis[1], axis[0]))


@pytest.mark.parametrize("bad, words", [
    (np.eye(3), "shape (4, 4)"),
    (np.full((4, 4), np.nan), "NaN"),
    (np.diag([2.0, 1.0, 1.0, 1.0]), "rotation"),
    (np.diag([-1.0, 1.0, 1.0, 1.0]), "rotation"),
    ("identity", "4x4 numeric"),
])
def test_bad_pose_raises_a_named_error(bad, words):
    with pytest.raises(TactileError, match="pose_1_in_0") as exc:
        check_pose(bad)
    assert words in str(exc.value)


def test_points_read_only_inside_the_box_are_the_same_points():
    prm = TactileParams()
    rng = np.random.default_rng(4)
    depth = rng.random(prm.image_shape).astype(np.float32)
    for trial in range(20):
        mask = np.zeros(prm.image_shape, np.uint8)
        y0, x0 = rng.integers(0, 200), rng.integers(0, 280)
        y1, x1 = y0 + rng.integers(1, 40), x0 + rng.integers(1, 40)
        mask[y0:y1, x0:x1] = (rng.random((y1 - y0, x1 - x0)) < 0.7) * 255
        full = depth_to_points(depth, mask, prm)
        boxed = depth_to_points(depth, mask, prm, box=(int(y0), int(y1), int(x0), int(x1)))
        assert np.array_equal(full, boxed), trial


def test_rotation_check_on_floats_matches_the_matrix_definition():
    rot = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    pose = np.eye(4)
    pose[:3, :3] = rot
    assert np.array_equal(check_pose(pose), pose)
    pose[0, 1] = -1.0004        # |R R^T - I| = 8e-4: still accepted
    check_pose(pose)
    pose[0, 1] = -1.002         # 4e-3: rejected
    with pytest.raises(TactileError, match="rotation"):
        check_pose(pose)
    pose[:3, :3] = rot
    pose[3, 0] = 1e-6
    with pytest.raises(TactileError, match="last row"):
        check_pose(pose)
