"""Parameters of the simulated GelSight Mini: depth unit, capture rate, latency, background
statistics (:class:`BackgroundParams`, the real seq0 values) and :class:`GelSightParams`."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from routing.errors import ConfigError

#: Metres of indentation per depth unit.
DEPTH_UNIT_M = 1e-4
#: Capture rate of the GelSight Mini, frames per second.
FRAME_RATE_HZ = 25.0
#: Delay from capture to availability measured in the paper (Sec. V), s.
DEFAULT_LATENCY_S = 0.070

Cable = tuple[np.ndarray, float]
"""One capsule chain: (N, 3) vertex positions in the world frame (m) and its radius (m)."""


@dataclass(frozen=True)
class BackgroundParams:
    """Statistics of a sensor's no-contact depth (depth units), see :func:`background_stats`.

    ``level``: median background depth; ``noise_std``: std after removing the slow part
    (normalised Gaussian smoothing, sigma 25 px); ``drift_std``: std of the quadratic
    surface fitted to the background (slow spatial drift); ``temporal_std``: frame-to-frame
    noise std; ``level_wander_std``: slow wander of the level over time;
    ``noise_corr_px``: correlation length (Gaussian sigma) of the spatial noise, px;
    ``drift_coef``: shape of the drift, coefficients of a, b, a^2, b^2, a b with
    a = row / 240, b = col / 320 (scaled to ``drift_std``).
    """

    level: float = 0.37
    noise_std: float = 0.17
    drift_std: float = 0.24
    temporal_std: float = 0.05
    level_wander_std: float = 0.10
    noise_corr_px: float = 5.0
    drift_coef: tuple[float, float, float, float, float] = (-0.467, -0.142, -0.264, -0.144, 0.001)


#: Background of the real seq0 recording, sensors 0 and 1 (medians over the 173 frames,
#: measured with :func:`background_stats`; docs/gelsight.md).
REAL_SEQ0_BACKGROUND: tuple[BackgroundParams, BackgroundParams] = (
    BackgroundParams(level=0.372, noise_std=0.169, drift_std=0.238,
                     drift_coef=(-0.467, -0.142, -0.264, -0.144, 0.001)),
    BackgroundParams(level=0.556, noise_std=0.136, drift_std=0.165,
                     drift_coef=(-0.048, -0.705, -0.360, 0.597, -0.078)),
)


@dataclass(frozen=True)
class GelSightParams:
    """Parameters of the simulated GelSight Mini (lengths m, times s, depths depth units).

    - ``fps``: capture rate; ``latency_s``: capture-to-delivery delay.
    - ``gel_thickness_m``: indentation limit (the rigid backing behind the gel).
    - ``spread_sigma_m``, ``spread_gain``: elastic spread outside the contact.
    - ``render_stride``: indentation computed every ``render_stride`` px, then upsampled.
    - ``noise``: add the background (level, drift, noise); False gives the pure indentation.
    - ``shear_gain``: slip limit of the gel's stick displacement per metre of peak
      indentation (friction x normal/shear stiffness ratio).
    - ``marker_grid``: (rows, cols) of markers; ``marker_noise_px``: tracking noise std, px.
    - ``background``: per-sensor background statistics.
    """

    fps: float = FRAME_RATE_HZ
    latency_s: float = DEFAULT_LATENCY_S
    gel_thickness_m: float = 3.0e-3
    spread_sigma_m: float = 0.5e-3
    spread_gain: float = 1.0
    render_stride: int = 2
    noise: bool = True
    shear_gain: float = 0.8
    marker_grid: tuple[int, int] = (7, 9)
    marker_noise_px: float = 0.35
    background: tuple[BackgroundParams, BackgroundParams] = REAL_SEQ0_BACKGROUND

    def __post_init__(self) -> None:
        positive = {"fps": self.fps, "gel_thickness_m": self.gel_thickness_m}
        for name, value in positive.items():
            if isinstance(value, bool) or not (isinstance(value, int | float) and math.isfinite(value)
                                               and value > 0):
                raise ConfigError(f"GelSightParams.{name} = {value!r}: expected a finite number > 0")
        non_negative = {"latency_s": self.latency_s, "spread_sigma_m": self.spread_sigma_m,
                        "spread_gain": self.spread_gain, "shear_gain": self.shear_gain,
                        "marker_noise_px": self.marker_noise_px}
        for name, value in non_negative.items():
            if isinstance(value, bool) or not (isinstance(value, int | float) and math.isfinite(value)
                                               and value >= 0):
                raise ConfigError(f"GelSightParams.{name} = {value!r}: expected a finite number >= 0")
        if not isinstance(self.noise, bool):
            raise ConfigError(f"GelSightParams.noise = {self.noise!r}: expected true or false")
        if isinstance(self.render_stride, bool) or not isinstance(self.render_stride, int) or \
                self.render_stride not in (1, 2, 4):
            raise ConfigError(f"GelSightParams.render_stride = {self.render_stride!r}: "
                              f"expected one of 1, 2, 4")
        grid = self.marker_grid
        if (len(grid) != 2 or not all(isinstance(g, int) and g >= 1 for g in grid)):
            raise ConfigError(f"GelSightParams.marker_grid = {grid!r}: expected (rows >= 1, cols >= 1)")
        if len(self.background) != 2 or not all(isinstance(b, BackgroundParams) for b in self.background):
            raise ConfigError("GelSightParams.background: expected two BackgroundParams (sensor 0, 1)")

    @classmethod
    def from_dict(cls, values: dict, where: str = "gelsight") -> GelSightParams:
        """Build from a mapping of field names (e.g. a scene file); unknown keys are errors."""
        valid = {f.name for f in fields(cls)} - {"background"}
        unknown = set(values) - valid
        if unknown:
            raise ConfigError(f"{where}: unknown GelSight parameter(s) {sorted(unknown)}; "
                              f"valid: {', '.join(sorted(valid))}")
        kw = dict(values)
        if "marker_grid" in kw:
            grid = kw["marker_grid"]
            if not isinstance(grid, list | tuple):
                raise ConfigError(f"{where}: marker_grid = {grid!r}: expected [rows, cols]")
            kw["marker_grid"] = tuple(grid)
        try:
            return cls(**kw)
        except TypeError as exc:
            raise ConfigError(f"{where}: {exc}") from None
