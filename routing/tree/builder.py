"""IR to py_trees: one py_trees node per :class:`routing.tree.ir.IRNode` (py_trees' own
composites and decorators, the runtime nodes and the registered skills)."""

from __future__ import annotations

import json
from typing import TYPE_CHECKING, Any

import py_trees
from py_trees.common import OneShotPolicy, ParallelPolicy

from routing.errors import ConfigError
from routing.tree.criteria import _jsonable
from routing.tree.nodes import Guard, SimTimeout
from routing.tree.registry import Skill, get_skill

if TYPE_CHECKING:
    from routing.tree.ir import IRNode

_STATUS_DECORATORS: dict[str, Any] = {
    "inverter": py_trees.decorators.Inverter,
    "success_is_failure": py_trees.decorators.SuccessIsFailure,
    "failure_is_success": py_trees.decorators.FailureIsSuccess,
    "success_is_running": py_trees.decorators.SuccessIsRunning,
    "failure_is_running": py_trees.decorators.FailureIsRunning,
    "running_is_success": py_trees.decorators.RunningIsSuccess,
    "running_is_failure": py_trees.decorators.RunningIsFailure,
    "pass_through": py_trees.decorators.PassThrough,
}


def build_nodes(root: IRNode, paths: dict[int, str],
           nodes: list[tuple[str, py_trees.behaviour.Behaviour]]) -> py_trees.behaviour.Behaviour:
    """Build the py_trees tree of ``root``; fill ``paths`` and ``nodes`` (pre-order).
    Iterative (children first), so the depth of the tree is not limited by Python's stack."""
    order = list(root.iterate())  # pre-order
    slot = {id(ir): i for i, ir in enumerate(order)}
    nodes.extend((ir.path, None) for ir in order)  # type: ignore[misc]  # filled below
    built: dict[int, py_trees.behaviour.Behaviour] = {}
    for ir in reversed(order):  # every child comes after its parent in pre-order
        node = _make(ir, [built.pop(id(c)) for c in ir.children])
        built[id(ir)] = node
        paths[id(node)] = ir.path
        nodes[slot[id(ir)]] = (ir.path, node)
    return built[id(root)]


def _make(ir: IRNode, children: list[py_trees.behaviour.Behaviour]) -> py_trees.behaviour.Behaviour:
    """The py_trees node of ``ir`` with the already built ``children``."""
    kw = ir.keyword
    node: py_trees.behaviour.Behaviour
    if kw == "sequence":
        node = py_trees.composites.Sequence(ir.name, memory=ir.args["memory"], children=children)
    elif kw in ("selector", "fallback"):
        node = py_trees.composites.Selector(ir.name, memory=ir.args["memory"], children=children)
    elif kw == "parallel":
        policy = ParallelPolicy.SuccessOnAll() if ir.args["policy"] == "all" \
            else ParallelPolicy.SuccessOnOne()
        node = py_trees.composites.Parallel(ir.name, policy=policy, children=children)
    elif kw == "retry":
        node = py_trees.decorators.Retry(ir.name, children[0], num_failures=ir.args["n"])
    elif kw == "repeat":
        node = py_trees.decorators.Repeat(ir.name, children[0], num_success=ir.args["n"])
    elif kw == "timeout":
        node = SimTimeout(ir.name, children[0], duration=ir.args["s"])
    elif kw == "one_shot":
        pol = OneShotPolicy.ON_COMPLETION if ir.args["policy"] == "on_completion" \
            else OneShotPolicy.ON_SUCCESSFUL_COMPLETION
        node = py_trees.decorators.OneShot(ir.name, children[0], policy=pol)
    elif kw == "guard" and ir.args.get("condition_skill"):
        node = py_trees.composites.Sequence(ir.name, memory=False, children=children)
    elif kw == "guard":
        node = Guard(ir.name, children[0], key=ir.args["key"], op=ir.args["op"],
                     value=json.dumps(ir.args["value"]))
        node.setup_ports({}, subtree_namespace=ir.namespace)
    elif kw in _STATUS_DECORATORS:
        node = _STATUS_DECORATORS[kw](ir.name, children[0])
    elif kw == "skill":
        cls = get_skill(ir.skill or "")
        assert cls is not None
        skill: Skill = cls(name=ir.name, **ir.params)
        skill.setup_ports(dict(ir.ports), subtree_namespace=ir.namespace)
        node = skill
    else:  # pragma: no cover - validated
        raise ConfigError(f"{ir.mark}: cannot build {kw!r}")
    return node


def _signature(ir: IRNode) -> tuple:
    args = {k: v for k, v in ir.args.items() if k != "explicit_name"}
    return (ir.keyword, ir.skill, ir.namespace, len(ir.children) > 0, repr(sorted(args.items())),
            repr(sorted((k, _jsonable(v)) for k, v in ir.params.items())),
            repr(sorted(ir.ports.items())))


def check_buildable(root: IRNode) -> None:
    """Make one py_trees node of every distinct kind of node in the tree (children stand-ins)."""
    seen: set[tuple] = set()
    for ir in root.iterate():
        sig = _signature(ir)
        if sig in seen:
            continue
        seen.add(sig)
        children = [py_trees.behaviours.Success(f"child_{i}") for i in range(len(ir.children))]
        _make(ir, children)
