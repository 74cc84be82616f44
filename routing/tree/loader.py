"""Tree files (YAML) -> validated intermediate tree -> py_trees tree.

:func:`load_tree` reads and validates a file completely before anything runs: schema,
node keywords, skill names, parameters (type, unit, range), ports and blackboard keys,
includes (missing, cyclic), data references and the ``scene:`` section. Every error is
a :class:`~routing.errors.ConfigError` starting with ``FILE:LINE:COL:`` and listing the
valid choices. :meth:`TreeFile.build` then makes the py_trees tree out of py_trees' own
composites and decorators and the registered skills. The language is documented in
docs/trees.md.

This module is the stable entry point; the parts live along the seams of BehaviorTree.CPP
(parser, factory, nodes):

- :mod:`routing.tree.ir`: the intermediate representation (``IRNode``, ``TreeFile``, ...);
- :mod:`routing.tree.parser` (+ :mod:`routing.tree.parse_nodes`, :mod:`routing.tree.parse_common`):
  YAML to IR;
- :mod:`routing.tree.criteria`: the ``success:`` criteria and the comparisons;
- :mod:`routing.tree.nodes`: the runtime nodes ``SimTimeout`` and ``Guard``;
- :mod:`routing.tree.builder`: IR to py_trees.
"""

from __future__ import annotations

from routing.tree.builder import build_nodes, check_buildable
from routing.tree.criteria import Criterion, _compare, _jsonable, _metric_lookup, _metric_names
from routing.tree.ir import BuiltTree, IRNode, RunOptions, TreeFile
from routing.tree.nodes import Guard, SimTimeout
from routing.tree.parse_common import (
    MAX_INCLUDE_DEPTH,
    MAX_INCLUDED_FILES,
    MAX_MESSAGE_CHARS,
    MAX_TREE_DEPTH,
    MAX_TREE_NODES,
    PROJECT_TREES,
    IncludeChainError,
)
from routing.tree.parser import TreeParser, include_roots, load_tree
from routing.tree.registry import KINDS

__all__ = ["load_tree", "TreeFile", "IRNode", "Criterion", "RunOptions", "BuiltTree",
           "SimTimeout", "Guard", "KINDS", "include_roots", "IncludeChainError", "TreeParser",
           "build_nodes", "check_buildable", "MAX_INCLUDE_DEPTH", "MAX_INCLUDED_FILES",
           "MAX_MESSAGE_CHARS", "MAX_TREE_DEPTH", "MAX_TREE_NODES", "PROJECT_TREES", "_compare",
           "_jsonable", "_metric_lookup", "_metric_names"]
