"""Simulated GelSight Mini: depth images, marker shear and sensor timing from sim geometry.

The simulated sensor produces what the real one produces (shared GelSight README,
docs/architecture.md): per pad a (240, 320) float32 depth image in sensor depth units
(1 unit = 1e-4 m of gel indentation, larger = deeper) and marker centroids in pixels
(column, row), now and at rest. Pixel (row r, col c) with depth D is the sensor-frame point
``x = (0.5 - r/240) * 0.0143``, ``y = (-0.5 + c/320) * 0.0186``, ``z = -D * 1e-4`` (m). The
gel surface is the plane z = 0 of the sensor frame, the gel body is at z < 0.

Pipeline of one frame (docs/gelsight.md gives the measurements behind each choice):

1. :func:`indentation_m`: analytic lowest point of the cable's capsule chain (and of any
   box / sphere / plane :class:`Solid`) over each pixel (exact vertical-line intersections,
   vectorised over the pixel grid), clipped to [0, gel thickness]. Computed on a grid of
   every ``render_stride`` pixels.
2. :func:`spread_indentation`: elastic spread of the gel, ``max(p, gain * G_sigma * p)``: the
   gel conforms to the indenter inside the contact and falls off over ``spread_sigma_m``
   (sized to the gel) outside it.
3. Upsampling to 240 x 320 and :class:`GelBackground`: level + slow spatial drift +
   spatially correlated noise + temporal noise, with the statistics measured on the real
   seq0 recording (:data:`REAL_SEQ0_BACKGROUND`).
4. :class:`MarkerShear`: a 7 x 9 marker grid displaced by the stick-slip shear of the gel
   under the cable (material point tracking with a slip limit).
5. :class:`GelSightSim`: 25 frames/s capture and a configurable latency (default 70 ms).

The renderer needs no MuJoCo: inputs are sensor poses (4x4, world) and cable vertex chains
((N, 3) world, m) with a radius (m). :class:`MujocoGelSight` adapts it to the sim backend's
tactile seam (reads sites, the cable flex and the geoms touching the gels from model/data).

The package holds one part of the pipeline per module (every name below is importable from
``sim.gelsight``):

- :mod:`sim.gelsight.params`: depth unit, frame rate, latency, :class:`BackgroundParams`,
  :data:`REAL_SEQ0_BACKGROUND`, :class:`GelSightParams` (the gel size is
  :data:`routing.robot_description.GEL_SIZE_M`, re-exported here);
- :mod:`sim.gelsight.geometry`: steps 1-2 (:func:`indentation_m`, :class:`Solid`, the
  force mode's :func:`foundation_offset_m`, :func:`spread_indentation`, :func:`contact_depth`);
- :mod:`sim.gelsight.background`: step 3 (:class:`GelBackground`, :func:`background_stats`);
- :mod:`sim.gelsight.markers`: step 4 (:func:`marker_grid_px`, :class:`MarkerShear`);
- :mod:`sim.gelsight.sensor`: step 5 (:class:`GelSightSim`, :class:`RenderStats`);
- :mod:`sim.gelsight.mujoco_adapter`: :class:`MujocoGelSight`.

``routing bench tactile-sim`` is in :mod:`sim.gelsight_bench`.
"""

from __future__ import annotations

from routing.robot_description import GEL_SIZE_M
from sim.gelsight.background import GelBackground, background_stats
from sim.gelsight.geometry import (
    FOUNDATION_REACH_M,
    GEL_FOUNDATION_N_M3,
    SOLID_KINDS,
    Solid,
    _indentation_grid,
    contact_depth,
    foundation_offset_m,
    indentation_m,
    spread_indentation,
)
from sim.gelsight.markers import MarkerShear, marker_grid_px
from sim.gelsight.mujoco_adapter import MujocoGelSight
from sim.gelsight.params import (
    DEFAULT_LATENCY_S,
    DEPTH_UNIT_M,
    FRAME_RATE_HZ,
    REAL_SEQ0_BACKGROUND,
    BackgroundParams,
    Cable,
    GelSightParams,
)
from sim.gelsight.sensor import GelSightSim, RenderStats

__all__ = [
    "GEL_SIZE_M", "DEPTH_UNIT_M", "FRAME_RATE_HZ", "DEFAULT_LATENCY_S", "Cable",
    "BackgroundParams", "REAL_SEQ0_BACKGROUND", "GelSightParams",
    "Solid", "SOLID_KINDS", "FOUNDATION_REACH_M", "GEL_FOUNDATION_N_M3", "indentation_m",
    "foundation_offset_m", "spread_indentation", "contact_depth", "_indentation_grid",
    "GelBackground", "background_stats", "MarkerShear", "marker_grid_px",
    "GelSightSim", "RenderStats", "MujocoGelSight",
]
