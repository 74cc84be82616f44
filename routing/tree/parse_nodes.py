"""YAML to IR, the nodes: composites, decorators, conditions, skill leaves and includes
(the mixin :class:`NodeParser` of :class:`routing.tree.parser.TreeParser`)."""

from __future__ import annotations

import re
from pathlib import Path
from typing import TYPE_CHECKING, Any

from routing.errors import ConfigError, choices
from routing.tree.criteria import (
    _jsonable,
)
from routing.tree.ir import IRNode
from routing.tree.parse_common import (
    KEY_RE,
    MAX_INCLUDE_DEPTH,
    MAX_TREE_DEPTH,
    MAX_TREE_NODES,
    NAME_RE,
    IncludeChainError,
    _check_finite,
    _check_keys,
    _Ctx,
    _describe,
    _err,
    _expect_map,
    _rename,
    _scalar_from_text,
    _suggest,
)
from routing.tree.registry import Param, get_skill, registered_skills
from routing.tree.schema import (
    COMPARISONS,
    CONSTRUCTS,
    GUARD_OPS,
)
from routing.tree.yamlsafe import Mark, YMap, YNode, YScalar, YSeq, cut


def _makers(key: str) -> list[str]:
    """Registered skills that write the tree-wide record ``key`` without needing one."""
    out = []
    for name, cls in registered_skills().items():
        spec = cls.SPEC
        writes = any(p.default_key == key for p in spec.outputs)
        needs = any(p.default_key == key and p.required and p.default is None
                    for p in spec.inputs)
        if writes and not needs:
            out.append(name)
    return out


class NodeParser:
    """Parsing of the nodes of a tree; the state (files, includes, scene) is the parser's."""

    if TYPE_CHECKING:  # the state and the methods of routing.tree.parser.TreeParser
        n_nodes: int
        roots: tuple[Path, ...]
        readers: Any
        writers: Any
        record_flow: Any
        chain_of: Any
        include_ids: Any
        key_of: Any
        resolve: Any
        lookup_ref: Any
        read: Any
        load_file: Any

    def node(self, node: YNode, ctx: _Ctx, parent_path: str,
             override_name: str | None = None) -> IRNode:
        self.n_nodes += 1
        if self.n_nodes > MAX_TREE_NODES:
            raise _err(node.mark, f"the tree has more than {MAX_TREE_NODES} nodes after expanding "
                                  "its includes; refusing a tree this large")
        depth = parent_path.count("/") + 1
        if depth > MAX_TREE_DEPTH:
            raise _err(node.mark, f"nodes nested deeper than {MAX_TREE_DEPTH} levels (across "
                                  "includes); flatten the tree")
        if isinstance(node, YScalar) and isinstance(node.value, str):
            example = node.value if len(node.value) <= 60 else "NAME"
            raise _err(node.mark, f"a node must be a mapping such as {{skill: {example}}}, got "
                                  f"the string {cut(node.value)}")
        m = _expect_map(node, "a node")
        kws = [k for k in m.value if k in CONSTRUCTS]
        if len(kws) == 0:
            others = [k for k in m.value if k not in ("name",)]
            word = others[0] if others else ""
            if word:
                raise _err(m.key_mark(word), f"unknown node type {cut(word)}"
                                             f"{_suggest(word, list(CONSTRUCTS))}")
            raise _err(m.mark, f"node has no node type key; {choices(CONSTRUCTS)}")
        if len(kws) > 1:
            raise _err(m.key_mark(kws[1]), f"node has two node types {kws[0]!r} and {kws[1]!r}; "
                                           "put one of them in a child")
        kw = kws[0]
        c = CONSTRUCTS[kw]
        _check_keys(m, ["name", kw, *c.args], f"a {kw} node")
        name = override_name
        if name is None and "name" in m.value:
            nn = m.value["name"]
            if not isinstance(nn.value, str) or not NAME_RE.match(nn.value):
                raise _err(nn.mark, f"node name must be letters, digits, '_' or '-', got "
                                    f"{_describe(nn)}")
            name = nn.value
        explicit = name is not None
        if c.kind == "leaf":
            sk = m.value[kw]
            if name is None and isinstance(sk.value, str):
                name = sk.value
        if c.kind == "include" and name is None:
            inc = m.value[kw]
            if isinstance(inc.value, str):
                name = re.sub(r"[^A-Za-z0-9_\-]", "_", Path(inc.value).stem)
        name = name or kw
        ir = IRNode(kw, name, f"{parent_path}/{name}", m.mark, ctx.namespace,
                    source=ctx.display, args={"explicit_name": explicit})
        if c.kind == "composite":
            self.composite(m, kw, ir, ctx)
        elif c.kind == "decorator":
            self.decorator(m, kw, ir, ctx)
        elif c.kind == "leaf":
            self.leaf(m, ir, ctx)
        else:
            return self.include(m, ir, ctx, parent_path)
        return ir

    def _children(self, items: list[YNode], ctx: _Ctx, ir: IRNode) -> list[IRNode]:
        out: list[IRNode] = []
        seen: dict[str, Mark] = {}
        next_suffix: dict[str, int] = {}  # base name -> next _i to try (keeps naming linear)
        for item in items:
            child = self.node(item, ctx, ir.path)
            if child.name in seen:
                if child.include_id is not None and not child.args.get("explicit_name"):
                    raise _err(child.mark, f"two subtrees named {child.name!r} under {ir.path}: "
                                           "give each include its own name: (each gets its own "
                                           "blackboard namespace)")
                if child.args.get("explicit_name"):
                    first = seen[child.name]
                    raise _err(child.mark, f"duplicate node name {child.name!r} under {ir.path} "
                                           f"(first at line {first.line}); names of siblings "
                                           "must differ")
                base = child.name
                i = next_suffix.get(base, 2)
                while f"{base}_{i}" in seen:
                    i += 1
                next_suffix[base] = i + 1
                _rename(child, f"{base}_{i}", ir.path)
            seen[child.name] = child.mark
            out.append(child)
        return out

    def composite(self, m: YMap, kw: str, ir: IRNode, ctx: _Ctx) -> None:
        body = m.value[kw]
        if not isinstance(body, YSeq) or not body.value:
            raise _err(body.mark, f"{kw}: expects a non-empty list of child nodes, got "
                                  f"{_describe(body)}")
        if kw in ("sequence", "selector", "fallback"):
            ir.args["memory"] = self._arg_bool(m, "memory", True, ctx)
        if kw == "parallel":
            pol = self._arg_choice(m, "policy", ("all", "one"), "all", ctx)
            ir.args["policy"] = pol
        ir.children = self._children(body.value, ctx, ir)

    def decorator(self, m: YMap, kw: str, ir: IRNode, ctx: _Ctx) -> None:
        body = m.value[kw]
        if isinstance(body, YSeq):
            raise _err(body.mark, f"{kw}: decorates exactly one child node (a mapping), got a "
                                  "list; wrap the children in a sequence")
        if kw in ("retry", "repeat"):
            ir.args["n"] = self._arg_int(m, "n", ctx, lo=-1 if kw == "repeat" else 1)
            if kw == "repeat" and ir.args["n"] == 0:
                raise _err(m.value["n"].mark, "repeat: n must be >= 1 or -1 (for ever)")
        elif kw == "timeout":
            ir.args["s"] = self._arg_seconds(m, "s", ctx)
        elif kw == "one_shot":
            ir.args["policy"] = self._arg_choice(m, "policy", ("on_completion", "on_success"),
                                                 "on_completion", ctx)
        elif kw == "guard":
            if "while" not in m.value:
                raise _err(m.mark, "guard: needs a 'while:' condition, e.g. while: '{cable_held}'")
            cond = m.value["while"]
            if isinstance(cond, YMap) and "skill" in cond.value:
                # a condition skill: py_trees' eternal-guard idiom, a sequence without memory
                # that ticks the condition before the child at every tick
                ir.args["condition_skill"] = True
                ir.children = self._children([cond, body], ctx, ir)
                return
            ir.args.update(self.condition(cond, ctx, ir))
        ir.children = self._children([body], ctx, ir)

    def condition(self, node: YNode, ctx: _Ctx, ir: IRNode) -> dict[str, Any]:
        if isinstance(node, YMap):
            _check_keys(node, ("key", "op", "value"), "a guard condition")
            if "key" not in node.value:
                raise _err(node.mark, "guard condition needs 'key: \"{name}\"'")
            key = self.key_of(node.value["key"], ctx, "guard condition key")
            op = "truthy"
            if "op" in node.value:
                op = node.value["op"].plain()
                if op not in GUARD_OPS:
                    raise _err(node.value["op"].mark, f"unknown comparison {op!r}; "
                                                      f"{choices(GUARD_OPS)}")
            if op in COMPARISONS and "value" not in node.value:
                raise _err(node.mark, f"guard condition with op {op!r} needs a 'value:'")
            value = self.resolve(node.value["value"], ctx) if "value" in node.value else None
        elif isinstance(node, YScalar) and isinstance(node.value, str):
            text = node.value.strip()
            mm = re.match(r"^(not\s+)?(\{[^}]*\})\s*(?:(==|!=|<=|>=|<|>|contains\s|excludes\s)"
                          r"\s*([^\s=<>!].*))?$", text)
            if not mm or (mm.group(1) and mm.group(3)):
                raise _err(node.mark, f"bad guard condition {text!r}; write '{{key}}', "
                                      "'not {key}' or '{key} OP value' with OP one of "
                                      + ", ".join(COMPARISONS))
            key = self.key_of(YScalar(mm.group(2), node.mark), ctx, "guard condition key")
            if mm.group(3):
                op, value = mm.group(3).strip(), _scalar_from_text(mm.group(4))
                if isinstance(value, str) and value.startswith("$"):
                    value = self.lookup_ref(value, node.mark, ctx)
                _check_finite(value, node.mark, "guard value")
            else:
                op, value = ("falsy" if mm.group(1) else "truthy"), None
        else:
            raise _err(node.mark, f"guard condition must be a string like '{{key}} == true', a "
                                  f"mapping {{key:, op:, value:}} or a condition skill "
                                  f"{{skill: NAME}}, got {_describe(node)}")
        self.readers.append((key, object, node.mark, f"guard {ir.path}", True))
        return {"key": key, "op": op, "value": _jsonable(value)}

    def leaf(self, m: YMap, ir: IRNode, ctx: _Ctx) -> None:
        sk = m.value["skill"]
        if not isinstance(sk.value, str):
            raise _err(sk.mark, f"skill: expects a skill name, got {_describe(sk)}")
        if len(sk.value) > 200:
            raise _err(sk.mark, f"unknown skill {cut(sk.value)}; {choices(registered_skills())}")
        cls = get_skill(sk.value)
        if cls is None:
            valid = list(registered_skills())
            hint = "" if valid else (" (no skills are registered: they register when the skills "
                                     "package is imported; test behaviours need "
                                     "ROUTING_TEST_SKILLS=1)")
            raise _err(sk.mark, f"unknown skill {cut(sk.value)}{_suggest(sk.value, valid)}{hint}")
        spec = cls.SPEC
        ir.skill = spec.name
        given: dict[str, Any] = {}
        marks: dict[str, Mark] = {}
        if "params" in m.value:
            pm = _expect_map(m.value["params"], f"params of skill {spec.name}")
            for k, v in pm.value.items():
                if spec.param(k) is None:
                    raise _err(pm.key_mark(k), f"unknown parameter {cut(k)} of skill {spec.name}"
                                               f"{_suggest(k, [p.name for p in spec.params])}")
                value = self.resolve(v, ctx)
                if isinstance(value, str) and KEY_RE.match(value):
                    raise _err(v.mark, f"parameter {k!r} is a constant; '{value}' is a blackboard "
                                       f"reference, which only ports take "
                                       f"({choices(p.name for p in spec.inputs + spec.outputs)})")
                p = spec.param(k)
                if p is not None and p.kind == "str" and isinstance(value, bool):
                    raise _err(v.mark, f"{spec.name}.{k} ({p.describe_type()}): expected a "
                                       f"string, got {_describe(v)}")
                given[k] = value
                marks[k] = v.mark
        params: dict[str, Any] = {}
        for p in spec.params:
            if p.name in given:
                params[p.name] = p.coerce(given[p.name], f"{marks[p.name]}: {spec.name}.{p.name} "
                                                         f"({p.describe_type()})")
            elif p.required:
                raise _err(sk.mark, f"skill {spec.name} needs parameter {p.name!r} "
                                    f"({p.describe_type()}: {p.doc}); add params: {{{p.name}: ...}}")
            else:
                params[p.name] = p.coerce(p.default, f"{sk.mark}: default of {spec.name}.{p.name}")
        bad = spec.order_error(params)
        if bad is not None:
            # at the value the tree wrote (the low one first), else at the skill
            raise _err(marks.get(bad[0]) or marks.get(bad[1]) or sk.mark, bad[2])
        ir.params = params
        ports: dict[str, str] = {}
        if "ports" in m.value:
            pm = _expect_map(m.value["ports"], f"ports of skill {spec.name}")
            names = [p.name for p in spec.inputs + spec.outputs]
            for k, v in pm.value.items():
                port = spec.port(k)
                if port is None:
                    raise _err(pm.key_mark(k), f"unknown port {cut(k)} of skill {spec.name}"
                                               f"{_suggest(k, names)}")
                key = self.key_of(v, ctx, f"port {spec.name}.{k}")
                ports[k] = key
                if port in spec.outputs:
                    self.writers.setdefault(key, []).append(
                        (port.data_type, f"{ir.path}.{k} ({port.kind})"))
                else:
                    self.readers.append((key, port.data_type, v.mark,
                                         f"{ir.path}.{k} ({port.kind})",
                                         port.required and port.default is None))
        for port in spec.inputs:
            needed = port.required and port.default is None
            if port.name not in ports and port.default_key:
                ports[port.name] = "/" + port.default_key
                if needed:  # an optional one takes the record when there is one, else None
                    who = (f"{ir.path}.{port.name} ({port.kind}: {port.doc}; skills that make "
                           f"one: {', '.join(_makers(port.default_key)) or 'none registered'})")
                    self.readers.append((ports[port.name], port.data_type, sk.mark, who, True))
                    self.record_flow.append((ports[port.name], (sk.mark, who)))
            elif port.name not in ports and needed:
                raise _err(sk.mark, f"input port {port.name!r} of skill {spec.name} is not "
                                    f"connected ({port.kind}: {port.doc}); add ports: "
                                    f"{{{port.name}: '{{some_key}}'}}")
        for port in spec.outputs:
            if port.name not in ports and port.default_key:
                # a shared record (e.g. the held grasp): the tree-wide key
                ports[port.name] = "/" + port.default_key
                self.writers.setdefault(ports[port.name], []).append(
                    (port.data_type, f"{ir.path}.{port.name} ({port.kind})"))
                self.record_flow.append((ports[port.name], None))
        ir.ports = ports

    def include(self, m: YMap, ir: IRNode, ctx: _Ctx, parent_path: str) -> IRNode:
        inc = m.value["include"]
        if not isinstance(inc.value, str) or not inc.value.strip():
            raise _err(inc.mark, f"include: expects a file path, got {_describe(inc)}")
        target, display = self.include_target(inc, ctx)
        if target in ctx.stack:
            chain = " -> ".join(p.name for p in (*ctx.stack, target))
            raise _err(inc.mark, f"cyclic include: {chain}")
        if len(ctx.stack) > MAX_INCLUDE_DEPTH:
            raise _err(inc.mark, f"includes nested deeper than {MAX_INCLUDE_DEPTH} files")
        self.chain_of.setdefault(display, [*self.chain_of.get(ctx.display, []), str(inc.mark)])
        try:
            return self._include_body(m, ir, ctx, parent_path, inc, target, display)
        except IncludeChainError as exc:
            exc.chain.insert(0, str(inc.mark))
            raise
        except ConfigError as exc:
            if str(exc).startswith(f"{ctx.display}:"):
                raise  # an error of the include statement itself (e.g. an unknown parameter)
            raise IncludeChainError(str(exc), [str(inc.mark), display]) from None

    def include_target(self, inc: YScalar, ctx: _Ctx) -> tuple[Path, str]:
        """The resolved file of ``include: PATH`` and its display name; ConfigError (quoting
        the path, never a file's content) for an absolute path, a path that leaves the
        allowed roots (``..`` or a symlink), or anything but a regular file."""
        text = inc.value
        shown = cut(text)
        if "\x00" in text:
            raise _err(inc.mark, f"include path {shown} contains a NUL character")
        rel = Path(text)
        if rel.is_absolute() or text.startswith("~"):
            raise _err(inc.mark, f"include path {shown} is absolute; includes are paths "
                                 "relative to the including file, inside "
                                 f"{self.roots_text()}")
        target = (ctx.file.parent / rel).resolve()
        if not any(target == r or target.is_relative_to(r) for r in self.roots):
            raise _err(inc.mark, f"include path {shown} leads outside the allowed folders "
                                 f"({self.roots_text()}); add a folder with --include-root "
                                 "DIR if it is meant")
        display = str(Path(ctx.display).parent / text)
        if not target.exists():
            raise _err(inc.mark, f"included file {shown} not found (looked for {target})")
        if not target.is_file():
            raise _err(inc.mark, f"included path {shown} is not a regular file")
        return target, display

    def roots_text(self) -> str:
        return ", ".join(str(r) for r in self.roots) or "(none)"

    def _include_body(self, m: YMap, ir: IRNode, ctx: _Ctx, parent_path: str, inc: YScalar,
                      target: Path, display: str) -> IRNode:
        # declared params of the included file (to check names before loading it)
        sub_doc = self.read(target, display)
        declared = []
        if "params" in sub_doc.value and isinstance(sub_doc.value["params"], YMap):
            declared = list(sub_doc.value["params"].value)
        sub_params: dict[str, Any] = {}
        if "params" in m.value:
            pm = _expect_map(m.value["params"], "include params")
            for k, v in pm.value.items():
                if k not in declared:
                    raise _err(pm.key_mark(k), f"{inc.value} has no parameter {k!r}"
                                               f"{_suggest(k, declared)}")
                sub_params[k] = self.resolve(v, ctx)
        namespace = f"{ctx.namespace}{ir.name}/"
        remap: dict[str, str] = {}
        if "ports" in m.value:
            pm = _expect_map(m.value["ports"], "include ports")
            for k, v in pm.value.items():
                if not re.match(r"^[A-Za-z_][A-Za-z0-9_]*$", k):
                    raise _err(pm.key_mark(k), f"subtree key {k!r} must be letters, digits, _")
                remap[k] = self.key_of(v, ctx, f"include port {k}")
        root, _ = self.load_file(target, display, sub_params, (*ctx.stack, target), namespace,
                                 remap, parent_path, inc.mark, ir.name)
        root.mark = ir.mark
        inc_id = "Subtree_" + namespace.strip("/").replace("/", "__")
        while inc_id in self.include_ids:
            inc_id += "_"
        self.include_ids.add(inc_id)
        root.include_id = inc_id
        root.include_ports = remap
        root.args["explicit_name"] = ir.args.get("explicit_name", False)
        return root

    # ---- argument helpers

    def _arg(self, m: YMap, key: str, ctx: _Ctx) -> tuple[Any, Mark] | None:
        if key not in m.value:
            return None
        node = m.value[key]
        return self.resolve(node, ctx), node.mark

    def _arg_bool(self, m: YMap, key: str, default: bool, ctx: _Ctx) -> bool:
        got = self._arg(m, key, ctx)
        if got is None:
            return default
        v, mark = got
        if not isinstance(v, bool):
            raise _err(mark, f"{key} must be true or false, got {v!r}")
        return v

    def _arg_choice(self, m: YMap, key: str, valid: tuple[str, ...], default: str,
                    ctx: _Ctx) -> str:
        got = self._arg(m, key, ctx)
        if got is None:
            return default
        v, mark = got
        if v not in valid:
            raise _err(mark, f"{key}: {v!r} is not allowed; {choices(valid)}")
        return v

    def _arg_int(self, m: YMap, key: str, ctx: _Ctx, lo: int) -> int:
        got = self._arg(m, key, ctx)
        if got is None:
            raise _err(m.mark, f"missing '{key}:' (an integer >= {lo})")
        v, mark = got
        return Param(key, "int", min=lo, max=1_000_000).coerce(v, f"{mark}: {key}")

    def _arg_seconds(self, m: YMap, key: str, ctx: _Ctx) -> float:
        got = self._arg(m, key, ctx)
        if got is None:
            raise _err(m.mark, f"missing '{key}:' (seconds > 0, e.g. {key}: 2.5)")
        v, mark = got
        s = Param(key, "float", unit="s", min=0.0, max=1e6).coerce(v, f"{mark}: {key}")
        if s <= 0:
            raise _err(mark, f"{key} must be > 0 s, got {s:g}")
        return s

    # ---- whole-tree checks
