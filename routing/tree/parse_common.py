"""What the YAML-to-IR parser's parts share: limits, name patterns, error helpers and the
loading context (:class:`_Ctx`)."""

from __future__ import annotations

import difflib
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from routing.errors import ConfigError, choices
from routing.tree.ir import IRNode
from routing.tree.registry import Param
from routing.tree.yamlsafe import Mark, YMap, YNode, YSeq, bool_hint, cut

NAME_RE = re.compile(r"^[A-Za-z0-9_\-]+$")
KEY_RE = re.compile(r"^\{([A-Za-z_][A-Za-z0-9_]*)\}$")
LOG_KEY_RE = re.compile(r"^\{(/?[A-Za-z_][A-Za-z0-9_]*(?:/[A-Za-z0-9_\-]+)*)\}$")
REF_RE = re.compile(r"^\$(\{)?([A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z0-9_\-]+)*)(\})?$")
#: Deepest chain of includes (file A includes B includes C ...).
MAX_INCLUDE_DEPTH = 16
#: Most nodes in a tree after expanding every include.
MAX_TREE_NODES = 20_000
#: Deepest nesting of nodes (root = 1), across includes; real trees are under 20 deep.
MAX_TREE_DEPTH = 100
#: Most different files one tree may read.
MAX_INCLUDED_FILES = 200
#: The project's own tree folder: includes may always read it.
PROJECT_TREES = Path(__file__).resolve().parents[2] / "trees"


#: Longest message a validation error may have (long values are cut before this).
MAX_MESSAGE_CHARS = 2_000


def _err(mark: Mark | str, msg: str) -> ConfigError:
    text = f"{mark}: {msg}"
    if len(text) > MAX_MESSAGE_CHARS:
        text = text[: MAX_MESSAGE_CHARS - 40] + f"... ({len(text)} characters cut)"
    return ConfigError(text)


class IncludeChainError(ConfigError):
    """A ConfigError inside an included file; ``chain`` holds the include marks from the
    file the user gave down to the file with the error."""

    def __init__(self, message: str, chain: list[str]):
        super().__init__(message)
        self.message = message
        self.chain = chain

    def __str__(self) -> str:
        return f"{self.message}\n  include chain: " + " -> ".join(self.chain)


def _suggest(word: str, valid: list[str] | tuple[str, ...]) -> str:
    if len(word) > 200:
        return f"; {choices(valid)}"
    close = difflib.get_close_matches(word, list(valid), n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return f"{hint}; {choices(valid)}"


def _expect_map(node: YNode, what: str) -> YMap:
    if not isinstance(node, YMap):
        raise _err(node.mark, f"{what} must be a mapping, got {_describe(node)}")
    return node


def _describe(node: YNode) -> str:
    if isinstance(node, YMap):
        return "a mapping"
    if isinstance(node, YSeq):
        return "a list"
    return cut(node.value) + bool_hint(node)


def _check_keys(m: YMap, allowed: dict[str, str] | tuple[str, ...] | list[str], what: str) -> None:
    valid = list(allowed)
    for key in m.value:
        if key not in valid:
            raise _err(m.key_mark(key), f"unknown key {cut(key)} in {what}{_suggest(key, valid)}")


def _scalar_from_text(text: str) -> Any:
    """A guard literal: YAML-like scalar (true/false/null/number/string)."""
    t = text.strip()
    low = t.lower()
    if low in ("true", "false"):
        return low == "true"
    if low in ("null", "none", "~"):
        return None
    try:
        return int(t)
    except ValueError:
        pass
    try:
        return float(t)
    except ValueError:
        pass
    if len(t) >= 2 and t[0] == t[-1] and t[0] in "'\"":
        return t[1:-1]
    return t


@dataclass
class _Ctx:
    file: Path
    display: str
    data: dict[str, Any]
    params: dict[str, Any]
    namespace: str  # "/" or "/left/"
    remap: dict[str, str]  # local key -> absolute key
    stack: tuple[Path, ...]
    path_prefix: str  # "" for root


def _check_finite(value: Any, mark: Mark, what: str) -> None:
    """ConfigError when a number in ``value`` (nested lists/dicts too) is NaN or infinite."""
    stack = [value]
    while stack:
        v = stack.pop()
        if isinstance(v, float) and not math.isfinite(v):
            raise _err(mark, f"{what}: {v!r} is not a finite number")
        if isinstance(v, dict):
            stack.extend(v.values())
        elif isinstance(v, (list, tuple)):
            stack.extend(v)


def _bb_value(v: Any) -> Any:
    """Initial blackboard values: number lists -> float arrays, pose mappings -> 4x4."""
    if isinstance(v, dict) and "position_m" in v:
        return Param("pose", "pose").coerce(v, "blackboard value")
    if isinstance(v, list) and v and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
        return np.asarray(v, dtype=float)
    if isinstance(v, list) and v and all(isinstance(x, list) for x in v):
        try:
            return np.asarray(v, dtype=float)
        except (TypeError, ValueError):
            return v
    return v


def _rename(ir: IRNode, new: str, parent_path: str) -> None:
    old = ir.path
    ir.name = new
    for n in ir.iterate():
        n.path = f"{parent_path}/{new}" + n.path[len(old):]
