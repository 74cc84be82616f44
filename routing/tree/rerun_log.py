"""``routing run --rerun FILE.rrd``: the run's streams in a Rerun recording (rerun-sdk).

Logged on the timeline ``sim_time`` (backend seconds) at the sample rate of the run:

- ``metrics/...``: the scalar read-outs of samples.jsonl (grip force in N, gripping angle
  target and measured in deg, tactile contact flag, in-hand angle estimate and truth in deg,
  grasp arc length in m) and ``joints/measured/<name>``, ``joints/command/<name>`` (rad;
  names :data:`JOINT_ENTITY_NAMES`);
- ``tactile/index``, ``tactile/thumb``: the two tactile depth images (colour-mapped,
  JPEG-compressed to keep the file small);
- ``scene/...`` (3-D, W, m): the robot (its MJCF through ``rerun.mjcf``, posed by the
  measured joints), the table, clamp and fixtures (static), the cable polyline from the
  ground truth, the fingertips' midpoint and its path.

Needs the ``rerun`` extra (``pip install 'dlo-routing[rerun]'``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from routing.backend import ROBOT_JOINT_NAMES, BackendBundle
from routing.errors import ConfigError


def rerun_available() -> bool:
    """True when rerun-sdk can be imported."""
    import importlib.util

    return importlib.util.find_spec("rerun") is not None


#: Entity names of the 14 joints: arm joint_1..6, then index_<motor> and thumb_<motor>.
JOINT_ENTITY_NAMES: tuple[str, ...] = (
    *ROBOT_JOINT_NAMES[:6], *(f"index_{n}" for n in ROBOT_JOINT_NAMES[6:10]),
    *(f"thumb_{n}" for n in ROBOT_JOINT_NAMES[10:14]))
#: Tactile read-outs older than this (s) are left out (as in the live status and the plots).
STALE_TACTILE_S = 0.25


class RerunLog:
    """A Rerun recording saved to ``path`` while the run goes (see the module docstring)."""

    def __init__(self, path: Path, name: str, bundle: BackendBundle) -> None:
        try:
            import rerun as rr
        except ImportError as exc:
            raise ConfigError("--rerun needs the rerun-sdk package: pip install "
                              "'dlo-routing[rerun]'") from exc
        self.rr = rr
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.rec = rr.RecordingStream(application_id="routing", recording_id=name)
        self.rec.save(str(self.path))
        self._path_w: list[list[float]] = []
        self._robot_joints: dict[str, Any] = {}
        #: why the robot model is not in the recording (None when it is)
        self.robot_note: str | None = None
        self._log_robot(bundle)
        self._log_static(bundle)

    def _log_robot(self, bundle: BackendBundle) -> None:
        """The robot's MJCF (``backend.robot_model_path()``) as 3-D geometry (rerun.mjcf),
        posed per sample by the measured joints; skipped with a note when it cannot be read."""
        try:
            from rerun.mjcf import MjcfTree

            path = Path(bundle.backend.robot_model_path())
            if not path.is_file():
                raise FileNotFoundError(f"no robot model at {path}")
            tree = MjcfTree.from_file_path(path, entity_path_prefix="scene/robot")
            tree.log_to_recording(self.rec)
            for name in ROBOT_JOINT_NAMES:
                joint = tree.get_joint_by_name(name)
                if joint is not None:
                    self._robot_joints[name] = joint
        except Exception as exc:  # noqa: BLE001 - the recording is useful without the robot
            self.robot_note = f"robot model not logged: {type(exc).__name__}: {exc}"

    def _log_static(self, bundle: BackendBundle) -> None:
        rr, rec = self.rr, self.rec
        rec.log("scene", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        layout = getattr(bundle.ground_truth, "layout", None)
        if layout is None:
            return
        lay = layout()
        fixtures = lay.get("fixtures", [])
        if fixtures:
            rec.log("scene/fixtures", rr.Points3D(
                [[*f["position_m"], 0.0] for f in fixtures], radii=0.008,
                labels=[f["name"] for f in fixtures], colors=[[230, 120, 30]]), static=True)
        clamp = lay.get("clamp")
        if clamp:
            rec.log("scene/clamp", rr.Points3D([[*clamp["position_m"], 0.0]], radii=0.01,
                                               labels=[clamp["name"]], colors=[[90, 90, 90]]),
                    static=True)
        table = lay.get("table")
        if table:
            (cx, cy), (sx, sy) = table["center_m"], table["size_m"]
            rec.log("scene/table", rr.Boxes3D(centers=[[cx, cy, -0.001]],
                                              half_sizes=[[sx / 2, sy / 2, 0.001]],
                                              colors=[[200, 200, 190]]), static=True)

    def log_sample(self, line: dict[str, Any], backend: Any, truth: Any,
                   cable_w: np.ndarray | None) -> None:
        """One sample of samples.jsonl, the tactile images and the 3-D scene at ``line['t_s']``."""
        rr, rec = self.rr, self.rec
        rec.set_time("sim_time", duration=float(line["t_s"]))
        scalars: dict[str, float] = {}
        for key in ("grip_force_n", "theta_target_deg", "theta_measured_deg"):
            if isinstance(line.get(key), (int, float)):
                scalars[key] = float(line[key])
        tac = line.get("tactile") or {}
        if tac.get("age_s", 0.0) > STALE_TACTILE_S:
            tac = {}  # the running skill does not use touch: an old estimate
        if "good_contact" in tac:
            scalars["tactile/good_contact"] = float(bool(tac["good_contact"]))
        for key in ("angle_deg", "tilt_deg", "offset_y_mm"):
            if isinstance(tac.get(key), (int, float)):
                scalars[f"tactile/{key}"] = float(tac[key])
        tr = line.get("truth") or {}
        for key in ("angle_deg", "tilt_deg", "offset_y_mm", "grasp_arc_length_m"):
            if isinstance(tr.get(key), (int, float)):
                scalars[f"truth/{key}"] = float(tr[key])
        if "cable_between_pads" in tr:
            scalars["truth/cable_between_pads"] = float(bool(tr["cable_between_pads"]))
        for key, value in scalars.items():
            rec.log(f"metrics/{key}", rr.Scalars(value))
        q_meas = line.get("q_measured_rad")
        if self._robot_joints and q_meas is not None and len(q_meas) == len(ROBOT_JOINT_NAMES):
            for name, entity, v in zip(ROBOT_JOINT_NAMES, JOINT_ENTITY_NAMES, q_meas, strict=True):
                joint = self._robot_joints.get(name)
                if joint is not None:
                    rec.log(f"scene/robot/joint_transforms/{entity}",
                            joint.compute_transform(float(v), clamp=False))
        for kind, key in (("measured", "q_measured_rad"), ("command", "q_command_rad")):
            q = line.get(key)
            if q is not None and len(q) == len(ROBOT_JOINT_NAMES):
                for name, v in zip(JOINT_ENTITY_NAMES, q, strict=True):
                    rec.log(f"joints/{kind}/{name}", rr.Scalars(float(v)))
        try:
            frames = backend.tactile()
        except Exception:  # noqa: BLE001 - a log must never end a run
            frames = ()
        if frames:
            from routing.tree.video import depth_rgb

            for f, label in zip(frames, ("index", "thumb"), strict=False):
                h, w = np.shape(f.depth)[:2]  # half size: the file stays small
                rec.log(f"tactile/{label}", rr.Image(depth_rgb(f.depth, (w // 2, h // 2)))
                        .compress(jpeg_quality=80))
        if cable_w is None and truth is not None:
            try:
                cable_w = np.asarray(truth.cable_vertices_w(), dtype=float)
            except Exception:  # noqa: BLE001
                cable_w = None
        if cable_w is not None:
            rec.log("scene/cable", rr.LineStrips3D([cable_w], radii=0.002,
                                                   colors=[[40, 110, 220]]))
        tip = line.get("tips_centre_w_m")
        if tip is not None:
            self._path_w.append([float(v) for v in tip])
            rec.log("scene/fingertips", rr.Points3D([tip], radii=0.006, colors=[[220, 40, 40]]))
            if len(self._path_w) > 1:
                rec.log("scene/fingertips_path", rr.LineStrips3D([self._path_w], radii=0.001,
                                                                 colors=[[220, 40, 40]]))

    def close(self) -> None:
        """Flush and close the file."""
        try:
            self.rec.flush(blocking=True)  # type: ignore[call-arg]  # not in every rerun
        except TypeError:
            self.rec.flush()
        disconnect = getattr(self.rec, "disconnect", None)
        if disconnect is not None:
            disconnect()
