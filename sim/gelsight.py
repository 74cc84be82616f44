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
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields, replace

import cv2
import numpy as np

from routing.backend import TACTILE_SHAPE, TactileFrame
from routing.errors import ConfigError, TactileError

#: Gel extent along sensor x (image rows) and sensor y (image columns), m.
GEL_SIZE_M: tuple[float, float] = (0.0143, 0.0186)
#: Metres of indentation per depth unit.
DEPTH_UNIT_M = 1e-4
#: Capture rate of the GelSight Mini, frames per second.
FRAME_RATE_HZ = 25.0
#: Delay from capture to availability measured in the paper (Sec. V), s.
DEFAULT_LATENCY_S = 0.070

Cable = tuple[np.ndarray, float]
"""One capsule chain: (N, 3) vertex positions in the world frame (m) and its radius (m)."""


# ---------------------------------------------------------------------------- parameters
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


# ---------------------------------------------------------------------------- geometry
def _check_pose(pose: np.ndarray, what: str) -> np.ndarray:
    p = np.asarray(pose, dtype=float)
    if p.shape != (4, 4) or not np.all(np.isfinite(p)):
        raise TactileError(f"{what}: expected a finite 4x4 pose matrix, got shape {p.shape}")
    return p


def _check_cable(cable: Cable, what: str) -> tuple[np.ndarray, float]:
    try:
        verts, radius = cable
    except (TypeError, ValueError):
        raise TactileError(f"{what}: expected (vertices (N, 3) m, radius m)") from None
    v = np.asarray(verts, dtype=float)
    if v.ndim != 2 or v.shape[1] != 3 or v.shape[0] < 2 or not np.all(np.isfinite(v)):
        raise TactileError(f"{what}: vertices must be a finite (N >= 2, 3) array, got {v.shape}")
    r = float(radius)
    if not (math.isfinite(r) and r > 0):
        raise TactileError(f"{what}: radius must be a finite number > 0 m, got {radius!r}")
    return v, r


def _grid_axes(stride: int) -> tuple[np.ndarray, np.ndarray]:
    """Sensor x of the sampled rows and y of the sampled columns, m.

    Samples sit at pixel ``stride*k + (stride-1)/2`` so that cv2.resize (INTER_LINEAR,
    pixel-centre aligned) puts them back exactly onto the full-resolution grid.
    """
    h, w = TACTILE_SHAPE
    off = (stride - 1) / 2.0
    rows = np.arange(h // stride) * stride + off
    cols = np.arange(w // stride) * stride + off
    x = ((0.5 - rows / h) * GEL_SIZE_M[0]).astype(np.float32)
    y = ((-0.5 + cols / w) * GEL_SIZE_M[1]).astype(np.float32)
    return x, y


_AXES_CACHE: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def _axes(stride: int) -> tuple[np.ndarray, np.ndarray]:
    if stride not in _AXES_CACHE:
        _AXES_CACHE[stride] = _grid_axes(stride)
    return _AXES_CACHE[stride]


def _index_range(axis: np.ndarray, lo: float, hi: float) -> tuple[int, int]:
    """Slice [i0, i1) of a uniform coordinate axis (from :func:`_axes`) covering [lo, hi]."""
    a0 = float(axis[0])
    step = float(axis[1] - axis[0])
    k_lo = (lo - a0) / step
    k_hi = (hi - a0) / step
    if step < 0:
        k_lo, k_hi = k_hi, k_lo
    i0 = max(int(math.ceil(k_lo)), 0)
    i1 = min(int(math.floor(k_hi)) + 1, axis.size)
    return i0, i1


#: Interior joints bending less than this get no sphere: the neighbouring cylinders are
#: extended by r * tan(angle / 2) instead (depth error <= r * angle^2 / 8 ~ 0.1 unit at 10 deg).
_SPHERE_BEND_RAD = math.radians(10.0)


def _lowest_z_capsule_chain(v_s: np.ndarray, r: float, x: np.ndarray, y: np.ndarray,
                            z_out: np.ndarray) -> float:
    """Lower ``z_out`` (rows x cols, sensor frame, m) to the lowest capsule surface point.

    The vertical line through (x_i, y_j) enters the union of capsules at its lowest point.
    For a capsule this is the lower intersection with the infinite cylinder when its axial
    parameter falls inside the segment, else the lower point of one of the end spheres
    (consecutive capsules share their end spheres). With u the unit axis, ``a = 1 - u_z^2``
    and ``c`` the xy cross product of (pixel - A) with u, the cylinder's lower intersection is
    ``zeta = (q u_z - sqrt(a r^2 - c^2)) / a`` above A_z (q = xy dot product). Only the part
    of each segment whose axis is below z = r can reach below the gel surface, so only its
    bounding box of pixels is evaluated. Returns a lower bound of the chain's lowest point
    over the grid (inf when the chain is not over the grid).
    """
    r2 = r * r
    n = v_s.shape[0]
    xmin, xmax = float(min(x[0], x[-1])) - r, float(max(x[0], x[-1])) + r
    ymin, ymax = float(y[0]) - r, float(y[-1]) + r
    low = v_s[:, 2] < r
    inside = ((v_s[:, 0] >= xmin) & (v_s[:, 0] <= xmax) & (v_s[:, 1] >= ymin)
              & (v_s[:, 1] <= ymax) & low)
    lo = np.minimum(v_s[:-1], v_s[1:])
    hi = np.maximum(v_s[:-1], v_s[1:])
    seg_near = ((hi[:, 0] >= xmin) & (lo[:, 0] <= xmax) & (hi[:, 1] >= ymin)
                & (lo[:, 1] <= ymax) & (lo[:, 2] < r))
    if not seg_near.any() and not inside.any():
        return math.inf
    d_all = v_s[1:] - v_s[:-1]
    len_all = np.linalg.norm(d_all, axis=1)
    u_all = d_all / np.maximum(len_all, 1e-12)[:, None]
    # bend angle at interior vertices; extension of the neighbouring cylinders
    cosb = np.clip(np.einsum("ij,ij->i", u_all[:-1], u_all[1:]), -1.0, 1.0)
    bend = np.arccos(cosb)
    sphere = np.ones(n, dtype=bool)
    sphere[1:-1] = bend >= _SPHERE_BEND_RAD
    ext = np.zeros(n)
    ext[1:-1] = np.where(sphere[1:-1], 0.0, r * np.tan(bend / 2) + 1e-6)
    lowest = math.inf
    for k in np.flatnonzero(inside & sphere):
        cx, cy, cz = v_s[k].tolist()  # python floats keep the float32 grid arithmetic float32
        m = math.sqrt(r2 - cz * cz) if cz > 0 else r  # shadow radius below z = 0
        i0, i1 = _index_range(x, cx - m, cx + m)
        j0, j1 = _index_range(y, cy - m, cy + m)
        if i0 >= i1 or j0 >= j1:
            continue
        dx = x[i0:i1, None] - cx
        dy = y[None, j0:j1] - cy
        h2 = (r2 - dx * dx) - dy * dy
        with np.errstate(invalid="ignore"):
            zs = cz - np.sqrt(h2)  # NaN outside the sphere's shadow: fmin ignores it
        view = z_out[i0:i1, j0:j1]
        np.fmin(view, zs, out=view)
        lowest = min(lowest, cz - r)
    for k in np.flatnonzero(seg_near):
        ax_, ay_, az_ = v_s[k].tolist()
        bz_ = float(v_s[k + 1, 2])
        length = float(len_all[k])
        ux, uy, uz = u_all[k].tolist()
        aq = 1.0 - uz * uz
        if length < 1e-12 or aq < 1e-9:  # degenerate or vertical: the spheres cover it
            continue
        dx_, dy_, dz_ = d_all[k].tolist()
        # axial range of the part of the axis below z = r
        t0, t1 = 0.0, 1.0
        if abs(dz_) > 1e-15:
            t_cross = (r - az_) / dz_
            if dz_ > 0:
                t1 = min(1.0, t_cross)
            else:
                t0 = max(0.0, t_cross)
        # xy reach of the surface below z = 0 around the axis at height h: sqrt(r^2 - h^2)
        # across it, plus r |u_z| along it (the cross-section circle is tilted), plus ext
        h = min(az_ + t0 * dz_, az_ + t1 * dz_)
        m = (math.sqrt(r2 - h * h) if h > 0 else r) + r * abs(uz) + max(ext[k], ext[k + 1])
        xa, xb = ax_ + t0 * dx_, ax_ + t1 * dx_
        ya, yb = ay_ + t0 * dy_, ay_ + t1 * dy_
        i0, i1 = _index_range(x, min(xa, xb) - m, max(xa, xb) + m)
        j0, j1 = _index_range(y, min(ya, yb) - m, max(ya, yb) + m)
        if i0 >= i1 or j0 >= j1:
            continue
        wx = x[i0:i1, None] - ax_
        wy = y[None, j0:j1] - ay_
        c = wx * uy - wy * ux
        q = wx * ux + wy * uy
        with np.errstate(invalid="ignore"):
            sq = np.sqrt(aq * r2 - c * c)  # NaN where the line misses the cylinder
        zeta = (q * uz - sq) * (1.0 / aq)
        s_ax = q + zeta * uz
        zeta[(s_ax < -float(ext[k])) | (s_ax > length + float(ext[k + 1]))] = np.nan
        zeta += az_
        view = z_out[i0:i1, j0:j1]
        np.fmin(view, zeta, out=view)
        lowest = min(lowest, min(az_, bz_) - r)
    return lowest


@dataclass(frozen=True)
class Solid:
    """A rigid shape that may press into the gel: ``kind`` "box" (``size`` = half extents, m),
    "sphere" (``size[0]`` = radius, m) or "plane" (MuJoCo plane: the solid is the half-space
    below the plane's z = 0, its normal is the pose's z axis); ``pose_w`` 4x4 in the world.
    Capsules and cylinders are passed as two-vertex cables (a cylinder's flat ends then become
    round: an approximation)."""

    kind: str
    pose_w: np.ndarray
    size: tuple[float, float, float] = (0.0, 0.0, 0.0)


SOLID_KINDS = ("box", "plane", "sphere")


def _check_solid(solid: Solid, what: str) -> Solid:
    if not isinstance(solid, Solid):
        raise TactileError(f"{what}: expected a sim.gelsight.Solid, got {type(solid).__name__}")
    if solid.kind not in SOLID_KINDS:
        raise TactileError(f"{what}: unknown kind {solid.kind!r}; valid: {', '.join(SOLID_KINDS)}")
    _check_pose(solid.pose_w, f"{what} pose")
    size = np.asarray(solid.size, dtype=float)
    need = {"box": 3, "sphere": 1, "plane": 0}[solid.kind]
    if size.shape != (3,) or not np.all(np.isfinite(size)) or np.any(size[:need] <= 0):
        raise TactileError(f"{what}: size must be 3 finite numbers (m), the first {need} > 0, "
                           f"got {solid.size!r}")
    return solid


def _lowest_z_box(rot_s: np.ndarray, c_s: np.ndarray, half: np.ndarray, x: np.ndarray, y: np.ndarray,
                  z_out: np.ndarray) -> float:
    """Lower ``z_out`` to the entry point of the vertical pixel lines into an oriented box
    (centre ``c_s``, axes = columns of ``rot_s``, in the sensor frame): slab method."""
    corners = c_s + (np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)])
                     * half) @ rot_s.T
    if corners[:, 2].min() >= 0:
        return math.inf
    i0, i1 = _index_range(x, corners[:, 0].min(), corners[:, 0].max())
    j0, j1 = _index_range(y, corners[:, 1].min(), corners[:, 1].max())
    if i0 >= i1 or j0 >= j1:
        return math.inf
    xs = x[i0:i1, None] - float(c_s[0])
    ys = y[None, j0:j1] - float(c_s[1])
    t_in = np.full((i1 - i0, j1 - j0), -np.inf, dtype=np.float32)
    t_out = np.full_like(t_in, np.inf)
    for k in range(3):
        ak = xs * float(rot_s[0, k]) + ys * float(rot_s[1, k]) - float(rot_s[2, k] * c_s[2])
        bk = float(rot_s[2, k])
        hk = float(half[k])
        if abs(bk) < 1e-12:
            outside = np.abs(ak) > hk
            t_in[outside] = np.inf
            continue
        t1 = (-hk - ak) * (1.0 / bk)
        t2 = (hk - ak) * (1.0 / bk)
        np.maximum(t_in, np.minimum(t1, t2), out=t_in)
        np.minimum(t_out, np.maximum(t1, t2), out=t_out)
    t_in[t_in > t_out] = np.inf
    view = z_out[i0:i1, j0:j1]
    np.minimum(view, t_in, out=view)
    return float(corners[:, 2].min())


def _lowest_z_solid(solid: Solid, pose: np.ndarray, x: np.ndarray, y: np.ndarray,
                    z_out: np.ndarray) -> float:
    """Lower ``z_out`` by one solid; returns a lower bound of its lowest point (inf: not near)."""
    rot, pos = pose[:3, :3], pose[:3, 3]
    g = np.asarray(solid.pose_w, dtype=float)
    rot_s = rot.T @ g[:3, :3]
    c_s = rot.T @ (g[:3, 3] - pos)
    if solid.kind == "sphere":
        r = float(solid.size[0])
        return _lowest_z_capsule_chain(np.stack([c_s, c_s]), r, x, y, z_out)
    if solid.kind == "box":
        return _lowest_z_box(rot_s, c_s, np.asarray(solid.size, dtype=float), x, y, z_out)
    # plane: solid = {p : n . (p - c) <= 0}, n = the plane's z axis in the sensor frame
    n = rot_s[:, 2]
    k_xy = float(n[2] * c_s[2] + n[0] * c_s[0] + n[1] * c_s[1])
    if abs(n[2]) < 1e-9:  # vertical plane: pixel lines entirely inside or outside
        inside = (n[0] * x[:, None] + n[1] * y[None, :]) <= k_xy
        z_out[inside] = -np.inf
        return -math.inf if inside.any() else math.inf
    t0 = (k_xy - n[0] * x[:, None] - n[1] * y[None, :]) * (1.0 / float(n[2]))
    if n[2] > 0:  # solid below the plane: every line starts inside it
        z_out[t0 > -np.inf] = -np.inf
        return -math.inf
    np.minimum(z_out, t0.astype(np.float32), out=z_out)
    return float(t0.min())


def _indentation_grid(pose: np.ndarray, cables: Sequence[tuple[np.ndarray, float]], stride: int,
                      gel_thickness_m: float, solids: Sequence[Solid] = (),
                      force_n: float | None = None, stiffness_n_m3: float = 0.0,
                      ) -> tuple[np.ndarray, list[np.ndarray], int | None, bool]:
    """(indentation (m, float32, sampled grid), cable vertices in the sensor frame, index of
    the cable reaching deepest or None, whether anything (cable or solid) touches).

    ``force_n`` None: geometric indentation (the overlap of the surfaces with the gel).
    Otherwise the cables' indentation comes from this normal force on an elastic foundation
    (:func:`foundation_offset_m`): the cables are pressed into the gel along its normal
    until ``stiffness_n_m3`` x the indented volume carries ``force_n`` (never less deep than
    the geometric overlap, at most FOUNDATION_REACH_M deeper); solids keep their geometric
    overlap.
    """
    rot, pos = pose[:3, :3], pose[:3, 3]
    x, y = _axes(stride)
    z = np.full((x.size, y.size), np.inf, dtype=np.float32)
    v_s_list = []
    touching, best = None, 0.0
    # force mode: evaluate the cable surfaces up to FOUNDATION_REACH_M above the gel (the
    # renderer only evaluates what reaches below z = 0: shift the chain down and back)
    reach = FOUNDATION_REACH_M if force_n is not None else 0.0
    lows = []
    for v_w, r in cables:
        v_s = (v_w - pos) @ rot
        v_s_list.append(v_s)
        if reach:
            v_s = v_s - np.array([0.0, 0.0, reach])
        lows.append(_lowest_z_capsule_chain(v_s, r, x, y, z) + reach)
    c = 0.0
    if reach:
        z += np.float32(reach)
        # the foundation presses in at least as deep as the geometric overlap
        c = max(foundation_offset_m(z, force_n, stiffness_n_m3, _pixel_area_m2(stride)) or 0.0, 0.0)
        c = min(c, reach)
        if c > 0.0:
            z -= np.float32(c)
    for k, lowest in enumerate(lows):
        if lowest < c and c - lowest > best:  # lower bound of the chain's lowest point
            best, touching = c - lowest, k
    any_contact = touching is not None
    for solid in solids:
        any_contact |= _lowest_z_solid(solid, pose, x, y, z) < 0.0
    if not any_contact:
        return np.zeros_like(z), v_s_list, None, False
    np.negative(z, out=z)
    np.clip(z, 0.0, gel_thickness_m, out=z)  # -inf (no surface) clips to 0
    return z, v_s_list, touching, True


#: Force mode: cable surfaces this far above the gel can be pressed in (m).
FOUNDATION_REACH_M = 1.0e-3
#: Elastic-foundation stiffness of the gel (pressure per indentation, N/m^3): a 4 mm cable
#: lying along the whole gel (14.3 mm) is indented 0.28 mm by 0.45 N, the calibration of
#: the cable-gel contact (docs/scene.md "Gel softness"): V = L (4/3) sqrt(2 r) d^1.5.
GEL_FOUNDATION_N_M3 = 0.45 / (0.0143 * 4.0 / 3.0 * math.sqrt(2 * 0.002) * 0.28e-3 ** 1.5)


def _pixel_area_m2(stride: int) -> float:
    return (GEL_SIZE_M[0] / TACTILE_SHAPE[0] * stride) * (GEL_SIZE_M[1] / TACTILE_SHAPE[1] * stride)


def foundation_offset_m(z_m: np.ndarray, force_n: float, stiffness_n_m3: float,
                        pixel_area_m2: float) -> float | None:
    """Offset c (m) that presses surfaces at heights ``z_m`` (sensor z of each pixel, m; inf
    where none) into an elastic foundation so that ``stiffness * area * sum(max(c - z, 0))``
    equals ``force_n``; None when the force is <= 0 or there is no surface."""
    if not force_n or force_n <= 0.0 or stiffness_n_m3 <= 0.0:
        return None
    zf = z_m[np.isfinite(z_m)]
    if zf.size == 0:
        return None
    zs = np.sort(zf.astype(np.float64))
    target = float(force_n) / (stiffness_n_m3 * pixel_area_m2)  # sum of depths, m
    n = np.arange(1, zs.size + 1)
    csum = np.cumsum(zs)
    # volume when c reaches the next height: n z_(n+1) - S_n (monotone)
    nxt = np.append(zs[1:], np.inf)
    vol = n * nxt - csum
    j = int(np.searchsorted(vol, target))
    j = min(j, zs.size - 1)
    return float((target + csum[j]) / (j + 1))


def indentation_m(pose_sensor_w: np.ndarray, cables: Sequence[Cable], *,
                  gel_thickness_m: float = 3.0e-3, stride: int = 1,
                  solids: Sequence[Solid] = ()) -> np.ndarray:
    """Gel indentation (m, >= 0, <= gel thickness) by capsule chains and solids, per pixel.

    ``pose_sensor_w``: 4x4 pose of the sensor frame in the world; ``cables``: sequence of
    (vertices (N, 3) world m, radius m); ``solids``: boxes, spheres, planes (:class:`Solid`).
    Returns (240 // stride, 320 // stride) float32; sample (k, l) is pixel
    (stride*k + (stride-1)/2, stride*l + (stride-1)/2).
    """
    pose = _check_pose(pose_sensor_w, "sensor pose")
    checked = [_check_cable(c, f"cable {k}") for k, c in enumerate(cables)]
    solids = [_check_solid(sd, f"solid {k}") for k, sd in enumerate(solids)]
    return _indentation_grid(pose, checked, stride, gel_thickness_m, solids)[0]


def spread_indentation(pen: np.ndarray, sigma_px: float, gain: float) -> np.ndarray:
    """Elastic spread: ``max(pen, gain * G_sigma * pen)`` (float32, any unit, same shape).

    Inside the contact the gel conforms to the indenter (the maximum keeps ``pen``); around
    it the surface is dragged down over a distance ~ ``sigma_px``. For sigma >= 3 px the
    blur runs on a 2x coarser grid (area-averaged, then bilinear back): 3.5x faster, within
    0.07 depth units of the full-resolution blur for a 3-unit cable contact.
    """
    if sigma_px <= 0 or gain <= 0:
        return pen
    h, w = pen.shape
    if sigma_px >= 3 and h % 2 == 0 and w % 2 == 0:
        small = cv2.resize(pen, (w // 2, h // 2), interpolation=cv2.INTER_AREA)
        blurred = cv2.GaussianBlur(small, (0, 0), sigmaX=sigma_px / 2, sigmaY=sigma_px / 2,
                                   borderType=cv2.BORDER_CONSTANT)
        blurred = cv2.resize(blurred, (w, h), interpolation=cv2.INTER_LINEAR)
    else:
        blurred = cv2.GaussianBlur(pen, (0, 0), sigmaX=sigma_px, sigmaY=sigma_px,
                                   borderType=cv2.BORDER_CONSTANT)
    if gain != 1.0:
        blurred *= np.float32(gain)
    return np.maximum(pen, blurred)


def contact_depth(pose_sensor_w: np.ndarray, cables: Sequence[Cable],
                  params: GelSightParams | None = None, solids: Sequence[Solid] = ()) -> np.ndarray:
    """Noise-free depth image (240, 320) float32, depth units: indentation + elastic spread."""
    p = params or GelSightParams()
    s = p.render_stride
    pen = indentation_m(pose_sensor_w, cables, gel_thickness_m=p.gel_thickness_m, stride=s, solids=solids)
    pen_u = (pen / DEPTH_UNIT_M).astype(np.float32)
    px_m = GEL_SIZE_M[0] / TACTILE_SHAPE[0] * s
    pen_u = spread_indentation(pen_u, p.spread_sigma_m / px_m, p.spread_gain)
    if s != 1:
        pen_u = cv2.resize(pen_u, (TACTILE_SHAPE[1], TACTILE_SHAPE[0]), interpolation=cv2.INTER_LINEAR)
    return pen_u


# ---------------------------------------------------------------------------- background
def _smooth_noise(rng: np.random.Generator, sigma_px: float) -> np.ndarray:
    """Unit-std Gaussian-correlated noise field of the tactile shape, float32."""
    white = rng.standard_normal(TACTILE_SHAPE).astype(np.float32)
    f = cv2.GaussianBlur(white, (0, 0), sigmaX=sigma_px, sigmaY=sigma_px, borderType=cv2.BORDER_REFLECT)
    return f / max(float(f.std()), 1e-9)


def _quadratic_basis() -> np.ndarray:
    """(5, 240, 320): a, b, a^2, b^2, a b with a = row / 240, b = col / 320 (the basis of
    :func:`background_stats` without the constant)."""
    h, w = TACTILE_SHAPE
    rr, cc = np.mgrid[0:h, 0:w].astype(np.float32)
    a, b = rr / h, cc / w
    return np.stack([a, b, a * a, b * b, a * b])


def _smooth_masked(d: np.ndarray, w: np.ndarray, sigma_px: float) -> np.ndarray:
    """Normalised Gaussian smoothing of ``d`` over the pixels where ``w`` = 1, computed on a 4x
    coarser grid (sigma >> 4 px, so the pyramid shortcut changes nothing visible)."""
    h, wd = d.shape
    small = (wd // 4, h // 4)
    num = cv2.resize((d * w).astype(np.float32), small, interpolation=cv2.INTER_AREA)
    den = cv2.resize(w.astype(np.float32), small, interpolation=cv2.INTER_AREA)
    num = cv2.GaussianBlur(num, (0, 0), sigma_px / 4)
    den = cv2.GaussianBlur(den, (0, 0), sigma_px / 4)
    sm = num / np.maximum(den, 1e-6)
    return cv2.resize(sm, (wd, h), interpolation=cv2.INTER_LINEAR)


def background_stats(depth: np.ndarray) -> dict[str, float]:
    """Background statistics of one depth image (depth units), same method for real and sim.

    Contact = pixels deeper than median + 1 unit, dilated by 20 px; on the remaining
    background: ``level`` (median), ``noise_std`` (std of depth minus its normalised Gaussian
    smoothing, sigma 25 px), ``drift_std`` / ``drift_ptp`` (std and peak-to-peak of a least-
    squares quadratic surface in a = row/240, b = col/320), ``background_fraction``.
    """
    d = np.asarray(depth, dtype=np.float32)
    if d.shape != TACTILE_SHAPE:
        raise TactileError(f"depth image shape {d.shape}: expected {TACTILE_SHAPE}")
    med = float(np.median(d))
    mask = cv2.dilate((d > med + 1.0).astype(np.uint8), np.ones((41, 41), np.uint8))
    bg = mask == 0
    if bg.sum() < 1000:
        raise TactileError("background_stats: fewer than 1000 background pixels")
    smooth = _smooth_masked(d, bg.astype(np.float32), 25.0)
    rr, cc = np.nonzero(bg)
    a, b = rr / TACTILE_SHAPE[0], cc / TACTILE_SHAPE[1]
    basis = np.stack([np.ones_like(a), a, b, a * a, b * b, a * b], axis=1)
    vals = d[bg].astype(np.float64)
    coef = np.linalg.solve(basis.T @ basis, basis.T @ vals)
    fit = basis @ coef
    return {"level": float(np.median(vals)), "noise_std": float((d - smooth)[bg].std()),
            "drift_std": float(fit.std()), "drift_ptp": float(np.ptp(fit)),
            "background_fraction": float(bg.mean()), "drift_coef": [float(c) for c in coef[1:]]}


class GelBackground:
    """No-contact depth of one sensor (depth units): level + drift + noise, like seq0.

    A static pattern (the real sensor's quadratic drift shape, coefficients jittered, plus
    two-scale correlated noise) is drawn once from ``rng`` and calibrated with
    :func:`background_stats` so that one frame reproduces ``drift_std`` and ``noise_std``.
    Each frame adds temporal noise (a random rotation between two fields of a bank, kept on
    the coarse render grid for speed) and a slowly wandering level (first-order process,
    2 s time constant).
    """

    N_TEMPORAL = 12

    def __init__(self, params: BackgroundParams, rng: np.random.Generator, stride: int = 1) -> None:
        self.params = params
        self.stride = int(stride)
        self._rng = rng
        # drift: the real sensor's mean quadratic surface, each coefficient jittered by 25 %
        coef = np.asarray(params.drift_coef, dtype=np.float32)
        coef = coef * (1.0 + 0.25 * rng.standard_normal(coef.shape).astype(np.float32))
        drift = np.tensordot(coef, _quadratic_basis(), axes=1)
        drift -= np.float32(np.median(drift))
        # two-scale correlated spatial noise: fine (noise_corr_px) and 3x coarser
        fine = _smooth_noise(rng, params.noise_corr_px)
        coarse = _smooth_noise(rng, 3 * params.noise_corr_px)
        spatial = 0.8 * fine + 0.6 * coarse
        # temporal bank on the coarse grid (unit std once upsampled)
        h, w = TACTILE_SHAPE
        bank = []
        for _ in range(self.N_TEMPORAL):
            full = _smooth_noise(rng, params.noise_corr_px)
            small = cv2.resize(full, (w // self.stride, h // self.stride), interpolation=cv2.INTER_AREA)
            up = self.upsample(small)
            bank.append(small / max(float(up.std()), 1e-9))
        self._temporal = np.stack(bank).astype(np.float32)
        self._wander = 0.0
        self._last_t: float | None = None
        # calibrate the drift and spatial-noise amplitudes so that background_stats of a frame
        # (static part + one temporal draw) gives drift_std and noise_std (fixed-point, 3 passes)
        k_drift, k_noise = 1.0, 1.0
        probe_t = self.upsample(params.temporal_std * self._temporal[0])
        for _ in range(3):
            probe = params.level + k_drift * drift + k_noise * spatial + probe_t
            st = background_stats(probe)
            k_drift *= params.drift_std / max(st["drift_std"], 1e-9)
            k_noise *= params.noise_std / max(st["noise_std"], 1e-9)
        self._static = (params.level + k_drift * drift + k_noise * spatial).astype(np.float32)

    def upsample(self, small: np.ndarray) -> np.ndarray:
        """Coarse-grid image -> (240, 320) (pixel-centre aligned bilinear)."""
        if self.stride == 1:
            return small
        h, w = TACTILE_SHAPE
        return cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR)

    @property
    def static(self) -> np.ndarray:
        """The static part (level + drift + spatial noise), (240, 320) float32."""
        return self._static

    def temporal_coarse(self, t_s: float) -> np.ndarray:
        """Temporal noise + level wander of the frame at ``t_s`` (s) on the coarse grid."""
        p = self.params
        if self._last_t is None:
            self._wander = p.level_wander_std * float(self._rng.standard_normal())
        else:
            dt = max(t_s - self._last_t, 0.0)
            a = math.exp(-dt / 2.0)
            self._wander = a * self._wander + p.level_wander_std * math.sqrt(1 - a * a) * float(
                self._rng.standard_normal())
        self._last_t = t_s
        i = int(self._rng.integers(0, self.N_TEMPORAL))
        j = (i + 1 + int(self._rng.integers(0, self.N_TEMPORAL - 1))) % self.N_TEMPORAL
        ang = float(self._rng.uniform(0, 2 * math.pi))
        out = cv2.addWeighted(self._temporal[i], p.temporal_std * math.cos(ang), self._temporal[j],
                              p.temporal_std * math.sin(ang), self._wander)
        return out

    def sample(self, t_s: float) -> np.ndarray:
        """One background frame at time ``t_s`` (s), (240, 320) float32."""
        return self._static + self.upsample(self.temporal_coarse(t_s))


# ---------------------------------------------------------------------------- markers / shear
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


# ---------------------------------------------------------------------------- the sensor pair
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


# ---------------------------------------------------------------------------- backend seam
class MujocoGelSight:
    """The sim backend's tactile source (``sim.tactile_placeholder.TactileSource``): a
    :class:`GelSightSim` fed from a MuJoCo model/data.

    Sensor frames are the sites ``sites`` (default ``finger0_tip_center``,
    ``thumb_tip_center``); the cable
    is the flex named ``cable_flex`` (default ``cable``) (vertices ``data.flexvert_xpos``, radius
    ``model.flex_radius``); the gel thickness is read from the ``index_gel`` geom when the
    model has it (box half-height x 2). Geoms in contact with a gel geom (``gel_geoms``) at
    capture time also indent it: boxes, spheres, planes, capsules (cylinders as capsules);
    meshes and ellipsoids are ignored. :meth:`update` is cheap when no capture is due.
    """

    name = "gelsight"

    def __init__(self, params: GelSightParams | None = None, seed: int = 0,
                 cable_flex: str = "cable", sites: tuple[str, str] | None = None,
                 gel_geoms: tuple[str, str] = ("index_gel", "thumb_gel")) -> None:
        from routing.backend import TIP_FRAMES

        self._params_in = params
        self.cable_flex = cable_flex
        self.site_names: tuple[str, str] = tuple(sites) if sites is not None else TIP_FRAMES
        self.gel_geom_names = tuple(gel_geoms)
        self._gel_ids: np.ndarray = np.zeros(0, dtype=int)
        self.sim = GelSightSim(params, seed=int(seed))
        self._sites: tuple[int, int] | None = None
        self._flex: tuple[int, int, float] | None = None
        self._flex_id = -1
        self._model_id: int | None = None

    def _bind(self, model) -> None:
        try:
            sites = tuple(int(model.site(n).id) for n in self.site_names)
        except KeyError:
            raise TactileError(f"GelSight sim: the model lacks the sensor sites {self.site_names}") from None
        import mujoco  # only the backend seam needs MuJoCo's name lookup

        fid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_FLEX, self.cable_flex)
        if fid < 0:
            names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_FLEX, i) for i in range(model.nflex)]
            raise TactileError(f"GelSight sim: no flex named {self.cable_flex!r} in the model; "
                               f"valid: {', '.join(map(str, names)) if names else '(none)'}")
        self._flex = (int(model.flex_vertadr[fid]), int(model.flex_vertnum[fid]),
                      float(model.flex_radius[fid]))
        self._flex_id = int(fid)
        gel_ids = []
        for name in self.gel_geom_names:
            gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
            if gid >= 0:
                gel_ids.append(gid)
        self._gel_ids = np.array(gel_ids, dtype=int)
        if self._params_in is None and gel_ids and int(model.geom_type[gel_ids[0]]) == int(
                mujoco.mjtGeom.mjGEOM_BOX):
            thickness = float(2.0 * model.geom_size[gel_ids[0]][2])
            self.sim.params = replace(self.sim.params, gel_thickness_m=thickness)
        gt = mujoco.mjtGeom
        self._types = {int(gt.mjGEOM_BOX): "box", int(gt.mjGEOM_SPHERE): "sphere",
                       int(gt.mjGEOM_PLANE): "plane", int(gt.mjGEOM_CAPSULE): "capsule",
                       int(gt.mjGEOM_CYLINDER): "capsule"}
        self._sites = sites  # type: ignore[assignment]
        self._model_id = id(model)

    def _geometry(self, model, data) -> tuple[list[np.ndarray], list[Cable], list[Solid]]:
        poses = []
        for sid in self._sites:  # type: ignore[union-attr]
            pose = np.eye(4)
            pose[:3, :3] = data.site_xmat[sid].reshape(3, 3)
            pose[:3, 3] = data.site_xpos[sid]
            poses.append(pose)
        adr, num, radius = self._flex  # type: ignore[misc]
        cables: list[Cable] = [(data.flexvert_xpos[adr:adr + num].copy(), radius)]
        solids: list[Solid] = []
        forces = self._cable_forces_n(model, data)
        if data.ncon and self._gel_ids.size:
            geoms = np.asarray(data.contact.geom)[: data.ncon].reshape(-1, 2)
            on_gel = np.isin(geoms, self._gel_ids)
            a, b = on_gel[:, 0], on_gel[:, 1]
            g0, g1 = geoms[:, 0], geoms[:, 1]
            # the non-gel geom of every contact with exactly one gel geom (sorted, distinct)
            others = np.union1d(g1[a & ~b & (g1 >= 0)], g0[b & ~a & (g0 >= 0)]).tolist()
            for gid in others:
                kind = self._types.get(int(model.geom_type[gid]))
                if kind is None:  # meshes, ellipsoids, height fields: not rendered
                    continue
                pose = np.eye(4)
                pose[:3, :3] = data.geom_xmat[gid].reshape(3, 3)
                pose[:3, 3] = data.geom_xpos[gid]
                size = model.geom_size[gid]
                if kind == "capsule":  # capsule (cylinder approximated) along its local z
                    half = pose[:3, 2] * float(size[1])
                    cables.append((np.stack([pose[:3, 3] - half, pose[:3, 3] + half]), float(size[0])))
                else:
                    solids.append(Solid(kind, pose, (float(size[0]), float(size[1]), float(size[2]))))
        return poses, cables, solids, forces

    def _cable_forces_n(self, model, data) -> tuple[float, float] | None:
        """Normal force (N) of the cable flex on each gel geom now; None without gel geoms
        (then the renderer falls back to the geometric indentation)."""
        if self._gel_ids.size != 2:
            return None
        import mujoco

        out = [0.0, 0.0]
        if not data.ncon:
            return (0.0, 0.0)
        geoms = np.asarray(data.contact.geom)[: data.ncon].reshape(-1, 2)
        flexes = np.asarray(data.contact.flex)[: data.ncon].reshape(-1, 2)
        f6 = np.zeros(6)
        for k in (0, 1):
            gid = int(self._gel_ids[k])
            rows = np.flatnonzero(((geoms[:, 0] == gid) & (flexes[:, 1] == self._flex_id))
                                  | ((geoms[:, 1] == gid) & (flexes[:, 0] == self._flex_id)))
            for i in rows:
                mujoco.mj_contactForce(model, data, int(i), f6)
                out[k] += max(float(f6[0]), 0.0)
        return (out[0], out[1])

    def update(self, model, data, t_s: float) -> None:
        """Called after every control cycle at simulated time ``t_s`` (s)."""
        if self._model_id != id(model):
            self._bind(model)
        self.sim.step(t_s, lambda: self._geometry(model, data))

    def frames(self, model, data, t_s: float) -> tuple[TactileFrame, TactileFrame]:
        """Newest frames available at ``t_s`` (captured >= latency earlier)."""
        if self.sim._current is None:
            self.update(model, data, t_s)
        return self.sim.frames()
