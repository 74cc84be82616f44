"""What a run records tick by tick: every node's status changes (``ticks.jsonl``), the errors
raised inside skills, each node's ticked time and tick count, and the last failed leaf.

:class:`TickRecorder` is fed by the runner's loop (:mod:`routing.tree.runner`) after every tick;
it writes one JSON line per status change (``t_s``, ``tick``, ``path``, ``old``, ``new``, the
logged blackboard keys, an ``error``, and the ``message`` a leaf ended SUCCESS or FAILURE with)
and gives the per-node statistics of ``result.json`` (with each leaf's last end ``message``).
"""

from __future__ import annotations

import json
from typing import Any, TextIO

import py_trees
from py_trees.common import Status

from routing.tree.criteria import _jsonable
from routing.tree.registry import Skill

Nodes = list[tuple[str, py_trees.behaviour.Behaviour]]


def status_name(s: Status | None) -> str:
    """py_trees status as text; None is "INVALID"."""
    return "INVALID" if s is None else s.name


def node_type(node: py_trees.behaviour.Behaviour) -> str:
    """The skill's name for a skill, else the py_trees class name."""
    if isinstance(node, Skill):
        return node.SPEC.name
    return type(node).__name__


class TickRecorder:
    """The record of one run's ticks over the built tree's ``nodes`` (path, node) in pre-order.

    ``period_s`` is the control period (s) each ticked node is charged; ``ticks_fh`` receives
    ``ticks.jsonl`` (None: no file); ``log_keys`` are the absolute blackboard keys copied into
    every line; skill errors are printed to ``log``.
    """

    def __init__(self, nodes: Nodes, period_s: float, ticks_fh: Any, log_keys: list[str],
                 log: TextIO) -> None:
        self.nodes = nodes
        self.period_s = period_s
        self.fh = ticks_fh
        self.log_keys = log_keys
        self.log = log
        #: errors of the run: {"path", "error", "t_s"[, "traceback"]}
        self.errors: list[dict[str, Any]] = []
        self.n_ticks = 0
        self.last_status: dict[int, Status] = {id(n): n.status for _, n in nodes}
        self.durations: dict[int, float] = {id(n): 0.0 for _, n in nodes}
        self.tick_counts: dict[int, int] = {id(n): 0 for _, n in nodes}
        #: the status each node ended with before the final stop (SUCCESS/FAILURE survive a stop)
        self.final_status: dict[int, str] = {}
        self.last_failed: list[str] = []
        #: each leaf's feedback message when it last ended (SUCCESS or FAILURE): why
        self.end_messages: dict[int, str] = {}

    def ticked(self, behaviours: list[py_trees.behaviour.Behaviour]) -> None:
        """One tick happened; ``behaviours`` are the nodes it ticked (charged one period each)."""
        self.n_ticks += 1
        for node in behaviours:
            key = id(node)
            if key in self.durations:
                self.durations[key] += self.period_s
                self.tick_counts[key] += 1

    def write_change(self, t_s: float, path: str, old: Status, new: Status,
                     extra: dict | None = None) -> None:
        if self.fh is None:
            return
        line: dict[str, Any] = {"t_s": round(t_s, 6), "tick": self.n_ticks, "path": path,
                                "old": status_name(old), "new": status_name(new)}
        if self.log_keys:
            bb = {}
            for key in self.log_keys:
                if py_trees.blackboard.Blackboard.exists(key):
                    bb[key] = _jsonable(py_trees.blackboard.Blackboard.get(key))
            line["blackboard"] = bb
        if extra:
            line.update(extra)
        self.fh.write(json.dumps(line) + "\n")

    def scan(self, t_s: float) -> dict[str, Any] | None:
        """Log the status changes since the last scan; return the first new node error, if any."""
        new_error = None
        for path, node in self.nodes:
            st = node.status
            key = id(node)
            if st is not self.last_status[key]:
                extra = None
                if isinstance(node, Skill) and node.error is not None:
                    err = {"path": path, "error": node.error, "t_s": round(t_s, 6),
                           "traceback": node.error_traceback}
                    self.errors.append(err)
                    node.error = None
                    extra = {"error": err["error"]}
                    print(f"routing run: error in {path}: {err['error']}", file=self.log)
                    new_error = new_error or err
                if st in (Status.SUCCESS, Status.FAILURE) and not node.children:
                    msg = node.feedback_message
                    if st is Status.FAILURE:
                        self.last_failed[:] = [f"{path}" + (f" ({msg})" if msg else "")]
                    if msg:
                        self.end_messages[key] = msg
                        extra = {**(extra or {}), "message": msg}
                self.write_change(t_s, path, self.last_status[key], st, extra)
                self.last_status[key] = st
        return new_error

    def freeze(self) -> None:
        """Keep every node's status now, before the runner stops what still runs."""
        self.final_status = {id(n): status_name(n.status) for _, n in self.nodes}

    def node_stats(self) -> dict[str, dict[str, Any]]:
        """``node_durations`` of result.json: ticked time (s), ticks, final status, type."""
        stats = {}
        for path, node in self.nodes:
            key = id(node)
            before = self.final_status.get(key, status_name(node.status))
            stats[path] = {"sim_s": round(self.durations[key], 6), "ticks": self.tick_counts[key],
                           "status": before, "type": node_type(node)}
            if before == "RUNNING":
                stats[path]["stopped"] = True  # still running at the end; stopped by the runner
            if key in self.end_messages:
                stats[path]["message"] = self.end_messages[key]
        return stats
