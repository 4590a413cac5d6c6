"""No import cycles in gcs_estimator or sim_vehicle, computed from the source (ast), not by importing.

Every ``import`` / ``from … import`` statement counts, wherever it is — at module level, or inside a
function or ``if`` (a local import hides a cycle from the interpreter at load time, not from the reader).
``from pkg import name`` is an edge to ``pkg.name`` when that is a module, else to ``pkg`` (its
``__init__``). Implicit parent-package loading is not an edge (a package's ``__init__`` never needs its
children to be loaded first).

ALLOWED_CYCLES lists cycles accepted for a reason written beside each (none today). A listed cycle that
no longer exists fails the test too, so the list cannot go stale.
"""
from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("gcs_estimator", "sim_vehicle", "simlab", "confschema", "sweeplab", "mavsign")

# TEMPORARY — each entry is removed by the branch named beside it (issue 8); the lead empties this at merge.
ALLOWED_CYCLES: dict[frozenset[str], str] = {}


def modules(root: Path = ROOT) -> dict[str, Path]:
    """Dotted module name → file, for every .py file of PACKAGES."""
    out = {}
    for pkg in PACKAGES:
        for f in sorted((root / pkg).rglob("*.py")):
            parts = list(f.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = f
    return out


def _runtime_nodes(tree: ast.AST):
    """Every node, except the bodies of ``if TYPE_CHECKING:`` (imports for annotations only: they never run,
    so they cannot form an import cycle)."""
    todo = [tree]
    while todo:
        node = todo.pop()
        yield node
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and getattr(child.test, "id", getattr(child.test, "attr", None)) == "TYPE_CHECKING":
                todo.extend(child.orelse)
                continue
            todo.append(child)


def import_graph(mods: dict[str, Path]) -> dict[str, set[str]]:
    """module → the package modules it imports (anywhere in its source, local imports included)."""
    def resolve(name: str) -> str | None:
        while name and name not in mods:
            name = name.rpartition(".")[0]
        return name or None

    graph: dict[str, set[str]] = {m: set() for m in mods}
    for mod, path in mods.items():
        package = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
        for node in _runtime_nodes(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
            if isinstance(node, ast.Import):
                targets = [resolve(a.name) for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")[: len(package.split(".")) - node.level + 1]
                    src = ".".join(base + ([node.module] if node.module else []))
                else:
                    src = node.module or ""
                targets = []
                for a in node.names:
                    sub = f"{src}.{a.name}"
                    targets.append(sub if sub in mods else resolve(src))
            else:
                continue
            graph[mod].update(t for t in targets if t is not None and t != mod)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[frozenset[str]]:
    """The strongly connected components with more than one module (Tarjan), i.e. the import cycles."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[frozenset[str]] = []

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
                found.append(frozenset(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def _describe(comp: frozenset[str], graph: dict[str, set[str]]) -> str:
    edges = sorted(f"{a} -> {b}" for a in comp for b in graph[a] if b in comp)
    return "{" + ", ".join(sorted(comp)) + "}: " + "; ".join(edges)


def test_the_checker_finds_a_cycle_hidden_in_a_function(tmp_path):
    """GIVEN a two-module package whose cycle goes through an import inside a function
    WHEN the graph is computed THEN the cycle is reported (so a clean result below means something)."""
    pkg = tmp_path / "gcs_estimator"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "a.py").write_text("from . import b\n")
    (pkg / "sub" / "b.py").write_text("def f():\n    from gcs_estimator.sub.a import x\n")
    (tmp_path / "sim_vehicle").mkdir()
    (tmp_path / "sim_vehicle" / "__init__.py").write_text("")
    found = cycles(import_graph(modules(tmp_path)))
    assert found == [frozenset({"gcs_estimator.sub.a", "gcs_estimator.sub.b"})]


def test_no_import_cycles():
    """GIVEN the source of gcs_estimator and sim_vehicle WHEN the import graph is computed
    THEN it has no cycle except the temporarily allowed ones, each of which still exists."""
    graph = import_graph(modules())
    assert len(graph) > 50, "the package files were not found"
    found = cycles(graph)
    new = [c for c in found if c not in ALLOWED_CYCLES]
    gone = [ALLOWED_CYCLES[c] for c in ALLOWED_CYCLES if c not in found]
    assert not new, "import cycles:\n  " + "\n  ".join(_describe(c, graph) for c in new)
    assert not gone, f"allowed cycles that no longer exist (remove them from ALLOWED_CYCLES): {gone}"


PURE_CORE = ("gcs_estimator.model", "gcs_estimator.laws", "gcs_estimator.estimation", "gcs_estimator.control")
NOT_FROM_THE_CORE = ("gcs_estimator.outputs", "gcs_estimator.runtime", "gcs_estimator.cli", "gcs_estimator.link.mavlink",
                     "gcs_estimator.link.tlog")


def test_the_pure_core_imports_no_outputs_runtime_or_sockets():
    """GIVEN the estimator, laws and control modules (pure code: arrays and dt in, arrays out)
    WHEN their imports are listed THEN none reaches the outputs (records, CSV), the runtime or the
    socket/log side of the link — e.g. the control step returns a result and the row is filled outside."""
    graph = import_graph(modules())

    def under(m: str, prefixes) -> bool:
        return any(m == p or m.startswith(p + ".") for p in prefixes)

    bad = sorted(f"{a} -> {b}" for a in graph if under(a, PURE_CORE) for b in graph[a] if under(b, NOT_FROM_THE_CORE))
    assert not bad, "the pure core imports: " + "; ".join(bad)
