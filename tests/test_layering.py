"""The package's import graph: no circle (lazy imports inside functions included), and the configs'
home, ``pref_torchrl.config``, imports nothing above it (the entry points and training loops)."""
from __future__ import annotations

import ast
from pathlib import Path

import networkx as nx

PACKAGE = Path(__file__).resolve().parents[1] / "pref_torchrl"

#: what pref_torchrl.config may not import: the modules that use it
ABOVE_CONFIG = ("pref_torchrl.cli", "pref_torchrl.__main__", "pref_torchrl.demo", "pref_torchrl.trainers",
                "pref_torchrl.benchmark", "pref_torchrl.viz", "pref_torchrl.hydra_callbacks")


def _modules(root: Path) -> dict[str, tuple[Path, bool]]:
    out = {}
    for path in root.rglob("*.py"):
        parts = list(path.relative_to(root.parent).with_suffix("").parts)
        is_package = parts[-1] == "__init__"
        out[".".join(parts[:-1] if is_package else parts)] = (path, is_package)
    return out


def import_graph(root: Path = PACKAGE) -> nx.DiGraph:
    """Module -> every module of the package it imports, at the top or inside a function.

    ``from a.b import c`` points at ``a.b.c`` when that is a module, else at ``a.b``; a package's
    own ``__init__`` is not counted as imported by its submodules (Python runs it first, but it
    is not a dependency the submodule chose).
    """
    modules = _modules(root)
    top = root.name
    graph = nx.DiGraph()
    for name, (path, is_package) in modules.items():
        graph.add_node(name)
        base = name if is_package else name.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                wanted = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    parts = base.split(".")
                    parts = parts[: len(parts) - (node.level - 1)]
                    source = ".".join(parts + ([node.module] if node.module else []))
                else:
                    source = node.module or ""
                wanted = [f"{source}.{a.name}" if f"{source}.{a.name}" in modules else source for a in node.names]
            else:
                continue
            for target in wanted:
                if target.split(".")[0] != top:
                    continue
                while target not in modules and "." in target:
                    target = target.rpartition(".")[0]
                if target in modules and target != name:
                    graph.add_edge(name, target, line=node.lineno)
    return graph


def test_the_import_graph_reads_lazy_imports():
    graph = import_graph()
    assert graph.has_edge("pref_torchrl.cli", "pref_torchrl.trainers.pbrl")  # imported inside main()
    assert graph.has_edge("pref_torchrl.config.schema", "pref_torchrl.envs.make")  # inside __post_init__


def test_no_import_circle_among_the_package_modules():
    graph = import_graph()
    circles = [sorted(c) for c in nx.strongly_connected_components(graph) if len(c) > 1]
    examples = [" -> ".join(next(nx.simple_cycles(graph.subgraph(c)))) for c in circles]
    assert not circles, f"import circles: {examples}"


def test_the_config_package_imports_nothing_above_it():
    graph = import_graph()
    bad = sorted((m, t) for m, t in graph.edges if m.startswith("pref_torchrl.config")
                 and any(t == a or t.startswith(a + ".") for a in ABOVE_CONFIG))
    assert not bad, f"pref_torchrl.config imports modules that use it: {bad}"
    # and nothing below it reaches up into it but through its public package
    users = sorted(m for m, t in graph.edges if t.startswith("pref_torchrl.config")
                   and m.split(".")[1] in ("graph", "reward", "teachers", "acquisition", "metrics", "transforms"))
    assert not users, f"modules below the configs import them: {users}"
