"""The intermediate representation of a tree file: validated nodes (:class:`IRNode`), run
options and the loaded file (:class:`TreeFile`), made by :mod:`routing.tree.parser` and
turned into py_trees by :mod:`routing.tree.builder`."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import py_trees

from routing.tree.criteria import (
    Criterion,
)
from routing.tree.yamlsafe import Mark


@dataclass
class IRNode:
    """One validated node. ``path`` is '/'-joined names from the root ("/main/grasp")."""

    keyword: str
    name: str
    path: str
    mark: Mark
    namespace: str
    children: list[IRNode] = field(default_factory=list)
    args: dict[str, Any] = field(default_factory=dict)
    skill: str | None = None
    params: dict[str, Any] = field(default_factory=dict)
    ports: dict[str, str] = field(default_factory=dict)  # port -> absolute blackboard key
    source: str = ""
    include_id: str | None = None  # for the root of an included subtree
    include_ports: dict[str, str] = field(default_factory=dict)  # local -> absolute key

    def iterate(self):
        """This node and all below it, pre-order (iterative: no recursion limit)."""
        stack = [self]
        while stack:
            n = stack.pop()
            yield n
            stack.extend(reversed(n.children))


@dataclass
class RunOptions:
    max_time_s: float = 120.0
    safe_policy: str = "hold"
    on_exception: str = "stop"
    log_blackboard: list[str] = field(default_factory=list)  # absolute keys


@dataclass
class BuiltTree:
    """A py_trees tree and the path of every node."""

    root: py_trees.behaviour.Behaviour
    paths: dict[int, str]  # id(node) -> path
    nodes: list[tuple[str, py_trees.behaviour.Behaviour]]


@dataclass
class TreeFile:
    """A loaded and validated tree file."""

    path: Path
    name: str
    root: IRNode
    scene: Any = None  # routing.scene.SceneConfig, when routing.scene is available
    scene_raw: dict[str, Any] | None = None
    success: list[Criterion] = field(default_factory=list)
    run: RunOptions = field(default_factory=RunOptions)
    blackboard_init: dict[str, Any] = field(default_factory=dict)  # absolute key -> value
    notes: list[str] = field(default_factory=list)
    files: list[Path] = field(default_factory=list)
    #: randomize: record of this episode (routing.tree.randomize.randomize_document), or None
    randomized: dict[str, Any] | None = None
    #: backend options the episode needs (from randomize:, e.g. tactile_noise_scale)
    backend_options: dict[str, Any] = field(default_factory=dict)

    def build(self) -> BuiltTree:
        """Make the py_trees tree (fresh behaviour instances every call)."""
        paths: dict[int, str] = {}
        nodes: list[tuple[str, py_trees.behaviour.Behaviour]] = []
        from routing.tree.builder import build_nodes

        root = build_nodes(self.root, paths, nodes)
        return BuiltTree(root, paths, nodes)

    def seed_blackboard(self) -> None:
        """Write the ``blackboard:`` initial values to the py_trees blackboard."""
        for key, value in self.blackboard_init.items():
            py_trees.blackboard.Blackboard.set(key, value)
