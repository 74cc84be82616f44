"""Contact segmentation of one GelSight depth image (paper Sec. III-B.1).

A two-component 1-D Gaussian mixture is fitted by EM to (a subsample of) the depth values.
The dominant component is the non-contact gel; pixels deeper than
``mu + max(sigma_factor * sigma, min_margin_depth)`` are contact. Small connected regions
are removed, the mask is closed morphologically, and an optional bottom band (where the
two sensors touch in a V-shaped grasp) is cleared.

The EM is written here (about 40 lines) rather than taken from scikit-learn: the project
does not otherwise depend on scikit-learn, a 1-D two-component EM is small and exact, and
owning it lets the estimator warm-start it from the previous frame, which keeps the whole
estimate within the 2 ms budget.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from routing.tactile.params import TactileParams

_LOG_2PI = float(np.log(2.0 * np.pi))


@dataclass(frozen=True)
class Gmm1d:
    """A two-component 1-D Gaussian mixture: weights, means, standard deviations (depth units)."""

    weights: np.ndarray
    means: np.ndarray
    sigmas: np.ndarray
    n_iter: int
    log_likelihood: float

    @property
    def background(self) -> int:
        """Index of the non-contact component: the one with the higher weight."""
        return int(np.argmax(self.weights))


def fit_gmm_1d(values: np.ndarray, init: Gmm1d | None = None, max_iter: int = 100,
               tol: float = 1e-5, min_sigma: float = 1e-3, n_bins: int = 256) -> Gmm1d:
    """Fit a two-component Gaussian mixture to 1-D ``values`` by EM.

    The EM runs on a histogram of ``n_bins`` equal bins over the data range (weighted by
    the counts), which is exact up to the bin width (range/256: a few thousandths of the
    background sigma on real frames) and makes an iteration cost O(bins), not O(samples).
    ``init`` warm-starts from a previous fit; otherwise the components start from a 1-D
    2-means split of the data. Stops when the mean log-likelihood per sample improves by
    less than ``tol``. ``min_sigma`` (depth units) keeps a component from collapsing.
    """
    x = np.asarray(values, dtype=np.float64).ravel()
    n = x.size
    x_min, x_max = float(x.min()), float(x.max())
    if x_max - x_min < 1e-9:
        w = np.array([1.0, 0.0])
        return Gmm1d(weights=w, means=np.array([x_min, x_min]), sigmas=np.array([min_sigma, min_sigma]),
                     n_iter=0, log_likelihood=0.0)
    width = (x_max - x_min) / n_bins
    idx = np.minimum(((x - x_min) / width).astype(np.intp), n_bins - 1)
    counts = np.bincount(idx, minlength=n_bins).astype(float)
    used = counts > 0
    cnt = counts[used]
    c = x_min + (np.flatnonzero(used) + 0.5) * width
    var_floor = min_sigma**2
    if init is not None:
        w0, w1 = (float(v) for v in init.weights)
        m0, m1 = (float(v) for v in init.means)
        v0, v1 = (max(float(s) ** 2, var_floor) for s in init.sigmas)
        w0, w1 = max(w0, 1e-3), max(w1, 1e-3)
    else:
        split = _two_means_split(np.sort(x))
        xs = np.sort(x)
        lo, hi = xs[:split], xs[split:]
        w0, w1 = lo.size / n, hi.size / n
        m0, m1 = float(lo.mean()), float(hi.mean())
        v0, v1 = max(float(lo.var()), var_floor), max(float(hi.var()), var_floor)
    prev = -np.inf
    ll = -np.inf
    it = 0
    for it in range(1, max_iter + 1):  # noqa: B007 - it is reported
        a0 = w0 / np.sqrt(2.0 * np.pi * v0)
        a1 = w1 / np.sqrt(2.0 * np.pi * v1)
        p0 = a0 * np.exp(-0.5 * (c - m0) ** 2 / v0)
        p1 = a1 * np.exp(-0.5 * (c - m1) ** 2 / v1)
        s = p0 + p1 + 1e-300
        ll = float(cnt @ np.log(s)) / n
        r0 = cnt * p0 / s
        r1 = cnt - r0
        n0, n1 = float(r0.sum()) + 1e-12, float(r1.sum()) + 1e-12
        w0, w1 = n0 / n, n1 / n
        m0, m1 = float(r0 @ c) / n0, float(r1 @ c) / n1
        v0 = max(float(r0 @ (c - m0) ** 2) / n0, var_floor)
        v1 = max(float(r1 @ (c - m1) ** 2) / n1, var_floor)
        if ll - prev < tol:
            break
        prev = ll
    return Gmm1d(weights=np.array([w0, w1]), means=np.array([m0, m1]),
                 sigmas=np.sqrt([v0, v1]), n_iter=it, log_likelihood=ll)


def _two_means_split(xs: np.ndarray, iters: int = 10) -> int:
    """Index splitting sorted ``xs`` into two clusters by Lloyd's 1-D 2-means."""
    n = xs.size
    if n < 2 or xs[0] == xs[-1]:
        return max(1, n // 2)
    csum = np.concatenate([[0.0], np.cumsum(xs)])
    t = 0.5 * (xs[0] + xs[-1])
    split = n // 2
    for _ in range(iters):
        split = int(np.clip(np.searchsorted(xs, t, side="right"), 1, n - 1))
        m_lo = csum[split] / split
        m_hi = (csum[n] - csum[split]) / (n - split)
        t_new = 0.5 * (m_lo + m_hi)
        if t_new == t:
            break
        t = t_new
    return split


@dataclass(frozen=True)
class Segmentation:
    """Contact mask of one sensor and the quantities behind it (depth units)."""

    mask: np.ndarray  # (rows, cols) uint8, 255 = contact
    threshold: float
    plane_depth: float
    gmm: Gmm1d | None


def contact_threshold(depth: np.ndarray, params: TactileParams,
                      init: Gmm1d | None = None) -> tuple[float, float, Gmm1d]:
    """(threshold, plane depth, GMM) of a finite depth image, depth units."""
    s = params.gmm_stride_px
    sample = depth[::s, ::s]
    gmm = fit_gmm_1d(sample, init=init)
    k = gmm.background
    mu, sigma = float(gmm.means[k]), float(gmm.sigmas[k])
    thr = mu + max(params.sigma_factor * sigma, params.min_margin_depth)
    return thr, mu, gmm


def clean_mask(raw: np.ndarray, params: TactileParams) -> np.ndarray:
    """Remove small connected regions (8-connectivity), close, and clear the bottom band."""
    mask = raw
    min_area = params.min_region_area_px
    if min_area > 1:
        n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8, ltype=cv2.CV_16U)
        small = np.flatnonzero(stats[1:, cv2.CC_STAT_AREA] < min_area) + 1
        if small.size:
            mask = mask.copy()
            for i in small:  # small regions have small bounding boxes: clear them in place
                x, y, w, h = stats[i, :4]
                sub = labels[y:y + h, x:x + w]
                mask[y:y + h, x:x + w][sub == i] = 0
    k = params.closing_size_px
    if k > 1:
        mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, np.ones((k, k), np.uint8))
    band = params.bottom_band_px
    if band > 0:
        mask = mask.copy() if mask is raw else mask
        mask[-band:, :] = 0
    return mask


def segment_contact(depth: np.ndarray, params: TactileParams, init: Gmm1d | None = None) -> Segmentation:
    """Contact mask of a finite (rows, cols) depth image in depth units."""
    thr, plane, gmm = contact_threshold(depth, params, init=init)
    raw = cv2.compare(np.asarray(depth, dtype=np.float32), thr, cv2.CMP_GT)
    return Segmentation(mask=clean_mask(raw, params), threshold=thr, plane_depth=plane, gmm=gmm)
