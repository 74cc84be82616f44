"""Synthetic GelSight depth frames of a rigid cylinder pressed between two sensors.

A simple geometric imprint model for tests and examples (not the GelSight simulation of
``sim/``): each gel is the half-space z < 0 of its sensor frame, the cable a cylinder of
radius ``radius_m`` around a line given in sensor 0's frame; the indentation of a pixel is
how far the cylinder's surface reaches below z = 0 along the pixel's normal. Depth units
are ``params.depth_unit_m`` (0.1 mm), larger = deeper, as on the real sensor.
"""

from __future__ import annotations

import numpy as np

from routing.tactile.params import TactileParams


def parallel_pose_1_in_0(gap_m: float) -> np.ndarray:
    """Pose of sensor 1 facing sensor 0 across a gap along z: x and z flipped, (0, 0, gap)."""
    pose = np.diag([-1.0, 1.0, -1.0, 1.0])
    pose[2, 3] = gap_m
    return pose


def cylinder_indentation_m(axis: np.ndarray, point: np.ndarray, radius_m: float,
                           params: TactileParams) -> np.ndarray:
    """(rows, cols) indentation (m, >= 0) of a cylinder (line in this sensor's frame) into the gel."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    p = np.asarray(point, dtype=float)
    rows, cols = params.image_shape
    x = (0.5 - np.arange(rows) / rows) * params.gel_size_m[0]
    y = (-0.5 + np.arange(cols) / cols) * params.gel_size_m[1]
    xx, yy = np.meshgrid(x, y, indexing="ij")
    # pixel column q(z) = (x, y, z); distance to the line = r  ->  quadratic in z
    w0 = np.stack([xx - p[0], yy - p[1], np.full_like(xx, -p[2])], axis=-1)
    wa = w0 @ a
    qa = 1.0 - a[2] ** 2
    qb = 2.0 * (w0[..., 2] - wa * a[2])
    qc = np.einsum("...i,...i->...", w0, w0) - wa**2 - radius_m**2
    disc = qb * qb - 4.0 * qa * qc
    z_low = np.where(disc >= 0, (-qb - np.sqrt(np.maximum(disc, 0.0))) / (2.0 * qa), np.inf)
    return np.maximum(-z_low, 0.0)


def render_pair(axis: np.ndarray, point: np.ndarray, radius_m: float, pose_1_in_0: np.ndarray,
                params: TactileParams | None = None, noise_depth: float = 0.15,
                background_depth: float = 0.4, rng: np.random.Generator | None = None,
                ) -> tuple[np.ndarray, np.ndarray]:
    """Depth images (float32, depth units) of both sensors for a cable given in sensor 0's frame.

    ``pose_1_in_0`` places sensor 1; ``noise_depth`` is the std of white noise and
    ``background_depth`` the offset of the non-contact gel, both in depth units.
    """
    prm = params or TactileParams()
    rng = rng or np.random.default_rng(0)
    a0 = np.asarray(axis, dtype=float)
    p0 = np.asarray(point, dtype=float)
    inv = np.linalg.inv(pose_1_in_0)
    a1 = inv[:3, :3] @ a0
    p1 = inv[:3, :3] @ p0 + inv[:3, 3]
    out = []
    for a, p in ((a0, p0), (a1, p1)):
        ind = cylinder_indentation_m(a, p, radius_m, prm) / prm.depth_unit_m
        d = ind + background_depth + noise_depth * rng.standard_normal(prm.image_shape)
        out.append(d.astype(np.float32))
    return out[0], out[1]
