"""YAML to IR: :func:`load_tree` reads and validates a tree file and its includes completely
(schema, node keywords, skills, parameters, ports, blackboard keys, includes, references, the
``scene:``, ``success:`` and ``run:`` sections). Node parsing: :mod:`routing.tree.parse_nodes`."""

from __future__ import annotations

import gc
import re
from pathlib import Path
from typing import Any

import py_trees

from routing.errors import ConfigError, choices
from routing.tree.builder import check_buildable
from routing.tree.criteria import (
    Criterion,
    _jsonable,
)
from routing.tree.ir import IRNode, RunOptions, TreeFile
from routing.tree.parse_common import (
    KEY_RE,
    LOG_KEY_RE,
    MAX_INCLUDED_FILES,
    PROJECT_TREES,
    REF_RE,
    IncludeChainError,
    _bb_value,
    _check_finite,
    _check_keys,
    _Ctx,
    _describe,
    _err,
    _expect_map,
    _scalar_from_text,
    _suggest,
)
from routing.tree.parse_nodes import NodeParser
from routing.tree.registry import load_skills
from routing.tree.schema import (
    COMPARISONS,
    ON_EXCEPTION,
    RUN_KEYS,
    SAFE_POLICIES,
    TOP_LEVEL_KEYS,
)
from routing.tree.yamlsafe import Mark, YMap, YNode, YScalar, YSeq, bool_hint, cut, load_yaml


class TreeParser(NodeParser):
    def __init__(self, top: Path, roots: tuple[Path, ...] = (), seed: int | None = None):
        self.top = top
        self.roots = roots  # resolved folders includes may read
        self.n_nodes = 0
        self.chain_of: dict[str, list[str]] = {}  # included file (display) -> include marks
        self.seed = seed  # episode seed of randomize: (None: the file's nominal values)
        self.randomized: dict[str, Any] | None = None
        self.cache: dict[Path, YNode] = {}
        self.scene_raw: dict[str, Any] | None = None
        self.scene_obj: Any = None
        self.notes: list[str] = []
        self.writers: dict[str, list[tuple[Any, str]]] = {}  # key -> [(data_type, who)]
        self.readers: list[tuple[str, Any, Mark, str, bool]] = []  # key, type, mark, who, required
        #: tree-wide records (ports' default_key) in document order: (key, None) for a
        #: writer, (key, (mark, who)) for a required reader, which needs a writer before it
        self.record_flow: list[tuple[str, tuple[Mark, str] | None]] = []
        self.blackboard_init: dict[str, Any] = {}
        self.files: list[Path] = []
        self.include_ids: set[str] = set()

    # ---- files

    def read(self, path: Path, display: str) -> YMap:
        rp = path.resolve()
        if rp not in self.cache and len(self.cache) >= MAX_INCLUDED_FILES:
            raise ConfigError(f"{display}: more than {MAX_INCLUDED_FILES} different files "
                              "included; refusing a tree this large")
        if rp not in self.cache:
            self.cache[rp] = load_yaml(rp, display)
            self.files.append(rp)
        doc = self.cache[rp]
        if not isinstance(doc, YMap):
            # never quote the content: the file may not be a tree file at all
            what = (f"a text of {len(doc.value)} characters" if isinstance(doc.value, str)
                    else "a list" if isinstance(doc, YSeq) else f"a {type(doc.value).__name__}")
            raise _err(doc.mark, f"a tree file must be a mapping with a 'tree:' key, got {what} "
                                 "(is this a tree file?)")
        return doc

    # ---- references

    def resolve(self, node: YNode, ctx: _Ctx) -> Any:
        """Plain value of ``node`` with ``${group.name}`` references substituted."""
        if isinstance(node, YMap):
            return {k: self.resolve(v, ctx) for k, v in node.value.items()}
        if isinstance(node, YSeq):
            return [self.resolve(v, ctx) for v in node.value]
        v = node.value
        if isinstance(v, str) and v.startswith("$"):
            if v.startswith("$$"):
                return v[1:]
            return self.lookup_ref(v, node.mark, ctx)
        if isinstance(v, str) and "${" in v:
            raise _err(node.mark, f"a ${{...}} reference must be the whole value, got {v!r} "
                                  "(write '$$' for a literal '$')")
        return v

    def lookup_ref(self, text: str, mark: Mark, ctx: _Ctx) -> Any:
        m = REF_RE.match(text)
        if not m or bool(m.group(1)) != bool(m.group(3)):
            raise _err(mark, f"malformed reference {text!r}: write ${{group.name}} or "
                             "$group.name (e.g. ${waypoints.above_fixture_2})")
        parts = m.group(2).split(".")
        roots: dict[str, Any] = dict(ctx.data)
        roots["params"] = ctx.params
        if self.scene_raw is not None:
            roots["scene"] = self.scene_raw
        root = parts[0]
        if root not in roots:
            raise _err(mark, f"unknown reference root {root!r} in {text!r}"
                             f"{_suggest(root, sorted(roots))}")
        cur: Any = roots[root]
        walked = [root]
        for part in parts[1:]:
            nxt, ok = self._step(cur, part)
            if not ok and root == "scene" and self.scene_obj is not None:
                # values the scene gets from presets/defaults (e.g. cable.material.diameter_m)
                nxt, ok = self._walk_obj(self.scene_obj, parts[1:])
                if ok:
                    return nxt
            if not ok:
                here = ".".join(walked)
                valid = sorted(cur) if isinstance(cur, dict) else (
                    [str(i) for i in range(len(cur))] if isinstance(cur, list) else [])
                raise _err(mark, f"reference {text!r}: {here!r} has no {part!r}"
                                 f"{_suggest(part, valid)}")
            cur = nxt
            walked.append(part)
        return cur

    @staticmethod
    def _step(cur: Any, part: str) -> tuple[Any, bool]:
        """One step of a reference path: mapping key, list index, or the list item whose
        ``name`` is ``part`` (``scene.fixtures.clip_a.position_m``)."""
        if isinstance(cur, dict) and part in cur:
            return cur[part], True
        if isinstance(cur, list):
            if part.isdigit() and int(part) < len(cur):
                return cur[int(part)], True
            for item in cur:
                if isinstance(item, dict) and item.get("name") == part:
                    return item, True
        return None, False

    @staticmethod
    def _walk_obj(obj: Any, parts: list[str]) -> tuple[Any, bool]:
        cur = obj
        for part in parts:
            if isinstance(cur, dict) and part in cur:
                cur = cur[part]
            elif isinstance(cur, (list, tuple)):
                if part.isdigit() and int(part) < len(cur):
                    cur = cur[int(part)]
                else:
                    match = [x for x in cur if getattr(x, "name", None) == part]
                    if not match:
                        return None, False
                    cur = match[0]
            elif not part.startswith("_") and hasattr(cur, part) and not callable(
                    getattr(cur, part)):
                cur = getattr(cur, part)
            else:
                return None, False
        if isinstance(cur, tuple):
            cur = list(cur)
        if hasattr(cur, "__dataclass_fields__"):
            return None, False  # a whole sub-config is not a parameter value
        return cur, True

    # ---- blackboard keys

    def key_of(self, node: YNode, ctx: _Ctx, what: str) -> str:
        v = node.value if isinstance(node, YScalar) else None
        m = KEY_RE.match(v) if isinstance(v, str) else None
        if not m:
            raise _err(node.mark, f"{what} must be a blackboard reference '{{key}}' (key: letters, "
                                  f"digits, _), got {_describe(node)}")
        return self.abs_key(m.group(1), ctx)

    @staticmethod
    def abs_key(local: str, ctx: _Ctx) -> str:
        return ctx.remap.get(local, ctx.namespace + local)

    # ---- files and sections

    def load_file(self, path: Path, display: str, ctx_params: dict[str, Any] | None,
                  stack: tuple[Path, ...], namespace: str, remap: dict[str, str],
                  path_prefix: str, include_mark: Mark | None, include_name: str | None
                  ) -> tuple[IRNode, YMap]:
        doc = self.read(path, display)
        _check_keys(doc, TOP_LEVEL_KEYS, "a tree file")
        is_top = include_mark is None
        if "randomize" in doc.value:  # routing.tree.randomize: sample before anything is read
            if is_top:
                from routing.tree.randomize import randomize_document

                doc, self.randomized = randomize_document(doc, self.seed)
            else:
                self.notes.append(f"{doc.key_mark('randomize')}: randomize: of an included "
                                  "file is ignored")
        if "version" in doc.value:
            ver = doc.value["version"]
            if isinstance(ver.value, bool) or ver.value != 1:
                raise _err(ver.mark, f"unsupported version {_describe(ver)}; valid: 1")
        for section in ("name", "description"):
            if section in doc.value and not isinstance(doc.value[section].value, str):
                raise _err(doc.value[section].mark, f"'{section}' must be a string, got "
                                                    f"{_describe(doc.value[section])}")
        # params declaration
        declared: dict[str, Any] = {}
        if "params" in doc.value:
            pm = _expect_map(doc.value["params"], "'params'")
            for k, v in pm.value.items():
                if not k.isidentifier():
                    raise _err(pm.key_mark(k), f"parameter name {k!r} must be an identifier")
                declared[k] = v
        data_plain: dict[str, Any] = {}
        pre_ctx = _Ctx(path, display, {}, {}, namespace, remap, stack, path_prefix)
        if "data" in doc.value:
            dm = _expect_map(doc.value["data"], "'data'")
            for k in dm.value:
                if k in ("params", "scene"):
                    raise _err(dm.key_mark(k), f"data group name {k!r} is reserved (params, scene)")
                if not k.isidentifier():
                    raise _err(dm.key_mark(k), f"data group name {k!r} must be an identifier")
            # data may reference scene and params (not other data)
        # scene (top-level only)
        if "scene" in doc.value:
            if is_top:
                self.load_scene(doc.value["scene"], display)
            else:
                self.notes.append(f"{doc.key_mark('scene')}: scene: of an included file is ignored")
        # resolve params values
        params: dict[str, Any] = {}
        given = ctx_params or {}
        for k, vnode in declared.items():
            if k in given:
                params[k] = given[k]
            elif isinstance(vnode, YScalar) and vnode.value is None:
                where = include_mark or vnode.mark
                raise _err(where, f"missing value for parameter {k!r} of {display}"
                                  + ("" if include_mark else " (a top-level file cannot have "
                                     "required params; give it a default)"))
            else:
                params[k] = self.resolve(vnode, pre_ctx)
        pre_ctx.params = params
        if "data" in doc.value:
            for k, v in doc.value["data"].value.items():
                data_plain[k] = self.resolve(v, pre_ctx)
        ctx = _Ctx(path, display, data_plain, params, namespace, remap, stack, path_prefix)
        # blackboard initial values
        if "blackboard" in doc.value:
            bm = _expect_map(doc.value["blackboard"], "'blackboard'")
            for k, v in bm.value.items():
                if not re.match(r"^[A-Za-z_][A-Za-z0-9_]*$", k):
                    raise _err(bm.key_mark(k), f"blackboard key {k!r} must be letters, digits, _")
                value = _bb_value(self.resolve(v, ctx))
                key = self.abs_key(k, ctx)
                self.blackboard_init[key] = value
                self.writers.setdefault(key, []).append((type(value), f"blackboard: {k}"))
        if "tree" not in doc.value:
            raise _err(doc.mark, f"{display} has no 'tree:' key (the root node)")
        root = self.node(doc.value["tree"], ctx, path_prefix, override_name=include_name)
        return root, doc

    def load_scene(self, node: YNode, display: str) -> None:
        sm = _expect_map(node, "'scene'")
        raw = sm.plain()
        self.scene_raw = raw
        try:
            from routing import scene as scene_mod  # written by another engineer
        except ImportError:
            self.notes.append(f"{sm.mark}: scene: not validated (routing.scene is not available)")
            return
        parse = getattr(scene_mod, "parse_scene", None)
        if parse is None:
            self.notes.append(f"{sm.mark}: scene: not validated (routing.scene.parse_scene missing)")
            return

        located: list[YNode] = []

        def locate(key_path: Any) -> str:
            parts = key_path.split(".") if isinstance(key_path, str) else list(key_path)
            cur: YNode = sm
            located.clear()
            for part in parts:
                if isinstance(cur, YMap) and str(part) in cur.value:
                    nxt = cur.value[str(part)]
                    if not isinstance(nxt, (YMap, YSeq)):
                        located.append(nxt)
                        return str(cur.key_mark(str(part)))
                    cur = nxt
                elif isinstance(cur, YSeq) and str(part).isdigit() and int(part) < len(cur.value):
                    cur = cur.value[int(part)]
                else:
                    break
            return str(cur.mark)

        try:
            self.scene_obj = parse(raw, source=display, locate=locate)
        except ConfigError as exc:
            hint = bool_hint(located[0]) if located else ""
            if hint:
                raise ConfigError(f"{exc}{hint}") from None
            raise

    # ---- nodes

    def check_keys(self) -> None:
        """Whole-tree blackboard checks; an error in an included file names its chain."""
        try:
            self._check_keys()
        except ConfigError as exc:
            file = str(exc).split(":", 1)[0]
            chain = self.chain_of.get(file)
            if chain:
                raise IncludeChainError(str(exc), [*chain, file]) from None
            raise

    def _check_record_flow(self) -> None:
        written = set(self.blackboard_init)  # initial values are there before the first tick
        for key, reader in self.record_flow:
            if reader is None:
                written.add(key)
            elif key in written:
                continue
            elif key in self.writers:
                mark, who = reader
                raise _err(mark, f"{who} reads {{{key.lstrip('/')}}} before any node of the tree "
                                 f"writes it (written only by "
                                 f"{', '.join(w for _, w in self.writers[key])}, later)")

    def _check_keys(self) -> None:
        self._check_record_flow()
        # one writer per (key, type) is enough to compare with: linear in readers + writers
        by_type: dict[str, dict[Any, str]] = {}
        for key, ws in self.writers.items():
            types = by_type.setdefault(key, {})
            for wtype, wwho in ws:
                types.setdefault(wtype, wwho)
        for key, dtype, mark, who, required in self.readers:
            writers = list(by_type.get(key, {}).items())
            if not writers:
                known = sorted(self.writers)
                what = "" if required else (" (an optional port mapped to a key must still be "
                                            "written somewhere; leave the port unmapped to use "
                                            "its default)")
                raise _err(mark, f"blackboard key {key!r} read by {who} is never written (no "
                                 f"output port or blackboard: value sets it){what}"
                                 f"{_suggest(key, known)}")
            for wtype, wwho in writers:
                if dtype is object or wtype is object or dtype is wtype:
                    continue
                if dtype is float and wtype is int:
                    raise _err(mark, f"type mismatch on {key!r}: {who} reads a float but {wwho} "
                                     "writes an int (write 1.0, not 1)")
                raise _err(mark, f"type mismatch on {key!r}: {who} reads {dtype.__name__} but "
                                 f"{wwho} writes {wtype.__name__}")

    def success_section(self, node: YNode, ctx: _Ctx) -> list[Criterion]:
        if not isinstance(node, YSeq):
            raise _err(node.mark, "'success' must be a list of criteria such as "
                                  "'followed_after_m >= 0.3' or {metric:, op:, value:}")
        out = []
        for item in node.value:
            if isinstance(item, YScalar) and isinstance(item.value, str):
                mm = re.match(r"^\s*([A-Za-z_][\w.\-]*)\s*(==|!=|<=|>=|<|>|\scontains\s|\sexcludes\s)\s*"
                              r"([^\s=<>!].*?)\s*$",
                              item.value)
                if not mm:
                    raise _err(item.mark, f"bad criterion {item.value!r}; write 'METRIC OP VALUE' "
                                          f"with OP one of {', '.join(COMPARISONS)}")
                value = _scalar_from_text(mm.group(3))
                if isinstance(value, str) and value.startswith("$"):
                    value = self.lookup_ref(value, item.mark, ctx)
                _check_finite(value, item.mark, "criterion value")
                out.append(Criterion(mm.group(1), mm.group(2).strip(), value, item.mark))
            elif isinstance(item, YMap):
                _check_keys(item, ("metric", "op", "value"), "a success criterion")
                if "metric" not in item.value or "value" not in item.value:
                    raise _err(item.mark, "a success criterion needs 'metric:' and 'value:'")
                metric = item.value["metric"].value
                if not isinstance(metric, str) or not re.match(r"^[A-Za-z_][\w.\-]*$", metric):
                    raise _err(item.value["metric"].mark, "metric must be a dotted name, e.g. "
                                                          "seated.fixture_2")
                op = item.value["op"].plain() if "op" in item.value else "=="
                if op not in COMPARISONS:
                    raise _err(item.value["op"].mark, f"unknown comparison {op!r}; "
                                                      f"{choices(COMPARISONS)}")
                value = self.resolve(item.value["value"], ctx)
                _check_finite(value, item.value["value"].mark, "criterion value")
                out.append(Criterion(metric, op, _jsonable(value), item.mark))
            else:
                raise _err(item.mark, f"bad criterion {_describe(item)}")
        return out

    def run_section(self, node: YNode, ctx: _Ctx) -> RunOptions:
        rm = _expect_map(node, "'run'")
        _check_keys(rm, RUN_KEYS, "'run'")
        opts = RunOptions()
        if "max_time_s" in rm.value:
            opts.max_time_s = self._arg_seconds(rm, "max_time_s", ctx)
        opts.safe_policy = self._arg_choice(rm, "safe_policy", SAFE_POLICIES, "hold", ctx)
        opts.on_exception = self._arg_choice(rm, "on_exception", ON_EXCEPTION, "stop", ctx)
        if "log_blackboard" in rm.value:
            lb = rm.value["log_blackboard"]
            if not isinstance(lb, YSeq):
                raise _err(lb.mark, "log_blackboard must be a list of '{key}'")
            for item in lb.value:
                v = item.value if isinstance(item, YScalar) else None
                mm = LOG_KEY_RE.match(v) if isinstance(v, str) else None
                if not mm:
                    raise _err(item.mark, f"log_blackboard entries are '{{key}}' or "
                                          f"'{{subtree/key}}', got {_describe(item)}")
                k = mm.group(1)
                opts.log_blackboard.append(k if k.startswith("/") else "/" + k)
        return opts


def include_roots(top: Path, extra: Any = ()) -> tuple[Path, ...]:
    """Folders includes may read: the top file's folder (and below), the project's trees/
    and ``extra`` (``--include-root``), resolved; ConfigError for an extra that is no folder."""
    roots = [top.resolve().parent, PROJECT_TREES]
    for r in extra:
        rp = Path(r).expanduser()
        if not rp.is_dir():
            raise ConfigError(f"--include-root {cut(str(r))}: not a folder")
        roots.append(rp.resolve())
    out: list[Path] = []
    for r in roots:
        if r not in out:
            out.append(r)
    return tuple(out)


def load_tree(path: str | Path, display_name: str | None = None,
              include_roots_extra: Any = (), seed: int | None = None) -> TreeFile:
    """Load and fully validate a tree file (and its includes); see the module docstring.

    Includes may only read files below the top file's folder, the project's ``trees/`` and
    the folders in ``include_roots_extra``. An error inside an included file ends with the
    include chain from ``path`` down to that file. ``seed``: the episode whose ``randomize:``
    sample to apply (None: the nominal file).
    """
    p = Path(path)
    display = display_name or str(path)
    load_skills()
    if not p.exists():
        raise ConfigError(f"{display}: file not found")
    top = p.resolve()
    loader = TreeParser(p, include_roots(p, include_roots_extra), seed)
    # the cyclic garbage collector would rescan the many young objects of a large tree again
    # and again (half the time of a 10 000-node tree); the node limits bound the memory
    gc_was_on = gc.isenabled()
    gc.disable()
    try:
        return _load_tree(loader, p, top, display)
    except IncludeChainError as exc:
        raise ConfigError(str(exc)) from None
    finally:
        if gc_was_on:
            gc.enable()


def _load_tree(loader: TreeParser, p: Path, top: Path, display: str) -> TreeFile:
    root, doc = loader.load_file(top, display, None, (top,), "/", {}, "", None, None)
    ctx = _Ctx(top, display, {}, {}, "/", {}, (top,), "")
    # data of the top file is needed for references in success:
    if "data" in doc.value:
        ctx.data = {k: loader.resolve(v, ctx) for k, v in doc.value["data"].value.items()}
    loader.check_keys()
    tf = TreeFile(path=p, name=doc.value["name"].value if "name" in doc.value else p.stem,
                  root=root, scene=loader.scene_obj, scene_raw=loader.scene_raw,
                  blackboard_init=loader.blackboard_init, notes=loader.notes, files=loader.files,
                  randomized=loader.randomized,
                  backend_options=dict((loader.randomized or {}).get("backend_options") or {}))
    if "success" in doc.value:
        tf.success = loader.success_section(doc.value["success"], ctx)
    if "run" in doc.value:
        tf.run = loader.run_section(doc.value["run"], ctx)
    # the py_trees classes must accept what we validated: build each distinct node once
    # (no setup, no tick); identical nodes build identically, so large trees stay fast
    try:
        check_buildable(tf.root)
    finally:
        py_trees.blackboard.Blackboard.clear()
    return tf
