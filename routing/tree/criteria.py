"""Success criteria of a tree file: ``metric OP value`` on the ground truth's metrics
(the ``success:`` section, docs/trees.md), and the comparisons shared with guards."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from routing.tree.yamlsafe import Mark


def _jsonable(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (np.floating, np.integer, np.bool_)):
        return v.item()
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    if v is None or isinstance(v, (bool, int, float, str)):
        return v
    to_dict = getattr(v, "to_dict", None)  # records on the blackboard (e.g. a held grasp)
    if callable(to_dict):
        return _jsonable(to_dict())
    return repr(v)


def _metric_lookup(metrics: Any, dotted: str) -> tuple[Any, bool]:
    cur = metrics
    for part in dotted.split("."):
        if isinstance(cur, dict) and part in cur:
            cur = cur[part]
        elif isinstance(cur, (list, tuple)) and part.isdigit() and int(part) < len(cur):
            cur = cur[int(part)]
        else:
            return None, False
    return cur, True


def _metric_names(metrics: Any, prefix: str = "") -> list[str]:
    if not isinstance(metrics, dict):
        return [prefix[:-1]] if prefix else []
    out: list[str] = []
    for k, v in metrics.items():
        if isinstance(v, dict):
            out += _metric_names(v, f"{prefix}{k}.")
        else:
            out.append(f"{prefix}{k}")
    return out


def _kind_of(v: Any) -> str:
    if v is None:
        return "no value (null)"
    if isinstance(v, bool):
        return "a true/false value"
    if isinstance(v, (int, float)):
        return "a number"
    if isinstance(v, str):
        return "a text"
    if isinstance(v, (list, tuple)):
        return "a list"
    if isinstance(v, dict):
        return "a mapping"
    return f"a {type(v).__name__}"


def _uncomparable(metric: str, actual: Any, op: str, value: Any) -> str:
    """Why ``metric op value`` cannot be decided, in words (for result.json and the summary)."""
    if actual is None:
        return (f"{metric} has no value in this run (the backend reports null when what it "
                f"measures never happened), so '{metric} {op} {value!r}' does not hold")
    if op in ("contains", "excludes"):
        return (f"'{op}' needs a list metric, but {metric} is {_kind_of(actual)} "
                f"({actual!r})")
    return (f"{metric} is {_kind_of(actual)} ({actual!r}) and cannot be compared with "
            f"{_kind_of(value)} ({value!r}) by '{op}'")


def _compare(a: Any, op: str, b: Any) -> bool:
    if op == "==":
        return a == b
    if op == "!=":
        return a != b
    if op == "<":
        return a < b
    if op == "<=":
        return a <= b
    if op == ">":
        return a > b
    if op == ">=":
        return a >= b
    if op == "contains":
        return b in a
    if op == "excludes":
        return b not in a
    if op == "truthy":
        return bool(a)
    if op == "falsy":
        return not bool(a)
    raise TypeError(f"unknown comparison {op!r}")


@dataclass(frozen=True)
class Criterion:
    """A success criterion on a ground-truth metric: ``metric OP value``."""

    metric: str
    op: str
    value: Any
    mark: Mark

    def evaluate(self, metrics: dict[str, Any]) -> dict[str, Any]:
        """Return {metric, op, value, actual, passed, note}."""
        actual, found = _metric_lookup(metrics, self.metric)
        out = {"metric": self.metric, "op": self.op, "value": self.value, "actual": None,
               "passed": False}
        if not found:
            out["note"] = f"metric not reported by the backend; available: " \
                          f"{', '.join(_metric_names(metrics)) or '(none)'}"
            return out
        out["actual"] = _jsonable(actual)
        try:
            out["passed"] = bool(_compare(actual, self.op, self.value))
        except TypeError:
            out["note"] = _uncomparable(self.metric, actual, self.op, self.value)
        return out

    def __str__(self) -> str:
        return f"{self.metric} {self.op} {self.value!r}"
