"""Video of a run: the mp4 writer and the tactile images drawn into a frame (``routing run
--video``, ``--video-tactile``; the Rerun log draws the tactile images the same way)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from routing.errors import BackendError


class VideoWriter:
    """mp4 writer: imageio (ffmpeg) when available, else OpenCV's mp4v."""

    def __init__(self, path: Path, fps: float):
        self.path = path
        self.fps = fps
        self._imageio: Any = None
        self._cv: Any = None
        path.parent.mkdir(parents=True, exist_ok=True)
        errors = []
        try:
            import imageio.v2 as iio
            import imageio_ffmpeg  # noqa: F401 - the ffmpeg plugin's binary

            self._imageio = iio.get_writer(str(path), fps=fps, codec="libx264", quality=7,
                                           macro_block_size=8)
        except Exception as exc:  # noqa: BLE001 - fall back to OpenCV
            errors.append(f"imageio[ffmpeg]: {type(exc).__name__}: {exc}")
        if self._imageio is None:
            self._cv_errors = errors
        #: "h264" (imageio-ffmpeg's libx264) or "mp4v" (OpenCV fallback, not played by browsers)
        self.codec = "h264" if self._imageio is not None else "mp4v"
        self.frames = 0

    def write(self, rgb: np.ndarray) -> None:
        frame = np.ascontiguousarray(rgb[..., :3], dtype=np.uint8)
        if self._imageio is not None:
            self._imageio.append_data(frame)
        else:
            if self._cv is None:
                import cv2

                h, w = frame.shape[:2]
                fourcc = cv2.VideoWriter_fourcc(*"mp4v")  # type: ignore[attr-defined]
                self._cv = cv2.VideoWriter(str(self.path), fourcc, self.fps, (w, h))
                if not self._cv.isOpened():
                    raise BackendError(
                        f"cannot write video {self.path}: neither imageio[ffmpeg] ("
                        f"{'; '.join(self._cv_errors)}) nor OpenCV's mp4v writer works; "
                        "install imageio and imageio-ffmpeg (pip install .[video])")
            import cv2

            self._cv.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
        self.frames += 1

    def close(self) -> None:
        if self._imageio is not None:
            self._imageio.close()
        if self._cv is not None:
            self._cv.release()


def depth_rgb(depth: np.ndarray, size: tuple[int, int], label: str = "") -> np.ndarray:
    """A tactile depth image (sensor units, larger = deeper) as a (h, w, 3) uint8 colour image
    of ``size`` = (w, h): the median (the gel's background) dark, the deepest pixel (at least
    2 units deeper) bright."""
    import cv2

    d = np.asarray(depth, dtype=np.float32)
    base = float(np.median(d)) if d.size else 0.0  # the gel's background (noise) level
    top = max((float(np.max(d)) if d.size else 0.0) - base, 2.0)
    u8 = np.clip((d - base) / top * 255.0, 0, 255).astype(np.uint8)
    img = cv2.cvtColor(cv2.applyColorMap(u8, cv2.COLORMAP_VIRIDIS), cv2.COLOR_BGR2RGB)
    img = cv2.resize(img, size, interpolation=cv2.INTER_AREA)
    if label:
        cv2.putText(img, label, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1,
                    cv2.LINE_AA)
    return img


def with_tactile_inset(frame: np.ndarray, backend: Any) -> np.ndarray:
    """``frame`` with the two tactile images (index, thumb) in its top-right corner (the
    close cameras keep the fingertips in the middle and the lower half)."""
    f0, f1 = backend.tactile()
    out = np.array(frame[..., :3], dtype=np.uint8)
    h, w = out.shape[:2]
    tw = max(32, w // 4)
    th = tw * 3 // 4
    margin = max(2, w // 100)
    for k, (frame_k, label) in enumerate(((f0, "index"), (f1, "thumb"))):
        x0 = w - (2 - k) * (tw + margin)
        y0 = margin
        if x0 < 0 or y0 < 0:
            break
        out[y0:y0 + th, x0:x0 + tw] = depth_rgb(frame_k.depth, (tw, th), label)
    return out
