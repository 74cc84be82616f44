"""Reading a GelSight sequence folder in the shared format (see the shared README).

Layout: ``tactile_{0,1}_depth_img/{i}.png`` (uint16, depth = (value - 10000) / 1000),
optional ``tactile_{0,1}_marker_pos/{i}.npy`` and ``tactile_{0,1}_marker_pos_init/{i}.npy``
(marker pixels, column, row), ``frames.npz`` with ``tactile_1_pose_in_tactile_0`` (N, 4, 4)
and optionally ``timestamp`` (N,), and optionally ``reference_estimates.jsonl``.
Every error names the file and what was expected.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from routing.errors import TactileError

PNG_OFFSET = 10000.0
PNG_SCALE = 1000.0
POSE_KEY = "tactile_1_pose_in_tactile_0"


def read_depth_png(path: Path, shape: tuple[int, int] | None = None) -> np.ndarray:
    """Depth image (float32, sensor depth units) from a uint16 PNG: (value - 10000) / 1000."""
    path = Path(path)
    if not path.is_file():
        raise TactileError(f"{path}: file not found (expected a uint16 depth PNG)")
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise TactileError(f"{path}: not a readable PNG image")
    if img.dtype != np.uint16 or img.ndim != 2:
        raise TactileError(f"{path}: {img.dtype} image of shape {img.shape}; expected a single-channel "
                           "uint16 PNG (value = depth * 1000 + 10000)")
    if shape is not None and img.shape != tuple(shape):
        raise TactileError(f"{path}: shape {img.shape}, expected {tuple(shape)}")
    return ((img.astype(np.float32) - PNG_OFFSET) / PNG_SCALE).astype(np.float32)


def write_depth_png(path: Path, depth: np.ndarray) -> None:
    """Write a depth image (depth units) as uint16 PNG, value = depth * 1000 + 10000 (clipped)."""
    v = np.clip(np.round(np.asarray(depth, dtype=np.float64) * PNG_SCALE + PNG_OFFSET), 0, 65535)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), v.astype(np.uint16)):
        raise TactileError(f"{path}: could not write the PNG")


def _read_markers(path: Path) -> np.ndarray:
    if not path.is_file():
        raise TactileError(f"{path}: file not found (expected an .npy of marker pixels)")
    try:
        a = np.load(path, allow_pickle=False)
    except (ValueError, OSError) as exc:
        raise TactileError(f"{path}: not a numeric .npy array ({exc})") from exc
    if a.dtype.kind not in "fiu" or a.size % 2:
        raise TactileError(f"{path}: expected an even number of marker coordinates, got {a.dtype} {a.shape}")
    return a.astype(float).reshape(-1, 2)


@dataclass(frozen=True)
class SequenceFrame:
    """One frame pair of a sequence; markers are (now, at rest) pairs or None."""

    index: int
    depth0: np.ndarray
    depth1: np.ndarray
    pose_1_in_0: np.ndarray
    markers0: tuple[np.ndarray, np.ndarray] | None
    markers1: tuple[np.ndarray, np.ndarray] | None


class Sequence:
    """A sequence folder; frames are read lazily by :meth:`frame`."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        if not self.root.is_dir():
            raise TactileError(f"{self.root}: not a directory (expected a sequence folder with "
                               "tactile_0_depth_img/, tactile_1_depth_img/ and frames.npz)")
        for sub in ("tactile_0_depth_img", "tactile_1_depth_img"):
            if not (self.root / sub).is_dir():
                raise TactileError(f"{self.root / sub}: folder not found (sequence layout: "
                                   "tactile_{0,1}_depth_img/{i}.png, frames.npz)")
        npz = self.root / "frames.npz"
        if not npz.is_file():
            raise TactileError(f"{npz}: file not found (needs the key {POSE_KEY!r})")
        try:
            with np.load(npz, allow_pickle=False) as data:
                if POSE_KEY not in data.files:
                    raise TactileError(f"{npz}: key {POSE_KEY!r} missing; "
                                       f"keys: {', '.join(sorted(data.files))}")
                poses = np.asarray(data[POSE_KEY], dtype=float)
                stamps = np.asarray(data["timestamp"], dtype=float) if "timestamp" in data.files else None
        except (ValueError, OSError, zipfile.BadZipFile) as exc:
            raise TactileError(f"{npz}: not a readable .npz file ({exc})") from exc
        if poses.ndim != 3 or poses.shape[1:] != (4, 4):
            raise TactileError(f"{npz}: {POSE_KEY} has shape {poses.shape}, expected (N, 4, 4)")
        self.poses = poses
        self.timestamps = stamps
        self.n_frames = poses.shape[0]
        self.has_markers = all((self.root / f"tactile_{k}_marker_pos{s}").is_dir()
                               for k in (0, 1) for s in ("", "_init"))

    def __len__(self) -> int:
        return self.n_frames

    def depth_path(self, sensor: int, index: int) -> Path:
        """Path of frame ``index`` of ``sensor``'s depth image."""
        return self.root / f"tactile_{sensor}_depth_img" / f"{index}.png"

    def frame(self, index: int, shape: tuple[int, int] | None = None, markers: bool = True) -> SequenceFrame:
        """Read frame ``index``; raises TactileError naming a missing or bad file."""
        if not 0 <= index < self.n_frames:
            raise TactileError(f"frame {index} out of range 0..{self.n_frames - 1} of {self.root}")
        d0 = read_depth_png(self.depth_path(0, index), shape)
        d1 = read_depth_png(self.depth_path(1, index), shape)
        m: list[tuple[np.ndarray, np.ndarray] | None] = [None, None]
        if markers and self.has_markers:
            for k in (0, 1):
                now = _read_markers(self.root / f"tactile_{k}_marker_pos" / f"{index}.npy")
                init = _read_markers(self.root / f"tactile_{k}_marker_pos_init" / f"{index}.npy")
                m[k] = (now, init)
        return SequenceFrame(index=index, depth0=d0, depth1=d1, pose_1_in_0=self.poses[index].copy(),
                             markers0=m[0], markers1=m[1])

    def reference(self) -> list[dict[str, Any]] | None:
        """The rows of ``reference_estimates.jsonl`` by frame, or None when absent."""
        path = self.root / "reference_estimates.jsonl"
        return read_jsonl(path) if path.is_file() else None


def read_jsonl(path: Path) -> list[dict[str, Any]]:
    """Rows of a JSON-lines file; errors name the file and line."""
    rows = []
    with open(path, encoding="utf-8") as fh:
        for lineno, line in enumerate(fh, 1):
            if not line.strip():
                continue
            try:
                row = json.loads(line)
            except json.JSONDecodeError as exc:
                raise TactileError(f"{path}:{lineno}: not valid JSON ({exc.msg})") from exc
            if not isinstance(row, dict):
                raise TactileError(f"{path}:{lineno}: expected a JSON object per line")
            rows.append(row)
    return rows
