"""The project's layers, read from its imports: ``python -m trustlab.layers`` prints them.

Bottom to top (each layer imports only from its own and those below it):

    domain     the learner and its step, the seed tree, records, metrics, errors (imports no other layer)
    robot      clients/: the simulated and the real robot
    services   services/: common (the HTTP shell, the scene) and one package per service
    trustlab   the CLI, launcher, experiment runner, analysis, sweeps, envs
    bench      the benchmarks

Between services, a service imports another's ``client`` and ``schemas`` only, never its
internals, and ``services.common`` imports no service. No two modules import each other,
directly or round a longer circle. Every import counts: those inside functions and under
``TYPE_CHECKING`` too (a lazy import still ties the two modules together). Read from the
source with ast: nothing of the project is imported.
"""

from __future__ import annotations

import ast
import sys
from collections import Counter
from collections.abc import Iterable, Mapping
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: (layer, its top-level folders), bottom first
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("domain", ("domain",)),
    ("robot", ("clients",)),
    ("services", ("services",)),
    ("trustlab", ("trustlab",)),
    ("bench", ("bench",)),
)
PACKAGES = tuple(folder for _, folders in LAYERS for folder in folders)
#: what a service may import of another service
PUBLIC = ("client", "schemas")
SHARED = "common"  #: services.common: below every service


def layer_of(module: str) -> int:
    top = module.split(".")[0]
    return next(i for i, (_, folders) in enumerate(LAYERS) if top in folders)


def module_name(path: Path, root: Path = ROOT) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def modules(root: Path = ROOT) -> dict[str, Path]:
    return {module_name(p, root): p for pkg in PACKAGES for p in sorted((root / pkg).rglob("*.py"))}


def imports(name: str, source: str, known: set[str], *, is_package: bool = False) -> set[str]:
    """The project's modules that module ``name`` (its ``source``) imports, with the packages whose
    ``__init__`` the import runs (except ``name``'s own packages)."""
    package = name if is_package else name.rpartition(".")[0]
    found: set[str] = set()

    own = {".".join(name.split(".")[:k]) for k in range(1, name.count(".") + 2)}

    def add(target: str) -> None:
        while target and target not in known:  # `import a.b.c` names a.b.c; a function of it names less
            target = target.rpartition(".")[0]
        if target and target != name:
            found.add(target)
        # importing a.b.c runs a/__init__ and a/b/__init__ first: those of other packages count
        for k in range(1, target.count(".") + 1):
            parent = ".".join(target.split(".")[:k])
            if parent in known and parent not in own:
                found.add(parent)

    for node in ast.walk(ast.parse(source, name)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                add(alias.name)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                origin = ".".join(base + ([node.module] if node.module else []))
            else:
                origin = node.module or ""
            if origin.split(".")[0] not in PACKAGES:
                continue
            for alias in node.names:
                sub = f"{origin}.{alias.name}"
                add(sub if sub in known else origin)
    return found


def graph(root: Path = ROOT) -> dict[str, set[str]]:
    """{module: the project's modules it imports} of the tree at ``root``."""
    found = modules(root)
    known = set(found)
    return {name: imports(name, path.read_text(encoding="utf-8"), known, is_package=path.name == "__init__.py")
            for name, path in found.items()}


def service_of(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if parts[0] == "services" and len(parts) > 1 else None


def violation(source: str, target: str) -> str | None:
    """Why ``source`` may not import ``target``, or None when it may."""
    if layer_of(target) > layer_of(source):
        return f"up the layers ({LAYERS[layer_of(source)][0]} -> {LAYERS[layer_of(target)][0]})"
    mine, theirs = service_of(source), service_of(target)
    if theirs is None or mine == theirs or theirs == SHARED and mine is not None:
        return None
    if mine == SHARED:
        return "services.common imports a service"
    if mine is not None and len(target.split(".")) > 2 and target.split(".")[2] not in PUBLIC:
        return f"into another service's internals (only its {' and '.join(PUBLIC)})"
    return None


def violations(edges: Mapping[str, Iterable[str]]) -> list[tuple[str, str, str]]:
    """(importer, imported, why) of every import against the layers, sorted."""
    return sorted((a, b, why) for a, targets in edges.items() for b in targets
                  if (why := violation(a, b)) is not None)


def circles(edges: Mapping[str, Iterable[str]]) -> list[list[str]]:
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


def group(module: str) -> str:
    """The unit a reader sees in the picture: a service's package, or a top-level folder."""
    return "services." + service_of(module) if service_of(module) else module.split(".")[0]


def describe(edges: Mapping[str, Iterable[str]]) -> str:
    """The layers top-down, each group with the groups it imports and how many imports."""
    counts: Counter[tuple[str, str]] = Counter(
        (group(a), group(b)) for a, targets in edges.items() for b in targets if group(a) != group(b))
    groups = sorted({group(m) for m in edges}, key=lambda g: (-layer_of(g), g))
    lines = []
    for i, (layer, folders) in reversed(list(enumerate(LAYERS))):
        lines.append(f"{layer} ({', '.join(f + '/' for f in folders)})")
        for g in (g for g in groups if layer_of(g) == i):
            used = sorted(((b, n) for (a, b), n in counts.items() if a == g), key=lambda t: (-layer_of(t[0]), t[0]))
            lines.append(f"  {g:<22} -> " + (", ".join(f"{b} ({n})" for b, n in used) or "nothing of the project"))
    bad, loops = violations(edges), circles(edges)
    lines.append("")
    lines.append(f"{sum(len(set(t)) for t in edges.values())} imports between {len(edges)} modules; "
                 f"{len(bad)} against the layers, {len(loops)} circles")
    lines += [f"  {a} -> {b}: {why}" for a, b, why in bad]
    lines += ["  circle: " + " <-> ".join(c) for c in loops]
    return "\n".join(lines)


def main() -> int:
    edges = graph()
    print(describe(edges))
    return 1 if violations(edges) or circles(edges) else 0


if __name__ == "__main__":
    sys.exit(main())
