"""No-contact depth of a sensor (step 3 of a frame): level, slow drift, spatially correlated
and temporal noise (:class:`GelBackground`), and :func:`background_stats`, the same
measurement for real and simulated images."""

from __future__ import annotations

import math

import cv2
import numpy as np

from routing.errors import TactileError
from routing.robot_description import TACTILE_SHAPE
from sim.gelsight.params import BackgroundParams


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
