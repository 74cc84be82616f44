"""Markers and shear (step 4 of a frame): the rest marker grid and the stick-slip shear of a
gel pad under the cable (:class:`MarkerShear`)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from routing.robot_description import GEL_SIZE_M, TACTILE_SHAPE
from sim.gelsight.params import GelSightParams


def marker_grid_px(grid: tuple[int, int] = (7, 9)) -> np.ndarray:
    """(rows*cols, 2) rest marker centroids (column, row), px: the real sensor's layout.

    The real GelSight Mini in seq0 has 7 x 9 markers from column ~25 to ~290 (step ~33 px)
    and row ~21 to ~213 (step ~32 px).
    """
    nr, nc = grid
    cols = np.linspace(25.0, 290.0, nc) if nc > 1 else np.array([160.0])
    rows = np.linspace(21.0, 213.0, nr) if nr > 1 else np.array([120.0])
    cc, rr = np.meshgrid(cols, rows)
    return np.stack([cc.ravel(), rr.ravel()], axis=1)


def _polyline_closest(v_s: np.ndarray) -> tuple[float, np.ndarray]:
    """Material coordinate (segment index + fraction) and xy of the axis point closest to the
    sensor's z axis (x = y = 0), projecting in the sensor's xy plane."""
    a, b = v_s[:-1, :2], v_s[1:, :2]
    d = b - a
    dd = np.maximum(np.einsum("ij,ij->i", d, d), 1e-18)
    t = np.clip(-np.einsum("ij,ij->i", a, d) / dd, 0.0, 1.0)
    p = a + t[:, None] * d
    k = int(np.argmin(np.einsum("ij,ij->i", p, p)))
    return k + float(t[k]), p[k]


def _material_point(v_s: np.ndarray, m: float) -> np.ndarray:
    k = int(min(max(math.floor(m), 0), v_s.shape[0] - 2))
    t = m - k
    return (1 - t) * v_s[k] + t * v_s[k + 1]


class MarkerShear:
    """Stick-slip shear of one gel pad, seen as marker displacements.

    While the cable touches the pad, the gel surface under it sticks to the cable's material:
    the stick displacement ``d`` (sensor xy, m) is the motion, relative to the pad, of the
    cable material point that was under the pad centre at contact onset. When |d| exceeds
    the slip limit ``shear_gain * peak indentation`` the contact slips: |d| stays at the
    limit and the anchor moves with the cable. Markers are displaced by ``d`` weighted by the
    (elastically spread) contact region; contact loss releases the gel (d = 0).
    """

    def __init__(self, params: GelSightParams, rng: np.random.Generator) -> None:
        self.params = params
        self._rng = rng
        base = marker_grid_px(params.marker_grid)
        self.init_px = base + rng.uniform(-1.5, 1.5, size=base.shape)  # printed grid is not perfect
        self.stick_m = np.zeros(2)
        self._anchor_m: float | None = None     # material coordinate of the anchor
        self._anchor_xy: np.ndarray | None = None
        self._cable_idx: int | None = None

    def reset(self) -> None:
        self.stick_m = np.zeros(2)
        self._anchor_m = None
        self._anchor_xy = None

    def update(self, v_s_list: Sequence[np.ndarray], peak_pen_m: float, touching: int | None) -> None:
        """Advance the stick-slip state. ``v_s_list``: cable vertices in the sensor frame;
        ``touching``: index of the chain in contact (None: no contact)."""
        if touching is None or peak_pen_m <= 0:
            self.reset()
            return
        v_s = v_s_list[touching]
        if self._anchor_m is None or self._cable_idx != touching:
            m, xy = _polyline_closest(v_s)
            self._anchor_m, self._anchor_xy, self._cable_idx = m, xy.copy(), touching
            self.stick_m = np.zeros(2)
            return
        cur = _material_point(v_s, self._anchor_m)[:2]
        d = cur - self._anchor_xy
        limit = self.params.shear_gain * peak_pen_m
        n = float(np.linalg.norm(d))
        if n > limit:
            d = d * (limit / n)
            # slip: re-anchor on the material now under the pad centre, keeping d
            m, xy = _polyline_closest(v_s)
            self._anchor_m = m
            self._anchor_xy = xy - d
        self.stick_m = d

    def markers_px(self, weight: np.ndarray | None) -> np.ndarray:
        """(M, 2) current marker centroids (column, row), px; ``weight`` (M,) is the contact
        weight (0..1) at each marker, None for no contact."""
        h, w = TACTILE_SHAPE
        wgt = np.zeros(self.init_px.shape[0]) if weight is None else np.asarray(weight, dtype=float)
        # sensor +x is image -row, sensor +y is image +col
        dcol = self.stick_m[1] / GEL_SIZE_M[1] * w
        drow = -self.stick_m[0] / GEL_SIZE_M[0] * h
        out = self.init_px.copy()
        out[:, 0] += wgt * dcol
        out[:, 1] += wgt * drow
        if self.params.marker_noise_px > 0:
            out += self.params.marker_noise_px * self._rng.standard_normal(out.shape)
        return out
