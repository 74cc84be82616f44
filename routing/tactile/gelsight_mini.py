"""The real GelSight Mini: capture, crop, depth from RGB, markers, timing and faults.

:class:`GelSightMiniDriver` reads one Mini in a background thread from a device index,
``/dev/videoN`` or a video file (played at its own frame rate, or as fast as it decodes
with ``realtime=False``), asks the camera for MJPG at 25 frames/s, crops the Mini's border
(``border_fraction`` of each side, default 1/7) and resizes to the (240, 320) image of the
estimator and the recordings (a frame already 320 x 240 is taken as cropped). The first
``reference_frames`` frames (default 10, 0.4 s) make the no-contact reference; after that
every frame gives depth (:mod:`routing.tactile.photometric`, or a user ``depth_model``) and
tracked markers (:mod:`routing.tactile.markers`) as a :class:`routing.backend.TactileFrame`
stamped with the backend clock when the camera handed the frame over (grab, before decoding).

Faults are errors, never stale data: a frame older than ``max_age_s`` (default 0.2 s, a
stalled camera), a grab that fails (end of file, unplugged camera) or an exception in the
depth or marker step make :meth:`GelSightMiniDriver.latest` raise
:class:`routing.errors.BackendError`; the first error is kept and raised on every later call.
The sensor's nominal rate (25 frames/s) and latency (~70 ms from exposure to the host, the
paper's measurement) are reported as ``fps`` / ``latency_s``; :meth:`stats` gives the
measured frame rate and per-frame processing time.
"""

from __future__ import annotations

import importlib
import threading
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from routing.backend import TACTILE_SHAPE, TactileFrame
from routing.errors import BackendError, ConfigError, RoutingError, TactileError
from routing.tactile.markers import MarkerTracker, detect_markers
from routing.tactile.photometric import Calibration, PhotometricDepth, reference_image

NOMINAL_FPS = 25.0
NOMINAL_LATENCY_S = 0.070
DEFAULT_MAX_AGE_S = 0.2
DEFAULT_BORDER_FRACTION = 1.0 / 7.0
ROWS, COLS = TACTILE_SHAPE


def crop_resize(frame_bgr: np.ndarray, border_fraction: float = DEFAULT_BORDER_FRACTION) -> np.ndarray:
    """The Mini's raw frame -> (240, 320, 3) uint8: ``border_fraction`` of each side removed, resized.

    A frame that is already (240, 320, 3) is returned unchanged (taken as cropped).
    """
    img = np.asarray(frame_bgr)
    if img.ndim == 2:
        img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise TactileError(f"GelSight frame: {img.dtype} array of shape {img.shape}, expected "
                           "an 8-bit BGR image")
    if img.shape[:2] == (ROWS, COLS):
        return img
    h, w = img.shape[:2]
    bh, bw = int(round(h * border_fraction)), int(round(w * border_fraction))
    core = img[bh:h - bh, bw:w - bw]
    if core.shape[0] < 2 or core.shape[1] < 2:
        raise TactileError(f"GelSight frame of {w} x {h} px: nothing left after cropping "
                           f"{border_fraction:.3f} of each side")
    return cv2.resize(core, (COLS, ROWS), interpolation=cv2.INTER_AREA)


def parse_device(device: int | str) -> int | str:
    """A camera index (int or digits), ``/dev/videoN`` or a video file path (must exist)."""
    if isinstance(device, bool):
        raise ConfigError(f"GelSight device {device!r}: expected a camera index, /dev/videoN or a video file")
    if isinstance(device, int):
        return device
    s = str(device)
    if s.isdigit():
        return int(s)
    if s.startswith("/dev/"):
        return s
    if not Path(s).is_file():
        raise ConfigError(f"GelSight device {s!r}: no such video file (expected a camera index, "
                          "/dev/videoN or a video file)")
    return s


class VideoSource:
    """A GelSight camera or a video file behind ``grab()`` / ``retrieve()`` / ``release()``.

    Cameras are asked for MJPG at 25 frames/s with a one-frame buffer (and for
    ``capture_size`` (width, height) when given: decoding and cropping a full 3280 x 2464
    frame costs more than the frame period, see docs/gelsight.md); files are paced to
    their own frame rate when ``realtime`` (frame i is grabbed at t0 + i / fps, t0 = first grab).
    """

    def __init__(self, device: int | str, realtime: bool = True, fps: float = NOMINAL_FPS,
                 capture_size: tuple[int, int] | None = None) -> None:
        self.device = parse_device(device)
        self.is_file = isinstance(self.device, str) and not self.device.startswith("/dev/")
        if self.is_file:
            cap = cv2.VideoCapture(self.device)
        elif isinstance(self.device, str):
            cap = cv2.VideoCapture(self.device, cv2.CAP_V4L2)
        else:
            cap = cv2.VideoCapture(self.device)
        if not cap.isOpened():
            raise BackendError(f"GelSight: cannot open {'video file' if self.is_file else 'camera'} "
                               f"{self.device!r}")
        if not self.is_file:
            cap.set(cv2.CAP_PROP_FOURCC, cv2.VideoWriter_fourcc(*"MJPG"))  # type: ignore[attr-defined]
            cap.set(cv2.CAP_PROP_FPS, fps)
            cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)
            if capture_size is not None:
                cap.set(cv2.CAP_PROP_FRAME_WIDTH, int(capture_size[0]))
                cap.set(cv2.CAP_PROP_FRAME_HEIGHT, int(capture_size[1]))
        got = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
        self.fps = got if 1.0 <= got <= 1000.0 else fps
        self.realtime = bool(realtime and self.is_file)
        self._cap = cap
        self._t0: float | None = None
        self._i = 0

    def grab(self) -> bool:
        """Wait for (camera) or pace to (file) the next frame and take it; False at the end."""
        if self.realtime:
            now = time.monotonic()
            if self._t0 is None:
                self._t0 = now
            delay = self._t0 + self._i / self.fps - now
            if delay > 0:
                time.sleep(delay)
        self._i += 1
        return bool(self._cap.grab())

    def retrieve(self) -> np.ndarray | None:
        """Decode the grabbed frame (BGR) or None."""
        ok, img = self._cap.retrieve()
        return img if ok else None

    def release(self) -> None:
        self._cap.release()


def _load_depth_model(spec: str, where: str) -> Callable[[np.ndarray], np.ndarray]:
    if ":" not in spec:
        raise ConfigError(f"{where}: expected 'package.module:function', got {spec!r}")
    mod, attr = spec.split(":", 1)
    try:
        fn = getattr(importlib.import_module(mod), attr)
    except (ImportError, AttributeError) as exc:
        raise ConfigError(f"{where}: cannot load {spec!r}: {exc}") from None
    return fn


class MiniPipeline:
    """Raw frame -> :class:`TactileFrame` of one sensor, without threads (the driver's work).

    The first ``reference_frames`` frames make the reference (``process`` returns None for
    them); then each frame gives depth and, with ``markers``, tracked marker positions.
    ``stage`` names the step running (for error messages).
    """

    def __init__(self, sensor: int, model: Any, border_fraction: float = DEFAULT_BORDER_FRACTION,
                 reference_frames: int = 10, markers: bool = True) -> None:
        if isinstance(model, (str, Path)):
            model = Calibration.load(Path(model))
        if not isinstance(model, Calibration) and not callable(model):
            raise ConfigError(f"GelSight {sensor}: expected a calibration (file) or a depth function, "
                              f"got {type(model).__name__}")
        if int(reference_frames) < 1:
            raise ConfigError(f"GelSight {sensor}: reference_frames = {reference_frames}: expected >= 1")
        if not 0 <= border_fraction < 0.5:
            raise ConfigError(f"GelSight {sensor}: border_fraction = {border_fraction}: expected in [0, 0.5)")
        self.sensor = int(sensor)
        self.model = model
        self.border_fraction = float(border_fraction)
        self.reference_frames = int(reference_frames)
        self.markers = bool(markers)
        self.stage = "capture"
        self.reference: np.ndarray | None = None
        self.tracker: MarkerTracker | None = None
        self._ref_frames: list[np.ndarray] = []
        #: (240, 320, 3) BGR -> depth units, set when the reference is taken
        self.depth_fn: Callable[[np.ndarray], np.ndarray] | None = None

    @property
    def ready(self) -> bool:
        """True once the reference is taken."""
        return self.depth_fn is not None

    def process(self, raw: np.ndarray, stamp_s: float) -> TactileFrame | None:
        """One raw BGR frame -> TactileFrame (None while taking the reference)."""
        self.stage = "crop"
        img = crop_resize(raw, self.border_fraction)
        if self.depth_fn is None:
            self.stage = "reference"
            self._ref_frames.append(img)
            if len(self._ref_frames) < self.reference_frames:
                return None
            ref = reference_image(self._ref_frames)
            self._ref_frames = []
            if self.markers:
                self.tracker = MarkerTracker(detect_markers(np.clip(ref, 0, 255).astype(np.uint8)))
            if isinstance(self.model, Calibration):
                self.depth_fn = PhotometricDepth(self.model, ref).depth
            else:
                self.depth_fn = self.model
            self.reference = ref
            return None
        self.stage = "depth"
        depth = np.asarray(self.depth_fn(img), dtype=np.float32)
        if depth.shape != TACTILE_SHAPE:
            raise TactileError(f"depth returned shape {depth.shape}, expected {TACTILE_SHAPE}")
        if not np.isfinite(depth).all():
            raise TactileError(f"depth has {int((~np.isfinite(depth)).sum())} NaN/inf pixels")
        marker_px = marker_init = None
        if self.tracker is not None:
            self.stage = "marker"
            marker_px, _ = self.tracker.update(detect_markers(img))
            marker_init = self.tracker.init_px
            marker_px.setflags(write=False)
            marker_init.setflags(write=False)
        depth.setflags(write=False)   # frames are shared by all readers, as in the simulation
        self.stage = "capture"
        return TactileFrame(sensor=self.sensor, depth=depth, stamp_s=stamp_s, marker_px=marker_px,
                            marker_init_px=marker_init)


class GelSightMiniDriver:
    """One GelSight Mini read in a background thread (see the module docstring).

    ``depth_model`` is a :class:`Calibration`, the path of a calibration file, or a callable
    ``(240, 320, 3) BGR uint8 -> (240, 320) depth units`` (then the reference frames only
    serve the markers). ``clock()`` is the backend clock (s). ``capture`` replaces the
    camera (an object with ``grab``/``retrieve``/``release``, or ``read``/``release``).
    """

    def __init__(self, sensor: int, device: int | str, depth_model: Any, clock: Callable[[], float],
                 capture: Any | None = None, *, max_age_s: float = DEFAULT_MAX_AGE_S,
                 reference_frames: int = 10, realtime: bool = True,
                 border_fraction: float = DEFAULT_BORDER_FRACTION, markers: bool = True,
                 startup_timeout_s: float = 5.0, latency_s: float = NOMINAL_LATENCY_S,
                 capture_size: tuple[int, int] | None = None) -> None:
        if not max_age_s > 0:
            raise ConfigError(f"GelSight {sensor}: max_age_s = {max_age_s}: expected > 0 s")
        self._pipe = MiniPipeline(sensor, depth_model, border_fraction, reference_frames, markers)
        self.sensor = int(sensor)
        self.device = device
        self.max_age_s = float(max_age_s)
        self.latency_s = float(latency_s)
        self.fps = NOMINAL_FPS
        self._clock = clock
        self._startup_timeout_s = float(startup_timeout_s)
        if capture is None:
            capture = VideoSource(device, realtime=realtime, capture_size=capture_size)
            self.fps = capture.fps
        self._cap = capture
        self._lock = threading.Lock()
        self._latest: TactileFrame | None = None
        self._error: str | None = None
        self._proc_ms: deque[float] = deque(maxlen=500)
        self._proc_cpu_ms: deque[float] = deque(maxlen=500)
        self._stamps: deque[float] = deque(maxlen=500)
        self.n_frames = 0
        self._running = True
        self._t_start = clock()
        self._thread = threading.Thread(target=self._loop, daemon=True, name=f"gelsight{sensor}")
        self._thread.start()

    # -------------------------------------------------------------------- thread
    def _fail(self, message: str) -> None:
        with self._lock:
            if self._error is None:      # the first error is kept
                self._error = message

    def _next(self) -> tuple[bool, np.ndarray | None, float]:
        if hasattr(self._cap, "grab"):
            ok = self._cap.grab()
            stamp = self._clock()
            return bool(ok), (self._cap.retrieve() if ok else None), stamp
        ok, img = self._cap.read()  # type: ignore[union-attr]  # a cv2 capture (no grab)
        return bool(ok), img, self._clock()

    def _loop(self) -> None:
        try:
            while self._running:
                ok, raw, stamp = self._next()
                if not self._running:
                    return
                if not ok or raw is None:
                    what = "end of the video file" if getattr(self._cap, "is_file", False) else \
                        "the camera stopped delivering frames (unplugged?)"
                    self._fail(f"grab failed after {self.n_frames} frames: {what}")
                    return
                t0, c0 = time.perf_counter(), time.thread_time()
                try:
                    frame = self._pipe.process(raw, stamp)
                except Exception as exc:  # noqa: BLE001 - every failure becomes the driver's error
                    self._fail(f"{self._pipe.stage} step failed on frame {self.n_frames}: "
                               f"{type(exc).__name__}: {exc}")
                    return
                if frame is None:
                    continue
                with self._lock:
                    self._latest = frame
                    self.n_frames += 1
                    self._proc_ms.append((time.perf_counter() - t0) * 1e3)
                    self._proc_cpu_ms.append((time.thread_time() - c0) * 1e3)
                    self._stamps.append(stamp)
        except Exception as exc:  # noqa: BLE001 - a dying thread must leave an error behind
            self._fail(f"capture failed: {type(exc).__name__}: {exc}")
        finally:
            if self._running:
                self._fail("capture thread ended")

    # -------------------------------------------------------------------- API
    def latest(self) -> TactileFrame | None:
        """The newest frame; None only while the reference is being taken (within the startup
        timeout). Raises BackendError on any fault (kept: every later call raises it too)."""
        with self._lock:
            err, frame = self._error, self._latest
        now = self._clock()
        if err is None and frame is None and now - self._t_start > self._startup_timeout_s:
            self._fail(f"no frame within {self._startup_timeout_s:.1f} s of opening the camera")
        elif err is None and frame is not None and now - frame.stamp_s > self.max_age_s:
            self._fail(f"newest frame is {now - frame.stamp_s:.3f} s old (limit {self.max_age_s:.3f} s): "
                       "the camera stalled")
        with self._lock:
            err = self._error
        if err is not None:
            raise BackendError(f"GelSight {self.sensor} ({self.device!r}): {err}")
        return frame

    def wait_ready(self, timeout_s: float | None = None) -> TactileFrame:
        """Block until the first frame after the reference (raises BackendError on a fault)."""
        limit = self._startup_timeout_s if timeout_s is None else timeout_s
        t_end = time.monotonic() + limit
        while True:
            frame = self.latest()
            if frame is not None:
                return frame
            if time.monotonic() > t_end:
                self._fail(f"no frame within {limit:.1f} s of opening the camera")
            time.sleep(0.005)

    def stats(self) -> dict[str, float]:
        """Measured frame rate (Hz, from the grab stamps), processing time per frame (ms)."""
        with self._lock:
            st, pm, pc = np.array(self._stamps), np.array(self._proc_ms), np.array(self._proc_cpu_ms)
        rate = float((len(st) - 1) / (st[-1] - st[0])) if len(st) > 2 and st[-1] > st[0] else float("nan")
        return {"frames": float(self.n_frames), "fps_measured": rate, "fps_nominal": self.fps,
                "latency_nominal_s": self.latency_s,
                "processing_median_ms": float(np.median(pm)) if len(pm) else float("nan"),
                "processing_p90_ms": float(np.percentile(pm, 90)) if len(pm) else float("nan"),
                "processing_cpu_median_ms": float(np.median(pc)) if len(pc) else float("nan")}

    @property
    def reference(self) -> np.ndarray | None:
        """The no-contact reference image (240, 320, 3) float32, once taken."""
        return self._pipe.reference

    def close(self) -> None:
        self._running = False
        self._thread.join(timeout=1.0)
        self._cap.release()


# ---------------------------------------------------------------------------- hardware file
TACTILE_KEYS = {"devices", "calibration", "depth_model", "max_frame_age_s", "reference_frames",
                "border_fraction", "markers", "latency_s", "capture_size", "as_fast_as_possible"}


def tactile_drivers(section: dict[str, Any], config_path: Path, clock: Callable[[], float],
                    wait: bool = True) -> tuple[GelSightMiniDriver, GelSightMiniDriver]:
    """The two Minis of the hardware file's ``tactile:`` section (see docs/hardware.md).

    ``calibration`` (one file per device, relative to the hardware file) or the older
    ``depth_model: package.module:function`` is required. With ``wait`` each driver has
    taken its reference and delivered a first frame on return.
    """
    where = f"{config_path}: tactile"
    if not isinstance(section, dict):
        raise ConfigError(f"{where}: expected a mapping, got {type(section).__name__}")
    bad = set(section) - TACTILE_KEYS
    if bad:
        raise ConfigError(f"{where}: unknown key(s) {sorted(bad)}; valid: {', '.join(sorted(TACTILE_KEYS))}")
    devices = section.get("devices", [0, 1])
    if not isinstance(devices, (list, tuple)) or len(devices) != 2:
        raise ConfigError(f"{where}.devices: expected 2 devices (index tip, thumb tip), got {devices!r}")
    size = section.get("capture_size")
    if size is not None and (not isinstance(size, (list, tuple)) or len(size) != 2
                             or not all(isinstance(v, int) and v > 0 for v in size)):
        raise ConfigError(f"{where}.capture_size: expected [width, height] in pixels, got {size!r}")

    def num(key: str, default: float, kind: type = float) -> Any:
        v = section.get(key, default)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or (kind is int and v != int(v)):
            raise ConfigError(f"{where}.{key}: expected a number{' (integer)' if kind is int else ''}, "
                              f"got {v!r}")
        return kind(v)

    opts = dict(capture_size=tuple(size) if size else None,
                max_age_s=num("max_frame_age_s", DEFAULT_MAX_AGE_S),
                reference_frames=num("reference_frames", 10, int),
                border_fraction=num("border_fraction", DEFAULT_BORDER_FRACTION),
                markers=bool(section.get("markers", True)),
                latency_s=num("latency_s", NOMINAL_LATENCY_S),
                realtime=not bool(section.get("as_fast_as_possible", False)))
    models: list[Any]
    if "calibration" in section:
        cal = section["calibration"]
        cal = [cal] * 2 if isinstance(cal, str) else list(cal)
        if len(cal) != 2:
            raise ConfigError(f"{where}.calibration: expected one file per device, got {cal!r}")
        models = []
        for k, c in enumerate(cal):
            p = Path(c) if Path(c).is_absolute() else config_path.parent / c
            try:
                models.append(Calibration.load(p))
            except TactileError as exc:
                raise ConfigError(f"{where}.calibration[{k}]: {exc}") from None
    elif section.get("depth_model"):
        models = [_load_depth_model(section["depth_model"], f"{where}.depth_model")] * 2
    else:
        raise ConfigError(f"{where}.calibration is required: one file per device from "
                          "'routing gelsight calibrate' (see docs/hardware.md)")
    drivers: list[GelSightMiniDriver] = []
    try:
        for k, (dev, model) in enumerate(zip(devices, models, strict=True)):
            drivers.append(GelSightMiniDriver(k, dev, model, clock, **opts))
        if wait:
            for d in drivers:
                d.wait_ready()
    except RoutingError as exc:
        for d in drivers:
            d.close()
        if not drivers:
            raise
        released = ", ".join(f"GelSight {k} released" for k in range(len(drivers)))
        raise type(exc)(f"{exc}; undone: {released}") from None
    return drivers[0], drivers[1]
