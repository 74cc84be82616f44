"""Every YAML example in docs/*.md and README.md validates as the page says it would.

An example is a fenced ``yaml`` block. It is checked as what it shows:

- a whole tree file (it has ``tree:``), or a file the page names in its first line
  (``# follow_and_place.yaml``: written next to the others so that includes find it);
- a node (its first key is a node keyword or ``include``): put under ``tree:``, after a
  RobustGrasp (a node of a tree that has grasped the cable);
- top-level sections (``scene:``, ``success:``, ``run:``, ``data:``, ``blackboard:``, ...):
  completed with a one-skill tree;
- a hardware file (``arm:``, ``hand:``, ``tactile:``): read by ``HardwareConfig.load``.

Tree examples are loaded with ``routing.tree.loader.load_tree`` (what ``routing validate``
does). A failure names the page and the line of the block.
"""

from __future__ import annotations

import re
import textwrap
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parents[1]
PAGES = [*sorted((REPO / "docs").glob("*.md")), REPO / "README.md"]
FENCE = re.compile(r"^```yaml[ \t]*\n(.*?)^```", re.S | re.M)
NAMED = re.compile(r"^#\s*([\w./-]+\.ya?ml)\s*$")
TOP_LEVEL = {"version", "name", "description", "params", "data", "blackboard", "scene", "randomize",
             "success", "run"}
HARDWARE = {"arm", "hand", "tactile", "control_rate_hz", "safe_policy"}


def _blocks() -> list[tuple[str, int, str]]:
    out = []
    for page in PAGES:
        text = page.read_text(encoding="utf-8")
        for m in FENCE.finditer(text):
            line = text.count("\n", 0, m.start()) + 2  # first line inside the fence
            out.append((str(page.relative_to(REPO)), line, m.group(1)))
    return out


BLOCKS = _blocks()


def _named_files(page: str) -> dict[str, str]:
    """Files a page names (``# NAME.yaml`` as the block's first line)."""
    out = {}
    for p, _, body in BLOCKS:
        first = body.splitlines()[0] if body.strip() else ""
        m = NAMED.match(first)
        if p == page and m:
            out[m.group(1)] = body
    return out


def _as_tree_file(body: str) -> str | None:
    """The example as a complete tree file, or None when it is not an example of one."""
    from routing.tree.schema import CONSTRUCTS

    data = yaml.safe_load(body)
    if not isinstance(data, dict) or not data:
        return None
    keys = list(data)
    if "tree" in data:
        return body
    if keys[0] in CONSTRUCTS or keys[0] == "include":
        # a node of a larger tree, after the cable was grasped (skills that continue the
        # held grasp need a skill that makes one before them)
        node = textwrap.indent(body, "      ")
        return "tree:\n  sequence:\n    - skill: RobustGrasp\n    - " + node[6:]
    if set(keys) <= TOP_LEVEL:
        return body + "\ntree: {skill: Wait}\n"
    return None


def test_the_pages_have_examples():
    pages = {p for p, _, _ in BLOCKS}
    assert "docs/trees.md" in pages
    assert sum(p == "docs/trees.md" for p, _, _ in BLOCKS) >= 15


@pytest.mark.parametrize(("page", "line", "body"), BLOCKS,
                         ids=[f"{p}:{line}" for p, line, _ in BLOCKS])
def test_example_validates(page, line, body, tmp_path):
    from routing.errors import RoutingError
    from routing.tree.loader import load_tree

    for name, text in _named_files(page).items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text, encoding="utf-8")
    first = body.splitlines()[0] if body.strip() else ""
    if NAMED.match(first):
        pytest.skip("a named file: checked through the examples that include it")
    data = yaml.safe_load(body)
    if isinstance(data, dict) and "arm" in data and set(data) <= HARDWARE:
        from routing.hardware import HardwareConfig

        path = tmp_path / "hw.yaml"
        path.write_text(body, encoding="utf-8")
        try:
            HardwareConfig.load(path)
        except RoutingError as exc:
            pytest.fail(f"{page}:{line}: the hardware file does not load: {exc}")
        return
    text = _as_tree_file(body)
    assert text is not None, f"{page}:{line}: not a tree file, node or section example"
    path = tmp_path / "example.yaml"
    path.write_text(text, encoding="utf-8")
    try:
        load_tree(path)
    except RoutingError as exc:
        pytest.fail(f"{page}:{line}: the example does not validate: {exc}")


def test_named_files_are_used_by_an_example():
    for page in {p for p, _, _ in BLOCKS}:
        for name in _named_files(page):
            users = [b for p, _, b in BLOCKS if p == page and f"include: {name}" in b]
            assert users, f"{page}: {name} is shown but no example includes it"
