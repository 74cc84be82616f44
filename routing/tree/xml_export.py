"""Export a loaded tree to BT.CPP-style XML that py_trees' XML parser reads back.

The XML uses the tags of ``py_trees.parsers.behaviour_tree_xml``: ``Sequence`` /
``Fallback`` (with ``memory``), ``Parallel`` (``policy``), py_trees' decorators by class
name with their constructor arguments (``Retry num_failures``, ``Repeat num_success``,
``Timeout duration``, ``OneShot policy``, ``Inverter``, ``SuccessIsFailure``, ...),
skills by name with their parameters and ``port="{key}"`` attributes, ``Guard`` (our
EternalGuard with a blackboard condition) and, for every include, a ``<SubTree>`` with
its own ``<BehaviorTree ID=...>`` and the port remapping of the include.

:func:`parse_exported` reads such XML back with py_trees' parser and
:func:`structure` gives a comparable description of a py_trees tree (types, names
without the parser's prefixes, arguments, remapped port keys), so that
``structure(parse_exported(xml)) == structure(tree.build().root)``.

Not exported (they are not tree structure): ``data:`` (already substituted),
``blackboard:`` initial values, ``scene:``, ``success:`` and ``run:``.
"""

from __future__ import annotations

import json
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
import py_trees
from py_trees.parsers import behaviour_tree_xml as btxml

from routing.errors import ConfigError
from routing.tree.criteria import _jsonable
from routing.tree.ir import IRNode, TreeFile
from routing.tree.nodes import Guard
from routing.tree.registry import Skill, get_skill, registered_skills

MAIN_TREE_ID = "MainTree"

_STATUS_TAGS = {
    "inverter": "Inverter",
    "success_is_failure": "SuccessIsFailure",
    "failure_is_success": "FailureIsSuccess",
    "success_is_running": "SuccessIsRunning",
    "failure_is_running": "FailureIsRunning",
    "running_is_success": "RunningIsSuccess",
    "running_is_failure": "RunningIsFailure",
    "pass_through": "PassThrough",
}


def _attr_value(value: Any, where: str) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float, np.integer, np.floating)):
        return repr(float(value)) if isinstance(value, (float, np.floating)) else str(value)
    if isinstance(value, str):
        if "{" in value or "}" in value:
            raise ConfigError(f"{where}: the string {value!r} contains braces, which BT.CPP XML "
                              "reads as a blackboard reference; it cannot be exported")
        return value
    if isinstance(value, np.ndarray):
        return json.dumps(value.tolist())
    if isinstance(value, (list, tuple)):
        return json.dumps(_jsonable(value))
    raise ConfigError(f"{where}: a {type(value).__name__} value cannot be written as an XML "
                      "attribute (mapping parameters are not exportable)")


class _Exporter:
    def __init__(self) -> None:
        self.trees: list[ET.Element] = []

    def key_ref(self, key: str, namespace: str, remap: dict[str, str], where: str) -> str:
        for local, target in remap.items():
            if target == key:
                return "{" + local + "}"
        if key.startswith(namespace):
            return "{" + key[len(namespace):] + "}"
        raise ConfigError(f"{where}: key {key!r} is outside the subtree namespace {namespace!r} "
                          "and not passed in through the include's ports")

    def element(self, ir: IRNode, remap: dict[str, str]) -> ET.Element:
        where = f"{ir.mark}: {ir.path}"
        kw = ir.keyword
        a: dict[str, str] = {"name": ir.name}
        if kw == "sequence":
            tag = "Sequence"
            a["memory"] = _attr_value(ir.args["memory"], where)
        elif kw in ("selector", "fallback"):
            tag = "Fallback"
            a["memory"] = _attr_value(ir.args["memory"], where)
        elif kw == "parallel":
            tag = "Parallel"
            a["policy"] = "success_on_all" if ir.args["policy"] == "all" else "success_on_one"
        elif kw == "retry":
            tag, a["num_failures"] = "Retry", str(ir.args["n"])
        elif kw == "repeat":
            tag, a["num_success"] = "Repeat", str(ir.args["n"])
        elif kw == "timeout":
            tag, a["duration"] = "Timeout", repr(float(ir.args["s"]))
        elif kw == "one_shot":
            tag = "OneShot"
            a["policy"] = "ON_COMPLETION" if ir.args["policy"] == "on_completion" \
                else "ON_SUCCESSFUL_COMPLETION"
        elif kw == "guard" and ir.args.get("condition_skill"):
            tag = "Sequence"  # the eternal-guard idiom: condition first, no memory
            a["memory"] = "false"
        elif kw == "guard":
            tag = "Guard"
            a.update(key=ir.args["key"], op=ir.args["op"], value=json.dumps(ir.args["value"]))
            if "{" in a["value"]:
                raise ConfigError(f"{where}: a guard value with braces cannot be exported")
        elif kw in _STATUS_TAGS:
            tag = _STATUS_TAGS[kw]
        elif kw == "skill":
            tag = ir.skill or ""
            for pname, pval in ir.params.items():
                a[pname] = _attr_value(pval, f"{where}: parameter {pname}")
            for port, key in ir.ports.items():
                a[port] = self.key_ref(key, ir.namespace, remap, f"{where}: port {port}")
        else:  # pragma: no cover
            raise ConfigError(f"{where}: cannot export {kw!r}")
        el = ET.Element(tag, a)
        for child in ir.children:
            el.append(self.node(child, remap))
        return el

    def node(self, ir: IRNode, remap: dict[str, str]) -> ET.Element:
        if ir.include_id is None:
            return self.element(ir, remap)
        # an included subtree: <SubTree ID=.. name=.. local="{parent}"/> + its BehaviorTree
        parent_ns = ir.namespace[: -len(ir.name) - 1]
        attrs = {"ID": ir.include_id, "name": ir.name}
        for local, key in ir.include_ports.items():
            attrs[local] = self.key_ref(key, parent_ns, remap, f"{ir.mark}: include port {local}")
        bt = ET.Element("BehaviorTree", {"ID": ir.include_id})
        bt.append(self.element(ir, ir.include_ports))
        self.trees.append(bt)
        return ET.Element("SubTree", attrs)


def to_xml(tree_file: TreeFile) -> str:
    """The tree as BT.CPP-style XML text (see the module docstring)."""
    ex = _Exporter()
    main = ET.Element("BehaviorTree", {"ID": MAIN_TREE_ID})
    main.append(ex.node(tree_file.root, {}))
    root = ET.Element("root", {"BTCPP_format": "4", "main_tree_to_execute": MAIN_TREE_ID})
    root.append(main)
    for bt in ex.trees:
        root.append(bt)
    root.append(_nodes_model(tree_file))
    ET.indent(root)
    return ET.tostring(root, encoding="unicode") + "\n"


def _nodes_model(tree_file: TreeFile) -> ET.Element:
    """``<TreeNodesModel>``: the skills used (parameters as input ports) for BT editors."""
    model = ET.Element("TreeNodesModel")
    used = sorted({n.skill for n in tree_file.root.iterate() if n.skill})
    for name in used:
        cls = get_skill(name)
        if cls is None:  # pragma: no cover - validated
            continue
        spec = cls.SPEC
        el = ET.SubElement(model, "Action", {"ID": name})
        for p in spec.params:
            attrs = {"name": p.name}
            if p.default is not None and not isinstance(p.default, (dict, list, tuple)):
                attrs["default"] = _attr_value(p.default, name)
            unit = f" [{p.unit}]" if p.unit else ""
            ET.SubElement(el, "input_port", attrs).text = f"{p.kind}{unit}: {p.doc}"
        for port in spec.inputs:
            ET.SubElement(el, "input_port", {"name": port.name}).text = \
                f"{port.kind} (blackboard): {port.doc}"
        for port in spec.outputs:
            ET.SubElement(el, "output_port", {"name": port.name}).text = \
                f"{port.kind} (blackboard): {port.doc}"
    if any(n.keyword == "guard" and not n.args.get("condition_skill")
           for n in tree_file.root.iterate()):
        el = ET.SubElement(model, "Decorator", {"ID": "Guard"})
        for name, doc in (("key", "absolute blackboard key"), ("op", "comparison"),
                          ("value", "JSON literal")):
            ET.SubElement(el, "input_port", {"name": name}).text = doc
    return model


def node_registry() -> dict[str, Any]:
    """Tag -> class for py_trees' parser: the registered skills and ``Guard``."""
    reg: dict[str, Any] = dict(registered_skills())
    reg["Guard"] = Guard
    return reg


def parse_exported(xml_text: str) -> py_trees.behaviour.Behaviour:
    """Read exported XML with ``py_trees.parsers.behaviour_tree_xml``."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "tree.xml"
        path.write_text(xml_text, encoding="utf-8")
        return btxml.parse_behaviour_tree_xml(str(path), node_registry=node_registry())


def _base_name(name: str) -> str:
    return name.rsplit(".", 1)[-1]


def structure(node: py_trees.behaviour.Behaviour) -> dict[str, Any]:
    """A comparable description of a py_trees tree: type, base name, args, children."""
    d: dict[str, Any] = {"name": _base_name(node.name)}
    if isinstance(node, Skill):
        d["type"] = node.SPEC.name
        d["params"] = _jsonable(node.params)
        ports = {}
        for port in list(node.input_ports()) + list(node.output_ports()):
            key = node._get_blackboard_key(port)
            if key != node._default_port_storage_key(port):
                ports[port] = key
        d["ports"] = ports
    elif isinstance(node, Guard):
        d["type"] = "Guard"
        d["args"] = {"key": node.key, "op": node.op, "value": node.value}
    else:
        cls = next(c for c in type(node).__mro__ if c.__module__.startswith("py_trees."))
        d["type"] = cls.__name__
        args: dict[str, Any] = {}
        if isinstance(node, (py_trees.composites.Sequence, py_trees.composites.Selector)):
            args["memory"] = node.memory
        if isinstance(node, py_trees.composites.Parallel):
            args["policy"] = type(node.policy).__name__
            args["synchronise"] = node.policy.synchronise
        if isinstance(node, py_trees.decorators.Retry):
            args["num_failures"] = node.num_failures
        if isinstance(node, py_trees.decorators.Repeat):
            args["num_success"] = node.num_success
        if isinstance(node, py_trees.decorators.Timeout):
            args["duration"] = float(node.duration)
        if isinstance(node, py_trees.decorators.OneShot):
            args["policy"] = node.policy.name
        d["args"] = args
    d["children"] = [structure(c) for c in node.children]
    return d


__all__ = ["to_xml", "parse_exported", "structure", "node_registry", "get_skill"]
