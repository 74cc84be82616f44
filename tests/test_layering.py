"""The project's layers, read from the source with ast (docs/architecture.md, "Layers").

- The core of ``routing`` (everything but the application layer ``routing/app`` +
  ``routing/cli.py`` and the hardware package ``routing/hardware``) names neither ``sim``, the
  hardware package, ``skills`` nor the application layer: not by an import statement
  (function-level ones included) and not by a string such as ``"sim.backend:create"`` or
  ``find_spec("sim")``.
- The hardware package names neither ``sim``, ``skills`` nor the application layer.
- ``skills`` imports neither ``sim``, the hardware package, the application layer nor
  ``mujoco``, and only the allowed layers; it never sees ground truth.
- No import cycles among the project's modules (``routing``, ``skills``, ``sim``).
- No module of ``routing``, ``skills`` or ``sim`` has more than 500 lines of code (blank,
  comment-only and docstring lines not counted), except the allow-listed generated or data
  files.
"""

from __future__ import annotations

import ast
import io
import re
import tokenize
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("routing", "skills", "sim")

APP = ("routing.app", "routing.cli")
HARDWARE = ("routing.hardware",)
SIM = ("sim",)
SKILLS = ("skills",)

#: What each layer must not name (module prefixes).
FORBIDDEN: dict[str, tuple[str, ...]] = {
    "core": SIM + SKILLS + HARDWARE + APP,
    "hardware": SIM + SKILLS + APP,
    "skills": SIM + HARDWARE + APP + ("mujoco",),
}
SKILLS_ALLOWED = ("routing.backend", "routing.robot_description", "routing.ik", "routing.force",
                  "routing.tactile", "routing.tree.registry", "routing.errors", "routing.telemetry",
                  "routing.profiling", "routing.geometry",
                  "skills", "numpy", "scipy", "py_trees", "__future__", "dataclasses", "typing",
                  "weakref", "math", "collections")
GROUND_TRUTH = ("GroundTruth", "ground_truth")

#: Most lines of code a module may have (docs/architecture.md, "Sizes").
MAX_CODE_LINES = 500
#: Modules allowed to be longer: only generated or data files, each with the reason. Empty:
#: every module of the project is hand-written code today.
CODE_LINES_ALLOWED: dict[str, str] = {}

#: A string that names a module of the project: "sim.backend", "routing.app:compose".
_MODULE_STRING = re.compile(r"(?:routing|sim|skills|mujoco)(?:\.[A-Za-z_]\w*)*(?::[A-Za-z_]\w*)?")
#: Calls whose first argument is a module name.
_IMPORT_CALLS = {"import_module", "find_spec", "__import__", "util.find_spec"}


@dataclass(frozen=True)
class Ref:
    """Module ``source`` names module ``target`` at ``line`` by ``how`` ("import", "string")."""

    source: str
    target: str
    line: int
    how: str

    def __str__(self) -> str:
        return f"{self.source}:{self.line} {self.how} {self.target}"


def module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def project_modules(root: Path = REPO) -> dict[str, Path]:
    """Module name -> file of every module of the project's packages under ``root``."""
    mods = {}
    for pkg in PACKAGES:
        for path in sorted((root / pkg).rglob("*.py")):
            mods[module_name(path, root)] = path
    return mods


def _call_name(func: ast.expr) -> str:
    if isinstance(func, ast.Name):
        return func.id
    if isinstance(func, ast.Attribute):
        inner = func.value.attr if isinstance(func.value, ast.Attribute) else ""
        return f"{inner}.{func.attr}" if inner == "util" else func.attr
    return ""


def references(name: str, path: Path) -> list[Ref]:
    """Every module that ``name`` (file ``path``) imports or names in a string."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    docstrings = {id(n.body[0].value) for n in ast.walk(tree)
                  if isinstance(n, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
                  and n.body and isinstance(n.body[0], ast.Expr)
                  and isinstance(n.body[0].value, ast.Constant)}
    type_only = {id(n) for block in ast.walk(tree) if _is_type_checking_block(block)
                 for stmt in block.body for n in ast.walk(stmt)}
    out: list[Ref] = []
    for node in ast.walk(tree):
        if isinstance(node, (ast.Import, ast.ImportFrom)) and id(node) in type_only:
            # ``if TYPE_CHECKING:`` imports: still names (layer rules), no runtime edge (cycles)
            for r in references_of_import(name, package, node):
                out.append(Ref(r.source, r.target, r.line, "type-" + r.how))
            continue
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            out += references_of_import(name, package, node)
        elif isinstance(node, ast.Call) and _call_name(node.func) in _IMPORT_CALLS and node.args:
            arg = node.args[0]
            if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
                out.append(Ref(name, arg.value, node.lineno, "string"))
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            args = node.args.posonlyargs + node.args.args
            for arg, default in zip(args[len(args) - len(node.args.defaults):], node.args.defaults,
                                    strict=True):
                if arg.arg in ("package", "module") and isinstance(default, ast.Constant) \
                        and isinstance(default.value, str):
                    out.append(Ref(name, default.value, node.lineno, "string"))
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docstrings:
            s = node.value
            if ("." in s or ":" in s) and _MODULE_STRING.fullmatch(s):
                out.append(Ref(name, s.partition(":")[0], node.lineno, "string"))
    return out


def _is_type_checking_block(node: ast.AST) -> bool:
    if not isinstance(node, ast.If):
        return False
    t = node.test
    return (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or (
        isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING")


def references_of_import(name: str, package: str, node: ast.Import | ast.ImportFrom) -> list[Ref]:
    if isinstance(node, ast.Import):
        return [Ref(name, a.name, node.lineno, "import") for a in node.names]
    if node.level:
        base = package.split(".")[: len(package.split(".")) - node.level + 1]
        module = ".".join(base + ([node.module] if node.module else []))
    else:
        module = node.module or ""
    return [Ref(name, module, node.lineno, "import")] + [
        Ref(name, f"{module}.{a.name}", node.lineno, "import-name") for a in node.names]


def code_lines(text: str) -> int:
    """Lines of ``text`` (Python source) that hold code: blank lines, comment-only lines and the
    lines of docstrings (module, class, function) do not count; every line of another
    multi-line string or statement does."""
    tree = ast.parse(text)
    docstring_lines: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) \
                and node.body and isinstance(node.body[0], ast.Expr) \
                and isinstance(node.body[0].value, ast.Constant) \
                and isinstance(node.body[0].value.value, str):
            doc = node.body[0]
            docstring_lines.update(range(doc.lineno, (doc.end_lineno or doc.lineno) + 1))
    lines: set[int] = set()
    skip = (tokenize.COMMENT, tokenize.NL, tokenize.NEWLINE, tokenize.INDENT, tokenize.DEDENT,
            tokenize.ENDMARKER)
    for tok in tokenize.generate_tokens(io.StringIO(text).readline):
        if tok.type not in skip:
            lines.update(range(tok.start[0], tok.end[0] + 1))
    return len(lines - docstring_lines)


def oversized_modules(mods: dict[str, Path], limit: int = MAX_CODE_LINES,
                      allowed: dict[str, str] | None = None) -> list[str]:
    """"module: N lines of code (limit L)" for every module over ``limit`` not in ``allowed``."""
    allowed = CODE_LINES_ALLOWED if allowed is None else allowed
    out = []
    for name, path in sorted(mods.items()):
        n = code_lines(path.read_text(encoding="utf-8"))
        if n > limit and name not in allowed:
            out.append(f"{name}: {n} lines of code (limit {limit})")
    return out


def layer(name: str) -> str:
    """ "app", "hardware", "core" (the rest of routing), "skills" or "sim"."""
    if _under(name, APP):
        return "app"
    if _under(name, HARDWARE):
        return "hardware"
    return "core" if _under(name, ("routing",)) else name.split(".")[0]


def _under(name: str, prefixes: tuple[str, ...]) -> bool:
    return any(name == p or name.startswith(p + ".") for p in prefixes)


def layer_violations(mods: dict[str, Path]) -> list[str]:
    bad = []
    for name, path in mods.items():
        forbidden = FORBIDDEN.get(layer(name), ())
        bad += [str(r) for r in references(name, path) if _under(r.target, forbidden)]
    return bad


def import_graph(mods: dict[str, Path]) -> dict[str, set[str]]:
    """Module -> the project modules it imports (import statements anywhere in the file; a
    ``from package import module`` points at the module)."""
    graph: dict[str, set[str]] = {m: set() for m in mods}
    for name, path in mods.items():
        for r in references(name, path):
            if r.how == "string" or r.how.startswith("type-"):
                continue
            if r.how == "import-name" and r.target not in mods:
                continue
            if r.target in mods and r.target != name:
                graph[name].add(r.target)
    return graph


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return cycles


# ------------------------------------------------------------------------------------ the rules


def test_the_project_has_its_layers():
    mods = project_modules()
    layers = {layer(m) for m in mods}
    assert {"app", "hardware", "core", "skills", "sim"} <= layers
    assert len([m for m in mods if layer(m) == "skills"]) >= 6


def test_no_layer_names_what_it_must_not():
    assert layer_violations(project_modules()) == []


def test_no_import_cycles_among_project_modules():
    assert import_cycles(import_graph(project_modules())) == []


def test_no_module_is_over_500_lines_of_code():
    assert oversized_modules(project_modules()) == []
    # an allow-list entry must name a module that exists and is still over the limit
    mods = project_modules()
    for name, reason in CODE_LINES_ALLOWED.items():
        assert name in mods and reason, name
        assert code_lines(mods[name].read_text(encoding="utf-8")) > MAX_CODE_LINES, name


def test_skills_import_only_the_allowed_layers_and_never_ground_truth():
    mods = {m: p for m, p in project_modules().items() if layer(m) == "skills"}
    for name, path in mods.items():
        for r in references(name, path):
            if r.how == "string":
                continue
            assert not any(part in GROUND_TRUTH for part in r.target.split(".")), str(r)
            assert r.target.startswith(SKILLS_ALLOWED), str(r)


# ------------------------------------------------------------------- the checker can fail


def _fake_project(tmp_path: Path, files: dict[str, str]) -> dict[str, Path]:
    for rel, text in files.items():
        p = tmp_path / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text, encoding="utf-8")
    for pkg in PACKAGES:
        (tmp_path / pkg).mkdir(exist_ok=True)
        (tmp_path / pkg / "__init__.py").touch()
    return project_modules(tmp_path)


def test_the_checker_catches_every_kind_of_forbidden_reference(tmp_path):
    mods = _fake_project(tmp_path, {
        "routing/tree/runner.py": "def f():\n    from sim.backend import create\n",
        "routing/backend.py": 'FACTORIES = {"sim": "sim.backend:create"}\nNAME = "sim"\n',
        "routing/ik/model.py": 'import importlib.util\nimportlib.util.find_spec("sim")\n',
        "routing/tree/registry.py": 'def load(package="skills"):\n    pass\n',
        "routing/sweep.py": "import routing.app\n",
        "routing/telemetry.py": "from routing.hardware import leap_hand\n",
        "routing/hardware/backend.py": "from sim.robot import ROBOT_XML\n",
        "routing/app/__init__.py": 'import sim.backend\nF = "skills.basic"\n',  # allowed here
        "skills/basic.py": "import mujoco\nfrom routing.hardware.backend import create\n",
        "skills/follow.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import sim.backend\n",
    })
    found = sorted(layer_violations(mods))
    assert found == sorted([
        "routing.tree.runner:2 import sim.backend",
        "routing.tree.runner:2 import-name sim.backend.create",
        "routing.backend:1 string sim.backend",
        "routing.ik.model:2 string sim",
        "routing.tree.registry:1 string skills",
        "routing.sweep:1 import routing.app",
        "routing.telemetry:1 import routing.hardware",
        "routing.telemetry:1 import-name routing.hardware.leap_hand",
        "routing.hardware.backend:1 import sim.robot",
        "routing.hardware.backend:1 import-name sim.robot.ROBOT_XML",
        "skills.basic:1 import mujoco",
        "skills.basic:2 import routing.hardware.backend",
        "skills.basic:2 import-name routing.hardware.backend.create",
        "skills.follow:3 type-import sim.backend",
    ]), found


def test_the_checker_finds_an_import_cycle_also_through_a_function_level_import(tmp_path):
    mods = _fake_project(tmp_path, {
        "sim/gelsight.py": "def bench():\n    from sim.gelsight_record import RecordScene\n",
        "sim/gelsight_record.py": "from sim.gelsight import GelSightSim\n",
        "routing/a.py": "from routing import b\n",
        "routing/b.py": "import routing.c\n",
        "routing/c.py": "from . import a\n",
        "routing/d.py": "import routing.a\n",
        "routing/e.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import routing.f\n",
        "routing/f.py": "import routing.e\n",  # e -> f is for the type checker only: no cycle
    })
    assert import_cycles(import_graph(mods)) == [
        ["routing.a", "routing.b", "routing.c"], ["sim.gelsight", "sim.gelsight_record"]]


def test_the_size_checker_counts_code_only_and_fails_over_the_limit(tmp_path):
    text = ('"""Module docstring,\n\ntwo paragraphs."""\n\n# a comment\n'
            'X = """a multi-line\nstring: code"""\n\n\n'
            'def f(a,\n      b):  # comment after code\n'
            '    """Docstring."""\n    return a + b\n')
    assert code_lines(text) == 2 + 2 + 1  # X (2 lines), def (2 lines), return
    body = "".join(f"V{i} = {i}  # {i}\n\n" for i in range(6))
    mods = _fake_project(tmp_path, {"routing/small.py": body, "sim/big.py": body + "W = 1\n"})
    assert oversized_modules(mods, limit=6) == ["sim.big: 7 lines of code (limit 6)"]
    assert oversized_modules(mods, limit=6, allowed={"sim.big": "generated"}) == []
