"""Sweeps: many episodes of a tree (or any task function) on a local process pool or Ray.

:func:`run_tasks` runs a list of :class:`Task` (a ``"module:function"`` name, its keyword
arguments and an output folder) on an engine and returns every task's result dict:

- ``local`` (default): ``workers`` long-lived worker processes (``spawn``) on this machine;
- ``ray``: one Ray task per episode (``ray.init()`` locally, or a running cluster by address;
  the optional extra ``.[ray]``).

Every finished task's result is written to ``OUT/result.json`` by the engine. A task whose
folder already holds a valid ``result.json`` is not run again (resume). A task that raises
is recorded as ``status: ERROR`` with the exception; a worker that dies (segfault,
``os._exit``) or exceeds ``wall_limit_s`` is recorded as ``ERROR`` / ``HUNG`` with the
reason, killed and replaced, and the sweep goes on. Ctrl-C stops the workers; the finished
results stay and :class:`SweepInterrupted` carries them.

:func:`run_sweep` is ``routing sweep``: the episodes ``seed0 .. seed0 + N - 1`` of a tree file
(``randomize:`` sampled per seed), each exactly ``routing run TREE --seed N`` (same backend
options), then ``summary.json``, ``summary.md`` and ``summary.png`` (success against the
randomized factors with Wilson 95 % intervals; written by :mod:`routing.sweep_summary`, whose
names this module re-exports). This module names no backend: the backend
name (and, for backends that are not in ``routing.backend.BACKEND_FACTORIES``, its factory's
``"module:function"``) comes from the caller. Documented in docs/experiments.md.
"""

from __future__ import annotations

import argparse
import importlib
import json
import multiprocessing as mp
import os
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from multiprocessing.connection import wait as mp_wait
from pathlib import Path
from typing import Any

from routing.composition import compose_worker, composer
from routing.errors import ConfigError, choices
from routing.sweep_summary import (  # noqa: F401 - re-exported: routing.sweep's public names
    Z95,
    failed_node,
    group_by_factors,
    json_default,
    summarize,
    summary_markdown,
    summary_png,
    wilson95,
    write_summary,
)

ENGINES = ("local", "ray")
#: Statuses that are not a finished episode (not written; the episode runs again on resume).
UNFINISHED = ("INTERRUPTED",)
#: Extra wall time a new local worker gets to start (spawn, imports) before its first task's
#: wall limit counts, s.
WORKER_START_S = 120.0


@dataclass
class Task:
    """One unit of work: ``fn`` ("module:function") called as ``fn(out_dir=..., **kwargs)``;
    it returns a JSON-able dict with at least ``status`` (and ``success``)."""

    key: str
    out_dir: Path
    fn: str
    kwargs: dict[str, Any] = field(default_factory=dict)


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`run_tasks`; ``results`` holds the finished tasks."""

    def __init__(self, results: dict[str, dict[str, Any]]):
        super().__init__("interrupted")
        self.results = results


# ---------------------------------------------------------------------------- running one task


def _resolve(fn: str) -> Callable[..., dict[str, Any]]:
    module, _, name = fn.partition(":")
    if not module or not name:
        raise ConfigError(f"task function {fn!r}: expected 'module:function'")
    return getattr(importlib.import_module(module), name)


def call_task(task: Task) -> dict[str, Any]:
    """Run ``task`` in this process; an exception becomes an ERROR result (never raised)."""
    t0 = time.perf_counter()
    try:
        Path(task.out_dir).mkdir(parents=True, exist_ok=True)
        result = dict(_resolve(task.fn)(out_dir=Path(task.out_dir), **task.kwargs))
    except KeyboardInterrupt:
        raise
    except BaseException as exc:  # noqa: BLE001 - one episode's failure must not end the sweep
        tb = traceback.format_exc(limit=6)
        result = {"status": "ERROR", "success": False,
                  "reason": f"{type(exc).__name__}: {exc}", "traceback": tb}
    result.setdefault("task_wall_s", round(time.perf_counter() - t0, 3))
    return result


def read_result(out_dir: Path) -> dict[str, Any] | None:
    """The finished result in ``out_dir/result.json``, or None (missing, unreadable,
    unfinished)."""
    p = Path(out_dir) / "result.json"
    try:
        r = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(r, dict) or "status" not in r or r["status"] in UNFINISHED:
        return None
    return r


def _write_result(task: Task, result: dict[str, Any]) -> None:
    out = Path(task.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tmp = out / "result.json.tmp"
    tmp.write_text(json.dumps(result, indent=2, default=json_default) + "\n", encoding="utf-8")
    os.replace(tmp, out / "result.json")


def _failed(reason: str, status: str = "ERROR") -> dict[str, Any]:
    return {"status": status, "success": False, "reason": reason}


# ---------------------------------------------------------------------------- local engine


def _worker_main(conn: Any, env: dict[str, str], composer_spec: str | None = None) -> None:
    """A local worker: run tasks sent on ``conn`` until it receives None. ``composer_spec`` wires
    the worker as the parent was (routing.composition)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C
    os.environ.update(env)
    compose_worker(composer_spec)
    while True:
        try:
            task = conn.recv()
        except EOFError:
            return
        if task is None:
            return
        try:  # imports are start-up, not episode time
            preload = getattr(_resolve(task.fn), "preload", None)
            if preload is not None:
                preload(**task.kwargs)
        except Exception:  # noqa: BLE001 - call_task reports the error
            pass
        conn.send(("started", task.key))  # the wall limit counts from here
        conn.send((task.key, call_task(task)))


class _Worker:
    def __init__(self, ctx: Any, env: dict[str, str]):
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_worker_main, args=(child, env, composer()), daemon=True)
        self.proc.start()
        child.close()
        self.task: Task | None = None
        self.t0 = 0.0
        self.started = False

    def stop(self, kill: bool = False) -> None:
        if self.proc.is_alive():
            if kill:
                self.proc.kill()
            else:
                self.proc.terminate()
        self.proc.join(5)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join(5)
        self.conn.close()


def _run_local(tasks: list[Task], workers: int, wall_limit_s: float | None,
               on_done: Callable[[Task, dict[str, Any]], None]) -> None:
    ctx = mp.get_context("spawn")
    env = {k: v for k, v in os.environ.items() if k.startswith(("ROUTING_", "MUJOCO_"))}
    pending = list(reversed(tasks))
    pool = [_Worker(ctx, env) for _ in range(min(workers, len(tasks)))]
    try:
        while pending or any(w.task is not None for w in pool):
            for w in pool:
                if w.task is None and pending:
                    w.task = pending.pop()
                    w.t0, w.started = time.perf_counter(), False
                    try:
                        w.conn.send(w.task)
                    except OSError:  # the idle worker died: the sentinel check replaces it
                        pass
            busy = [w for w in pool if w.task is not None]
            ready = mp_wait([w.conn for w in busy] + [w.proc.sentinel for w in busy], timeout=0.5)
            now = time.perf_counter()
            for i, w in enumerate(pool):
                if w.task is None:
                    continue
                task = w.task
                result = None
                key = None
                if w.conn in ready:
                    try:
                        key, result = w.conn.recv()
                    except (EOFError, OSError):
                        result = None
                    if key == "started":
                        w.t0, w.started = now, True
                        result = None
                if result is None and (w.proc.sentinel in ready or not w.proc.is_alive()):
                    w.proc.join(1)
                    result = _failed(f"worker process died (exit code {w.proc.exitcode}) while "
                                     f"running this episode")
                    result["task_wall_s"] = round(now - w.t0, 3)
                    w.stop()
                    pool[i] = _Worker(ctx, env)
                elif result is None and wall_limit_s is not None and now - w.t0 > (
                        wall_limit_s if w.started else wall_limit_s + WORKER_START_S):
                    result = _failed(f"hung: no result after the wall limit of {wall_limit_s:g} s "
                                     f"(worker killed)", "HUNG")
                    result["task_wall_s"] = round(now - w.t0, 3)
                    w.stop(kill=True)
                    pool[i] = _Worker(ctx, env)
                if result is not None:
                    w.task = None
                    on_done(task, result)
    finally:
        for w in pool:
            if w.task is None and w.proc.is_alive():
                try:
                    w.conn.send(None)
                except (OSError, BrokenPipeError):
                    pass
            w.stop()


# ---------------------------------------------------------------------------- ray engine


def _ray_call(task: Task, composer_spec: str | None = None) -> dict[str, Any]:
    compose_worker(composer_spec)
    return call_task(task)


def _run_ray(tasks: list[Task], workers: int, wall_limit_s: float | None,
             on_done: Callable[[Task, dict[str, Any]], None], address: str | None) -> None:
    try:
        import ray
    except ImportError as exc:
        raise ConfigError("--engine ray needs Ray: pip install '.[ray]' (the 'ray' extra)") from exc
    started = False
    if not ray.is_initialized():
        env = {k: v for k, v in os.environ.items() if k.startswith(("ROUTING_", "MUJOCO_"))}
        kwargs: dict[str, Any] = {"runtime_env": {"env_vars": env}, "log_to_driver": False,
                                  "include_dashboard": False}
        if address:
            ray.init(address=address, **kwargs)
        else:
            ray.init(num_cpus=workers, **kwargs)
        started = True
    remote = ray.remote(num_cpus=1, max_retries=0)(_ray_call)
    pending = list(reversed(tasks))
    running: dict[Any, tuple[Task, float]] = {}
    try:
        while pending or running:
            while pending and len(running) < workers:
                t = pending.pop()
                running[remote.remote(t, composer())] = (t, time.perf_counter())
            done, _ = ray.wait(list(running), num_returns=1, timeout=0.5)
            for ref in done:
                task, t0 = running.pop(ref)
                try:
                    result = ray.get(ref)
                except Exception as exc:  # noqa: BLE001 - worker crash, cancellation
                    result = _failed(f"worker failed: {type(exc).__name__}: "
                                     f"{str(exc).splitlines()[0] if str(exc) else ''}")
                    result["task_wall_s"] = round(time.perf_counter() - t0, 3)
                on_done(task, result)
            now = time.perf_counter()
            if wall_limit_s is not None:
                for ref, (task, t0) in list(running.items()):
                    if now - t0 > wall_limit_s:
                        ray.cancel(ref, force=True)
                        running.pop(ref)
                        result = _failed(f"hung: no result after the wall limit of "
                                         f"{wall_limit_s:g} s (Ray task cancelled)", "HUNG")
                        result["task_wall_s"] = round(now - t0, 3)
                        on_done(task, result)
    finally:
        for ref in running:
            ray.cancel(ref, force=True)
        if started:
            ray.shutdown()


# ---------------------------------------------------------------------------- the engine API


def run_tasks(tasks: Sequence[Task], *, workers: int = 1, engine: str = "local",
              wall_limit_s: float | None = None, ray_address: str | None = None,
              progress: Callable[[Task, dict[str, Any]], None] | None = None,
              retry_errors: bool = False) -> dict[str, dict[str, Any]]:
    """Run the tasks that have no result yet; return {key: result} of all of them.

    ``progress(task, result)`` is called in this process after each task (also for the
    results found on disk, before anything runs). See the module docstring.
    """
    if engine not in ENGINES:
        raise ConfigError(f"--engine: unknown engine {engine!r}; {choices(ENGINES)}")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ConfigError(f"--workers: {workers!r}; valid: an integer >= 1")
    if wall_limit_s is not None and not wall_limit_s > 0:
        raise ConfigError(f"wall limit {wall_limit_s!r}; valid: seconds > 0")
    keys = [t.key for t in tasks]
    if len(set(keys)) != len(keys):
        raise ConfigError("run_tasks: task keys must be unique")
    results: dict[str, dict[str, Any]] = {}
    todo: list[Task] = []
    for t in tasks:
        r = read_result(t.out_dir)
        if r is not None and not (retry_errors and r.get("status") in ("ERROR", "HUNG")):
            results[t.key] = r
            if progress:
                progress(t, r)
        else:
            todo.append(t)

    def on_done(task: Task, result: dict[str, Any]) -> None:
        if result.get("status") in UNFINISHED:
            return
        _write_result(task, result)
        results[task.key] = result
        if progress:
            progress(task, result)

    if todo:
        old_term = None
        if threading.current_thread() is threading.main_thread():
            # a terminated sweep stops its workers like Ctrl-C does (finished results stay)
            old_term = signal.signal(signal.SIGTERM, _term_as_interrupt)
        try:
            if engine == "local":
                _run_local(todo, workers, wall_limit_s, on_done)
            else:
                _run_ray(todo, workers, wall_limit_s, on_done, ray_address)
        except KeyboardInterrupt as exc:
            raise SweepInterrupted(results) from exc
        finally:
            if old_term is not None:
                signal.signal(signal.SIGTERM, old_term)
    return results


def _term_as_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


# ---------------------------------------------------------------------------- tree episodes


def tree_episode(out_dir: Path, tree: str, seed: int, backend: str = "sim",
                 backend_options: dict[str, Any] | None = None,
                 backend_factories: dict[str, str] | None = None,
                 max_time_s: float | None = None) -> dict[str, Any]:
    """One episode: ``routing run TREE --seed SEED --out OUT_DIR`` (with the same backend
    options, e.g. ``{"tactile": "placeholder"}`` for ``--tactile off``). The runner's log
    goes to ``OUT_DIR/run.log``. ``backend_factories`` registers extra backends by name
    (``{"name": "module:function"}``) in the worker."""
    from routing.backend import BACKEND_FACTORIES
    from routing.tree.loader import load_tree
    from routing.tree.runner import RunConfig, run_tree

    for name, factory in (backend_factories or {}).items():
        BACKEND_FACTORIES.setdefault(name, factory)
    tf = load_tree(tree, seed=int(seed))
    with open(Path(out_dir) / "run.log", "w", encoding="utf-8") as log:
        cfg = RunConfig(backend=backend, seed=int(seed), out_dir=Path(out_dir), log_stream=log,
                        max_time_s=max_time_s, backend_options=dict(backend_options or {}))
        return run_tree(tf, cfg)


def _preload_tree_episode(backend: str = "sim", backend_factories: dict[str, str] | None = None,
                          **_: Any) -> None:
    """Import what :func:`tree_episode` needs (the runner, the skills, the backend's module,
    named by its factory string)."""
    from routing.backend import BACKEND_FACTORIES
    from routing.tree import runner  # noqa: F401
    from routing.tree.registry import load_skills

    load_skills()
    for name, factory in (backend_factories or {}).items():
        BACKEND_FACTORIES.setdefault(name, factory)
    if backend in BACKEND_FACTORIES:
        importlib.import_module(BACKEND_FACTORIES[backend].split(":")[0])


tree_episode.preload = _preload_tree_episode  # type: ignore[attr-defined]


def episode_tasks(tree: str | Path, seeds: Sequence[int], out: Path, **kwargs: Any) -> list[Task]:
    """The tasks of :func:`tree_episode` for ``seeds``, in ``out/episodes/<seed>/``."""
    return [Task(str(s), Path(out) / "episodes" / str(s), "routing.sweep:tree_episode",
                 {"tree": str(tree), "seed": int(s), **kwargs}) for s in seeds]


# ---------------------------------------------------------------------------- the tree sweep


class Progress:
    """tqdm progress bar with ETA and the running success rate (silent without a tty
    when ``quiet``)."""

    def __init__(self, total: int, desc: str, quiet: bool = False):
        self.ok = 0
        self.n = 0
        self.bar = None
        if not quiet:
            try:
                from tqdm import tqdm

                self.bar = tqdm(total=total, desc=desc, unit="ep", dynamic_ncols=True,
                                file=sys.stderr)
            except ImportError:  # pragma: no cover - tqdm is a core dependency
                self.bar = None

    def __call__(self, task: Task, result: dict[str, Any]) -> None:
        self.n += 1
        self.ok += bool(result.get("success"))
        if self.bar is not None:
            self.bar.set_postfix_str(f"success {self.ok}/{self.n} "
                                     f"({100 * self.ok / self.n:.0f} %)", refresh=False)
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def run_sweep(tree: str | Path, episodes: int, out: Path, *, seed0: int = 0, workers: int = 1,
              engine: str = "local", ray_address: str | None = None, tactile: str = "on",
              backend: str = "sim", backend_factories: dict[str, str] | None = None,
              wall_limit_s: float | None = None, max_time_s: float | None = None,
              quiet: bool = False, retry_errors: bool = False) -> dict[str, Any]:
    """``routing sweep``: run the episodes, write the summary files, return summary.json's
    dict. The tree is validated first (nominal and episode ``seed0``), so bad input is one
    ConfigError before any worker starts. Ctrl-C writes the summary of the finished
    episodes and re-raises :class:`SweepInterrupted`."""
    from routing.tree.loader import load_tree

    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ConfigError(f"--episodes: {episodes!r}; valid: an integer >= 1")
    if isinstance(seed0, bool) or not isinstance(seed0, int) or seed0 < 0:
        raise ConfigError(f"--seed0: {seed0!r}; valid: an integer >= 0")
    if tactile not in ("on", "off"):
        raise ConfigError(f"--tactile: {tactile!r}; valid: on, off")
    if backend == "hardware":
        raise ConfigError("routing sweep runs simulated episodes; --backend hardware is not "
                          "allowed")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out: {out} exists and is not a folder")
    nominal = load_tree(tree)
    load_tree(tree, seed=seed0)
    options = {"tactile": "placeholder"} if tactile == "off" else {}
    seeds = list(range(seed0, seed0 + episodes))
    tasks = episode_tasks(tree, seeds, out, backend=backend, backend_options=options,
                          backend_factories=backend_factories or {}, max_time_s=max_time_s)
    if wall_limit_s is None:
        wall_limit_s = 120.0 + 20.0 * float(max_time_s or nominal.run.max_time_s)
    extra = {"seeds": [seeds[0], seeds[-1]], "engine": engine, "workers": workers,
             "tactile": tactile, "backend": backend, "wall_limit_s": wall_limit_s}
    bar = Progress(len(tasks), Path(tree).stem, quiet=quiet)
    t0 = time.perf_counter()
    try:
        results = run_tasks(tasks, workers=workers, engine=engine, wall_limit_s=wall_limit_s,
                            ray_address=ray_address, progress=bar, retry_errors=retry_errors)
    except SweepInterrupted as exc:
        bar.close()
        write_summary(out, summarize(str(tree), exc.results,
                                     _cumulative_wall(out, time.perf_counter() - t0),
                                     {**extra, "interrupted": True}))
        raise
    bar.close()
    s = summarize(str(tree), results, _cumulative_wall(out, time.perf_counter() - t0), extra)
    write_summary(out, s)
    return s


def _cumulative_wall(out: Path, wall_s: float) -> float:
    """Wall time of this call plus that of the earlier calls on ``out`` (resumed sweeps)."""
    try:
        before = json.loads((out / "summary.json").read_text(encoding="utf-8"))
        return float(before.get("wall_s") or 0.0) + wall_s
    except (OSError, ValueError, TypeError):
        return wall_s


# ---------------------------------------------------------------------------- CLI


def sweep_configure(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``routing sweep``."""
    parser.add_argument("tree", metavar="TREE", help="YAML tree file (with a randomize: section)")
    parser.add_argument("--episodes", type=int, required=True, help="number of episodes")
    parser.add_argument("--seed0", type=int, default=0, help="seed of the first episode (0)")
    parser.add_argument("--workers", type=int, default=1, help="parallel workers (1)")
    parser.add_argument("--engine", default="local", help="local (default) or ray")
    parser.add_argument("--ray-address", default=None, metavar="ADDR",
                        help="a running Ray cluster (default: start Ray locally)")
    parser.add_argument("--tactile", default="on",
                        help="on (default) or off: every skill without tactile estimates "
                             "(flat sensor frames: the paper's open-loop condition)")
    parser.add_argument("--out", type=Path, required=True, help="output folder (resumable)")
    parser.add_argument("--wall-limit", type=float, default=None, metavar="S",
                        help="per-episode wall-clock limit, s (default 120 + 20 x max_time_s)")
    parser.add_argument("--max-time", type=float, default=None, metavar="S",
                        help="per-episode limit in backend seconds (default: the tree's)")
    parser.add_argument("--retry-errors", action="store_true",
                        help="run again the episodes recorded as ERROR or HUNG")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def sweep_main(args: argparse.Namespace, backend: str = "sim",
               backend_factories: dict[str, str] | None = None) -> int:
    """Run the sweep and print the headline; exit 0 when every episode has a result (however
    many succeeded), 130 on Ctrl-C."""
    try:
        s = run_sweep(args.tree, args.episodes, args.out, seed0=args.seed0, workers=args.workers,
                      engine=args.engine, ray_address=args.ray_address, tactile=args.tactile,
                      backend=backend, backend_factories=backend_factories,
                      wall_limit_s=args.wall_limit, max_time_s=args.max_time, quiet=args.quiet,
                      retry_errors=args.retry_errors)
    except SweepInterrupted as exc:
        print(f"routing sweep: interrupted; {len(exc.results)} finished episode(s) kept, summary "
              f"in {args.out}/summary.json", file=sys.stderr)
        return 130
    lo, hi = s["wilson95"]
    print(f"{s['successes']}/{s['episodes']} episodes succeeded "
          f"({100 * (s['success_rate'] or 0):.0f} %, Wilson 95 % {100 * lo:.0f}-{100 * hi:.0f} %)"
          f" in {s['wall_s']:.1f} s wall; {args.out}/summary.md")
    for f in s["failures"][:10]:
        print(f"  seed {f['seed']}: {f['status']} at {f['node'] or '-'}: {f['reason']}")
    return 0
