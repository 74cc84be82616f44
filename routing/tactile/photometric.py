"""Depth from a GelSight RGB image by the classical photometric method.

1. A reference (no-contact) image: the per-pixel median of the first frames.
2. Per pixel, the relative colour change ``f = (I - I_ref) / max(I_ref, 10)`` (B, G, R) is
   mapped to the surface gradients (dD/du, dD/dv) (mm of depth per mm along image columns u
   and rows v) by a cubic polynomial regression, calibrated from presses of a ball of known
   radius (:func:`calibrate`): in each press frame the ball's contact circle is found, and
   inside it the gradients of the sphere are the regression targets; outside, zero.
3. Marker dots (dark in the image, the colour change there is not shading) are filled from
   the gradients around them (normalised box filter).
4. The gradients are integrated by a Poisson solve with Neumann boundaries (DCT-II through
   ``scipy.fft``), so that a cable crossing the image border is not pinned to zero there;
   the background (median) is set to 0.

Output: (240, 320) float32 depth in sensor depth units (1 unit = 1e-4 m, larger = deeper),
the units of the recorded sequences. Pixel pitch: 14.3 mm / 240 rows, 18.6 mm / 320 columns.
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import scipy.fft

from routing.errors import TactileError
from routing.tactile.params import TactileParams

_PRM = TactileParams()
ROWS, COLS = _PRM.image_shape
MM_PER_ROW = _PRM.gel_size_m[0] * 1e3 / ROWS
MM_PER_COL = _PRM.gel_size_m[1] * 1e3 / COLS
MM_PER_UNIT = _PRM.depth_unit_m * 1e3
REF_FLOOR = 10.0          # grey levels: darker reference pixels are divided by this instead
CALIB_VERSION = 1


# ---------------------------------------------------------------------------- features
def reference_image(frames: list[np.ndarray]) -> np.ndarray:
    """(ROWS, COLS, 3) float32 per-pixel median of no-contact BGR frames."""
    if not frames:
        raise TactileError("reference image: no frames given")
    stack = np.stack([np.asarray(f) for f in frames])
    if stack.shape[1:] != (ROWS, COLS, 3):
        raise TactileError(f"reference image: frames of shape {stack.shape[1:]}, "
                           f"expected ({ROWS}, {COLS}, 3)")
    return np.median(stack, axis=0).astype(np.float32)


def colour_change(image_bgr: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """(ROWS, COLS, 3) float32 relative colour change (I - I_ref) / max(I_ref, 10)."""
    ref = np.maximum(reference, REF_FLOOR)
    return (image_bgr.astype(np.float32) - reference) / ref


def _poly_list(b: np.ndarray, g: np.ndarray, r: np.ndarray) -> list[np.ndarray]:
    """The 19 cubic monomials of the three colour changes (no constant: no change -> flat)."""
    bb, gg, rr = b * b, g * g, r * r
    return [b, g, r, bb, gg, rr, b * g, b * r, g * r, bb * b, gg * g, rr * r, bb * g, bb * r,
            gg * b, gg * r, rr * b, rr * g, b * g * r]


def _poly_terms(f: np.ndarray) -> np.ndarray:
    """(N, 19) cubic monomials of (N, 3) colour changes."""
    return np.stack(_poly_list(f[:, 0], f[:, 1], f[:, 2]), axis=1)


def apply_regression(change: np.ndarray, coef: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(g_col, g_row) float32 images from a (rows, cols, 3) colour change and (19, 2) coefficients."""
    b, g, r = (np.ascontiguousarray(change[..., k]) for k in range(3))
    out_c = np.zeros(b.shape, np.float32)
    out_r = np.zeros(b.shape, np.float32)
    for term, (kc, kr) in zip(_poly_list(b, g, r), coef.tolist(), strict=True):
        out_c += np.float32(kc) * term
        out_r += np.float32(kr) * term
    return out_c, out_r


def marker_mask(image_bgr: np.ndarray, reference: np.ndarray | None = None,
                darkness: float = 0.75, size_px: int = 9) -> np.ndarray:
    """uint8 mask (1 = marker dot) of pixels darker than ``darkness`` x their local bright level.

    The local bright level is a grey dilation over ``size_px``; with a reference, its dots
    are masked too (the colour change is wrong at both the old and the new dot position).
    """
    grey = cv2.cvtColor(image_bgr, cv2.COLOR_BGR2GRAY)
    bright = cv2.dilate(grey, np.ones((size_px, size_px), np.uint8))
    mask = (grey.astype(np.float32) < darkness * bright.astype(np.float32)).astype(np.uint8)
    if reference is not None:
        ref_grey = cv2.cvtColor(np.clip(reference, 0, 255).astype(np.uint8), cv2.COLOR_BGR2GRAY)
        ref_bright = cv2.dilate(ref_grey, np.ones((size_px, size_px), np.uint8))
        mask |= (ref_grey.astype(np.float32) < darkness * ref_bright.astype(np.float32)).astype(np.uint8)
    return cv2.dilate(mask, np.ones((3, 3), np.uint8))


# ---------------------------------------------------------------------------- Poisson
@dataclass(frozen=True)
class PoissonSolver:
    """Least-squares integration of gradients on a (rows, cols) grid, Neumann boundary, DCT-II."""

    rows: int = ROWS
    cols: int = COLS
    h_row_mm: float = MM_PER_ROW
    h_col_mm: float = MM_PER_COL

    def __post_init__(self) -> None:
        lam_r = (2.0 * np.cos(np.pi * np.arange(self.rows) / self.rows) - 2.0) / self.h_row_mm**2
        lam_c = (2.0 * np.cos(np.pi * np.arange(self.cols) / self.cols) - 2.0) / self.h_col_mm**2
        den = lam_r[:, None] + lam_c[None, :]
        den[0, 0] = 1.0
        object.__setattr__(self, "_inv_den", (1.0 / den).astype(np.float32))

    def solve(self, g_col: np.ndarray, g_row: np.ndarray) -> np.ndarray:
        """Height (mm, mean 0) whose gradients (per mm along columns, rows) best match the given ones.

        The central gradients are averaged onto the half-pixel edges; the edges on the
        image border carry no flux (Neumann), as the DCT-II eigenbasis requires.
        """
        g_col = np.asarray(g_col, np.float32)
        g_row = np.asarray(g_row, np.float32)
        div = np.empty((self.rows, self.cols), np.float32)
        # column part: (edge j+1/2 - edge j-1/2) / h, edge = mean of its two pixels, 0 outside
        hc, hr = 2.0 * self.h_col_mm, 2.0 * self.h_row_mm
        np.subtract(g_col[:, 2:], g_col[:, :-2], out=div[:, 1:-1])
        div[:, 0] = g_col[:, 0] + g_col[:, 1]
        div[:, -1] = -(g_col[:, -2] + g_col[:, -1])
        div /= hc
        tmp = np.empty_like(div)
        np.subtract(g_row[2:], g_row[:-2], out=tmp[1:-1])
        tmp[0] = g_row[0] + g_row[1]
        tmp[-1] = -(g_row[-2] + g_row[-1])
        tmp /= hr
        div += tmp
        spec = scipy.fft.dctn(div, type=2, norm="ortho", workers=1)
        spec *= self._inv_den  # type: ignore[attr-defined]  # set in __post_init__ (frozen)
        spec[0, 0] = 0.0
        return scipy.fft.idctn(spec, type=2, norm="ortho", workers=1)


# ---------------------------------------------------------------------------- calibration
@dataclass(frozen=True)
class Calibration:
    """Colour change -> gradient regression of one sensor (see the module docstring).

    ``coef`` (19, 2) maps :func:`_poly_terms` to (dD/du, dD/dv) per mm. The rest is provenance:
    ``ball_radius_mm``, ``n_presses``, ``fit_rmse`` (gradient RMSE on the calibration pixels).
    """

    coef: np.ndarray
    ball_radius_mm: float
    n_presses: int
    fit_rmse: float

    def save(self, path: Path) -> None:
        """Write the calibration as .npz (keys coef, ball_radius_mm, n_presses, fit_rmse, version)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        try:
            with open(path, "wb") as fh:
                np.savez(fh, coef=self.coef, ball_radius_mm=self.ball_radius_mm,
                         n_presses=self.n_presses, fit_rmse=self.fit_rmse, version=CALIB_VERSION)
        except OSError as exc:
            raise TactileError(f"{path}: cannot write the calibration ({exc.strerror})") from exc

    @classmethod
    def load(cls, path: Path) -> Calibration:
        """Read a calibration written by :meth:`save`; errors name the file and the key."""
        path = Path(path)
        if not path.is_file():
            raise TactileError(f"{path}: calibration file not found (make one with "
                               "'routing gelsight calibrate')")
        try:
            with np.load(path, allow_pickle=False) as data:
                missing = {"coef", "ball_radius_mm", "n_presses", "fit_rmse", "version"} - set(data.files)
                if missing:
                    raise TactileError(f"{path}: not a GelSight calibration, "
                                       f"key(s) {sorted(missing)} missing")
                if int(data["version"]) != CALIB_VERSION:
                    raise TactileError(f"{path}: calibration version {int(data['version'])}, "
                                       f"expected {CALIB_VERSION}; re-run 'routing gelsight calibrate'")
                coef = np.asarray(data["coef"], dtype=np.float64)
                out = cls(coef=coef, ball_radius_mm=float(data["ball_radius_mm"]),
                          n_presses=int(data["n_presses"]), fit_rmse=float(data["fit_rmse"]))
        except (ValueError, OSError, zipfile.BadZipFile) as exc:
            raise TactileError(f"{path}: not a readable .npz file ({exc})") from exc
        if coef.shape != (19, 2) or not np.all(np.isfinite(coef)):
            raise TactileError(f"{path}: coef has shape {coef.shape}, expected 19 x 2 finite values")
        return out


@dataclass(frozen=True)
class BallPress:
    """The contact circle found in one press frame: centre (column, row) px, radius mm."""

    centre_px: tuple[float, float]
    radius_mm: float
    press_mm: float


def find_ball(change: np.ndarray, mask_markers: np.ndarray, ball_radius_mm: float,
              threshold: float = 0.06) -> BallPress | None:
    """The ball's contact circle in a colour-change image, or None when there is no press.

    Pixels whose colour change exceeds ``threshold`` (marker dots filled from around them) form
    the imprint; its largest region is filled (the flat centre of a press barely changes
    colour) and a circle is fitted to the region's outline in mm (algebraic least squares, refitted four times
    without the outline points far from the circle).
    """
    mag = np.sqrt((change**2).sum(axis=2)).astype(np.float32)
    keep = (mask_markers == 0).astype(np.float32)
    fill = cv2.blur(mag * keep, (9, 9)) / np.maximum(cv2.blur(keep, (9, 9)), 1e-3)
    mag = cv2.medianBlur(np.where(keep > 0, mag, fill).astype(np.float32), 3)
    bw = (mag > threshold).astype(np.uint8)
    bw = cv2.morphologyEx(bw, cv2.MORPH_CLOSE, np.ones((7, 7), np.uint8))
    contours, _ = cv2.findContours(bw, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return None
    c = max(contours, key=cv2.contourArea)
    if cv2.contourArea(c) < 100:
        return None
    pts = c.reshape(-1, 2).astype(float)
    x, y = pts[:, 0] * MM_PER_COL, pts[:, 1] * MM_PER_ROW
    keep = np.ones(x.size, bool)
    for _ in range(4):   # refit without the outline's notches and bumps (dots on the rim)
        a = np.stack([x[keep], y[keep], np.ones(int(keep.sum()))], axis=1)
        sol, *_ = np.linalg.lstsq(a, x[keep] ** 2 + y[keep] ** 2, rcond=None)
        cx, cy = sol[0] / 2, sol[1] / 2
        rad = float(np.sqrt(max(sol[2] + cx * cx + cy * cy, 0.0)))
        res = np.abs(np.hypot(x - cx, y - cy) - rad)
        keep = res < max(2.5 * float(np.median(res[keep])), 0.5 * MM_PER_COL)
        if keep.sum() < 8:
            return None
    if not 0 < rad < ball_radius_mm:
        return None
    press = ball_radius_mm - float(np.sqrt(ball_radius_mm**2 - rad**2))
    return BallPress(centre_px=(cx / MM_PER_COL, cy / MM_PER_ROW), radius_mm=rad, press_mm=press)


def ball_gradients(press: BallPress, ball_radius_mm: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(g_col, g_row, inside) of the pressed sphere: gradients per mm and the contact mask."""
    v, u = np.mgrid[0:ROWS, 0:COLS].astype(float)
    du = (u - press.centre_px[0]) * MM_PER_COL
    dv = (v - press.centre_px[1]) * MM_PER_ROW
    r2 = du * du + dv * dv
    inside = r2 < press.radius_mm**2
    s = np.sqrt(np.maximum(ball_radius_mm**2 - r2, 1e-12))
    return np.where(inside, -du / s, 0.0), np.where(inside, -dv / s, 0.0), inside


def calibrate(press_frames: list[np.ndarray], reference: np.ndarray, ball_radius_mm: float,
              names: list[str] | None = None, rim_margin: float = 0.12, ridge: float = 1e-6,
              ) -> tuple[Calibration, list[BallPress | None]]:
    """Fit the colour -> gradient regression from ball-press frames (BGR, ROWS x COLS).

    Pixels inside (1 - rim_margin) x the contact radius are sphere targets; pixels beyond
    (1 + 2 rim_margin) x are flat; the ring in between (the gel's skirt) is not used.
    Raises TactileError when fewer than one press is found.
    """
    if not ball_radius_mm > 0:
        raise TactileError(f"ball radius {ball_radius_mm} mm: expected > 0")
    names = names or [f"frame {i}" for i in range(len(press_frames))]
    feats, targets, found = [], [], []
    rng = np.random.default_rng(0)
    for img, name in zip(press_frames, names, strict=True):
        if img.shape != (ROWS, COLS, 3):
            raise TactileError(f"{name}: image of shape {img.shape}, expected ({ROWS}, {COLS}, 3)")
        ch = colour_change(img, reference)
        mk = marker_mask(img, reference)
        press = find_ball(ch, mk, ball_radius_mm)
        found.append(press)
        if press is None:
            continue
        g_col, g_row, _ = ball_gradients(press, ball_radius_mm)
        v, u = np.mgrid[0:ROWS, 0:COLS].astype(float)
        rr = np.hypot((u - press.centre_px[0]) * MM_PER_COL, (v - press.centre_px[1]) * MM_PER_ROW)
        use_in = (rr < (1 - rim_margin) * press.radius_mm) & (mk == 0)
        use_out = (rr > (1 + 2 * rim_margin) * press.radius_mm) & (mk == 0)
        idx_out = np.flatnonzero(use_out)
        idx_out = rng.choice(idx_out, size=min(idx_out.size, 3 * int(use_in.sum())), replace=False)
        idx = np.concatenate([np.flatnonzero(use_in), idx_out])
        feats.append(ch.reshape(-1, 3)[idx])
        targets.append(np.stack([g_col.ravel()[idx], g_row.ravel()[idx]], axis=1))
    n = sum(p is not None for p in found)
    if n == 0:
        raise TactileError("calibration: no ball press found in any frame (is the reference a "
                           "no-contact frame, and are the presses visible?)")
    x = _poly_terms(np.concatenate(feats).astype(np.float64))
    y = np.concatenate(targets)
    coef = np.linalg.solve(x.T @ x + ridge * len(x) * np.eye(x.shape[1]), x.T @ y)
    rmse = float(np.sqrt(np.mean((x @ coef - y) ** 2)))
    return Calibration(coef=coef, ball_radius_mm=float(ball_radius_mm), n_presses=n, fit_rmse=rmse), found


# ---------------------------------------------------------------------------- depth
class PhotometricDepth:
    """Depth images from BGR frames with one sensor's :class:`Calibration` and a reference.

    ``depth(image)`` -> (ROWS, COLS) float32 depth units (background 0, larger = deeper).
    ``scale`` 2 (default) computes gradients and the Poisson solve on the image averaged
    2 x 2 (120 x 160, four times cheaper) and upsamples the depth bilinearly; 1 = full size.
    """

    def __init__(self, calibration: Calibration, reference: np.ndarray, scale: int = 2) -> None:
        if reference.shape != (ROWS, COLS, 3):
            raise TactileError(f"reference image of shape {reference.shape}, expected ({ROWS}, {COLS}, 3)")
        if scale not in (1, 2, 4):
            raise TactileError(f"depth scale {scale}: expected 1, 2 or 4")
        self.calibration = calibration
        self.scale = int(scale)
        self._size = (COLS // scale, ROWS // scale)
        self.reference = self._small(reference.astype(np.float32))
        self._coef = calibration.coef.astype(np.float32)
        self._win = 9 if scale == 1 else 5
        self._ref_markers = marker_mask(np.clip(self.reference, 0, 255).astype(np.uint8), size_px=self._win)
        self._poisson = PoissonSolver(ROWS // scale, COLS // scale, MM_PER_ROW * scale, MM_PER_COL * scale)

    def _small(self, img: np.ndarray) -> np.ndarray:
        return img if self.scale == 1 else cv2.resize(img, self._size, interpolation=cv2.INTER_AREA)

    def gradients(self, image_bgr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(g_col, g_row) per mm at the working scale; marker dots filled from their surroundings."""
        img = self._small(image_bgr)
        ch = colour_change(img, self.reference)
        g = np.stack(apply_regression(ch, self._coef), axis=2)
        mk = marker_mask(img, size_px=self._win) | self._ref_markers
        keep = (1 - mk).astype(np.float32)
        g *= keep[..., None]
        box = (11, 11) if self.scale == 1 else (7, 7)
        num = cv2.blur(g, box)
        den = cv2.blur(keep, box)
        fill = num / np.maximum(den, 1e-3)[..., None]
        g = np.where(mk[..., None] > 0, fill, g)
        return g[..., 0], g[..., 1]

    def depth(self, image_bgr: np.ndarray) -> np.ndarray:
        """(ROWS, COLS) float32 depth units of one BGR frame (ROWS x COLS x 3 uint8)."""
        if image_bgr.shape != (ROWS, COLS, 3):
            raise TactileError(f"GelSight image of shape {image_bgr.shape}, expected ({ROWS}, {COLS}, 3) "
                               "(crop and resize the raw frame first)")
        g_col, g_row = self.gradients(image_bgr)
        d = self._poisson.solve(g_col, g_row) * np.float32(1.0 / MM_PER_UNIT)
        d -= np.median(d[::2, ::2])
        if self.scale != 1:
            d = cv2.resize(d, (COLS, ROWS), interpolation=cv2.INTER_LINEAR)
        return d
