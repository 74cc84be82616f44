"""Depth pixels -> 3-D contact points in the sensor frame, and frame changes.

Pixel (row r, column c) with depth D is the point, in metres, in the sensor frame
``x = (0.5 - r / rows) * gel_x``, ``y = (-0.5 + c / cols) * gel_y``, ``z = -D * depth_unit``
(docs/architecture.md, shared GelSight README).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from routing.errors import TactileError
from routing.tactile.params import TactileParams


@lru_cache(maxsize=16)
def _grid(shape: tuple[int, int], gel_size_m: tuple[float, float],
          stride: int) -> tuple[np.ndarray, np.ndarray]:
    rows = np.arange(0, shape[0], stride)
    cols = np.arange(0, shape[1], stride)
    x_m = (0.5 - rows / shape[0]) * gel_size_m[0]
    y_m = (-0.5 + cols / shape[1]) * gel_size_m[1]
    xx, yy = np.meshgrid(x_m, y_m, indexing="ij")
    xx.setflags(write=False)
    yy.setflags(write=False)
    return xx, yy


def pixel_to_sensor_xy(rows: np.ndarray, cols: np.ndarray, params: TactileParams) -> np.ndarray:
    """(N, 2) sensor-frame (x, y) in metres of pixel coordinates (row, col), floats allowed."""
    x_m = (0.5 - np.asarray(rows, dtype=float) / params.image_shape[0]) * params.gel_size_m[0]
    y_m = (-0.5 + np.asarray(cols, dtype=float) / params.image_shape[1]) * params.gel_size_m[1]
    return np.stack([x_m, y_m], axis=-1)


def depth_to_points(depth: np.ndarray, mask: np.ndarray, params: TactileParams,
                    stride: int | None = None, box: tuple[int, int, int, int] | None = None,
                    ) -> np.ndarray:
    """Contact points (N, 3), m, in the sensor frame: pixels of ``mask`` every ``stride`` px.

    ``depth`` is the full-resolution depth image in depth units, ``mask`` a boolean (or
    non-zero) array of the same shape. ``stride`` defaults to ``params.point_stride_px``.
    Pixels (row, col) with row and col multiples of the stride are used, in row-major
    order. ``box`` = (y0, y1, x0, x1) promises that the mask is zero outside rows y0:y1
    and columns x0:x1 (``Segmentation.box``); only that part is read.
    """
    s = params.point_stride_px if stride is None else int(stride)
    if depth.shape != tuple(params.image_shape) or mask.shape != depth.shape:
        raise TactileError(f"depth {depth.shape} and mask {mask.shape} must both be {params.image_shape}")
    xx, yy = _grid(tuple(params.image_shape), tuple(params.gel_size_m), s)
    if box is None:
        r0 = c0 = 0
        y1, x1 = depth.shape
    else:
        y0, y1, x0, x1 = box
        r0, c0 = -(-y0 // s), -(-x0 // s)     # first grid row / column inside the box
    sel = mask[r0 * s:y1:s, c0 * s:x1:s] != 0
    r1, c1 = r0 + sel.shape[0], c0 + sel.shape[1]
    out = np.empty((int(np.count_nonzero(sel)), 3))
    out[:, 0] = xx[r0:r1, c0:c1][sel]
    out[:, 1] = yy[r0:r1, c0:c1][sel]
    out[:, 2] = depth[r0 * s:y1:s, c0 * s:x1:s][sel]
    out[:, 2] *= -params.depth_unit_m
    return out


def transform_points(points: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """Apply a 4x4 homogeneous pose to (N, 3) points: ``R @ p + t`` for each row."""
    return points @ pose[:3, :3].T + pose[:3, 3]


def check_pose(pose: np.ndarray, name: str = "pose_1_in_0") -> np.ndarray:
    """Validate a 4x4 rigid transform; return it as float64. Raises TactileError.

    The rotation must satisfy |R R^T - I| <= 1e-3 elementwise and det R > 0; the last row
    must be [0, 0, 0, 1] within 1e-9. Checked on Python floats (16 numbers).
    """
    try:
        p = np.asarray(pose, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TactileError(f"{name}: expected a 4x4 numeric matrix, got {type(pose).__name__}") from exc
    if p.shape != (4, 4):
        raise TactileError(f"{name}: expected shape (4, 4), got {p.shape}")
    rows = p.tolist()
    # a sum of finite numbers is finite unless it overflows; only then look closer
    if not math.isfinite(sum(rows[0]) + sum(rows[1]) + sum(rows[2]) + sum(rows[3])) and not all(
            math.isfinite(v) for row in rows for v in row):
        raise TactileError(f"{name}: contains NaN or inf")
    (a, b, c, _), (d, e, f, _), (g, h, i, _) = rows[0], rows[1], rows[2]
    ortho = max(abs(a * a + b * b + c * c - 1.0), abs(d * d + e * e + f * f - 1.0),
                abs(g * g + h * h + i * i - 1.0), abs(a * d + b * e + c * f),
                abs(a * g + b * h + c * i), abs(d * g + e * h + f * i))
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    if ortho > 1e-3 or det < 0:
        raise TactileError(f"{name}: the upper-left 3x3 block is not a rotation matrix")
    if max(abs(v - w) for v, w in zip(rows[3], (0.0, 0.0, 0.0, 1.0), strict=True)) > 1e-9:
        raise TactileError(f"{name}: last row must be [0, 0, 0, 1], got {rows[3]}")
    return p


def pose_at_x0(axis: np.ndarray, point: np.ndarray) -> np.ndarray:
    """[px, py, pz, rx, ry, rz] of a line (unit ``axis`` through ``point``) where it crosses x = 0.

    px = 0, rx = 0, ry = -atan2(axis_z, hypot(axis_x, axis_y)), rz = atan2(axis_y, axis_x);
    the axis is taken with axis_x > 0. Metres and radians, sensor 0's frame.
    """
    ax, ay, az = np.asarray(axis, dtype=float).reshape(3).tolist()
    if ax < 0:
        ax, ay, az = -ax, -ay, -az
    px, py, pz = np.asarray(point, dtype=float).reshape(3).tolist()
    t = -px / ax if abs(ax) > 1e-12 else 0.0
    ry = -math.atan2(az, math.hypot(ax, ay))
    rz = math.atan2(ay, ax)
    return np.array([0.0, py + t * ay, pz + t * az, 0.0, ry, rz])
