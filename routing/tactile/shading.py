"""Synthetic GelSight Mini RGB images from a known depth map (tests and the benchmark).

A shading model of its own, not a model of a particular sensor: the gel is lit by three
coloured LEDs (blue, green, red channels of a BGR image) from directions 120 deg apart in
azimuth and ``elevation_deg`` above the gel plane; each channel is Lambertian,
``I_c = gain_c(r, c) * (ambient + diffuse * max(n . l_c, 0))`` with the surface normal n of
the indented gel, plus a smooth per-channel gain field (vignetting), dark marker dots and
white noise. Depth is in sensor depth units (1 unit = 1e-4 m, larger = deeper) on the
(240, 320) image with the Mini's pixel pitch (14.3 mm / 240 rows, 18.6 mm / 320 columns).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from routing.tactile.params import TactileParams

_PRM = TactileParams()
ROWS, COLS = _PRM.image_shape
MM_PER_ROW = _PRM.gel_size_m[0] * 1e3 / ROWS
MM_PER_COL = _PRM.gel_size_m[1] * 1e3 / COLS
MM_PER_UNIT = _PRM.depth_unit_m * 1e3


@dataclass(frozen=True)
class ShadingModel:
    """Three-LED Lambertian shading of the gel (see the module docstring)."""

    elevation_deg: float = 35.0
    azimuth0_deg: float = 90.0
    ambient: float = 0.45
    diffuse: float = 0.55
    peak_level: float = 200.0        # grey level of a channel with gain 1 lit head-on
    vignetting: float = 0.15         # relative gain variation across the image
    noise_std: float = 1.0           # grey levels
    marker_darkness: float = 0.75    # fraction of light absorbed at a dot centre
    marker_sigma_px: float = 1.6     # Gaussian radius of a dot
    #: None: lights at infinity; else each LED sits this far (mm) from the gel centre, in the
    #: direction of ``light_directions``, so the direction of its light varies across the gel
    light_distance_mm: float | None = None

    def light_directions(self) -> np.ndarray:
        """(3, 3) unit light directions (u = column, v = row, w = out of the gel) of B, G, R."""
        el = np.radians(self.elevation_deg)
        az = np.radians(self.azimuth0_deg) + np.radians([0.0, 120.0, 240.0])
        return np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az),
                         np.full(3, np.sin(el))], axis=1)

    def gain(self) -> np.ndarray:
        """(ROWS, COLS, 3) smooth per-channel gain field (vignetting)."""
        v, u = np.mgrid[0:ROWS, 0:COLS].astype(float)
        a, b = v / ROWS - 0.5, u / COLS - 0.5
        out = np.empty((ROWS, COLS, 3))
        for ch, (ca, cb) in enumerate(((0.8, -0.3), (-0.4, 0.9), (-0.5, -0.6))):
            out[..., ch] = 1.0 + self.vignetting * (ca * a + cb * b - 0.8 * (a * a + b * b))
        return out


def depth_gradients_per_mm(depth_units: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Central-difference gradients of depth (mm of depth per mm) along columns and rows."""
    d_mm = np.asarray(depth_units, float) * MM_PER_UNIT
    g_row, g_col = np.gradient(d_mm, MM_PER_ROW, MM_PER_COL)
    return np.asarray(g_col), np.asarray(g_row)


def marker_grid_px(grid: tuple[int, int] = (7, 9), jitter_px: float = 0.0,
                   rng: np.random.Generator | None = None) -> np.ndarray:
    """(rows*cols, 2) marker centroids (column, row): the Mini's ~33 px grid of seq0."""
    cols = np.linspace(25.0, 290.0, grid[1])
    rows = np.linspace(21.0, 213.0, grid[0])
    cc, rr = np.meshgrid(cols, rows)
    pts = np.stack([cc.ravel(), rr.ravel()], axis=1)
    if jitter_px > 0:
        rng = rng or np.random.default_rng(0)
        pts = pts + rng.uniform(-jitter_px, jitter_px, pts.shape)
    return pts


def render_rgb(depth_units: np.ndarray, model: ShadingModel | None = None,
               markers_px: np.ndarray | None = None, rng: np.random.Generator | None = None,
               ) -> np.ndarray:
    """BGR uint8 (240, 320, 3) image of the gel indented by ``depth_units`` (larger = deeper).

    The gel surface height is ``-depth``; its normal is (dD/du, dD/dv, 1) normalised.
    ``markers_px`` (M, 2) (column, row) are drawn as dark Gaussian dots.
    """
    m = model or ShadingModel()
    g_col, g_row = depth_gradients_per_mm(depth_units)
    norm = np.sqrt(1.0 + g_col**2 + g_row**2)
    lights = m.light_directions()
    if m.light_distance_mm is None:
        shade = (g_col[..., None] * lights[:, 0] + g_row[..., None] * lights[:, 1] + lights[:, 2])
    else:
        v, u = np.mgrid[0:ROWS, 0:COLS].astype(float)
        pix = np.stack([(u - COLS / 2) * MM_PER_COL, (v - ROWS / 2) * MM_PER_ROW, np.zeros_like(u)], axis=-1)
        to_led = m.light_distance_mm * lights[None, None, :, :] - pix[..., None, :]
        to_led /= np.linalg.norm(to_led, axis=-1, keepdims=True)
        shade = g_col[..., None] * to_led[..., 0] + g_row[..., None] * to_led[..., 1] + to_led[..., 2]
    shade /= norm[..., None]
    img = m.peak_level * m.gain() * (m.ambient + m.diffuse * np.maximum(shade, 0.0))
    if markers_px is not None and len(markers_px):
        img *= (1.0 - m.marker_darkness * _dots(np.asarray(markers_px, float), m.marker_sigma_px))[..., None]
    if m.noise_std > 0:
        rng = rng or np.random.default_rng(0)
        img = img + m.noise_std * rng.standard_normal(img.shape)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


def _dots(centres: np.ndarray, sigma: float) -> np.ndarray:
    """(ROWS, COLS) sum of unit-peak Gaussian dots (each drawn in a small window)."""
    out = np.zeros((ROWS, COLS))
    half = int(np.ceil(4 * sigma))
    for cu, cv in centres:
        if not (np.isfinite(cu) and np.isfinite(cv)):
            continue
        u0, u1 = max(int(cu) - half, 0), min(int(cu) + half + 2, COLS)
        v0, v1 = max(int(cv) - half, 0), min(int(cv) + half + 2, ROWS)
        if u1 <= u0 or v1 <= v0:
            continue
        uu = np.arange(u0, u1) - cu
        vv = np.arange(v0, v1) - cv
        out[v0:v1, u0:u1] += np.exp(-(vv[:, None] ** 2 + uu[None, :] ** 2) / (2 * sigma * sigma))
    return np.minimum(out, 1.0)


def ball_depth(centre_px: tuple[float, float], ball_radius_mm: float, press_mm: float) -> np.ndarray:
    """(ROWS, COLS) depth units of a sphere pressed ``press_mm`` into the gel at (column, row)."""
    v, u = np.mgrid[0:ROWS, 0:COLS].astype(float)
    du = (u - centre_px[0]) * MM_PER_COL
    dv = (v - centre_px[1]) * MM_PER_ROW
    r2 = du * du + dv * dv
    z = np.sqrt(np.maximum(ball_radius_mm**2 - r2, 0.0)) - (ball_radius_mm - press_mm)
    return (np.maximum(z, 0.0) / MM_PER_UNIT).astype(np.float32)


def cylinder_depth(angle_deg: float, offset_mm: float, radius_mm: float, press_mm: float) -> np.ndarray:
    """(ROWS, COLS) depth units of a cylinder (a cable) pressed ``press_mm`` into the gel.

    The axis crosses the image centre shifted by ``offset_mm`` across it and makes
    ``angle_deg`` with the image columns axis (u, i.e. the sensor's y axis).
    """
    v, u = np.mgrid[0:ROWS, 0:COLS].astype(float)
    du = (u - COLS / 2) * MM_PER_COL
    dv = (v - ROWS / 2) * MM_PER_ROW
    a = np.radians(angle_deg)
    dist = -np.sin(a) * du + np.cos(a) * dv - offset_mm
    z = np.sqrt(np.maximum(radius_mm**2 - dist * dist, 0.0)) - (radius_mm - press_mm)
    return (np.maximum(z, 0.0) / MM_PER_UNIT).astype(np.float32)


def shift_markers(markers_px: np.ndarray, depth_units: np.ndarray, shift_px: tuple[float, float],
                  ) -> np.ndarray:
    """Markers displaced by ``shift_px`` (column, row) where the gel is indented, 0 elsewhere.

    The weight of a marker is the indentation at it over 30 % of the peak, clipped to 1.
    """
    d = np.asarray(depth_units, float)
    peak = float(d.max())
    if peak <= 0:
        return markers_px.copy()
    c = np.clip(np.round(markers_px[:, 0]).astype(int), 0, COLS - 1)
    r = np.clip(np.round(markers_px[:, 1]).astype(int), 0, ROWS - 1)
    w = np.clip(d[r, c] / (0.3 * peak), 0.0, 1.0)
    return markers_px + w[:, None] * np.asarray(shift_px, float)[None, :]
