"""Per-frame in-hand 3-D DLO pose estimation from two GelSight Minis (paper Sec. III-B).

:class:`TactileEstimator` keeps the warm start (the previous line fit) between frames;
``estimate`` takes the two depth images (sensor depth units), the 4x4 pose of sensor 1 in
sensor 0 (from the hand FK) and optional markers, and returns a :class:`TactileEstimate`
in sensor 0's frame. It reads no files and is fast enough for a 25 Hz loop.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from routing.backend import TactileFrame
from routing.errors import TactileError
from routing.tactile.geometry import check_pose, depth_to_points, pose_at_x0, transform_points
from routing.tactile.linefit import LineFit, elongation, fit_line
from routing.tactile.params import TactileParams
from routing.tactile.segmentation import Segmentation, _square, segment_contact

_FLOAT_KINDS = "f"
#: Above this fraction of contact pixels the GMM's premise (the non-contact gel is the
#: dominant component) fails: the image is saturated or pressed by a flat object.
MAX_CONTACT_FRACTION = 0.5


@dataclass(frozen=True)
class TactileEstimate:
    """Estimate of one frame pair. Vectors are in sensor 0's frame; lengths in metres.

    - ``good_contact``: enough contact points and an elongated contact (see TactileParams);
      when false, ``reason`` says why and ``axis``/``point``/``radius_m``/``pose``/``delta_p_m``
      are None.
    - ``axis``: unit direction of the cable axis (axis_x > 0); ``point``: a point on it.
    - ``radius_m``: fitted cable radius.
    - ``pose``: [px, py, pz, rx, ry, rz] where the axis crosses x = 0 (px = rx = 0,
      ry = -atan2(axis_z, hypot(axis_x, axis_y)), rz = atan2(axis_y, axis_x)), m and rad.
    - ``delta_p_m``: fitted correction of sensor 1's position in sensor 0's frame.
    - ``n_points``: contact points (subsampled) of sensor 0 and 1.
    - ``normal_proxy_mm``: per sensor, mean contact depth above the fitted gel plane (GMM
      background mean), mm of indentation: a normal-force proxy (0 without contact).
    - ``shear_mm``: per sensor, mean marker displacement (x, y in that sensor's frame, mm)
      inside the dilated contact mask; None when markers were not given.
    - ``time_ms``: wall time of the estimate alone.
    """

    good_contact: bool
    reason: str | None
    axis: np.ndarray | None
    point: np.ndarray | None
    radius_m: float | None
    pose: np.ndarray | None
    delta_p_m: np.ndarray | None
    n_points: tuple[int, int]
    normal_proxy_mm: tuple[float, float]
    shear_mm: tuple[np.ndarray | None, np.ndarray | None]
    time_ms: float
    # diagnostics (not serialised by to_json)
    thresholds: tuple[float | None, float | None] = (None, None)
    points0_m: np.ndarray | None = field(default=None, repr=False)
    points1_in_0_m: np.ndarray | None = field(default=None, repr=False)
    masks: tuple[np.ndarray | None, np.ndarray | None] = field(default=(None, None), repr=False)
    fit: LineFit | None = field(default=None, repr=False)
    stage_ms: dict[str, float] = field(default_factory=dict, repr=False)

    @property
    def on_both_pads(self) -> bool:
        """Good contact with contact points on both pads: a cable held between the gels
        (the estimate can be good from one pad alone, e.g. the bare gels touching)."""
        return bool(self.good_contact) and min(self.n_points) > 0

    def to_json(self, frame: int | None = None) -> dict[str, Any]:
        """JSON-serialisable dict with the keys of the replay output."""
        def vec(a: np.ndarray | None) -> list[float] | None:
            return None if a is None else [float(v) for v in a]

        out: dict[str, Any] = {}
        if frame is not None:
            out["frame"] = int(frame)
        out.update({
            "good_contact": bool(self.good_contact),
            "reason": self.reason,
            "axis": vec(self.axis),
            "point": vec(self.point),
            "radius": None if self.radius_m is None else float(self.radius_m),
            "pose": vec(self.pose),
            "delta_p": vec(self.delta_p_m),
            "n_points": [int(n) for n in self.n_points],
            "normal_proxy_mm": [float(v) for v in self.normal_proxy_mm],
            "shear_mm": [vec(s) for s in self.shear_mm],
            "time_ms": float(self.time_ms),
        })
        return out


def check_depth(depth: Any, sensor: int, params: TactileParams) -> tuple[np.ndarray | None, str | None]:
    """(float32 depth, None) for a usable image, or (None, reason) for one that is not."""
    name = f"sensor {sensor} depth"
    if not isinstance(depth, np.ndarray):
        return None, f"{name}: expected a numpy array, got {type(depth).__name__}"
    if depth.shape != tuple(params.image_shape):
        return None, f"{name}: shape {depth.shape}, expected {tuple(params.image_shape)}"
    if depth.dtype.kind not in _FLOAT_KINDS:
        hint = " (PNG files: depth = (value - 10000) / 1000)" if depth.dtype.kind in "ui" else ""
        return None, f"{name}: dtype {depth.dtype}, expected float32 in sensor depth units{hint}"
    d = depth.astype(np.float32, copy=False)
    # min and max propagate NaN and show inf: two read-only passes, no temporary image
    if not (math.isfinite(float(d.min())) and math.isfinite(float(d.max()))):
        bad = int(np.count_nonzero(~np.isfinite(d)))
        return None, f"{name}: {bad} NaN/inf pixels"
    return d, None


def _check_markers(m: Any, name: str) -> np.ndarray | None:
    if m is None:
        return None
    try:
        a = np.asarray(m, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TactileError(f"{name}: expected (M, 2) marker pixels (column, row)") from exc
    if a.size % 2:
        raise TactileError(f"{name}: expected (M, 2) marker pixels (column, row), got shape {a.shape}")
    return a.reshape(-1, 2)


def marker_shear_mm(markers_px: np.ndarray, markers_init_px: np.ndarray, mask: np.ndarray,
                    params: TactileParams, box: tuple[int, int, int, int] | None = None) -> np.ndarray:
    """Mean displacement (x, y), mm in the sensor frame, of the markers inside the dilated mask.

    Markers are (M, 2) pixel centroids (column, row) now and at rest; the mask is dilated
    by the closing size so that markers on the contact's rim count. (0, 0) when none.
    ``box`` = (y0, y1, x0, x1) promises that the mask is zero outside it
    (``Segmentation.box``): only the box grown by the dilation is dilated.
    """
    if markers_px.shape != markers_init_px.shape:
        raise TactileError(f"markers: {markers_px.shape} now vs {markers_init_px.shape} at rest; "
                           "expected the same (M, 2)")
    k = max(params.closing_size_px, 1)
    rows, cols = params.image_shape
    if box is None:
        y0, y1, x0, x1 = 0, rows, 0, cols
    else:
        reach = k // 2 + 1                   # the dilation reaches k // 2 pixels
        y0, y1 = max(box[0] - reach, 0), min(box[1] + reach, rows)
        x0, x1 = max(box[2] - reach, 0), min(box[3] + reach, cols)
    if y1 <= y0 or x1 <= x0:
        return np.zeros(2)
    x0 = max(x1 - -(-(x1 - x0) // 16) * 16, 0)  # a width OpenCV dilates twice as fast
    dil = cv2.dilate(np.ascontiguousarray(mask[y0:y1, x0:x1]), _square(k))
    disp = markers_px - markers_init_px
    if not math.isfinite(float(disp.sum())):  # a lost marker (NaN) does not count
        ok = np.isfinite(disp).all(axis=1)
        markers_px, disp = markers_px[ok], disp[ok]
    # marker pixel (col, row), truncated, clipped into the image as a whole and then into
    # the dilated region: the region's outer ring is zero (it reaches one pixel past the
    # dilation) unless it is the image border, so clipping into it changes no answer
    rc = markers_px.astype(np.intp)
    rc -= (x0, y0)
    np.maximum(rc, 0, out=rc)
    np.minimum(rc, (x1 - x0 - 1, y1 - y0 - 1), out=rc)
    inside = dil[rc[:, 1], rc[:, 0]] != 0
    n_in = int(np.count_nonzero(inside))
    if n_in == 0:
        return np.zeros(2)
    d_col, d_row = disp[inside].sum(axis=0).tolist()
    # x = (0.5 - row / rows) * gel_x, y = (-0.5 + col / cols) * gel_y  (linear: means commute)
    scale = 1e3 / n_in
    gel_x, gel_y = params.gel_size_m
    return np.array([-d_row / rows * gel_x * scale, d_col / cols * gel_y * scale])


def _to_ms(stages: dict[str, float]) -> None:
    for k in stages:
        stages[k] *= 1e3


class TactileEstimator:
    """In-hand DLO pose estimator with warm start; one instance per sensor pair.

    ``estimate(depth0, depth1, pose_1_in_0, markers0=None, markers1=None)``: ``depth*`` are
    (240, 320) float32 images in sensor depth units, ``pose_1_in_0`` the 4x4 pose of sensor 1
    in sensor 0 from the hand FK (m), ``markers*`` optional pairs (now, at rest) of (M, 2)
    marker pixels (column, row). Bad images give good_contact=False with a reason; a bad
    pose or malformed markers raise TactileError.
    """

    def __init__(self, params: TactileParams | None = None) -> None:
        self.params = params if params is not None else TactileParams()
        self._theta_mm: np.ndarray | None = None

    def estimate_frames(self, frame0: TactileFrame, frame1: TactileFrame,
                        pose_1_in_0: np.ndarray) -> TactileEstimate:
        """:meth:`estimate` from two :class:`routing.backend.TactileFrame` (sensor 0, sensor 1)."""
        for k, fr in enumerate((frame0, frame1)):
            if not isinstance(fr, TactileFrame):
                raise TactileError(f"frame{k}: expected a routing.backend.TactileFrame, "
                                   f"got {type(fr).__name__}")
            if fr.sensor != k:
                raise TactileError(f"frame{k}: is the frame of sensor {fr.sensor}; "
                                   "pass sensor 0 then sensor 1")

        def marks(fr: TactileFrame) -> tuple[np.ndarray, np.ndarray] | None:
            if fr.marker_px is None or fr.marker_init_px is None:
                return None
            return fr.marker_px, fr.marker_init_px

        return self.estimate(frame0.depth, frame1.depth, pose_1_in_0, marks(frame0), marks(frame1))

    def reset(self) -> None:
        """Forget the line fit's warm start (e.g. after the cable was released)."""
        self._theta_mm = None

    def estimate(self, depth0: np.ndarray, depth1: np.ndarray, pose_1_in_0: np.ndarray,
                 markers0: tuple[np.ndarray, np.ndarray] | None = None,
                 markers1: tuple[np.ndarray, np.ndarray] | None = None) -> TactileEstimate:
        """Estimate the cable axis from one frame pair (see the class docstring)."""
        t_start = time.perf_counter()
        prm = self.params
        pose = check_pose(pose_1_in_0)
        marks: list[tuple[np.ndarray | None, np.ndarray | None] | None] = []
        for k, m in enumerate((markers0, markers1)):
            if m is None:
                marks.append(None)
                continue
            if not isinstance(m, (tuple, list)) or len(m) != 2:
                raise TactileError(f"markers{k}: expected a pair (marker_px, marker_init_px), "
                                   f"got {type(m).__name__}")
            marks.append((_check_markers(m[0], f"markers{k}[0]"), _check_markers(m[1], f"markers{k}[1]")))

        depths: list[np.ndarray] = []
        reasons: list[str] = []
        for k, d in enumerate((depth0, depth1)):
            dd, why = check_depth(d, k, prm)
            if why or dd is None:
                reasons.append(why or f"depth{k}: no image")
            else:
                depths.append(dd)
        if reasons:
            return self._fail("; ".join(reasons), t_start)

        t_check = time.perf_counter()
        # The GMM is fitted afresh each frame (deterministic, no drift between frames);
        # only the line fit is warm-started.
        segs = [segment_contact(depths[k], prm) for k in (0, 1)]
        t_seg = time.perf_counter()

        pts0 = depth_to_points(depths[0], segs[0].mask, prm, box=segs[0].box)
        pts1_s1 = depth_to_points(depths[1], segs[1].mask, prm, box=segs[1].box)
        pose_c = pose.copy()
        lo, hi = prm.gap_z_range_m
        pose_c[2, 3] = min(max(pose_c[2, 3], lo), hi)
        pts1 = transform_points(pts1_s1, pose_c)

        normal = (self._normal_proxy_mm(pts0, segs[0]), self._normal_proxy_mm(pts1_s1, segs[1]))
        shear: list[np.ndarray | None] = []
        for k in (0, 1):
            mk = marks[k]
            if mk is None or mk[0] is None or mk[1] is None:
                shear.append(None)
            else:
                shear.append(marker_shear_mm(mk[0], mk[1], segs[k].mask, prm, box=segs[k].box))
        n_pts = (pts0.shape[0], pts1.shape[0])
        t_pts = time.perf_counter()
        stages = {"check": t_check - t_start, "segment": t_seg - t_check, "points_force_shear": t_pts - t_seg}
        common: dict[str, Any] = dict(
            n_points=n_pts, stage_ms=stages, normal_proxy_mm=normal, shear_mm=tuple(shear),
            thresholds=(segs[0].threshold, segs[1].threshold),
            masks=(segs[0].mask, segs[1].mask), points0_m=pts0)

        why = self._contact_reason(pts0, pts1, segs)
        t_contact = time.perf_counter()
        stages["contact_check"] = t_contact - t_pts
        if why:
            _to_ms(stages)
            return TactileEstimate(good_contact=False, reason=why, axis=None, point=None, radius_m=None,
                                   pose=None, delta_p_m=None, points1_in_0_m=pts1,
                                   time_ms=(time.perf_counter() - t_start) * 1e3, **common)

        fit = fit_line(pts0, pts1, prm, theta0_mm=self._theta_mm)
        if not fit.success and self._theta_mm is not None:
            fit = fit_line(pts0, pts1, prm)   # the warm start may be far off: retry cold
        if not fit.success:
            self._theta_mm = None
            stages["line_fit"] = time.perf_counter() - t_contact
            _to_ms(stages)
            why = f"line fit did not converge (SLSQP: {fit.message})"
            return TactileEstimate(good_contact=False, reason=why, axis=None, point=None, radius_m=None,
                                   pose=None, delta_p_m=None, points1_in_0_m=pts1, fit=fit,
                                   time_ms=(time.perf_counter() - t_start) * 1e3, **common)
        self._theta_mm = fit.theta_mm
        pose6 = pose_at_x0(fit.axis, fit.point)
        stages["line_fit"] = time.perf_counter() - t_contact
        _to_ms(stages)
        return TactileEstimate(good_contact=True, reason=None, axis=fit.axis, point=fit.point,
                               radius_m=fit.radius_m, pose=pose6, delta_p_m=fit.delta_p_m,
                               points1_in_0_m=pts1 + fit.delta_p_m, fit=fit,
                               time_ms=(time.perf_counter() - t_start) * 1e3, **common)

    # ------------------------------------------------------------------------------
    def _contact_reason(self, pts0: np.ndarray, pts1: np.ndarray, segs: list[Segmentation]) -> str | None:
        """None when the contact is good, else the reason (good_contact = false)."""
        prm = self.params
        notes = []
        for k, seg in enumerate(segs):
            box = seg.box if seg.box is not None else (0, seg.mask.shape[0], 0, seg.mask.shape[1])
            cover = cv2.countNonZero(seg.mask[box[0]:box[1], box[2]:box[3]]) / seg.mask.size
            if cover > MAX_CONTACT_FRACTION:
                return (f"sensor {k}: contact covers {cover:.0%} of the gel (> {MAX_CONTACT_FRACTION:.0%}): "
                        "saturated image or a flat object, not a cable")
            g = seg.gmm
            if g is not None and g.n_iter == 0:
                notes.append(f"sensor {k}: constant image (blank or saturated)")
            elif g is not None:
                b = g.background
                mb, mo = g.means.tolist() if b == 0 else g.means.tolist()[::-1]
                # the dominant component lies clearly deeper than the other one: most of
                # the gel is pressed in, the premise of the segmentation does not hold
                margin = max(prm.sigma_factor * float(g.sigmas[1 - b]), prm.min_margin_depth)
                if mb - mo > margin:
                    return (f"sensor {k}: most of the gel is indented (dominant depth "
                            f"{g.means[b]:.2f} vs {g.means[1 - b]:.2f} units): saturated image or a "
                            "flat object, not a cable")
        n_min = prm.min_contact_points
        n_all = pts0.shape[0] + pts1.shape[0]
        if n_all <= n_min:
            area = n_all * prm.pixel_area_mm2 * prm.point_stride_px**2
            extra = ("; " + "; ".join(notes)) if notes else ""
            return (f"too little contact: {area:.2f} mm^2 (sensor 0: {pts0.shape[0]}, sensor 1: "
                    f"{pts1.shape[0]} points), need > {prm.min_contact_area_mm2} mm^2{extra}")
        ratios = []
        for k in range(3):
            pts = (pts0, pts1)[k] if k < 2 else np.vstack([pts0, pts1])
            if pts.shape[0] > n_min:
                ratios.append(elongation(pts))
                if ratios[-1] > prm.min_elongation:
                    return None
        best = max(ratios) if ratios else 0.0
        return (f"contact not elongated: PCA eigenvalue ratio {best:.1f} <= {prm.min_elongation} "
                "(not a cable-like line contact)")

    def _normal_proxy_mm(self, pts_own_frame: np.ndarray, seg: Segmentation) -> float:
        """Mean depth of the (subsampled) contact pixels above the gel plane, mm."""
        if pts_own_frame.shape[0] == 0:
            return 0.0
        mean_depth_mm = -float(pts_own_frame[:, 2].sum()) / pts_own_frame.shape[0] * 1e3
        return mean_depth_mm - seg.plane_depth * self.params.depth_unit_m * 1e3

    def _fail(self, reason: str, t_start: float) -> TactileEstimate:
        return TactileEstimate(good_contact=False, reason=reason, axis=None, point=None, radius_m=None,
                               pose=None, delta_p_m=None, n_points=(0, 0), normal_proxy_mm=(0.0, 0.0),
                               shear_mm=(None, None), time_ms=(time.perf_counter() - t_start) * 1e3)
