"""Contact segmentation of one GelSight depth image (paper Sec. III-B.1).

A two-component 1-D Gaussian mixture is fitted by EM to (a subsample of) the depth values.
The dominant component is the non-contact gel; pixels deeper than
``mu + max(sigma_factor * sigma, min_margin_depth)`` are contact. Small connected regions
are removed, the mask is closed morphologically, and an optional bottom band (where the
two sensors touch in a V-shaped grasp) is cleared.

The EM is written here (about 40 lines) rather than taken from scikit-learn: the project
does not otherwise depend on scikit-learn, a 1-D two-component EM is small and exact, and
owning it lets it run on a histogram of the sample with a threshold-based stop, a few
numpy calls per iteration (docs/tactile.md, "Why our own EM"). It is fitted afresh on
every frame (deterministic); ``init`` can warm-start it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from routing.tactile.params import TactileParams

_LOG_2PI = float(np.log(2.0 * np.pi))
#: The EM stops when the contact threshold moves by less than this (depth units, 1 um).
THRESHOLD_TOL_DEPTH = 0.01


@dataclass(frozen=True)
class Gmm1d:
    """A two-component 1-D Gaussian mixture: weights, means, standard deviations (depth units)."""

    weights: np.ndarray
    means: np.ndarray
    sigmas: np.ndarray
    n_iter: int
    log_likelihood: float  # mean per sample at the last E step; NaN when stopping on the threshold

    @property
    def background(self) -> int:
        """Index of the non-contact component: the one with the higher weight."""
        return int(np.argmax(self.weights))


def fit_gmm_1d(values: np.ndarray, init: Gmm1d | None = None, max_iter: int = 100,
               tol: float = 1e-3, min_sigma: float = 1e-3, n_bins: int = 128,
               threshold_rule: tuple[float, float] | None = None) -> Gmm1d:
    """Fit a two-component Gaussian mixture to 1-D ``values`` by EM.

    The EM runs on a histogram of ``n_bins`` equal bins over the data range, weighted by
    the counts: exact up to the bin width (range / 128, about 2 % of the non-contact sigma
    on real frames; the threshold moves by < 0.01 depth units) and an iteration costs
    O(bins) instead of O(samples). Without ``init`` the components start from Otsu's split
    of the histogram (the optimal 1-D 2-means partition). Stops when the mean
    log-likelihood per sample improves by less than ``tol``; with ``threshold_rule =
    (k, margin)`` it stops instead when the contact threshold mu + max(k sigma, margin) of
    the dominant component moves by less than ``tol`` depth units between iterations
    (what the segmentation needs; 2 iterations on most real frames). ``min_sigma`` (depth units)
    keeps a component from collapsing onto one value.
    """
    x = np.ascontiguousarray(values, dtype=np.float32).ravel()
    n = x.size
    x_min, x_max, _, _ = cv2.minMaxLoc(x)
    if not x_max - x_min > 1e-6:
        return Gmm1d(weights=np.array([1.0, 0.0]), means=np.array([x_min, x_min]),
                     sigmas=np.array([min_sigma, min_sigma]), n_iter=0, log_likelihood=0.0)
    width = (x_max - x_min) / n_bins
    idx = ((x - np.float32(x_min)) * np.float32(1.0 / width)).astype(np.intp)
    np.minimum(idx, n_bins - 1, out=idx)
    counts = np.bincount(idx, minlength=n_bins).astype(float)
    used = counts > 0
    cnt = counts[used]
    c = x_min + (np.flatnonzero(used) + 0.5) * width
    var_floor = min_sigma**2
    # moments by one product with [1, c - c_ref, (c - c_ref)^2], centred on the fullest bin
    # so that E[c^2] - m^2 keeps its digits
    c_ref = float(c[cnt.argmax()])
    cs = c - c_ref
    basis = np.empty((3, cs.size))
    basis[0] = 1.0
    basis[1] = cs
    np.multiply(cs, cs, out=basis[2])
    if init is not None:
        w0, w1 = (max(float(x), 1e-3) for x in init.weights)
        m0, m1 = (float(x) - c_ref for x in init.means)
        v0, v1 = (max(float(x) ** 2, var_floor) for x in init.sigmas)
    else:
        (w0, w1), (m0, m1), (v0, v1) = _otsu_init(cnt, basis, var_floor)
    prev = -np.inf
    ll = float("nan") if threshold_rule is not None else -np.inf
    it = 0
    prev_thr = np.inf
    log_2pi = math.log(2.0 * math.pi)
    for it in range(1, max_iter + 1):  # noqa: B007 - it is reported
        # log of w N(c; m, v) = [log w - log(2 pi v)/2 - m^2/(2v), m/v, -1/(2v)] . [1, c, c^2]
        a0, a1 = 0.5 / v0, 0.5 / v1
        coef = np.array([[math.log(w0) - 0.5 * (log_2pi + math.log(v0)) - a0 * m0 * m0, 2.0 * a0 * m0, -a0],
                         [math.log(w1) - 0.5 * (log_2pi + math.log(v1)) - a1 * m1 * m1, 2.0 * a1 * m1, -a1]])
        p = coef @ basis
        # the exponent is clipped at -300 so that far tails never produce subnormal floats,
        # whose arithmetic is ~100x slower; exp(-300) is already negligible
        np.maximum(p, -300.0, out=p)
        np.exp(p, out=p)
        s = p[0] + p[1]
        s += 1e-300
        if threshold_rule is None:
            ll = float(cnt @ np.log(s)) / n
        p *= cnt / s
        (n0, s0, q0), (n1, s1, q1) = (p @ basis.T).tolist()
        n0 += 1e-12
        n1 += 1e-12
        w0, w1 = n0 / n, n1 / n
        m0, m1 = s0 / n0, s1 / n1
        v0 = max(q0 / n0 - m0 * m0, var_floor)
        v1 = max(q1 / n1 - m1 * m1, var_floor)
        if threshold_rule is not None:
            mb, vb = (m0, v0) if w0 >= w1 else (m1, v1)
            thr = mb + max(threshold_rule[0] * math.sqrt(vb), threshold_rule[1])
            if abs(thr - prev_thr) < tol:
                break
            prev_thr = thr
        elif ll - prev < tol:
            break
        prev = ll
    return Gmm1d(weights=np.array([w0, w1]), means=np.array([m0 + c_ref, m1 + c_ref]),
                 sigmas=np.sqrt([v0, v1]), n_iter=it, log_likelihood=ll)


def _otsu_init(cnt: np.ndarray, basis: np.ndarray, var_floor: float,
               ) -> tuple[tuple[float, float], tuple[float, float], tuple[float, float]]:
    """Weights, means and variances of the two sides of Otsu's split of a histogram.

    ``basis`` is [1, c, c^2] per bin (columns); means and variances are in its ``c``.
    The split maximises the between-class variance n0 n1 (m0 - m1)^2.
    """
    cum = np.cumsum(basis * cnt, axis=1)                     # (3, bins): n, sum c, sum c^2
    (total, s_tot, q_tot) = cum[:, -1].tolist()
    c0, s0 = cum[0, :-1], cum[1, :-1]
    c1 = total - c0
    diff = s0 / c0 - (s_tot - s0) / c1
    k = int((c0 * c1 * diff * diff).argmax())
    n0, sk, qk = cum[:, k].tolist()
    n1 = total - n0
    m0, m1 = sk / n0, (s_tot - sk) / n1
    v0 = max(qk / n0 - m0 * m0, var_floor)
    v1 = max((q_tot - qk) / n1 - m1 * m1, var_floor)
    return (n0 / total, n1 / total), (m0, m1), (v0, v1)


@dataclass(frozen=True)
class Segmentation:
    """Contact mask of one sensor and the quantities behind it (depth units)."""

    mask: np.ndarray  # (rows, cols) uint8, 255 = contact
    threshold: float
    plane_depth: float
    gmm: Gmm1d | None
    #: (y0, y1, x0, x1): the mask is zero outside rows y0:y1, columns x0:x1 (None: empty)
    box: tuple[int, int, int, int] | None = None


def contact_threshold(depth: np.ndarray, params: TactileParams,
                      init: Gmm1d | None = None) -> tuple[float, float, Gmm1d]:
    """(threshold, plane depth, GMM) of a finite depth image, depth units."""
    s = params.gmm_stride_px
    sample = depth[::s, ::s]
    gmm = fit_gmm_1d(sample, init=init, tol=THRESHOLD_TOL_DEPTH,
                     threshold_rule=(params.sigma_factor, params.min_margin_depth))
    k = gmm.background
    mu, sigma = float(gmm.means[k]), float(gmm.sigmas[k])
    thr = mu + max(params.sigma_factor * sigma, params.min_margin_depth)
    return thr, mu, gmm


@lru_cache(maxsize=8)
def _square(k: int) -> np.ndarray:
    return np.ones((k, k), np.uint8)


#: Crops are widened to a multiple of this many columns: OpenCV's vectorised morphology
#: and labelling run about twice as fast on such widths as on odd ones.
_CROP_WIDTH_MULTIPLE = 16


def _aligned_columns(x0: int, x1: int, cols: int) -> tuple[int, int]:
    """Columns [x0, x1) widened to the right (or left at the border) to a multiple of 16."""
    width = min(-(-(x1 - x0) // _CROP_WIDTH_MULTIPLE) * _CROP_WIDTH_MULTIPLE, cols)
    x1 = min(x0 + width, cols)
    return x1 - width, x1


def clean_mask(raw: np.ndarray, params: TactileParams) -> np.ndarray:
    """Remove small connected regions (8-connectivity), close, and clear the bottom band.

    The work is done on the bounding box of the foreground padded by more than the closing
    size (pixels farther away are zero before and after, and the closing cannot reach past
    the pad), which gives the same mask as processing the whole image at a fraction of
    the cost.
    """
    return _clean_mask_box(raw, params)[0]


def _clean_mask_box(raw: np.ndarray, params: TactileParams, in_place: bool = False,
                    ) -> tuple[np.ndarray, tuple[int, int, int, int] | None]:
    """:func:`clean_mask` and the (y0, y1, x0, x1) box outside which the mask is zero.

    ``in_place`` writes the mask into ``raw`` (which is zero outside the box already), so
    that no second full-size image is made.
    """
    x, y, w, h = cv2.boundingRect(raw)
    mask = raw if in_place else np.zeros_like(raw)
    if w == 0 or h == 0:
        return mask, None
    k = params.closing_size_px
    pad = k + 1
    rows, cols = raw.shape
    y0, y1 = max(y - pad, 0), min(y + h + pad, rows)
    x0, x1 = _aligned_columns(max(x - pad, 0), min(x + w + pad, cols), cols)
    # a copy unless in place (a whole-image box would otherwise alias the caller's image)
    crop = np.ascontiguousarray(raw[y0:y1, x0:x1]) if in_place else raw[y0:y1, x0:x1].copy()
    min_area = params.min_region_area_px
    if min_area > 1:
        # labelling on the foreground's bounding box only (within the padded crop)
        lx0, lx1 = _aligned_columns(x - x0, x - x0 + w, x1 - x0)
        ly0, ly1 = y - y0, y - y0 + h
        sub = np.ascontiguousarray(crop[ly0:ly1, lx0:lx1])
        n, labels, stats, _ = cv2.connectedComponentsWithStats(sub, connectivity=8, ltype=cv2.CV_16U)
        keep = stats[:, cv2.CC_STAT_AREA] >= min_area
        keep[0] = False
        if not keep[1:].all():
            if n <= 256:  # relabel through an 8-bit lookup table
                lut = np.zeros(256, np.uint8)
                lut[:n][keep] = 255
                crop[ly0:ly1, lx0:lx1] = cv2.LUT(labels.astype(np.uint8), lut)
            else:
                region = crop[ly0:ly1, lx0:lx1]
                for i in np.flatnonzero(~keep[1:]) + 1:  # small regions: small bounding boxes
                    bx, by, bw, bh = stats[i, :4]
                    sub_l = labels[by:by + bh, bx:bx + bw]
                    region[by:by + bh, bx:bx + bw][sub_l == i] = 0
    if k > 1:
        crop = cv2.morphologyEx(crop, cv2.MORPH_CLOSE, _square(k))
    mask[y0:y1, x0:x1] = crop
    band = params.bottom_band_px
    if band > 0:
        mask[-band:, :] = 0
    return mask, (y0, y1, x0, x1)


def _clean_mask_full(raw: np.ndarray, params: TactileParams) -> np.ndarray:
    """Reference implementation of :func:`clean_mask` on the whole image (for tests)."""
    mask = raw.copy()
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    for i in range(1, n):
        if stats[i, cv2.CC_STAT_AREA] < params.min_region_area_px:
            mask[labels == i] = 0
    k = params.closing_size_px
    if k > 1:
        mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, np.ones((k, k), np.uint8))
    if params.bottom_band_px > 0:
        mask[-params.bottom_band_px:, :] = 0
    return mask


def segment_contact(depth: np.ndarray, params: TactileParams, init: Gmm1d | None = None) -> Segmentation:
    """Contact mask of a finite (rows, cols) depth image in depth units."""
    thr, plane, gmm = contact_threshold(depth, params, init=init)
    raw = cv2.compare(np.asarray(depth, dtype=np.float32), thr,  # type: ignore[call-overload]
                      cv2.CMP_GT)  # (the cv2 stubs want an array threshold; a float works)
    mask, box = _clean_mask_box(raw, params, in_place=True)
    return Segmentation(mask=mask, threshold=thr, plane_depth=plane, gmm=gmm, box=box)
