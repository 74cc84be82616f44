"""BT.CPP-style XML export, read back by py_trees' own XML parser (round trip)."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import py_trees
import pytest

from routing.errors import ConfigError
from routing.tree.loader import load_tree
from routing.tree.xml_export import parse_exported, structure, to_xml


@pytest.mark.parametrize("name", ["all_constructs.yaml", "with_includes.yaml", "run_ok.yaml"])
def test_round_trip_through_py_trees_xml_parser(data_dir, name):
    tf = load_tree(data_dir / name)
    xml = to_xml(tf)
    ours = structure(tf.build().root)
    py_trees.blackboard.Blackboard.clear()
    theirs = structure(parse_exported(xml))
    assert theirs == ours


def test_the_comparison_sees_differences(data_dir):
    tf = load_tree(data_dir / "run_ok.yaml")
    xml = to_xml(tf).replace('n="5"', 'n="6"')
    ours = structure(tf.build().root)
    py_trees.blackboard.Blackboard.clear()
    assert structure(parse_exported(xml)) != ours


def test_xml_shape(data_dir):
    xml = to_xml(load_tree(data_dir / "with_includes.yaml"))
    root = ET.fromstring(xml)
    assert root.tag == "root" and root.attrib["main_tree_to_execute"] == "MainTree"
    ids = [bt.attrib["ID"] for bt in root.findall("BehaviorTree")]
    assert ids == ["MainTree", "Subtree_left", "Subtree_right"]
    subtrees = root.find("BehaviorTree").iter("SubTree")
    assert [(s.attrib["name"], s.attrib["hand"]) for s in subtrees] == [
        ("left", "{hand}"), ("right", "{hand}")]
    left = root.findall("BehaviorTree")[1]
    write = left.find(".//WriteValue")
    assert write.attrib == {"name": "WriteValue", "value": "0.45", "out": "{local}"}
    move = left.find(".//MoveHand")
    assert move.attrib["hand_q_rad"] == "{hand}"


def test_subtree_keys_resolve_like_ours(data_dir):
    """Keys inside a parsed subtree land in the same blackboard namespace as ours."""
    tf = load_tree(data_dir / "with_includes.yaml")
    parsed = parse_exported(to_xml(tf))
    keys = sorted(
        node._get_blackboard_key(port)
        for node in parsed.iterate() if hasattr(node, "SPEC")
        for port in node.SPEC.outputs and [p.name for p in node.SPEC.outputs]
    )
    assert keys == ["/hand", "/hand", "/left/local", "/right/local"]


def test_unexportable_values_are_reported(write):
    p = write("t.yaml", "tree: {skill: Counter, name: x}\n")
    tf = load_tree(p)
    tf.root.params["n"] = {"a": 1}
    with pytest.raises(ConfigError, match=r"t.yaml:1:7: /x: parameter n: a dict value cannot be "
                                          r"written as an XML attribute"):
        to_xml(tf)
