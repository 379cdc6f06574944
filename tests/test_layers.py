"""The layers read top-down: no two modules of services/, clients/, trustlab/ import each other
(directly or round a longer circle), and nothing in services/ or clients/ imports trustlab/.

Read from the source with ast, nothing imported; every import counts, those inside functions
too (a lazy import still ties the two modules together).
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("services", "clients", "trustlab")
LOWER = ("services", "clients")  #: may never import trustlab

#: imports known to break the rules, each until the change that removes it; keep it empty
ALLOWED: dict[tuple[str, str], str] = {}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for pkg in PACKAGES for p in sorted((ROOT / pkg).rglob("*.py"))}


def imports(name: str, path: Path, known: set[str]) -> set[str]:
    """The project's modules that ``name`` imports (a package's __init__ only when it is named
    itself, not for each of its submodules)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()

    def add(target: str) -> None:
        while target and target not in known:  # `import a.b.c` names a.b.c; a function of it names less
            target = target.rpartition(".")[0]
        if target and target != name:
            found.add(target)

    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                add(alias.name)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            if source.split(".")[0] not in PACKAGES:
                continue
            for alias in node.names:
                sub = f"{source}.{alias.name}"
                add(sub if sub in known else source)
    return found


def graph() -> dict[str, set[str]]:
    found = modules()
    known = set(found)
    return {name: imports(name, path, known) for name, path in found.items()}


def circles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(edges.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return found


def without_allowed(edges: dict[str, set[str]]) -> dict[str, set[str]]:
    return {a: {b for b in targets if (a, b) not in ALLOWED} for a, targets in edges.items()}


def test_no_import_circles():
    found = circles(without_allowed(graph()))
    assert found == [], "modules importing each other (round a circle): " + "; ".join(" <-> ".join(c) for c in found)


def test_services_and_clients_never_import_trustlab():
    upward = sorted((a, b) for a, targets in without_allowed(graph()).items() for b in targets
                    if a.split(".")[0] in LOWER and b.split(".")[0] == "trustlab")
    assert upward == [], "imports up the layers: " + ", ".join(f"{a} -> {b}" for a, b in upward)


def test_every_allowed_import_still_exists():
    edges = graph()
    gone = sorted(edge for edge in ALLOWED if edge[1] not in edges.get(edge[0], set()))
    assert gone == [], f"no longer imported, remove from ALLOWED: {gone}"


def test_the_reader_finds_circles_and_imports():
    """The checks on a made-up tree, so a reader that found nothing cannot pass them."""
    edges = {"a.x": {"a.y"}, "a.y": {"a.z"}, "a.z": {"a.x"}, "a.w": {"a.x"}}
    assert circles(edges) == [["a.x", "a.y", "a.z"]]
    assert circles({"a.x": {"a.y"}, "a.y": set()}) == []
    real = graph()
    assert "services.agent.records" in real["services.agent.results"]  # a top-level import
    assert "trustlab.system" in real["trustlab.experiment"]  # one inside a function
    assert "services.agent.results" in real["services.agent.app"]  # a relative one (from .results)
