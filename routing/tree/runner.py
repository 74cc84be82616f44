"""Run a loaded tree on a backend: one tick per control cycle, logs and a result.

:func:`run_tree` creates the backend (``routing.backend.create_backend``), calls every
node's ``setup(backend=...)``, then ticks the tree once per control cycle and calls
``backend.step()`` after each tick, until the root succeeds or fails, the backend time
exceeds the time limit, or Ctrl-C. An exception inside a skill becomes FAILURE of that
skill (path and error in the log and the result); with ``run.on_exception: stop`` (the
default) the run then ends. At every end the running nodes are stopped and
``backend.make_safe(policy)`` is called ("hold" after success, ``run.safe_policy``
otherwise); a run whose backend then reports a ``fault()`` (dead bus, watchdog) ends
FAILURE. Ground truth, where the backend has it, is used only here, for the metrics and
the ``success:`` criteria.

Outputs (with ``out_dir``): ``result.json``, ``ticks.jsonl`` (one line per node status
change) and ``samples.jsonl`` (the robot's and the sensors' state at ``sample_rate_hz``,
10 Hz of backend time by default: measured joints, the read-outs that producers offer in
:mod:`routing.telemetry` such as joint targets, grip force, gripping angle and the tactile
estimate, and the ground truth's ``sample()`` where the backend has one; the truth's cable
polyline once a second). With ``rerun`` the same streams, the tactile images and the 3-D
scene go to a Rerun recording. The per-tick cost is one visitor call per ticked node and
one status comparison per node; samples are read only at their rate.
"""

from __future__ import annotations

import json
import math
import shutil
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

import numpy as np
import py_trees
from py_trees.common import Status

from routing import profiling
from routing.backend import BackendBundle, create_backend
from routing.errors import BackendError, RoutingError
from routing.telemetry import telemetry_for
from routing.tree.criteria import _jsonable
from routing.tree.ir import TreeFile
from routing.tree.tick_recorder import TickRecorder
from routing.tree.tick_recorder import status_name as _status_name
from routing.tree.video import VideoWriter, with_tactile_inset

#: Seconds of backend time between two copies of the cable polyline in samples.jsonl.
CABLE_SAMPLE_EVERY_S = 1.0
#: A tactile estimate older than this (s) is not shown live (the running skill does not use touch).
STALE_TACTILE_S = 0.25


@dataclass
class RunConfig:
    """Options of one run (the CLI's ``routing run`` flags)."""

    backend: str = "sim"
    seed: int = 0
    out_dir: Path | None = None
    viewer: bool = False
    video: Path | None = None
    realtime: bool = False
    max_time_s: float | None = None  # overrides run.max_time_s of the file
    status_stream: TextIO | None = None  # live status line (only when it is a tty)
    log_stream: TextIO | None = None  # errors and warnings (default: stderr)
    hardware_config: Path | None = None  # --hardware-config (hardware backend only)
    video_fps: float = 30.0
    video_size: tuple[int, int] = (640, 480)
    camera: str | None = None  # --camera: a named camera of the scene (None: the backend's)
    video_tactile: bool = False  # --video-tactile: inset the two tactile images
    sample_rate_hz: float = 10.0  # samples.jsonl rate in backend time; 0: no samples
    rerun: Path | None = None  # --rerun FILE.rrd
    #: extra backend-factory options (e.g. {"tactile": "placeholder"} for ``--tactile off``);
    #: merged over the tree's own (``randomize:`` sensor factors). Not for hardware.
    backend_options: dict[str, Any] | None = None


class _TickVisitor(py_trees.visitors.VisitorBase):
    """Collects the nodes ticked in one tick."""

    def __init__(self) -> None:
        super().__init__(full=False)
        self.ticked: list[py_trees.behaviour.Behaviour] = []

    def initialise(self) -> None:
        self.ticked.clear()

    def run(self, behaviour: py_trees.behaviour.Behaviour) -> None:
        self.ticked.append(behaviour)


def _rounded(v: Any, digits: int = 6) -> Any:
    """``v`` made JSON-able with floats rounded to ``digits`` decimals (log lines stay short)."""
    if isinstance(v, float):
        return round(v, digits) if math.isfinite(v) else None
    if isinstance(v, dict):
        return {k: _rounded(x, digits) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_rounded(x, digits) for x in v]
    if isinstance(v, np.ndarray):
        return _rounded(v.tolist(), digits)
    if isinstance(v, (np.floating, np.integer, np.bool_)):
        return _rounded(v.item(), digits)
    return v


class _Sampler:
    """The per-tick log: samples.jsonl lines and Rerun streams at ``rate_hz`` of backend time."""

    def __init__(self, cfg: RunConfig, bundle: BackendBundle, fh: Any, rerun: Any) -> None:
        self.backend = bundle.backend
        self.truth = bundle.ground_truth
        self.telemetry = telemetry_for(self.backend)
        self.fh = fh
        self.rerun = rerun
        period = float(self.backend.control_period_s)
        rate = cfg.sample_rate_hz
        self.every = max(1, round(1.0 / (rate * period))) if rate and rate > 0 else 0
        self.cable_every = max(1, round(CABLE_SAMPLE_EVERY_S / period))
        self.last: dict[str, Any] = {}
        self.count = 0
        self._last_cable_tick: int | None = None
        self._truth_sample = getattr(self.truth, "sample", None)

    @property
    def active(self) -> bool:
        return self.every > 0 and (self.fh is not None or self.rerun is not None)

    def due(self, tick: int) -> bool:
        return self.every > 0 and tick % self.every == 0

    def read(self) -> dict[str, Any]:
        """The current read-outs (telemetry and truth), also kept in ``last``."""
        values = dict(self.telemetry.sample())
        if self._truth_sample is not None:
            try:
                values["truth"] = self._truth_sample()
            except Exception as exc:  # noqa: BLE001 - a log must never end a run
                values["truth"] = {"error": f"{type(exc).__name__}: {exc}"}
        self.last = values
        return values

    def write(self, t_s: float, tick: int, node: str, final: bool = False) -> None:
        """One sample: measured joints, read-outs, truth; the cable now and then."""
        if not self.active:
            return
        line: dict[str, Any] = {"t_s": t_s, "tick": tick, "node": node}
        try:
            line["q_measured_rad"] = self.backend.robot_q()
        except Exception as exc:  # noqa: BLE001
            line["q_measured_error"] = f"{type(exc).__name__}: {exc}"
        line.update(self.read())
        cable = None
        if self.truth is not None and (final or self._last_cable_tick is None
                                       or tick - self._last_cable_tick >= self.cable_every):
            try:
                cable = np.asarray(self.truth.cable_vertices_w(), dtype=float)
                line.setdefault("truth", {})["cable_w_m"] = _rounded(cable, 4)
                self._last_cable_tick = tick
            except Exception:  # noqa: BLE001
                cable = None
        if final:
            line["final"] = True
        self.count += 1
        if self.fh is not None:
            self.fh.write(json.dumps(_rounded(line)) + "\n")
        if self.rerun is not None:
            self.rerun.log_sample(line, self.backend, self.truth, cable)


def run_tree(tree_file: TreeFile, cfg: RunConfig) -> dict[str, Any]:
    """Run ``tree_file`` as described in the module docstring; return the result dict.

    Raises :class:`~routing.errors.RoutingError` only before the first tick (backend
    creation, video/viewer/Rerun not available); everything after ends in a result. The
    output files are opened only once those checks have passed.
    """
    log = cfg.log_stream or sys.stderr
    notes: list[str] = list(tree_file.notes)

    def note(msg: str) -> None:
        notes.append(msg)
        print(f"routing run: {msg}", file=log)

    # ---- backend
    scene = None
    if tree_file.scene_raw is not None:
        if cfg.backend == "hardware":
            note("warning: the scene: section is ignored on the hardware backend")
        elif tree_file.scene is not None:
            scene = tree_file.scene
        else:
            note("warning: scene: could not be parsed into a SceneConfig (routing.scene not "
                 "available); the backend uses its default scene")
    options: dict[str, Any] = {"seed": cfg.seed}
    if cfg.backend == "hardware":
        if cfg.hardware_config is not None:
            options["hardware_config"] = cfg.hardware_config
    else:  # hardware always runs in real time (its factory's default)
        options["scene"] = scene
        options["realtime"] = cfg.realtime
        options.update(getattr(tree_file, "backend_options", None) or {})
        options.update(cfg.backend_options or {})
    _say(cfg.status_stream, f"starting the {cfg.backend} backend ...")
    try:
        bundle: BackendBundle = create_backend(cfg.backend, **options)
    finally:
        _say(cfg.status_stream, "")
    backend = bundle.backend

    out_dir = cfg.out_dir
    files: list[Any] = []
    video: VideoWriter | None = None
    rerun = None
    # one BLAS thread: the numbers of a run do not depend on the machine's core count, the
    # number of sweep workers or the engine (local pool, Ray), so episodes are reproducible
    blas = _single_thread_blas()
    try:
        # ---- everything that can refuse to start, before any output file exists
        if cfg.viewer:
            launch = getattr(backend, "launch_viewer", None)
            if launch is None:
                raise BackendError(f"backend {cfg.backend!r} has no viewer (launch_viewer)")
            launch()
        render = None
        first = None
        if cfg.video is not None:
            render = _renderer(backend, cfg)
            first = render()  # raises BackendError when no GL or an unknown camera
        if cfg.rerun is not None:
            from routing.tree.rerun_log import RerunLog

            rerun = RerunLog(cfg.rerun, tree_file.name, bundle)
            if rerun.robot_note:
                note(rerun.robot_note)
        # ---- outputs
        ticks_fh = samples_fh = None
        if out_dir is not None:
            out_dir.mkdir(parents=True, exist_ok=True)
            ticks_fh = open(out_dir / "ticks.jsonl", "w", encoding="utf-8")  # noqa: SIM115
            files.append(ticks_fh)
            if cfg.sample_rate_hz and cfg.sample_rate_hz > 0:
                samples_fh = open(out_dir / "samples.jsonl", "w", encoding="utf-8")  # noqa: SIM115
                files.append(samples_fh)
        if first is not None and cfg.video is not None:
            video = VideoWriter(cfg.video, cfg.video_fps)
            if video.codec != "h264":
                note("warning: imageio-ffmpeg is not installed, so the video is OpenCV's mp4v, "
                     "which web browsers do not play; pip install 'dlo-routing[video]' for H.264")
            video.write(first)
        sampler = _Sampler(cfg, bundle, samples_fh, rerun)
        result = _loop(tree_file, cfg, bundle, ticks_fh, video, render, note, log, sampler)
    except BaseException:
        _close(bundle, files, video, rerun)
        blas.unregister()
        raise
    _close(bundle, files, video, rerun)
    blas.unregister()
    result["notes"] = notes
    if getattr(tree_file, "randomized", None) is not None:
        result["randomized"] = _jsonable(tree_file.randomized)
    if cfg.backend_options:
        result["backend_options"] = _jsonable(cfg.backend_options)
    if video is not None:
        result["video"] = {"path": str(cfg.video), "frames": video.frames, "fps": cfg.video_fps,
                           "codec": video.codec, "camera": cfg.camera,
                           "tactile_inset": cfg.video_tactile}
    if rerun is not None:
        result["rerun"] = {"path": str(cfg.rerun)}
    result["samples"] = {"rate_hz": cfg.sample_rate_hz, "lines": sampler.count,
                         "telemetry": sampler.telemetry.names()}
    layout = getattr(bundle.ground_truth, "layout", None)
    if layout is not None:
        try:
            result["layout"] = _jsonable(layout())
        except Exception as exc:  # noqa: BLE001
            notes.append(f"scene layout not available: {type(exc).__name__}: {exc}")
    if out_dir is not None:
        with open(out_dir / "result.json", "w", encoding="utf-8") as fh:
            json.dump(_jsonable(result), fh, indent=2, allow_nan=False)  # strict JSON
            fh.write("\n")
    return result


def _single_thread_blas() -> Any:
    """Limit the loaded BLAS libraries (numpy's, scipy's OpenBLAS) to one thread until
    ``.unregister()`` (threadpoolctl)."""
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1, user_api="blas")


def _renderer(backend: Any, cfg: RunConfig):
    """A function () -> RGB frame of the video (camera and tactile inset applied)."""
    render = getattr(backend, "render_rgb", None)
    if render is None:
        raise BackendError(f"backend {cfg.backend!r} cannot render video (no render_rgb)")
    w, h = cfg.video_size

    def frame() -> np.ndarray:
        img = render(w, h) if cfg.camera is None else render(w, h, camera=cfg.camera)
        return with_tactile_inset(img, backend) if cfg.video_tactile else img

    return frame


def _close(bundle: BackendBundle, files: list[Any], video: VideoWriter | None,
           rerun: Any = None) -> None:
    closers = [getattr(f, "close", None) for f in files]
    closers += [getattr(video, "close", None), getattr(rerun, "close", None),
                bundle.backend.close]
    for fn in closers:
        if fn is None:
            continue
        try:
            fn()
        except Exception as exc:  # noqa: BLE001 - closing must not hide the result
            warnings.warn(f"closing failed: {exc}", stacklevel=2)


def _running_leaf(nodes: list) -> str:
    return next((p for p, n in nodes if not n.children and n.status is Status.RUNNING), "-")


class _Episode:
    """One run's loop state: set the nodes up, tick until the run ends, finish (stop what
    runs, make the robot safe, check the backend's fault), then the result. The ticks are
    recorded by a :class:`TickRecorder`."""

    def __init__(self, tf: TreeFile, cfg: RunConfig, bundle: BackendBundle, ticks_fh: Any,
                 video: VideoWriter | None, render: Any, note: Any, log: TextIO,
                 sampler: _Sampler) -> None:
        self.tf, self.cfg, self.bundle, self.backend = tf, cfg, bundle, bundle.backend
        self.video, self.render, self.note, self.log, self.sampler = video, render, note, log, sampler
        py_trees.blackboard.Blackboard.clear()
        built = tf.build()
        tf.seed_blackboard()
        self.nodes, self.root = built.nodes, built.root
        self.max_time = cfg.max_time_s if cfg.max_time_s is not None else tf.run.max_time_s
        self.period = float(self.backend.control_period_s)
        self.rec = TickRecorder(self.nodes, self.period, ticks_fh, tf.run.log_blackboard, log)
        self.stream = cfg.status_stream
        self.live = self.stream is not None and getattr(self.stream, "isatty", lambda: False)()
        self.frame_every = max(1, round(1.0 / (cfg.video_fps * self.period))) if video is not None else 0
        self.t_start = self.backend.time_s()
        self.wall_start = time.perf_counter()
        self.status, self.reason = "RUNNING", ""
        self.tree = py_trees.trees.BehaviourTree(self.root)
        self.visitor = _TickVisitor()
        self.tree.visitors.append(self.visitor)
        self.last_print = 0.0
        self.setup_wall_s = 0.0
        self.sim_time = self.wall_time = 0.0
        self.policy = tf.run.safe_policy
        self.safe_error: str | None = None
        self.prof = profiling.active()

    def _fail(self, status: str, reason: str, path: str | None, error: str, t_s: float) -> None:
        self.status, self.reason = status, reason
        self.rec.errors.append({"path": path, "error": error, "t_s": t_s})

    def setup(self) -> None:
        """``setup(backend=...)`` of every node; the first failure ends the run (ERROR)."""
        if self.live:
            _print_status(self.stream, f"setting up {len(self.nodes)} nodes ...")
        for path, node in self.nodes:
            try:
                node.setup(backend=self.backend)
            except Exception as exc:  # noqa: BLE001
                self._fail("ERROR", f"setup of {path} failed: {type(exc).__name__}: {exc}", path,
                           f"{type(exc).__name__}: {exc}", 0.0)
                print(f"routing run: {self.reason}", file=self.log)
                break
        self.setup_wall_s = time.perf_counter() - self.wall_start
        self.wall_start = time.perf_counter()  # the real-time factor counts the ticking only
        self.prof = profiling.active()  # routing bench episode's split (a no-op otherwise)
        self.prof.start()
        if self.status == "RUNNING":
            self.sampler.write(0.0, 0, "-")

    def tick(self) -> None:
        """One control cycle: tick the tree, record it, step the backend, video and samples,
        then decide whether the run has ended."""
        backend, rec = self.backend, self.rec
        t_now = backend.time_s()
        prof = self.prof
        try:
            with prof.section("tree"):
                self.tree.tick()
        except Exception as exc:  # noqa: BLE001 - not inside a skill (guard, composite)
            self._fail("ERROR", f"exception while ticking: {type(exc).__name__}: {exc}", None,
                       f"{type(exc).__name__}: {exc}", round(t_now - self.t_start, 6))
            print(f"routing run: {self.reason}", file=self.log)
            return
        rec.ticked(self.visitor.ticked)
        with prof.section("logging"):
            err = rec.scan(t_now - self.t_start)
        if err is not None and self.tf.run.on_exception == "stop":
            self.status = "ERROR"
            self.reason = f"exception in {err['path']}: {err['error']}"
        try:
            with prof.section("backend"):
                backend.step()
        except Exception as exc:  # noqa: BLE001
            reason = f"backend step failed: {type(exc).__name__}: {exc}"
            self._fail("ERROR", reason, None, reason, round(t_now - self.t_start, 6))
            return
        if self.video is not None and rec.n_ticks % self.frame_every == 0:
            try:
                self.video.write(self.render())
            except RoutingError as exc:
                self.note(f"video stopped: {exc}")
                self.video = None
        if self.sampler.due(rec.n_ticks):
            with prof.section("logging"):
                self.sampler.write(backend.time_s() - self.t_start, rec.n_ticks,
                                   _running_leaf(self.nodes))
        if self.status != "RUNNING":
            return
        self._decide()
        if self.live and time.perf_counter() - self.last_print > 0.1:
            self._print_live()

    def _decide(self) -> None:
        if self.root.status is Status.SUCCESS:
            self.status, self.reason = "SUCCESS", "the root node succeeded"
        elif self.root.status is Status.FAILURE:
            failed = self.rec.last_failed
            self.status = "FAILURE"
            self.reason = "the root node failed" + (
                f"; last failed leaf: {failed[0]}" if failed else "")
        elif self.backend.time_s() - self.t_start >= self.max_time - 1e-9:
            self.status, self.reason = "TIMEOUT", f"time limit of {self.max_time:g} s reached"

    def _print_live(self) -> None:
        self.last_print = time.perf_counter()
        if not self.sampler.active or not self.sampler.last:
            self.sampler.read()
        _print_status(self.stream, status_line(self.backend.time_s() - self.t_start, self.max_time,
                                               self.last_print - self.wall_start,
                                               _status_name(self.root.status),
                                               _running_leaf(self.nodes), self.sampler.last))

    def finish(self) -> None:
        """Stop what still runs (terminate() hooks), leave the robot safe, check for a fault."""
        backend, rec, log = self.backend, self.rec, self.log
        self.sim_time = sim_time = backend.time_s() - self.t_start
        self.wall_time = time.perf_counter() - self.wall_start
        profiling.active().stop()
        rec.freeze()
        try:
            if self.root.status is Status.RUNNING:
                self.root.stop(Status.INVALID)
                rec.scan(sim_time)
        except Exception as exc:  # noqa: BLE001
            rec.errors.append({"path": None, "error": f"stopping the tree: {exc}",
                               "t_s": round(sim_time, 6)})
        self.policy = policy = "hold" if self.status == "SUCCESS" else self.tf.run.safe_policy
        try:
            backend.make_safe(policy)  # type: ignore[arg-type]  # validated: run.safe_policy
        except Exception as exc:  # noqa: BLE001
            self.safe_error = f"{type(exc).__name__}: {exc}"
            print(f"routing run: make_safe({policy!r}) failed: {self.safe_error}", file=log)
        fault = _backend_fault(backend)
        if fault is not None:  # a dead bus or a tripped watchdog can never end in SUCCESS
            self._fail("FAILURE", f"hardware fault: {fault}", None, f"hardware fault: {fault}",
                       round(sim_time, 6))
            print(f"routing run: {self.reason}", file=log)
        try:
            self.sampler.write(sim_time, rec.n_ticks, "-", final=True)
        except Exception as exc:  # noqa: BLE001
            print(f"routing run: the last sample failed: {type(exc).__name__}: {exc}", file=log)
        if self.live and self.stream is not None:
            self.stream.write("\r\033[K")
            self.stream.flush()

    def result(self) -> dict[str, Any]:
        """result.json's content: status, reason, times, metrics and criteria, node statistics."""
        tf, cfg, bundle = self.tf, self.cfg, self.bundle
        metrics = None
        if bundle.ground_truth is not None:
            try:
                metrics = _jsonable(bundle.ground_truth.metrics())
            except Exception as exc:  # noqa: BLE001
                self.note(f"ground-truth metrics failed: {type(exc).__name__}: {exc}")
        criteria = []
        success = self.status == "SUCCESS"
        reason = self.reason
        if tf.success:
            if metrics is None:
                self.note("success: criteria not evaluated (this backend has no ground truth)")
            else:
                criteria = [c.evaluate(metrics) for c in tf.success]
                failed = [c for c in criteria if not c["passed"]]
                if success and failed:
                    success = False
                    reason += "; success criteria failed: " + "; ".join(
                        criterion_text(c) for c in failed)
        sim_time, wall_time = self.sim_time, self.wall_time
        return {
            "tree": str(tf.path),
            "tree_name": tf.name,
            "backend": cfg.backend,
            "success": success,
            "status": self.status,
            "reason": reason,
            "seed": cfg.seed,
            "sim_time_s": round(sim_time, 6),
            "wall_time_s": round(wall_time, 6),
            "realtime_factor": round(sim_time / wall_time, 3) if wall_time > 0 else None,
            "setup_wall_s": round(self.setup_wall_s, 6),
            "ticks": self.rec.n_ticks,
            "control_period_s": self.period,
            "max_time_s": self.max_time,
            "safe_policy": self.policy,
            "make_safe_error": self.safe_error,
            "errors": [{k: v for k, v in e.items() if k != "traceback"} for e in self.rec.errors],
            "node_durations": self.rec.node_stats(),
            "metrics": metrics,
            "criteria": criteria,
            "backend_info": _jsonable(bundle.info),
        }


def _loop(tf: TreeFile, cfg: RunConfig, bundle: BackendBundle, ticks_fh: Any,
          video: VideoWriter | None, render: Any, note: Any, log: TextIO,
          sampler: _Sampler) -> dict[str, Any]:
    """Set up, tick until the run ends (or Ctrl-C), finish; return the result."""
    run = _Episode(tf, cfg, bundle, ticks_fh, video, render, note, log, sampler)
    try:
        run.setup()
        while run.status == "RUNNING":
            run.tick()
    except KeyboardInterrupt:
        run.status, run.reason = "INTERRUPTED", "interrupted by the user (Ctrl-C)"
    finally:
        run.finish()
    return run.result()


def _backend_fault(backend: Any) -> str | None:
    ask = getattr(backend, "fault", None)  # Backend.fault(); absent on duck-typed test doubles
    if ask is None:
        return None
    try:
        return ask()
    except Exception as exc:  # noqa: BLE001 - asking must not hide the result
        return f"the backend's fault() failed: {type(exc).__name__}: {exc}"


def criterion_text(c: dict[str, Any]) -> str:
    """One criterion's outcome in words: ``metric op value (actual ...)`` and its note."""
    text = f"{c['metric']} {c['op']} {c['value']!r} (actual {c['actual']!r})"
    return text + (f": {c['note']}" if c.get("note") else "")


def status_line(sim_s: float, max_s: float, wall_s: float, root_status: str, leaf: str,
                values: dict[str, Any]) -> str:
    """The live status: backend time of the limit, real-time factor, root status, running
    leaf, and the key read-outs when present (grip force, gripping angle, tactile contact,
    whether the cable is between the pads in the ground truth)."""
    rtf = sim_s / wall_s if wall_s > 0 else 0.0
    parts = [f"[sim {sim_s:6.2f}/{max_s:g} s | {rtf:4.1f}x real time] {root_status:8s} {leaf}"]
    if "grip_force_n" in values:
        parts.append(f"F {values['grip_force_n']:.2f} N")
    if "theta_measured_deg" in values:
        parts.append(f"theta {values['theta_measured_deg']:5.1f} deg")
    tac = values.get("tactile")
    if isinstance(tac, dict) and tac.get("age_s", 0.0) <= STALE_TACTILE_S:
        if tac.get("good_contact"):
            parts.append(f"contact ok, angle {tac.get('angle_deg', float('nan')):+.1f} deg")
        else:
            parts.append(f"contact none ({sum(tac.get('n_points', [0, 0]))} pts)")
    truth = values.get("truth")
    if isinstance(truth, dict) and "cable_between_pads" in truth:
        parts.append("cable between pads" if truth["cable_between_pads"] else "cable NOT held")
    return " | ".join(parts)


def _say(stream: TextIO | None, line: str) -> None:
    """Show ``line`` as the status line on a terminal (clear it with ""); else nothing."""
    if stream is not None and getattr(stream, "isatty", lambda: False)():
        if line:
            _print_status(stream, line)
        else:
            stream.write("\r\033[K")
            stream.flush()


def _print_status(stream: TextIO | None, line: str) -> None:
    if stream is None:
        return
    width = shutil.get_terminal_size((120, 20)).columns - 1
    stream.write("\r\033[K" + (line if len(line) <= width else line[:max(width - 1, 10)] + "~"))
    stream.flush()


def summary_text(result: dict[str, Any]) -> str:
    """The final summary printed by ``routing run``."""
    lines = [
        f"{'SUCCESS' if result['success'] else 'FAILED'}: {result['status']} - {result['reason']}",
        f"  sim {result['sim_time_s']:.2f} s, wall {result['wall_time_s']:.2f} s, "
        f"real-time factor {result['realtime_factor']}, {result['ticks']} ticks, "
        f"seed {result['seed']}",
    ]
    for c in result.get("criteria", []):
        mark = "ok  " if c["passed"] else "FAIL"
        lines.append(f"  [{mark}] {c['metric']} {c['op']} {c['value']!r} "
                     f"(actual {c['actual']!r}){' - ' + c['note'] if c.get('note') else ''}")
    for e in result.get("errors", []):
        lines.append(f"  error in {e['path']}: {e['error']}")
    return "\n".join(lines)
