"""Gel indentation from the sim geometry (steps 1-2 of a frame): the analytic lowest point of
capsule chains and solids over each pixel of the sensor grid, the elastic-foundation force
mode, the elastic spread, and the noise-free :func:`contact_depth`."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from routing.errors import TactileError
from routing.robot_description import GEL_SIZE_M, TACTILE_SHAPE
from sim.gelsight.params import DEPTH_UNIT_M, Cable, GelSightParams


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
