"""Parameters of the tactile DLO pose estimator (paper Sec. III-B), one frozen dataclass.

Every default is chosen from the GelSight Mini's geometry and physics, not fitted to a
recording; docs/tactile.md gives the justification of each. Lengths are metres unless a
name says ``_mm``; depths are sensor depth units (1 unit ~ 0.1 mm of gel indentation).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields
from functools import cached_property

import numpy as np

from routing.errors import ConfigError


@dataclass(frozen=True)
class TactileParams:
    """Parameters of segmentation, contact points and the eq. (3) line fit.

    Sensor geometry (GelSight Mini defaults):

    - ``image_shape``: depth image (rows, cols) = (240, 320).
    - ``gel_size_m``: gel extent along sensor x (image rows) and y (image columns), m.
    - ``depth_unit_m``: metres of indentation per depth unit (1e-4 m).

    Segmentation (Sec. III-B.1):

    - ``gmm_stride_px``: the EM fits every n-th pixel in rows and columns (speed).
    - ``sigma_factor``: threshold = mu + sigma_factor * sigma of the non-contact component.
    - ``min_margin_depth``: the threshold is at least mu + this many depth units.
    - ``min_region_area_mm2``: connected contact regions smaller than this are removed.
    - ``closing_size_mm``: side of the square structuring element of the closing.
    - ``bottom_band_m``: band at the bottom of the image (largest rows, sensor -x edge)
      removed from the mask, where the two sensors touch in a V-shaped grasp; 0 = off.

    Contact points and line fit (Sec. III-B.2, eq. (3)):

    - ``point_stride_px``: contact points are taken every n-th pixel (rows and columns).
    - ``min_contact_area_mm2``: minimum total contact area for good_contact.
    - ``min_elongation``: ratio of the first to the second PCA eigenvalue of the contact
      points (of one sensor or of both) required for good_contact.
    - ``gap_z_range_m``: physical range of the separation of the two gel surfaces along
      sensor 0's z axis; the z translation of ``pose_1_in_0`` is clamped into it.
    - ``delta_p_bounds_m``: bounds of the correction delta_p (x, y, z) of sensor 1's
      position in sensor 0's frame: x and y symmetric (+-), z in [0, bound].
    - ``w_radius``, ``w_axis``, ``w_delta_p``: diagonal of W_r (1/mm^2, relative to the
      mean squared residual in mm^2) on r, on (psi_y, psi_z) and on delta_p.
    - ``max_radius_m``: upper bound of the fitted radius.
    """

    image_shape: tuple[int, int] = (240, 320)
    gel_size_m: tuple[float, float] = (0.0143, 0.0186)
    depth_unit_m: float = 1e-4

    gmm_stride_px: int = 10
    sigma_factor: float = 3.0
    min_margin_depth: float = 1.0
    min_region_area_mm2: float = 1.0
    closing_size_mm: float = 0.6
    bottom_band_m: float = 0.0

    point_stride_px: int = 4
    min_contact_area_mm2: float = 3.5
    min_elongation: float = 7.0
    gap_z_range_m: tuple[float, float] = (0.004, 0.006)
    delta_p_bounds_m: tuple[float, float, float] = (0.002, 0.005, 0.002)
    w_radius: float = 1e-4
    w_axis: float = 1e-4
    w_delta_p: float = 5e-4
    max_radius_m: float = 0.01

    def __post_init__(self) -> None:
        def bad(name: str, expected: str) -> ConfigError:
            return ConfigError(f"TactileParams.{name} = {getattr(self, name)!r}: expected {expected}")

        for f in fields(self):
            value = getattr(self, f.name)
            n_want = len(f.default) if isinstance(f.default, tuple) else 0
            if n_want and not (isinstance(value, tuple) and len(value) == n_want):
                raise bad(f.name, f"a tuple of {n_want} numbers")
            items = value if isinstance(value, tuple) else (value,)
            for v in items:
                if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(v):
                    raise bad(f.name, "finite numbers")
        rows, cols = self.image_shape
        if rows < 8 or cols < 8 or int(rows) != rows or int(cols) != cols:
            raise bad("image_shape", "(rows, cols), integers >= 8")
        if min(self.gel_size_m) <= 0:
            raise bad("gel_size_m", "(x_m, y_m), both > 0")
        for name in ("depth_unit_m", "sigma_factor", "min_elongation", "max_radius_m"):
            if getattr(self, name) <= 0:
                raise bad(name, "a number > 0")
        for name in ("min_margin_depth", "min_region_area_mm2", "closing_size_mm", "bottom_band_m",
                     "min_contact_area_mm2", "w_radius", "w_axis", "w_delta_p"):
            if getattr(self, name) < 0:
                raise bad(name, "a number >= 0")
        for name in ("gmm_stride_px", "point_stride_px"):
            v = getattr(self, name)
            if int(v) != v or not 1 <= v <= min(rows, cols) // 4:
                raise bad(name, f"an integer in 1..{min(rows, cols) // 4}")
        lo, hi = self.gap_z_range_m
        if not 0 <= lo <= hi:
            raise bad("gap_z_range_m", "(min_m, max_m) with 0 <= min <= max")
        if min(self.delta_p_bounds_m) < 0:
            raise bad("delta_p_bounds_m", "(x_m, y_m, z_m), all >= 0")
        if self.bottom_band_m >= self.gel_size_m[0]:
            raise bad("bottom_band_m", f"less than the gel length {self.gel_size_m[0]} m")

    # Derived quantities (computed once: the dataclass is frozen) ---------------------
    @cached_property
    def pixel_area_mm2(self) -> float:
        """Area of one full-resolution pixel on the gel, mm^2."""
        rows, cols = self.image_shape
        return (self.gel_size_m[0] * 1e3 / rows) * (self.gel_size_m[1] * 1e3 / cols)

    @cached_property
    def pixel_pitch_mm(self) -> float:
        """Mean side of one pixel on the gel, mm."""
        return math.sqrt(self.pixel_area_mm2)

    @cached_property
    def min_region_area_px(self) -> int:
        """``min_region_area_mm2`` in full-resolution pixels."""
        return int(round(self.min_region_area_mm2 / self.pixel_area_mm2))

    @cached_property
    def closing_size_px(self) -> int:
        """``closing_size_mm`` in pixels, rounded to the nearest odd number (0 = no closing).

        An odd side keeps the structuring element centred: with an even one, OpenCV's
        dilation and erosion use the same off-centre anchor and the closing shifts the
        mask by one pixel.
        """
        k = self.closing_size_mm / self.pixel_pitch_mm
        return 0 if k < 1 else int(2 * np.floor(k / 2) + 1)

    @cached_property
    def bottom_band_px(self) -> int:
        """``bottom_band_m`` in image rows."""
        return int(round(self.bottom_band_m / self.gel_size_m[0] * self.image_shape[0]))

    @cached_property
    def min_contact_points(self) -> float:
        """``min_contact_area_mm2`` as a number of subsampled contact points."""
        return self.min_contact_area_mm2 / (self.pixel_area_mm2 * self.point_stride_px**2)
