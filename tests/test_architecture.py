"""The structure the README promises: no import cycles between modules, and dependencies that
point one way (shared data types at the bottom, the daemon at the top).

Imports are read from the source (every ``import`` statement, at module level, inside functions
and under ``TYPE_CHECKING`` alike), so a lazy import that closes a cycle is found too.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("mios", "services")
GENERATED = ("mios/interface/pb",)

# rank of each top-level part of the daemon: a module may import only from its own rank or lower
# (one rank may hold two parts that meet: interface and telemetry are one layer)
RANKS: dict[str, int] = {
    "mios": 0,  # the package root (version only)
    "mios.errors": 0,
    "mios.types": 1,
    "mios.codec": 1,
    "mios.config": 1,
    "mios.jit": 1,  # the kernels' dispatch-free entry points (numba only)
    "mios.model": 2,
    "mios.control": 2,
    "mios.body": 3,
    "mios.safety": 3,
    "mios.memory": 3,
    "mios.skills": 3,
    "mios.taxonomy": 2,  # process definitions, catalogue and synthesis: pure data and maths
    "mios.taxonomy.skill": 4,  # ... except the two modules that turn a synthesis into a skill type
    "mios.taxonomy.report": 4,
    "mios.core": 4,
    "mios.viz": 5,  # recordings, live Foxglove server, dashboard
    "mios.tasks": 5,
    "mios.interface": 6,
    "mios.telemetry": 6,
    "mios.daemon": 7,
    "mios.warm": 8,
    "mios.cli": 8,
    "mios.planning": 8,  # mios-plan: its own command, a client of the daemons
    "services": 9,
}
BOTTOM = ("mios.errors", "mios.types", "mios.codec")


def _modules() -> dict[str, Path]:
    out: dict[str, Path] = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            rel = path.relative_to(ROOT)
            if any(str(rel).startswith(g) for g in GENERATED):
                continue
            parts = list(rel.with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(parts)] = path
    return out


MODULES = _modules()


def _imports(name: str, path: Path) -> set[str]:
    """The project modules ``name`` imports (a ``from pkg import sub`` counts as ``pkg.sub``)."""
    is_pkg = path.name == "__init__.py"
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".")
                base = base[: len(base) - node.level + (1 if is_pkg else 0)]
                mod = ".".join([*base, *([node.module] if node.module else [])])
            else:
                mod = node.module or ""
            subs = [f"{mod}.{a.name}" for a in node.names if f"{mod}.{a.name}" in MODULES]
            found.update(subs)
            if len(subs) < len(node.names):
                found.add(mod)
    return {m for m in found if m in MODULES and m != name}


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def _part(module: str) -> str:
    """The most specific entry of RANKS that ``module`` belongs to."""
    parts = module.split(".")
    for n in range(len(parts), 0, -1):
        if ".".join(parts[:n]) in RANKS:
            return ".".join(parts[:n])
    return module


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []
    counter = 0
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    out.append(sorted(comp))
    return out


def test_the_cycle_finder_finds_a_cycle() -> None:
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycles_between_modules() -> None:
    assert len(GRAPH) > 100  # the whole code base was read
    assert _cycles(GRAPH) == []


def test_every_part_has_a_rank() -> None:
    assert {_part(m) for m in MODULES} <= set(RANKS), sorted({_part(m) for m in MODULES} - set(RANKS))


def test_dependencies_point_down() -> None:
    wrong = [
        f"{src} -> {dst}"
        for src, deps in GRAPH.items()
        for dst in deps
        if RANKS[_part(dst)] > RANKS[_part(src)]
    ]
    assert wrong == []


def test_the_bottom_layer_imports_only_the_bottom_layer() -> None:
    for src, deps in GRAPH.items():
        if _part(src) in BOTTOM:
            assert {_part(d) for d in deps} <= set(BOTTOM), (src, deps)


def test_the_core_loop_and_telemetry_know_nothing_above_them() -> None:
    # the loop gets its skill-engine warm-up passed in; telemetry encodes with mios.codec
    assert not any(d.startswith("mios.skills") for m in GRAPH if m.startswith("mios.core") for d in GRAPH[m])
    assert not any(d.startswith("mios.interface") for d in GRAPH["mios.telemetry.publisher"])


def test_the_learning_service_uses_only_the_daemons_protocols() -> None:
    allowed = ("mios.errors", "mios.interface.client", "mios.interface.pb", "mios.codec")
    for src, deps in GRAPH.items():
        if src.startswith("services"):
            bad = [d for d in deps if d.startswith("mios") and not d.startswith(allowed)]
            assert bad == [], (src, bad)
