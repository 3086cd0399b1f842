"""Noisy and intransitive teachers: the closure's mitigations, mistake spread, and counters that add up."""
from __future__ import annotations

import json
import random

import networkx as nx
import numpy as np
import pytest
import torch
from test_graph import _random_dag_edges

from pref_torchrl.collectors import PreferenceCollector
from pref_torchrl.config import GRAPH_DEFAULTS, make_graph, make_method
from pref_torchrl.graph import SOURCE_CODES, AddOutcome, EdgeSource, PreferenceGraph
from pref_torchrl.metrics import label_errors
from pref_torchrl.metrics.ground_truth import GroundTruthEvaluator
from pref_torchrl.pools import make_navigation_pool
from pref_torchrl.reward import EnsembleTrainer, RewardEnsemble
from pref_torchrl.teachers import ScriptedTeacher
from pref_torchrl.trainers import run_reward_learning


def _noisy_graph(graph: PreferenceGraph, n=60, answers=150, eps=0.2, seed=0):
    """Answers random pairs over items ranked by their id (lower id = better), flipping each with prob eps."""
    rng = random.Random(seed)
    for i in range(n):
        graph.add_node(i)
    for _ in range(answers):
        a, b = rng.sample(range(n), 2)
        a, b = min(a, b), max(a, b)  # truth: a > b
        if rng.random() < eps:
            a, b = b, a
        graph.add_edge(a, b, source="human")
    return graph


def _errors(graph: PreferenceGraph) -> dict:
    e = graph.training_edges()
    true_return = lambda ids: -ids.double()  # noqa: E731 - lower id, higher return
    return label_errors(e["label"], e["source"], e["weight"], true_return(e["seg_0"]), true_return(e["seg_1"]))


def test_depth_cap_exports_exactly_the_pairs_within_that_many_direct_edges():
    for depth in (1, 2, 3):
        g, ref = PreferenceGraph(max_depth=depth), nx.DiGraph()
        for a, b in _random_dag_edges(50, 90, seed=depth):
            if g.add_edge(a, b) is not AddOutcome.CONTRADICTION:
                ref.add_edge(a, b)
        expected = {(a, b) for a in ref for b, d in nx.single_source_shortest_path_length(ref, a, cutoff=depth).items()
                    if d >= 1}
        e = g.training_edges()
        got = set(zip(e["seg_0"].tolist(), e["seg_1"].tolist(), strict=True))
        assert got == expected
        assert g.num_inferred() == len(expected) - ref.number_of_edges()
        # contradiction detection still sees the whole closure: the graph stays acyclic
        assert nx.is_directed_acyclic_graph(g.to_networkx(closure=True))
    assert PreferenceGraph(max_depth=1).training_edges()["label"].numel() == 0


def test_soft_transitivity_weighs_only_inferred_labels():
    g = _noisy_graph(PreferenceGraph(transitive_weight=0.8))
    e = g.training_edges()
    inferred = e["source"] == SOURCE_CODES[EdgeSource.TRANSITIVE]
    assert inferred.any() and (~inferred).any()
    assert torch.allclose(e["weight"][inferred], torch.tensor(0.8))
    assert torch.allclose(e["weight"][~inferred], torch.tensor(1.0))


def test_ratings_give_inferred_pairs_soft_labels_and_doubt_a_contradicted_chain():
    chain = PreferenceGraph(propagation="ratings")
    for a, b in [(1, 2), (2, 3), (3, 4)]:
        chain.add_edge(a, b)
    e = chain.training_edges()
    inferred = e["source"] == SOURCE_CODES[EdgeSource.TRANSITIVE]
    assert (e["label"][~inferred] == 0).all()  # answers stay hard labels
    p_win = dict(zip(zip(e["seg_0"][inferred].tolist(), e["seg_1"][inferred].tolist(), strict=True),
                     (1 - e["label"][inferred]).tolist(), strict=True))
    assert 0.5 < p_win[(1, 3)] < p_win[(1, 4)] < 1.0  # the longer the chain, the surer
    doubted = PreferenceGraph(propagation="ratings")
    for a, b in [(1, 2), (2, 3), (3, 4)]:
        doubted.add_edge(a, b)
    assert doubted.add_edge(4, 1) is AddOutcome.CONTRADICTION  # rejected by the DAG, kept as evidence
    e2 = doubted.training_edges()
    row = ((e2["seg_0"] == 1) & (e2["seg_1"] == 4)).nonzero().item()
    assert 1 - e2["label"][row].item() < p_win[(1, 4)]


def test_mitigations_reduce_the_wrong_label_mass_a_mistake_spreads():
    hard = _errors(_noisy_graph(PreferenceGraph()))
    assert hard["wrong_human"] > 10 and hard["spread"] > 1  # closure amplifies each mistake
    assert hard["wrong_transitive_mass"] == pytest.approx(hard["wrong_transitive"])  # hard labels: mass = count
    soft = _errors(_noisy_graph(PreferenceGraph(transitive_weight=0.8)))
    assert soft["wrong_transitive"] == hard["wrong_transitive"]
    assert soft["wrong_transitive_mass"] == pytest.approx(0.8 * hard["wrong_transitive_mass"], rel=1e-5)
    depth = _errors(_noisy_graph(PreferenceGraph(max_depth=2)))
    assert depth["wrong_transitive"] < hard["wrong_transitive"]
    ratings = _errors(_noisy_graph(PreferenceGraph(propagation="ratings")))
    # ratings point fewer inferred labels the wrong way (the contradicted answers pull them back) ...
    assert ratings["wrong_transitive"] < hard["wrong_transitive"]
    # ... but soften the right ones too, so their total |label - truth| is larger (measured: 343 vs 249)
    assert ratings["wrong_transitive_mass"] > hard["wrong_transitive_mass"]
    # same answers everywhere: the mitigations change the training set, not which answers are accepted
    assert depth["wrong_human"] == soft["wrong_human"] == ratings["wrong_human"] == hard["wrong_human"]


def test_graph_settings_survive_a_checkpoint():
    g = _noisy_graph(PreferenceGraph(transitive_weight=0.8, max_depth=3, propagation="ratings", rating_prior=0.5))
    h = PreferenceGraph()
    h.load_state_dict(g.state_dict())
    assert h.settings() == g.settings()
    a, b = g.training_edges(), h.training_edges()
    assert torch.equal(a["seg_0"], b["seg_0"]) and torch.allclose(a["label"], b["label"], atol=1e-5)


def _run(method: str, teacher: ScriptedTeacher, graph: str = "hard", budget: int = 40, seed: int = 0,
         num_segments: int = 200, eval_size: int = 40):
    pool = make_navigation_pool(num_segments=num_segments, horizon=5, seed=seed)
    ens = RewardEnsemble(2, 2, num_members=3, num_cells=[16], seed=seed)
    g = dict(GRAPH_DEFAULTS)
    g.update({"soft": {"transitive_weight": 0.8}, "depth2": {"max_depth": 2}, "ratings": {"propagation": "ratings"},
              "reask": {"reask_contradictions": True}, "hard": {}}[graph])
    m = make_method(method, queries_per_round=5 if method.startswith("pebble") else 1, seed=seed)
    collector = PreferenceCollector(m, ens, teacher, graph=make_graph(g), min_labels_for_auto=5,
                                    reask_contradictions=g["reask_contradictions"])
    logs = run_reward_learning(pool, m, ens, EnsembleTrainer(ens, lr=1e-2, max_steps=30, seed=seed), teacher,
                               budget=budget, num_candidates=20, update_every=10, eval_size=eval_size, seed=seed,
                               collector=collector, eval_split="window")  # the draws these cases were written for
    return collector, logs


@pytest.mark.parametrize("preset,over", [("mistake", {}), ("mistake", {"eps_mistake": 0.3}), ("stoc", {}),
                                         ("skip", {"eps_skip": 0.5}), ("equal", {"eps_equal": 0.3}), ("myopic", {})])
@pytest.mark.parametrize("method", ["hybrid", "seqrank_root", "pebble_uniform"])
def test_every_teacher_runs_and_the_counters_add_up(method, preset, over):
    collector, logs = _run(method, ScriptedTeacher(preset, seed=1, **over))
    g, c = collector.graph, collector.counters
    assert nx.is_directed_acyclic_graph(g.to_networkx(closure=True))
    assert c.queries == 40 == logs[-1].queries
    human_direct = sum(1 for *_, s, _w in g.direct_edges() if s is EdgeSource.HUMAN)
    human_rejected = sum(1 for x in g.contradictions if x.source is EdgeSource.HUMAN)
    # every query is accounted for exactly once (duplicates: a pair answered the same way twice)
    counts = g.counts()
    assert c.queries == human_direct + counts["equal"] + c.skipped + human_rejected + g.duplicates_by_source["human"]
    assert g.n_duplicates == sum(g.duplicates_by_source.values())
    assert counts["human"] + counts["auto"] == len(g.direct_edges())
    # inferred labels: the closure's strict pairs plus the tied pairs the tie closure implies
    assert counts["transitive"] + len(g.direct_edges()) == g.num_edges() + g.num_inferred_ties()
    assert g.num_edges() == len(g.closure_edges())
    errors = GroundTruthEvaluator(g).label_errors(collector.preferences())
    assert errors["wrong_human"] == logs[-1].wrong_human
    if preset == "skip" and method == "pebble_uniform":  # a good champion is never skipped: both must be poor
        assert c.skipped > 0
    if preset == "equal":
        assert c.equal > 0 and counts["equal"] > 0
        if method != "pebble_uniform":  # a defender is never asked again about a pair answered "equal"
            assert c.equal == counts["equal"]


def test_equal_answers_train_as_one_half_and_skips_add_no_edge():
    collector, _ = _run("pebble_uniform", ScriptedTeacher("oracle", eps_equal=0.3, eps_skip=0.5, seed=0))
    c, g = collector.counters, collector.graph
    assert c.equal > 0 and c.skipped > 0
    prefs = collector.preferences()
    assert int((prefs["label"] == 0.5).sum()) == g.counts()["equal"]
    answered = len(g.direct_edges()) + g.counts()["equal"] + len(g.contradictions) + g.n_duplicates
    assert answered == c.queries - c.skipped  # a skipped query costs one and adds nothing


def test_mistakes_spread_through_the_closure_in_a_real_run_and_soft_transitivity_discounts_them():
    hard, _ = _run("seqrank_root", ScriptedTeacher("mistake", eps_mistake=0.3, seed=3), budget=60)
    e = GroundTruthEvaluator(hard.graph).label_errors(hard.preferences())
    assert e["wrong_human"] > 0 and e["wrong_transitive"] > e["wrong_human"]
    soft, _ = _run("seqrank_root", ScriptedTeacher("mistake", eps_mistake=0.3, seed=3), "soft", budget=60)
    s = GroundTruthEvaluator(soft.graph).label_errors(soft.preferences())
    # the same answers (the acquisition does not read the weights), at 0.8 of the weight
    assert s["wrong_transitive"] == e["wrong_transitive"]
    assert s["wrong_transitive_mass"] == pytest.approx(0.8 * e["wrong_transitive_mass"], rel=1e-5)


def test_reask_costs_a_query_and_can_undo_a_contradiction():
    # 40 training segments: 80 random pairs close cycles, so answers contradict the closure
    collector, logs = _run("pebble_uniform", ScriptedTeacher("mistake", eps_mistake=0.3, seed=2), "reask", budget=80,
                           num_segments=60, eval_size=20)
    c = collector.counters
    assert c.reasked > 0 and logs[-1].reasked == c.reasked
    assert c.queries == 80  # re-asks are paid from the budget, never beyond it
    assert 0 <= c.reask_changed <= c.reasked
    plain, _ = _run("pebble_uniform", ScriptedTeacher("mistake", eps_mistake=0.3, seed=2), "hard", budget=80,
                    num_segments=60, eval_size=20)
    assert plain.counters.reasked == 0 and len(plain.graph.contradictions) > 0


def test_label_errors_ignore_ties_and_equal_labels():
    e = label_errors([0.0, 0.5, 1.0], [0, 0, 2], [1, 1, 1], [1.0, 1.0, 5.0], [1.0, 3.0, 2.0])
    assert e["wrong_human"] == 0 and e["wrong_transitive"] == 1
    assert np.isnan(e["spread"])  # no wrong direct label to blame
    with pytest.raises(ValueError, match="differ in length"):
        label_errors([0.0], [0, 1], [1], [1.0], [2.0])


_SLOW = pytest.mark.slow  # each case is a SAC run of 15-25 s: two by default, the rest with -m slow


@pytest.mark.parametrize("preset,method,graph", [
    ("mistake", "hybrid", {"transitive_weight": 0.8}),
    pytest.param("mistake", "pebble_uniform", {"reask_contradictions": True}, marks=_SLOW),
    pytest.param("stoc", "seqrank_root", {"max_depth": 2}, marks=_SLOW), pytest.param("skip", "hybrid", {},
                                                                                      marks=_SLOW),
    ("equal", "pebble_uniform", {}), pytest.param("myopic", "hybrid", {"propagation": "ratings"}, marks=_SLOW),
])
def test_sac_training_runs_end_to_end_with_every_noisy_teacher(tmp_path, preset, method, graph):
    from pref_torchrl.trainers.pbrl import train

    from conftest import train_cfg

    teacher = {"preset": preset, **({"eps_skip": 0.5} if preset == "skip" else {})}
    summary = train(train_cfg(tmp_path, teacher=teacher, method={"name": method}, graph=graph))
    assert summary["queries"] == 12 and summary["frames"] == 800
    log = [json.loads(line) for line in (tmp_path / "preferences.jsonl").read_text().splitlines()]
    assert [r["q"] for r in log] == list(range(1, 13))  # every answer on disk, in order
    assert sum(r["skipped"] for r in log) == summary["skipped"]
    answered = summary["human"] + summary["equal"] + summary["skipped"] + summary["contradictions"]
    assert answered <= summary["queries"]  # the rest are duplicates
