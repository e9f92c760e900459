"""The architecture drawn in the README holds in the code: every import of a monocap module (lazy
ones inside functions too) runs to its own floor or one below, and no modules import each other
in a circle.  The floors are read from the README's "Architecture" block, so the picture and the
code cannot drift apart."""
from __future__ import annotations

import ast
import re
from collections import defaultdict
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PKG = REPO / "monocap"
PACKAGES = {p.name for p in PKG.iterdir() if (p / "__init__.py").is_file()}


def _unit(module: str) -> str | None:
    """``monocap.io.bvh`` -> ``io/`` (a subpackage is one unit), ``monocap.cli`` -> ``cli``."""
    parts = module.split(".")[1:]
    if not parts:
        return None                       # the package face (lazy re-exports): not a floor of its own
    return parts[0] + "/" if parts[0] in PACKAGES else parts[0]


def _imports(path: Path) -> set[str]:
    """The monocap modules ``path`` imports (absolute names; relative imports resolved)."""
    rel = path.relative_to(REPO).with_suffix("")
    package = list(rel.parts) if path.name == "__init__.py" else list(rel.parts[:-1])
    if path.name == "__init__.py":
        package = package[:-1]
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = ".".join(package[:len(package) - node.level + 1] + [node.module or ""]).strip(".") \
                if node.level else (node.module or "")
            out |= {base} | {f"{base}.{a.name}" for a in node.names}
    return {m for m in out if m == "monocap" or m.startswith("monocap.")}


def _graph() -> dict[str, set[str]]:
    edges: dict[str, set[str]] = defaultdict(set)
    for f in PKG.rglob("*.py"):
        rel = f.relative_to(REPO).with_suffix("")
        name = ".".join(rel.parts[:-1] if f.name == "__init__.py" else rel.parts)
        u = _unit(name)
        if u is None:
            continue
        for m in _imports(f):
            v = _unit(m)
            if v is not None and v != u:
                edges[u].add(v)
    return edges


def _floors() -> dict[str, int]:
    """README "## Architecture": the first fenced block, one floor a line, top floor first; a
    line is ``names   what they do`` with the names (``cli``, ``bench/``) before two spaces."""
    text = (REPO / "README.md").read_text(encoding="utf-8")
    section = text.split("\n## Architecture", 1)[1]
    block = re.search(r"```[a-z]*\n(.*?)```", section, re.S).group(1)
    lines = [ln for ln in block.splitlines() if ln.strip()]
    floors: dict[str, int] = {}
    for level, line in enumerate(reversed(lines), start=1):
        names = re.split(r"\s{3,}", line.strip(), maxsplit=1)[0]
        for n in names.split():
            floors[n] = level
    return floors


def test_readme_architecture_names_every_module_once():
    floors = _floors()
    units = {_unit(".".join(f.relative_to(REPO).with_suffix("").parts)) for f in PKG.glob("*.py")
             if f.name != "__init__.py"}
    units |= {p + "/" for p in PACKAGES}
    units.discard(None)
    assert units - set(floors) == set(), "modules missing from README.md's Architecture block"
    assert set(floors) - units == set(), "README.md's Architecture block names modules that do not exist"


def test_imports_run_down_the_floors_and_never_in_a_circle():
    floors, edges = _floors(), _graph()
    up = sorted(f"{u} (floor {floors[u]}) imports {v} (floor {floors[v]})"
                for u, vs in edges.items() for v in vs if floors[v] > floors[u])
    assert not up, "imports running back up:\n" + "\n".join(up)

    state: dict[str, int] = {}

    def visit(u: str, path: list[str]) -> None:       # path: the import chain ending in u
        state[u] = 1
        for v in sorted(edges.get(u, ())):
            if state.get(v) == 1:
                pytest.fail("import circle: " + " -> ".join(path[path.index(v):] + [v]))
            if v not in state:
                visit(v, path + [v])
        state[u] = 2

    for u in sorted(edges):
        if u not in state:
            visit(u, [u])
