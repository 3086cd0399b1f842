"""PreferenceGraph: closure correctness, contradictions, sources, export, checkpoint 2."""
from __future__ import annotations

import random

import networkx as nx
import pytest
import torch

from pref_torchrl.graph import (
    SOURCE_CODES,
    AddOutcome,
    EdgeSource,
    PageRankDefender,
    PreferenceGraph,
    RootPairwise,
    SegmentStore,
    SequentialPairwise,
    make_defender,
)
from pref_torchrl.metrics import augmentation_ratio
from pref_torchrl.validation import augmentation_check

from conftest import make_segments


def _random_dag_edges(n, m, seed):
    rng = random.Random(seed)
    order = list(range(n))
    rng.shuffle(order)
    rank = {v: i for i, v in enumerate(order)}
    edges = []
    for _ in range(m):
        a, b = rng.sample(range(n), 2)
        edges.append((a, b) if rank[a] < rank[b] else (b, a))
    return edges


@pytest.mark.parametrize("n,m,seed", [(10, 15, 0), (40, 60, 1), (80, 400, 2), (150, 150, 3)])
def test_closure_matches_networkx_on_random_dags(n, m, seed):
    g, ref = PreferenceGraph(), nx.DiGraph()
    for i in range(n):
        g.add_node(i)
    ref.add_nodes_from(range(n))
    for step, (a, b) in enumerate(_random_dag_edges(n, m, seed)):
        g.add_edge(a, b)
        ref.add_edge(a, b)
        if step % 25 == 0 or step == m - 1:  # check along the way, not only at the end
            expected = set(nx.transitive_closure(ref, reflexive=False).edges())
            assert set(g.closure_edges()) == expected
            assert g.num_edges() == len(expected)
    closure = nx.transitive_closure(ref, reflexive=False)
    assert all(g.prefers(a, b) == closure.has_edge(a, b) for a in range(n) for b in range(n) if a != b)


def test_contradiction_is_recorded_not_added_and_graph_stays_acyclic():
    g = PreferenceGraph()
    assert g.add_edge(1, 2) is AddOutcome.ADDED
    assert g.add_edge(2, 3) is AddOutcome.ADDED
    before = set(g.closure_edges())
    assert g.add_edge(3, 1, source="human") is AddOutcome.CONTRADICTION  # via transitivity
    assert g.add_edge(2, 1, source="auto") is AddOutcome.CONTRADICTION  # direct reversal
    assert set(g.closure_edges()) == before
    assert [(c.winner, c.loser, c.source) for c in g.contradictions] == [
        (3, 1, EdgeSource.HUMAN), (2, 1, EdgeSource.AUTO)]
    assert g.counts()["contradictions"] == 2
    assert nx.is_directed_acyclic_graph(g.to_networkx(closure=True))


def test_random_noisy_labels_keep_dag_and_counters_add_up():
    rng = random.Random(5)
    g = PreferenceGraph()
    outcomes = {o: 0 for o in AddOutcome}
    for _ in range(300):
        a, b = rng.sample(range(40), 2)  # no hidden order: many contradictions
        outcomes[g.add_edge(a, b, source=rng.choice(["human", "auto"]))] += 1
    c = g.counts()
    assert nx.is_directed_acyclic_graph(g.to_networkx(closure=True))
    assert c["contradictions"] == outcomes[AddOutcome.CONTRADICTION] > 0
    assert c["human"] + c["auto"] == outcomes[AddOutcome.ADDED] + outcomes[AddOutcome.UPGRADED]
    assert c["duplicates"] == outcomes[AddOutcome.DUPLICATE]
    assert c["human"] + c["auto"] + c["transitive"] == g.num_edges()


def test_upgrade_and_duplicate_and_sources():
    g = PreferenceGraph(transitive_weight=0.8)
    g.add_edge(1, 2, source="human")
    g.add_edge(2, 3, source="auto", weight=0.5)
    assert g.counts() == {"human": 1, "auto": 1, "transitive": 1, "equal": 0, "contradictions": 0,
                          "duplicates": 0}
    assert g.add_edge(1, 3, source="human") is AddOutcome.UPGRADED  # was transitive
    assert g.counts()["transitive"] == 0 and g.counts()["human"] == 2
    assert g.add_edge(1, 3) is AddOutcome.DUPLICATE
    g.add_edge(0, 1)  # 0 > 1 > 2 > 3: three new transitive pairs (0,2), (0,3)
    edges = g.training_edges()
    by_pair = {(a, b): (s, w) for a, b, s, w in zip(edges["seg_0"].tolist(), edges["seg_1"].tolist(),
                                                     edges["source"].tolist(), edges["weight"].tolist(), strict=True)}
    assert by_pair[(2, 3)] == (SOURCE_CODES[EdgeSource.AUTO], 0.5)
    assert by_pair[(1, 3)] == (SOURCE_CODES[EdgeSource.HUMAN], 1.0)
    assert by_pair[(0, 3)][0] == SOURCE_CODES[EdgeSource.TRANSITIVE]
    assert by_pair[(0, 3)][1] == pytest.approx(0.8)
    assert set(by_pair) == {(1, 2), (2, 3), (1, 3), (0, 1), (0, 2), (0, 3)}
    assert (edges["label"] == 0).all()  # exported winner-first
    direct_only = g.training_edges(include_transitive=False)
    direct_pairs = set(zip(direct_only["seg_0"].tolist(), direct_only["seg_1"].tolist(), strict=True))
    assert direct_pairs == {(1, 2), (2, 3), (1, 3), (0, 1)}


def test_equal_answers_are_soft_labels_outside_the_closure():
    g = PreferenceGraph()
    assert g.add_preference(4, 5, 0.5) is AddOutcome.EQUAL
    assert g.add_preference(5, 4, 0.5) is AddOutcome.DUPLICATE
    assert g.add_preference(4, 6, 1.0) is AddOutcome.ADDED  # 6 > 4
    assert g.prefers(6, 4) and not g.prefers(6, 5)
    edges = g.training_edges()
    assert sorted(edges["label"].tolist()) == [0.0, 0.5]
    assert g.counts()["equal"] == 1
    assert g.training_edges(include_equal=False).batch_size[0] == 1


def test_label_convention_and_bad_input():
    g = PreferenceGraph()
    g.add_preference(1, 2, label=1.0)  # seg_1 (=2) wins
    assert g.prefers(2, 1) and not g.prefers(1, 2)
    with pytest.raises(ValueError, match="label"):
        g.add_preference(1, 3, label=0.7)
    with pytest.raises(ValueError, match="itself"):
        g.add_edge(3, 3)
    with pytest.raises(ValueError, match="source"):
        g.add_edge(1, 3, source="oracle")
    with pytest.raises(ValueError, match="transitive"):
        g.add_edge(1, 3, source="transitive")
    with pytest.raises(ValueError, match="weight"):
        g.add_edge(1, 3, weight=0.0)
    with pytest.raises(ValueError, match="transitive_weight"):
        PreferenceGraph(transitive_weight=1.5)


def test_checkpoint2_augmentation_ratio_after_100_random_insertions():
    """Thesis checkpoint 2: closure edges / direct edges > 1.5 after 100 random insertions."""
    ratios = augmentation_check(num_insertions=100, num_segments=60)
    assert ratios[-1] > 1.5, ratios[-1]
    assert ratios[-1] > ratios[10]  # amplification grows with the number of insertions
    assert ratios[0] == 1.0


def test_augmentation_ratio_breakdown_from_graph_counts():
    g = PreferenceGraph()
    for a, b in [(0, 1), (1, 2), (2, 3)]:
        g.add_edge(a, b)
    g.add_edge(3, 4, source="auto")
    r_aug, parts = augmentation_ratio(g.counts())  # closure of a 5-chain: 10 pairs, 3 human, 1 auto
    assert r_aug == pytest.approx(10 / 3)
    assert parts == {"human": 1.0, "auto": pytest.approx(1 / 3), "transitive": pytest.approx(2.0)}


def test_segment_store_owns_copies_and_checks_shapes():
    segs = make_segments(6)
    g = PreferenceGraph()
    ids = g.add_segments(segs)
    assert ids.tolist() == list(range(6))
    segs["observation"].zero_()  # the buffer is overwritten: the graph's copy must survive
    assert g.store.get([3])["observation"].abs().sum() > 0
    g.add_segments(make_segments(3, first_id=4))  # ids 4, 5 known: only id 6 is new
    assert len(g.store) == 7
    with pytest.raises(ValueError, match="segment length"):
        g.add_segments(make_segments(2, horizon=7, first_id=100))
    with pytest.raises(ValueError, match="observation"):
        g.add_segments(make_segments(2, obs_dim=4, first_id=100))
    bad = make_segments(2, first_id=200)
    bad["observation"][1, 2, 0] = float("nan")
    with pytest.raises(ValueError, match="NaN"):
        g.add_segments(bad)
    with pytest.raises(KeyError, match="segment_id"):
        SegmentStore().add(make_segments(2).exclude("segment_id"))
    with pytest.raises(KeyError, match="999"):
        g.store.get([999])


def test_segment_store_grows_past_capacity():
    store = SegmentStore(initial_capacity=2)
    for k in range(5):
        store.add(make_segments(3, first_id=3 * k, seed=k))
    assert len(store) == 15
    assert torch.equal(store.get([13])["observation"][0], make_segments(3, first_id=12, seed=4)["observation"][1])


def test_state_dict_roundtrip_rebuilds_closure():
    g = PreferenceGraph(transitive_weight=0.9)
    g.add_segments(make_segments(5))
    g.add_edge(0, 1)
    g.add_edge(1, 2, source="auto")
    g.add_preference(3, 4, 0.5)
    g.add_edge(2, 0)  # contradiction
    h = PreferenceGraph()
    h.load_state_dict(g.state_dict())
    assert set(h.closure_edges()) == set(g.closure_edges())
    assert h.counts() == g.counts()
    assert torch.equal(h.store.data["observation"], g.store.data["observation"])
    assert h.transitive_weight == 0.9


def test_defenders():
    g = PreferenceGraph()
    root = RootPairwise()
    root.set_defender(0)
    root.observe(g, 0, 1, 0.0)
    assert root.defender == 0
    root.observe(g, 0, 2, 1.0)
    assert root.defender == 2
    seq = SequentialPairwise()
    seq.observe(g, 0, 1, 0.0)
    assert seq.defender == 1
    for a, b in [(1, 2), (1, 3), (2, 4), (5, 1)]:
        g.add_edge(a, b)
    assert PageRankDefender().select(g) == 5
    assert g.top_k(2) == [5, 1]
    with pytest.raises(ValueError, match="allowed"):
        make_defender("champion")


def test_periodic_reset_draws_from_top_k():
    g = PreferenceGraph()
    for a, b in [(0, 1), (1, 2), (2, 3), (3, 4), (4, 5)]:
        g.add_edge(a, b)
    d = RootPairwise(reset_every=5, reset_top_k=3, seed=0)
    d.set_defender(5)
    picks = set()
    for i in range(100):
        d.observe(g, d.defender, 99, 0.0)
        if (i + 1) % 5 == 0:
            picks.add(d.defender)
    assert d.n_resets == 20
    assert picks <= set(g.top_k(3)) and len(picks) > 1


def _reference_weak_order(n, answers):
    """Tie classes by union-find over "equal" answers, then networkx's closure of the quotient."""
    parent = list(range(n))

    def find(x):
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for a, b, label in answers:
        if label == 0.5:
            parent[find(a)] = find(b)
    quotient = nx.DiGraph()
    quotient.add_nodes_from({find(i) for i in range(n)})
    for a, b, label in answers:
        if label != 0.5:
            w, lo = (a, b) if label == 0.0 else (b, a)
            quotient.add_edge(find(w), find(lo))
    closure = nx.transitive_closure(quotient, reflexive=False)
    beats = {(a, b) for a in range(n) for b in range(n) if closure.has_edge(find(a), find(b))}
    tied = {(a, b) for a in range(n) for b in range(n) if a != b and find(a) == find(b)}
    return beats, tied


@pytest.mark.parametrize("n,m,levels,seed", [(12, 20, 4, 0), (40, 80, 6, 1), (60, 300, 10, 2)])
def test_tie_closure_matches_union_find_reference(n, m, levels, seed):
    """Answers drawn from a random weak order (many exact ties) are never contradictory; the
    tie closure must then hold exactly the reference's ordered and tied pairs, and export them."""
    rng = random.Random(seed)
    level = [rng.randrange(levels) for _ in range(n)]
    g = PreferenceGraph(equal_closure=True)
    answers = []
    for step in range(m):
        a, b = rng.sample(range(n), 2)
        label = 0.5 if level[a] == level[b] else float(level[b] > level[a])
        answers.append((a, b, label))
        assert g.add_preference(a, b, label) is not AddOutcome.CONTRADICTION
        if step % 20 == 0 or step == m - 1:
            beats, tied = _reference_weak_order(n, answers)
            assert {(a, b) for a in range(n) for b in range(n) if g.prefers(a, b)} == beats
            assert {(a, b) for a in range(n) for b in range(n) if g.tied(a, b)} == tied
    edges = g.training_edges()
    ordered = {(a, b) for a, b, lab in zip(edges["seg_0"].tolist(), edges["seg_1"].tolist(), edges["label"].tolist(),
                                           strict=True)
               if lab == 0.0}
    equal = {frozenset((a, b)) for a, b, lab in zip(edges["seg_0"].tolist(), edges["seg_1"].tolist(),
                                                    edges["label"].tolist(), strict=True) if lab == 0.5}
    assert ordered == beats and equal == {frozenset(p) for p in tied}
    assert edges.batch_size[0] == len(beats) + len(tied) // 2  # every pair once
    c = g.counts()
    assert c["human"] + c["equal"] + c["transitive"] == edges.batch_size[0]
    m_ = g.order_matrix(list(range(n)))
    assert all((m_[a, b] == 1) == ((a, b) in beats) and (m_[a, b] == 2) == ((a, b) in tied)
               for a in range(n) for b in range(n) if a != b)
    h = PreferenceGraph()
    h.load_state_dict(g.state_dict())
    assert h.equal_closure and set(h.closure_edges()) == set(g.closure_edges()) and h.counts() == c


def test_tie_closure_contradictions_and_the_default_without_it():
    g = PreferenceGraph(equal_closure=True)
    assert g.add_preference(1, 2, 0.5) is AddOutcome.EQUAL
    assert g.add_edge(3, 1) is AddOutcome.ADDED  # 3 > 1 = 2: 3 > 2
    assert g.prefers(3, 2) and g.compared(2, 3)
    assert g.add_edge(2, 1) is AddOutcome.CONTRADICTION  # tied pairs cannot be ordered
    assert g.add_preference(3, 2, 0.5) is AddOutcome.CONTRADICTION  # ordered pairs cannot be tied
    assert [(c.winner, c.loser, c.equal) for c in g.contradictions] == [(2, 1, False), (2, 3, True)]
    assert g.tie_class(1) == [1, 2]
    plain = PreferenceGraph()  # the SeqRank graph: an "equal" answer is a 0.5 label outside the closure
    plain.add_preference(1, 2, 0.5)
    plain.add_edge(3, 1)
    assert not plain.prefers(3, 2) and plain.tied(1, 2) and plain.counts()["transitive"] == 0
