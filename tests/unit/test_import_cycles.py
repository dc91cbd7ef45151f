"""No import cycle among the project's modules, nor among its three packages.

A cycle patched with an import inside a function still couples the two modules both ways and
breaks as soon as someone moves the import to the top, so every import counts here, lazy ones
included; only ``if TYPE_CHECKING:`` blocks are left out (they never run). Packages must
layer: es_tasks imports neither of the others, es_optimizer does not import es_evaluators.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

from conftest import REPO

PACKAGES = ("es_tasks", "es_optimizer", "es_evaluators")

#: Cycles known and owned elsewhere, each as the set of modules it runs through, with the
#: files to change named beside it. Remove an entry with the cycle; an entry whose cycle is
#: gone fails too, so the list never outlives its cycles.
KNOWN_CYCLES: frozenset[frozenset[str]] = frozenset()


def module_files() -> dict[str, Path]:
    """Every module of :data:`PACKAGES` by dotted name (a package by its ``__init__``)."""
    modules = {}
    for package in PACKAGES:
        for path in sorted((REPO / package).rglob("*.py")):
            parts = list(path.relative_to(REPO).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            modules[".".join(parts)] = path
    return modules


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _imports_in(node: ast.AST) -> Iterator[ast.Import | ast.ImportFrom]:
    """Every import statement in ``node``, at any depth, outside TYPE_CHECKING blocks."""
    if isinstance(node, (ast.Import, ast.ImportFrom)):
        yield node
        return
    if isinstance(node, ast.If) and _is_type_checking(node.test):
        for stmt in node.orelse:
            yield from _imports_in(stmt)
        return
    for child in ast.iter_child_nodes(node):
        yield from _imports_in(child)


def imports_of(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The project modules that module ``name`` (at ``path``) imports."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in _imports_in(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        else:
            base = node.module or ""
            if node.level:  # relative: from the package, one level up per extra dot
                anchor = package.split(".")
                anchor = anchor[:len(anchor) - (node.level - 1)]
                base = ".".join([*anchor, base] if base else anchor)
            # ``from pkg import sub`` imports the module pkg.sub where there is one
            targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in modules else base
                       for alias in node.names]
        for target in targets:
            while target and target not in modules:  # ``import a.b.c`` of a name inside a.b
                target = target.rpartition(".")[0]
            if target and target != name:
                found.add(target)
    return found


def import_graph() -> dict[str, set[str]]:
    modules = module_files()
    return {name: imports_of(name, path, modules) for name, path in modules.items()}


def cycles(graph: dict[str, set[str]]) -> list[frozenset[str]]:
    """The strongly connected components of more than one node (Tarjan, iteratively)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found = []
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, edges = work[-1]
            for nxt in edges:
                if nxt not in index:
                    index[nxt] = low[nxt] = len(index)
                    stack.append(nxt)
                    on_stack.add(nxt)
                    work.append((nxt, iter(sorted(graph.get(nxt, ())))))
                    break
                if nxt in on_stack:
                    low[node] = min(low[node], index[nxt])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    component = set()
                    while True:
                        member = stack.pop()
                        on_stack.discard(member)
                        component.add(member)
                        if member == node:
                            break
                    if len(component) > 1:
                        found.append(frozenset(component))
    return found


def test_the_walker_counts_lazy_imports_but_not_type_checking_blocks(tmp_path):
    source = ("from typing import TYPE_CHECKING\n"
              "if TYPE_CHECKING:\n    from pkg import c\nelse:\n    import pkg.d\n"
              "def f():\n    from pkg import b\n    from . import e\n    from .b import name\n")
    modules = {name: tmp_path / f"{name}.py" for name in ("pkg.a", "pkg.b", "pkg.c", "pkg.d",
                                                           "pkg.e")}
    modules["pkg"] = tmp_path / "__init__.py"
    modules["pkg.a"].write_text(source)
    assert imports_of("pkg.a", modules["pkg.a"], modules) == {"pkg.b", "pkg.d", "pkg.e"}
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [frozenset("abc")]


def test_no_module_imports_itself_through_others():
    found = set(cycles(import_graph()))
    unknown = found - KNOWN_CYCLES
    assert not unknown, "import cycles: " + "; ".join(
        " <-> ".join(sorted(cycle)) for cycle in unknown)
    assert not KNOWN_CYCLES - found, f"known cycles that are gone: {KNOWN_CYCLES - found}"


def test_packages_layer_tasks_then_optimizer_then_evaluators():
    graph = import_graph()
    rank = {package: i for i, package in enumerate(PACKAGES)}
    upward = sorted(f"{name} -> {target}" for name, targets in graph.items()
                    for target in targets
                    if rank[target.split(".")[0]] > rank[name.split(".")[0]])
    assert not upward, upward


#: What es_evaluators may use of es_optimizer, as its package.xml says: the shared evaluation
#: layer, the policy runtime and the ROS layer.
EVALUATOR_SURFACE = ("es_optimizer.evaluation", "es_optimizer.controller", "es_optimizer.ros")


def test_evaluators_use_only_the_documented_part_of_the_optimizer():
    graph = import_graph()
    outside = sorted(f"{name} -> {target}" for name, targets in graph.items()
                     if name.startswith("es_evaluators")
                     for target in targets
                     if target.startswith("es_optimizer")
                     and not any(target == s or target.startswith(s + ".")
                                 for s in EVALUATOR_SURFACE))
    assert not outside, outside
