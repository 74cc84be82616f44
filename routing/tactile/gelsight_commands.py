"""CLI commands ``routing gelsight calibrate``, ``routing gelsight record`` and ``routing bench gelsight``."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from routing.errors import RoutingError, TactileError
from routing.tactile.gelsight_mini import (
    DEFAULT_BORDER_FRACTION,
    MiniPipeline,
    VideoSource,
    crop_resize,
)
from routing.tactile.io import write_depth_png
from routing.tactile.photometric import Calibration, calibrate, reference_image

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
REFERENCE_STEMS = ("reference", "ref", "blank", "frame0")
BUDGET_MS = 40.0          # the frame period at 25 frames/s
TARGET_CPU_MS = 20.0      # "well under the frame period": half of it, CPU time (shared machine)


# ---------------------------------------------------------------------------- calibrate
def _read_image(path: Path, border_fraction: float) -> np.ndarray:
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise TactileError(f"{path}: not a readable image")
    return crop_resize(img, border_fraction)


def calibrate_folder(frames_dir: Path, ball_radius_mm: float, reference: Path | None = None,
                     border_fraction: float = DEFAULT_BORDER_FRACTION) -> tuple[Calibration, dict[str, Any]]:
    """Calibration from a folder of ball-press images (any size; cropped like the camera).

    The reference is ``reference`` if given, else the folder's ``reference.*`` / ``ref.*`` /
    ``blank.*`` / ``frame0.*`` image, else the per-pixel median of all images (presses at
    different places leave most pixels untouched in most images).
    """
    frames_dir = Path(frames_dir)
    if not frames_dir.is_dir():
        raise TactileError(f"{frames_dir}: not a directory (expected ball-press images)")
    files = sorted(p for p in frames_dir.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    ref_file = reference
    if ref_file is None:
        ref_file = next((p for p in files if p.stem.lower() in REFERENCE_STEMS), None)
    presses = [p for p in files if p != ref_file]
    if not presses:
        raise TactileError(f"{frames_dir}: no press images ({', '.join(IMAGE_SUFFIXES)}) found")
    imgs = [_read_image(p, border_fraction) for p in presses]
    if ref_file is not None:
        ref = reference_image([_read_image(Path(ref_file), border_fraction)])
        ref_what = str(ref_file)
    else:
        if len(imgs) < 3:
            raise TactileError(f"{frames_dir}: give a no-contact image (--reference or reference.png): "
                               "a median reference needs at least 3 press images")
        ref = reference_image(imgs)
        ref_what = f"median of {len(imgs)} images"
    cal, found = calibrate(imgs, ref, ball_radius_mm, names=[str(p) for p in presses])
    report = {"reference": ref_what, "ball_radius_mm": ball_radius_mm, "fit_rmse": cal.fit_rmse,
              "presses": [{"file": p.name, "found": f is not None,
                           **({"centre_px": [round(v, 2) for v in f.centre_px],
                               "contact_radius_mm": round(f.radius_mm, 4),
                               "press_mm": round(f.press_mm, 4)} if f is not None else {})}
                          for p, f in zip(presses, found, strict=True)]}
    return cal, report


def calibrate_configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--ball-radius-mm", type=float, required=True, metavar="R",
                        help="radius of the calibration ball, mm")
    parser.add_argument("--frames", type=Path, required=True, metavar="DIR",
                        help="folder of press images (a ball pressed at different places)")
    parser.add_argument("--out", type=Path, required=True, metavar="CALIB.npz", help="calibration file")
    parser.add_argument("--reference", type=Path, metavar="FILE",
                        help="no-contact image (default: DIR/reference.* or the median of the images)")
    parser.add_argument("--border-fraction", type=float, default=DEFAULT_BORDER_FRACTION,
                        help="fraction of each side cropped from raw frames (default 1/7)")


def calibrate_main(args: argparse.Namespace) -> int:
    cal, report = calibrate_folder(args.frames, args.ball_radius_mm, args.reference, args.border_fraction)
    cal.save(args.out)
    for p in report["presses"]:
        if p["found"]:
            print(f"  {p['file']}: ball at column {p['centre_px'][0]:.1f}, row {p['centre_px'][1]:.1f}, "
                  f"contact radius {p['contact_radius_mm']:.3f} mm, pressed {p['press_mm']:.3f} mm")
        else:
            print(f"  {p['file']}: no ball press found (skipped)")
    print(f"{cal.n_presses} presses, gradient fit RMSE {cal.fit_rmse:.4f}, reference: "
          f"{report['reference']} -> {args.out}")
    return 0


# ---------------------------------------------------------------------------- record
def nominal_pose_1_in_0(gap_mm: float) -> np.ndarray:
    """Sensor 1 facing sensor 0 across ``gap_mm`` (x and z flipped), as the recordings' pose."""
    pose = np.diag([-1.0, 1.0, -1.0, 1.0])
    pose[2, 3] = gap_mm * 1e-3
    return pose


def record(devices: list[str], calibrations: list[Path], out: Path, frames: int = 150,
           realtime: bool = True, gap_mm: float = 5.0, border_fraction: float = DEFAULT_BORDER_FRACTION,
           reference_frames: int = 10, overwrite: bool = False) -> dict[str, Any]:
    """Record ``frames`` frame pairs from one or two Minis (or video files) in the shared format.

    With one device, sensor 1 is written as a flat (zero) image without markers. The pose of
    sensor 1 in sensor 0 is the nominal facing pose at ``gap_mm`` (the hand FK is not read).
    Stops at the end of a file; raises when a source fails before the reference is taken.
    """
    if not 1 <= len(devices) <= 2:
        raise TactileError(f"--device given {len(devices)} times: expected 1 or 2 (index tip, thumb tip)")
    if len(calibrations) == 1:
        calibrations = calibrations * len(devices)
    if len(calibrations) != len(devices):
        raise TactileError(f"{len(calibrations)} --calibration files for {len(devices)} devices")
    out = Path(out)
    if out.exists() and any(out.iterdir()) and not overwrite:
        raise TactileError(f"{out}: exists and is not empty (use --overwrite)")
    if frames < 1:
        raise TactileError(f"--frames {frames}: expected >= 1")
    pipes = [MiniPipeline(k, Calibration.load(c), border_fraction, reference_frames)
             for k, c in enumerate(calibrations)]
    sources = [VideoSource(d, realtime=realtime) for d in devices]
    for k in (0, 1):
        for sub in ("depth_img", "marker_pos", "marker_pos_init"):
            folder = out / f"tactile_{k}_{sub}"
            folder.mkdir(parents=True, exist_ok=True)
            for f in list(folder.glob("*.png")) + list(folder.glob("*.npy")):
                f.unlink()
    t0 = time.monotonic()
    stamps: list[float] = []
    cpu_ms: list[float] = []
    end = None
    try:
        while len(stamps) < frames:
            got = []
            for src, pipe in zip(sources, pipes, strict=True):
                if not src.grab():
                    end = f"{src.device}: end of the video file" if src.is_file else \
                        f"{src.device}: the camera stopped delivering frames"
                    break
                stamp = time.monotonic() - t0
                raw = src.retrieve()
                if raw is None:
                    end = f"{src.device}: frame could not be decoded"
                    break
                c0 = time.thread_time()
                got.append(pipe.process(raw, stamp))
                cpu_ms.append((time.thread_time() - c0) * 1e3)
            if end is not None:
                break
            ready = [g for g in got if g is not None]
            if len(ready) < len(got):  # a pipeline still collects its reference frames
                continue
            i = len(stamps)
            for k in (0, 1):
                if k < len(ready):
                    fr = ready[k]
                    depth, mp, mi = fr.depth, fr.marker_px, fr.marker_init_px
                else:
                    depth, mp, mi = np.zeros_like(ready[0].depth), np.zeros((0, 2)), np.zeros((0, 2))
                write_depth_png(out / f"tactile_{k}_depth_img" / f"{i}.png", depth)
                np.save(out / f"tactile_{k}_marker_pos" / f"{i}.npy", np.asarray(mp, float).ravel())
                np.save(out / f"tactile_{k}_marker_pos_init" / f"{i}.npy", np.asarray(mi, float).ravel())
            stamps.append(ready[0].stamp_s)
    finally:
        for s in sources:
            s.release()
    if not stamps:
        raise TactileError(f"no frame recorded ({end or 'no source'}; the first {reference_frames} "
                           "frames of each device make the reference)")
    n = len(stamps)
    np.savez(out / "frames.npz", timestamp=np.array(stamps),
             tactile_1_pose_in_tactile_0=np.repeat(nominal_pose_1_in_0(gap_mm)[None], n, axis=0),
             arm_joint_pos=np.full((n, 6), np.nan), hand_curr_joint_pos=np.full((n, 16), np.nan),
             hand_target_joint_pos=np.full((n, 16), np.nan))
    info = {"frames": n, "devices": [str(d) for d in devices], "stopped": end, "gap_mm": gap_mm,
            "fps_measured": float((n - 1) / (stamps[-1] - stamps[0])) if n > 2 and stamps[-1] > stamps[0]
            else None, "cpu_ms_per_frame_median": float(np.median(cpu_ms))}
    (out / "sequence.json").write_text(json.dumps(info, indent=2) + "\n")
    return info


def record_configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--device", action="append", required=True, metavar="D",
                        help="camera index, /dev/videoN or video file; give twice for sensor 0 and 1")
    parser.add_argument("--calibration", action="append", required=True, type=Path, metavar="CALIB.npz",
                        help="calibration file (once for both, or once per device)")
    parser.add_argument("--out", type=Path, required=True, metavar="SEQ_DIR", help="sequence folder")
    parser.add_argument("--frames", type=int, default=150, help="frame pairs to record (default 150)")
    parser.add_argument("--gap-mm", type=float, default=5.0,
                        help="gel gap of the nominal pose of sensor 1 in sensor 0 (default 5 mm)")
    parser.add_argument("--as-fast-as-possible", action="store_true",
                        help="video files: decode as fast as possible instead of at their frame rate")
    parser.add_argument("--reference-frames", type=int, default=10,
                        help="first frames of each device averaged into the no-contact reference")
    parser.add_argument("--border-fraction", type=float, default=DEFAULT_BORDER_FRACTION)
    parser.add_argument("--overwrite", action="store_true", help="replace the frames of an earlier recording")


def record_main(args: argparse.Namespace) -> int:
    info = record(args.device, args.calibration, args.out, frames=args.frames,
                  realtime=not args.as_fast_as_possible, gap_mm=args.gap_mm,
                  border_fraction=args.border_fraction, reference_frames=args.reference_frames,
                  overwrite=args.overwrite)
    rate = f"{info['fps_measured']:.1f} frames/s" if info["fps_measured"] else "rate n/a"
    stop = f" (stopped: {info['stopped']})" if info["stopped"] else ""
    print(f"{info['frames']} frame pairs, {rate}, {info['cpu_ms_per_frame_median']:.1f} ms CPU per frame "
          f"-> {args.out}{stop}")
    return 0


# ---------------------------------------------------------------------------- bench
def bench(frames: int = 100, raw_size: tuple[int, int] = (820, 616), seed: int = 0) -> dict[str, Any]:
    """Per-frame cost (ms) of MJPG decode + crop/resize + depth + markers on synthetic frames.

    Frames: a calibrated synthetic sensor (:mod:`routing.tactile.shading`) pressed by a cable
    at varying angles, upscaled into a raw frame of ``raw_size`` (width, height) with the Mini's
    border, JPEG-encoded at quality 90 (what an MJPG camera delivers).
    """
    from routing.tactile import shading as sh

    if frames < 1:
        raise RoutingError(f"--frames {frames}: expected >= 1")
    rng = np.random.default_rng(seed)
    mk = sh.marker_grid_px(jitter_px=1.5, rng=rng)
    flat = np.zeros((240, 320), np.float32)
    refs = [sh.render_rgb(flat, markers_px=mk, rng=rng) for _ in range(10)]
    presses = [sh.render_rgb(sh.ball_depth((rng.uniform(70, 250), rng.uniform(60, 180)), 2.0,
                                           rng.uniform(0.4, 0.9)), markers_px=mk, rng=rng) for _ in range(8)]
    cal, _ = calibrate(presses, reference_image(refs), 2.0)
    w, h = raw_size
    bf = DEFAULT_BORDER_FRACTION
    inner = (w - 2 * round(w * bf), h - 2 * round(h * bf))

    def raw(img: np.ndarray) -> bytes:
        big = cv2.resize(img, inner, interpolation=cv2.INTER_LINEAR)
        full = cv2.copyMakeBorder(big, round(h * bf), round(h * bf), round(w * bf), round(w * bf),
                                  cv2.BORDER_CONSTANT, value=(20, 20, 20))
        return cv2.imencode(".jpg", full, [cv2.IMWRITE_JPEG_QUALITY, 90])[1].tobytes()

    jpgs = [raw(r) for r in refs]
    for i in range(min(frames, 25)):
        dep = sh.cylinder_depth(-40 + 80 * i / 25, 0.5, 2.5, 0.3)
        jpgs.append(raw(sh.render_rgb(dep, markers_px=sh.shift_markers(mk, dep, (1.0, 0.5)), rng=rng)))
    pipe = MiniPipeline(0, cal, bf, reference_frames=10)
    stages: dict[str, list[float]] = {"decode": [], "crop": [], "depth": [], "markers": []}
    total, total_cpu = [], []
    from routing.tactile.markers import detect_markers

    for j in range(10 + frames):
        buf = np.frombuffer(jpgs[j if j < 10 else 10 + (j - 10) % (len(jpgs) - 10)], np.uint8)
        c0, t0 = time.thread_time(), time.perf_counter()
        img = cv2.imdecode(buf, cv2.IMREAD_COLOR)
        if img is None:
            raise TactileError(f"bench frame {j}: the JPEG could not be decoded")
        t1 = time.perf_counter()
        if j < 10:
            pipe.process(img, 0.0)
            continue
        small = crop_resize(img, bf)
        t2 = time.perf_counter()
        if pipe.depth_fn is None or pipe.tracker is None:
            raise TactileError("bench: the pipeline has no reference after 10 frames")
        pipe.depth_fn(small)
        t3 = time.perf_counter()
        pipe.tracker.update(detect_markers(small))
        t4 = time.perf_counter()
        total_cpu.append((time.thread_time() - c0) * 1e3)
        total.append((t4 - t0) * 1e3)
        for k, v in zip(stages, (t1 - t0, t2 - t1, t3 - t2, t4 - t3), strict=True):
            stages[k].append(v * 1e3)
    t = np.array(total)
    return {"frames": frames, "raw_size": list(raw_size), "median_ms": float(np.median(t)),
            "p90_ms": float(np.percentile(t, 90)), "cpu_median_ms": float(np.median(total_cpu)),
            "budget_ms": BUDGET_MS, "stage_median_ms": {k: float(np.median(v)) for k, v in stages.items()}}


def bench_configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--frames", type=int, default=100, help="timed frames (default 100)")
    parser.add_argument("--raw-size", type=int, nargs=2, default=(820, 616), metavar=("W", "H"),
                        help="raw camera frame size before the crop (default 820 616)")
    parser.add_argument("--json", type=Path, metavar="FILE", help="also write the numbers as JSON")


def bench_main(args: argparse.Namespace) -> int:
    r = bench(args.frames, tuple(args.raw_size))
    met = r["cpu_median_ms"] <= TARGET_CPU_MS
    print(f"GelSight Mini pipeline on {r['frames']} frames ({r['raw_size'][0]} x {r['raw_size'][1]} MJPG): "
          f"median {r['median_ms']:.2f} ms, p90 {r['p90_ms']:.2f} ms wall, CPU median "
          f"{r['cpu_median_ms']:.2f} ms per frame (frame period {BUDGET_MS:.0f} ms; target CPU median "
          f"<= {TARGET_CPU_MS:.0f} ms: {'met' if met else 'NOT met'})")
    print("  stage medians: " + ", ".join(f"{k} {v:.2f} ms" for k, v in r["stage_median_ms"].items()))
    if args.json:
        args.json.write_text(json.dumps(r, indent=2) + "\n")
    return 0 if met else 1
