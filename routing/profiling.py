"""Where an episode's wall time goes: named sections that the runner, the backend and the
controller report into, read by ``routing bench episode``.

The hooks are ``with profiling.section("ik"): ...`` around a piece of work. By default no
profiler is active and :func:`section` returns one shared do-nothing context manager (a
global lookup and an empty ``__enter__``/``__exit__``, well under a microsecond per hook),
so the hooks cost nothing measurable in a normal run. Inside ``with profiling.use(p):``
every section adds its *exclusive* wall time (its own time minus that of the sections
nested in it) to ``p.exclusive_s[name]``; the parts therefore never count a second twice,
and their sum is at most the wall time of the outermost sections.

A :class:`Profiler` records only between :meth:`Profiler.start` and :meth:`Profiler.stop`
(the runner calls them around its tick loop), so set-up and shut-down work outside the
measured window is not counted.

Section names used by the project (``routing bench episode`` reports them all):
``physics`` (mj_step), ``gelsight`` (tactile rendering), ``tactile`` (the estimator),
``ik`` (IK solves), ``force`` (eq. 2 grip targets, hand force), ``truth`` (the ground
truth's per-cycle metrics), ``backend`` (the rest of a backend step), ``tree`` (py_trees
ticking and the skills, minus the nested sections), ``logging`` (samples.jsonl, status
changes), ``runner`` (the rest of the tick loop).
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any, Literal

#: The section names, in report order.
SECTIONS = ("physics", "gelsight", "tactile", "ik", "force", "truth", "backend", "tree",
            "logging", "runner")


class _NullSection:
    """A context manager that does nothing (shared by every hook when not profiling)."""

    __slots__ = ()

    def __enter__(self) -> None:
        return None

    def __exit__(self, *exc: Any) -> Literal[False]:
        return False


_NULL_SECTION = _NullSection()


class NullProfiler:
    """The default: records nothing."""

    enabled = False

    def section(self, name: str) -> _NullSection:
        """The shared no-op context manager."""
        return _NULL_SECTION

    def start(self) -> None:
        """Nothing to start."""

    def stop(self) -> None:
        """Nothing to stop."""


class _Section:
    __slots__ = ("profiler", "name", "t0", "child_s")

    def __init__(self, profiler: Profiler, name: str) -> None:
        self.profiler = profiler
        self.name = name
        self.child_s = 0.0

    def __enter__(self) -> None:
        self.profiler._stack.append(self)
        self.t0 = time.perf_counter()

    def __exit__(self, *exc: Any) -> Literal[False]:
        elapsed = time.perf_counter() - self.t0
        p = self.profiler
        stack = p._stack
        stack.pop()
        if stack:
            stack[-1].child_s += elapsed
        if p.recording:
            p.exclusive_s[self.name] = p.exclusive_s.get(self.name, 0.0) + elapsed - self.child_s
            p.calls[self.name] = p.calls.get(self.name, 0) + 1
        return False


class Profiler:
    """Exclusive wall time (s) and call count per section name, recorded between
    :meth:`start` and :meth:`stop`."""

    enabled = True

    def __init__(self) -> None:
        self.exclusive_s: dict[str, float] = {}
        self.calls: dict[str, int] = {}
        self.recording = False
        self.window_s = 0.0
        #: CPU time (s) of the process in the window (less sensitive to other processes)
        self.window_cpu_s = 0.0
        self._t_start: float | None = None
        self._cpu_start = 0.0
        self._stack: list[_Section] = []

    def section(self, name: str) -> _Section:
        """A context manager that times its body as section ``name``."""
        return _Section(self, name)

    def start(self) -> None:
        """Forget what was recorded and start recording (the measured window opens)."""
        self.exclusive_s.clear()
        self.calls.clear()
        self.recording = True
        self._cpu_start = time.process_time()
        self._t_start = time.perf_counter()

    def stop(self) -> None:
        """Stop recording; ``window_s`` (``window_cpu_s``) is the wall (CPU) time (s) since
        :meth:`start`."""
        if self.recording and self._t_start is not None:
            self.window_s = time.perf_counter() - self._t_start
            self.window_cpu_s = time.process_time() - self._cpu_start
        self.recording = False

    def split_s(self) -> dict[str, float]:
        """Exclusive seconds per section: the known names first (0.0 when never entered),
        then any others."""
        out = {name: self.exclusive_s.get(name, 0.0) for name in SECTIONS}
        out.update({k: v for k, v in self.exclusive_s.items() if k not in out})
        return out


_ACTIVE: NullProfiler | Profiler = NullProfiler()


def active() -> NullProfiler | Profiler:
    """The profiler the hooks report into (a :class:`NullProfiler` unless :func:`use`)."""
    return _ACTIVE


def section(name: str) -> _NullSection | _Section:
    """``with section("ik"): ...``: time the body in the active profiler (no-op by default)."""
    return _ACTIVE.section(name)


@contextmanager
def use(profiler: Profiler) -> Iterator[Profiler]:
    """Make ``profiler`` the active one for the body (the previous one afterwards)."""
    global _ACTIVE
    before = _ACTIVE
    _ACTIVE = profiler
    try:
        yield profiler
    finally:
        _ACTIVE = before
