"""The import graph of the source tree (every import statement, also those inside
functions, read with ``ast``): no two modules import each other, directly or round a
longer loop, and nothing under ``ssomotion/`` imports the ``viewer`` package except the
sub-commands that open its window."""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: The only library modules that may import ``viewer`` (each only when run).
OPENS_THE_WINDOW = {"ssomotion.commands.view", "ssomotion.commands.demo", "ssomotion.commands.bench"}


def modules() -> dict[str, Path]:
    out = {}
    for top in ("ssomotion", "viewer"):
        for f in sorted((ROOT / top).rglob("*.py")):
            parts = f.relative_to(ROOT).with_suffix("").parts
            out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = f
    return out


def import_graph() -> dict[str, set[str]]:
    """``{module: modules it imports}`` among the tree's own modules. ``from pkg import
    sub`` counts as importing the submodule ``pkg.sub`` when there is one (Python runs the
    package's ``__init__`` first either way; a package importing its own submodules is
    how a package is built, not a loop)."""
    mods = modules()
    edges: dict[str, set[str]] = defaultdict(set)
    for name, path in mods.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                found = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")[: len(package.split(".")) - node.level + 1]
                    mod = ".".join(base + ([node.module] if node.module else []))
                else:
                    mod = node.module or ""
                subs = [f"{mod}.{a.name}" for a in node.names if f"{mod}.{a.name}" in mods]
                found = subs if subs and len(subs) == len(node.names) else [mod, *subs]
            else:
                continue
            edges[name].update(m for m in found if m in mods and m != name)
    return edges


def loops(edges: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(edges.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


def test_no_two_modules_import_each_other():
    edges = import_graph()
    assert len(edges) > 100  # the graph was read
    assert "ssomotion.synthesis.rollout" in edges["ssomotion.synthesis.api"]  # an import it must see
    assert loops(edges) == []


def test_the_loop_finder_finds_a_loop():
    assert loops({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_only_the_window_commands_import_the_viewer():
    edges = import_graph()
    reach = sorted(m for m, deps in edges.items() if m.startswith("ssomotion") and any(d.startswith("viewer") for d in deps))
    assert set(reach) <= OPENS_THE_WINDOW, reach
    assert "ssomotion.commands.view" in reach
