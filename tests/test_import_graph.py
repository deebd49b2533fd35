"""The package's import graph (issue #48): no circle, no private name imported across modules.

Every ``import``/``from … import`` in ``pixer_cv/`` (top-level and inside functions) is an edge
between modules (a package is its ``__init__``); a circle is a strongly connected component of
more than one module.
"""
from __future__ import annotations

import ast
from pathlib import Path
from typing import Dict, List, Set, Tuple

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "pixer_cv"


def module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def modules() -> Dict[str, Path]:
    return {module_name(p): p for p in PKG.rglob("*.py")}


def _resolve(name: str, known: Set[str]) -> str:
    """The longest known module that ``name`` starts with ('' if none)."""
    while name and name not in known:
        name = name.rpartition(".")[0]
    return name


def edges() -> Tuple[Dict[str, Set[str]], List[Tuple[str, str, str]]]:
    """(module → modules it imports, [(importer, module, private name)])."""
    mods = modules()
    known = set(mods)
    graph: Dict[str, Set[str]] = {m: set() for m in mods}
    private: List[Tuple[str, str, str]] = []
    for mod, path in mods.items():
        is_pkg = path.name == "__init__.py"
        base = mod.split(".") if is_pkg else mod.split(".")[:-1]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                for a in node.names:
                    target = _resolve(a.name, known)
                    if target and target != mod:
                        graph[mod].add(target)
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    anchor = base[: len(base) - (node.level - 1)]
                    src = ".".join(anchor + ([node.module] if node.module else []))
                else:
                    src = node.module or ""
                if not src.startswith("pixer_cv"):
                    continue
                for a in node.names:
                    full = f"{src}.{a.name}"
                    target = full if full in known else _resolve(src, known)
                    if target and target != mod:
                        graph[mod].add(target)
                    if a.name.startswith("_") and not a.name.startswith("__") and full not in known:
                        private.append((mod, src, a.name))
    return graph, private


def circles(graph: Dict[str, Set[str]]) -> List[List[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: Dict[str, int] = {}
    low: Dict[str, int] = {}
    stack: List[str] = []
    on: Set[str] = set()
    out: List[List[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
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

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def _parent_packages(graph: Dict[str, Set[str]]) -> Dict[str, Set[str]]:
    """The graph without the edges from a package's ``__init__`` to its own submodules (a
    package's lazy name table: importing the package does not import them) — those are not
    circles a reader meets."""
    return {m: {t for t in ts if not t.startswith(m + ".")} for m, ts in graph.items()}


def test_the_graph_sees_real_edges():
    graph, _ = edges()
    assert "pixer_cv.policies" in graph["pixer_cv.wrapper"]
    assert "pixer_cv.spreads" in graph["pixer_cv.policies"]
    assert circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert circles({"a": {"b"}, "b": set()}) == []


def test_no_import_circle():
    graph, _ = edges()
    assert circles(_parent_packages(graph)) == []


def test_no_private_name_imported_across_modules():
    _, private = edges()
    assert private == []
