"""The two simulated GelSight Minis with capture timing (step 5 of a frame): 25 frames/s
capture, pending frames delivered after the latency, rendering of a pair
(:class:`GelSightSim`)."""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from routing.backend import TactileFrame
from routing.errors import ConfigError, TactileError
from routing.robot_description import GEL_SIZE_M, TACTILE_SHAPE
from sim.gelsight.background import GelBackground
from sim.gelsight.geometry import (
    GEL_FOUNDATION_N_M3,
    Solid,
    _check_cable,
    _check_pose,
    _check_solid,
    _indentation_grid,
    spread_indentation,
)
from sim.gelsight.markers import MarkerShear
from sim.gelsight.params import DEPTH_UNIT_M, Cable, GelSightParams


@dataclass
class _Pending:
    stamp_s: float
    frames: tuple[TactileFrame, TactileFrame]


@dataclass
class RenderStats:
    """Counters of a :class:`GelSightSim`: rendered pairs, wall and CPU time spent rendering
    (s), and the last 10000 per-pair wall / CPU times (s)."""

    pairs: int = 0
    render_s: float = 0.0
    per_pair_s: deque = field(default_factory=lambda: deque(maxlen=10000))
    per_pair_cpu_s: deque = field(default_factory=lambda: deque(maxlen=10000))


class GelSightSim:
    """The two simulated GelSight Minis (0: index tip, 1: thumb tip) with capture timing.

    Call :meth:`step` (or :meth:`update`) once per control step with the backend time. A
    pair of frames is captured when a capture instant (every 1/fps s from the first call) is
    reached, from the geometry at that step, and becomes available ``latency_s`` later.
    :meth:`frames` returns the newest available pair; before the first capture has aged
    by the latency it returns the first capture stamped ``t0 - latency`` (the sensor was
    streaming a static scene before the simulation started).
    """

    def __init__(self, params: GelSightParams | None = None, seed: int = 0) -> None:
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
            raise ConfigError(f"GelSight sim seed {seed!r}: expected an integer >= 0")
        self.params = params or GelSightParams()
        rng = np.random.default_rng(seed)
        self._rng = rng
        self.backgrounds = tuple(GelBackground(b, np.random.default_rng(rng.integers(2**63)),
                                               stride=self.params.render_stride)
                                 for b in self.params.background)
        self.shear = tuple(MarkerShear(self.params, np.random.default_rng(rng.integers(2**63)))
                           for _ in range(2))
        self._period = 1.0 / self.params.fps
        self._next_capture: float | None = None
        self._queue: deque[_Pending] = deque()
        self._current: tuple[TactileFrame, TactileFrame] | None = None
        self._now = 0.0
        self.stats = RenderStats()
        self.last_indentation_m: tuple[float, float] = (0.0, 0.0)
        self._marker_idx: list[np.ndarray | None] = [None, None]

    def reset(self) -> None:
        """Forget the capture schedule, pending frames and the shear state (new episode)."""
        self._next_capture = None
        self._queue.clear()
        self._current = None
        for sh in self.shear:
            sh.reset()

    # -- timing
    def frame_due(self, t_s: float) -> bool:
        """True when a capture is due at backend time ``t_s`` (s)."""
        return self._next_capture is None or t_s >= self._next_capture - 1e-9

    def step(self, t_s: float, geometry: Callable[[], tuple]) -> bool:
        """Advance to ``t_s``; ``geometry()`` -> (two sensor poses in the world, cables),
        (poses, cables, solids) or (poses, cables, solids, cable normal force on each pad
        (N, N) or None) is called only when a capture is due. Returns True when a pair
        was captured. Time going backwards (a new episode on a reset clock) resets the sensor."""
        if t_s < self._now - 1e-9:
            self.reset()
        self._now = float(t_s)
        captured = False
        if self.frame_due(t_s):
            geo = geometry()
            if not isinstance(geo, tuple) or len(geo) not in (2, 3, 4):
                raise TactileError("geometry() must return (poses, cables), (poses, cables, solids) "
                                   "or (poses, cables, solids, forces)")
            self._capture(t_s, *geo)
            captured = True
        self._deliver()
        return captured

    def update(self, t_s: float, poses_sensor_w: Sequence[np.ndarray], cables: Sequence[Cable],
               solids: Sequence[Solid] = ()) -> bool:
        """Like :meth:`step` with the geometry given directly."""
        return self.step(t_s, lambda: (poses_sensor_w, cables, solids))

    def frames(self) -> tuple[TactileFrame, TactileFrame]:
        """Newest available pair (sensor 0, sensor 1)."""
        if self._current is None:
            raise TactileError("GelSightSim.frames() called before the first step()")
        return self._current

    def _deliver(self) -> None:
        lat = self.params.latency_s
        while self._queue and self._queue[0].stamp_s + lat <= self._now + 1e-9:
            self._current = self._queue.popleft().frames

    # -- rendering
    def render_pair(self, t_s: float, poses_sensor_w: Sequence[np.ndarray],
                    cables: Sequence[Cable], solids: Sequence[Solid] = (),
                    forces_n: Sequence[float] | None = None) -> tuple[TactileFrame, TactileFrame]:
        """Render both sensors now (no timing): frames stamped ``t_s``. ``forces_n``: the
        cables' normal force on each pad (N); given, the cables' indentation is force-based
        (elastic foundation, see :func:`foundation_offset_m`), else geometric."""
        if len(poses_sensor_w) != 2:
            raise TactileError(f"expected 2 sensor poses (index, thumb), got {len(poses_sensor_w)}")
        t0 = time.perf_counter()
        c0 = time.process_time()
        checked = [_check_cable(c, f"cable {k}") for k, c in enumerate(cables)]
        solids = [_check_solid(sd, f"solid {k}") for k, sd in enumerate(solids)]
        out = []
        pens = []
        for sensor in (0, 1):
            pose = _check_pose(poses_sensor_w[sensor], f"sensor {sensor} pose")
            force = None if forces_n is None else float(forces_n[sensor])
            out_frame, peak = self._render_one(sensor, t_s, pose, checked, solids, force)
            out.append(out_frame)
            pens.append(peak)
        self.last_indentation_m = (pens[0], pens[1])
        dt = time.perf_counter() - t0
        self.stats.pairs += 1
        self.stats.render_s += dt
        self.stats.per_pair_s.append(dt)
        self.stats.per_pair_cpu_s.append(time.process_time() - c0)
        return out[0], out[1]

    def _render_one(self, sensor: int, t_s: float, pose: np.ndarray,
                    cables: list[tuple[np.ndarray, float]], solids: Sequence[Solid] = (),
                    force_n: float | None = None) -> tuple[TactileFrame, float]:
        p = self.params
        s = p.render_stride
        pen, v_s_list, touching, contact = _indentation_grid(pose, cables, s, p.gel_thickness_m, solids,
                                                             force_n, GEL_FOUNDATION_N_M3)
        peak = float(pen.max()) if contact else 0.0
        pen_u = pen * np.float32(1.0 / DEPTH_UNIT_M)
        px_m = GEL_SIZE_M[0] / TACTILE_SHAPE[0] * s
        sigma_px = p.spread_sigma_m / px_m
        spread = spread_indentation(pen_u, sigma_px, p.spread_gain) if peak > 0 else pen_u
        # one upsampling of (contact + temporal noise), then the static background
        bg = self.backgrounds[sensor]
        coarse = cv2.add(spread, bg.temporal_coarse(t_s)) if p.noise else spread
        depth = bg.upsample(coarse)
        if p.noise:
            depth = cv2.add(depth, bg.static)
        elif depth is pen_u:
            depth = depth.copy()
        # shear / markers
        sh = self.shear[sensor]
        # markers: stick-slip under the cable (solids press but are not tracked for slip)
        sh.update(v_s_list, peak, touching if peak > 0 else None)
        weights = self._marker_weights(sensor, spread, peak / DEPTH_UNIT_M) if peak > 0 else None
        markers = sh.markers_px(weights)
        depth = depth.astype(np.float32, copy=False)
        depth.setflags(write=False)  # frames are shared by every reader until the next capture
        frame = TactileFrame(sensor=sensor, depth=depth, stamp_s=float(t_s),
                             marker_px=markers, marker_init_px=sh.init_px.copy())
        return frame, peak

    def _marker_weights(self, sensor: int, spread_u: np.ndarray, peak_u: float) -> np.ndarray:
        """Contact weight (0..1) at the rest marker positions: the spread depth image there
        relative to 30 % of the peak (1 inside the contact, the elastic skirt outside)."""
        idx = self._marker_idx[sensor]
        if idx is None:
            s = self.params.render_stride
            init = self.shear[sensor].init_px
            ci = np.clip(np.rint((init[:, 0] - (s - 1) / 2) / s).astype(int), 0, spread_u.shape[1] - 1)
            ri = np.clip(np.rint((init[:, 1] - (s - 1) / 2) / s).astype(int), 0, spread_u.shape[0] - 1)
            idx = self._marker_idx[sensor] = ri * spread_u.shape[1] + ci
        w = spread_u.ravel()[idx] * (1.0 / max(0.3 * peak_u, 1e-6))
        return np.minimum(w, 1.0, out=w)

    def _capture(self, t_s: float, poses: Sequence[np.ndarray], cables: Sequence[Cable],
                 solids: Sequence[Solid] = (), forces_n: Sequence[float] | None = None) -> None:
        pair = self.render_pair(t_s, poses, cables, solids, forces_n)
        if self._next_capture is None:
            early = t_s - self.params.latency_s
            self._current = tuple(replace(f, stamp_s=early) for f in pair)  # type: ignore[assignment]
            self._next_capture = t_s
        self._queue.append(_Pending(t_s, pair))
        while self._next_capture <= t_s + 1e-9:
            self._next_capture += self._period
