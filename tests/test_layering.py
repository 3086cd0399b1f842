"""The package's import graph: no circle (lazy imports inside functions included), the configs'
home, ``pref_torchrl.config``, imports nothing above it (the entry points and training loops), and no
package imports one of a higher layer (:data:`LAYERS`)."""
from __future__ import annotations

import ast
from pathlib import Path

import networkx as nx

PACKAGE = Path(__file__).resolve().parents[1] / "pref_torchrl"

#: what pref_torchrl.config may not import: the modules that use it
ABOVE_CONFIG = ("pref_torchrl.cli", "pref_torchrl.__main__", "pref_torchrl.demo", "pref_torchrl.trainers",
                "pref_torchrl.evaluation", "pref_torchrl.viz", "pref_torchrl.hydra_callbacks")

#: the package's layers, bottom first: a module may import modules of its own layer and those below, never
#: above (lazy imports inside functions included). A module's layer is that of its longest listed dotted
#: prefix (``pref_torchrl.config.schema`` is ``pref_torchrl.config``'s, not the root's); a listed name not
#: (yet) in the package is no error, a module of the package under no listed name is.
LAYERS = (
    # foundations: the package root (its version), the graph, the transforms, the acquisition rules, file locks
    # and comparing run settings (standard library, torch and tensordict only)
    ("pref_torchrl", "pref_torchrl.graph", "pref_torchrl.transforms", "pref_torchrl.acquisition",
     "pref_torchrl.locks", "pref_torchrl.run_settings"),
    ("pref_torchrl.reward",),  # the reward ensemble and its Bradley-Terry trainer
    ("pref_torchrl.teachers",),  # scripted and replayed teachers, the preference log every answer goes to
    ("pref_torchrl.envs",),  # the environments (fixed-horizon CartPole, Pendulum, MetaWorld)
    ("pref_torchrl.pools",),  # segment pools: made from the envs, saved, split, filtered and cached
    ("pref_torchrl.metrics",),  # rank correlations, augmentation, calibration, the ground-truth evaluator
    ("pref_torchrl.collectors",),  # query rounds: acquisition -> teacher -> graph -> ensemble update
    ("pref_torchrl.labeler",),  # the web labeler, its renderer and the human teacher it serves
    ("pref_torchrl.validation",),  # the thesis's checkpoints 1-4
    ("pref_torchrl.config",),  # the configs: schema, checks, methods and teachers built from their groups
    ("pref_torchrl.trainers",),  # the training loops: reward-only on a pool, the SAC trainer
    ("pref_torchrl.viz",),  # the report's figures
    ("pref_torchrl.evaluation",),  # the reward benchmark job and the tables of runs: aggregate, suite, screen, online
    # the entry points: pref-torchrl (cli, __main__), the demo, the sweeps' job-status callback
    ("pref_torchrl.cli", "pref_torchrl.__main__", "pref_torchrl.demo", "pref_torchrl.hydra_callbacks"),
)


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


def _layer(module: str, layer_of: dict[str, int]) -> tuple[str | None, int]:
    """``(the longest listed name module is under, its layer)``; ``(None, -1)`` when it is under none
    (the package root's name matches the root alone, not everything under it)."""
    if module == PACKAGE.name:
        return (module, layer_of[module]) if module in layer_of else (None, -1)
    parts = module.split(".")
    for n in range(len(parts), 1, -1):
        name = ".".join(parts[:n])
        if name in layer_of:
            return name, layer_of[name]
    return None, -1


def test_no_package_imports_back_up_the_layers():
    layer_of = {name: i for i, layer in enumerate(LAYERS) for name in layer}
    assert len(layer_of) == sum(map(len, LAYERS)), "a name is listed in two layers"
    graph, files = import_graph(), _modules(PACKAGE)
    unlisted = sorted(m for m in graph if _layer(m, layer_of)[0] is None)
    assert not unlisted, f"modules under no name of LAYERS (tests/test_layering.py): add them to a layer: {unlisted}"
    upward = []
    for module, target, data in graph.edges(data=True):
        (name, low), (target_name, high) = _layer(module, layer_of), _layer(target, layer_of)
        if high > low:
            where = files[module][0].relative_to(PACKAGE.parent)
            upward.append(f"{where}:{data['line']}: {module} imports {target} ({target_name}, layer {high}, is above "
                          f"{name}, layer {low})")
    assert not upward, ("imports back up the layers (a module may import only its own layer and those below; "
                        "LAYERS in tests/test_layering.py):\n  " + "\n  ".join(sorted(upward)))
