"""Graph-wide acquisition: ranked insertion (LiRE + the thesis's parts) and closure-gain pairs."""
from __future__ import annotations

import math

import torch
from tensordict import TensorDict

from pref_torchrl.acquisition import (
    ClosureGainPairs,
    DefenderChallengerAcquisition,
    QueryContext,
    RandomChallenger,
    RankedInsertion,
    UCBLCBFilter,
)
from pref_torchrl.collectors import PreferenceCollector
from pref_torchrl.config import make_method
from pref_torchrl.graph import PreferenceGraph
from pref_torchrl.metrics.ground_truth import GroundTruthEvaluator
from pref_torchrl.pools import true_returns
from pref_torchrl.reward import RewardEnsemble
from pref_torchrl.teachers import ScriptedTeacher


def _pool(returns: list[float], horizon: int = 4) -> TensorDict:
    """Segments whose true return is ``returns[i]`` (spread evenly over the steps)."""
    n = len(returns)
    r = torch.tensor(returns, dtype=torch.float32)[:, None, None].expand(n, horizon, 1) / horizon
    obs = torch.randn(n, horizon, 2, generator=torch.Generator().manual_seed(0))
    return TensorDict({"observation": obs, "action": torch.zeros(n, horizon, 2), ("next", "reward"): r.clone(),
                       "segment_id": torch.arange(n)[:, None].expand(n, horizon).clone()}, [n, horizon])


class _TrueReturnEnsemble:
    """A stand-in for a perfectly trained ensemble: each member returns the true return plus a
    small member offset, so the UCB/LCB filter decides any pair whose returns differ by > 0.5."""

    num_members = 3

    def segment_returns(self, segments):
        ret = true_returns(segments)
        return ret[None] + 0.01 * torch.arange(3.0)[:, None]


def _insert_all(pool, method, ensemble=None, teacher=None, allow_auto=False, max_rounds=2000, with_truth=False):
    ens = ensemble if ensemble is not None else RewardEnsemble(2, 2, num_members=3, num_cells=[8], seed=0)
    teacher = teacher if teacher is not None else ScriptedTeacher("oracle", ties="equal")
    collector = PreferenceCollector(method, ens, teacher, graph=PreferenceGraph(equal_closure=True),
                                    min_labels_for_auto=0)
    collector.ensemble_updates = int(allow_auto)  # as if trained: pseudo-labels allowed
    truth = GroundTruthEvaluator(collector.graph)  # with_truth: also return the pseudo-labels' precision
    truth.watch(collector)
    n = pool.batch_size[0]
    for _ in range(max_rounds):
        if sum(map(len, method.acquisition.ranking())) == n:
            break
        collector.round(pool, max_queries=1)
    return (collector, truth) if with_truth else collector


def test_insertion_orders_n_distinct_segments_in_n_log_n_oracle_queries():
    n = 64
    returns = torch.randperm(n, generator=torch.Generator().manual_seed(1)).float().tolist()
    method = make_method("lire_insertion", seed=0)
    collector = _insert_all(_pool(returns), method)
    g = collector.graph
    # the closure orders every pair the right way round
    assert all(g.prefers(a, b) == (returns[a] > returns[b]) for a in range(n) for b in range(n) if a != b)
    assert [grp[0] for grp in method.acquisition.ranking()] == sorted(range(n), key=lambda i: returns[i])
    queries = collector.counters.queries
    binary_insertion = sum(math.ceil(math.log2(i + 1)) for i in range(1, n))  # worst case of binary insertion
    assert math.log2(math.factorial(n)) <= queries <= binary_insertion  # O(n log n): 296 <= q <= 322
    c = g.counts()
    assert c["human"] == queries and c["human"] + c["transitive"] == n * (n - 1) // 2  # every pair labelled


def test_insertion_with_ties_joins_tie_groups():
    levels = [float(i % 5) for i in range(40)]  # 5 return levels, 8 segments each
    method = make_method("lire_insertion", seed=0)
    collector = _insert_all(_pool(levels), method)
    ranking = method.acquisition.ranking()
    assert [sorted(levels[i] for i in grp) for grp in ranking] == [[float(v)] * 8 for v in range(5)]
    assert collector.counters.queries <= 40 * math.ceil(math.log2(5 + 1))
    g = collector.graph
    assert all(g.tied(a, b) == (levels[a] == levels[b]) for a in range(40) for b in range(40) if a != b)
    edges = g.training_edges()
    assert edges.batch_size[0] == 40 * 39 // 2  # each pair once: ordered, or tied at 0.5
    assert int((edges["label"] == 0.5).sum()) == 5 * (8 * 7 // 2)


def test_pseudo_labels_replace_the_search_steps_the_ensemble_is_sure_of():
    n = 30
    returns = torch.randperm(n, generator=torch.Generator().manual_seed(2)).float().tolist()
    method = make_method("ranked_insertion", seed=0)
    collector, truth = _insert_all(_pool(returns), method, ensemble=_TrueReturnEnsemble(), allow_auto=True,
                                   with_truth=True)
    g = collector.graph
    assert collector.counters.queries == 0  # every step decided by the filter
    assert truth.checked > 0 and truth.auto_precision == 1.0
    assert all(g.prefers(a, b) == (returns[a] > returns[b]) for a in range(n) for b in range(n) if a != b)
    assert method.acquisition.placed_free == n


def test_the_uncertain_candidate_is_inserted_next():
    acq = RankedInsertion(UCBLCBFilter(), candidate_rule="uncertain", epsilon=0.0, seed=0)
    acq.groups = [[0], [1], [2]]
    reps = torch.tensor([[0.0, 10.0, 20.0], [0.0, 10.0, 20.0], [0.0, 10.0, 20.0]]) + torch.tensor([[0.], [1.], [2.]])
    # candidate 3 sits clearly above everything; candidate 4's members disagree about where it goes
    cands = torch.tensor([[30.0, 0.0], [31.0, 25.0], [32.0, 10.0]])
    j = acq._choose([0, 1], cands, lambda ids: reps[:, ids], allow_auto=True)
    assert j == 1


def test_a_skipped_search_step_abandons_the_target_and_counts_the_query():
    always_skip = ScriptedTeacher("oracle", eps_skip=1.0)
    always_skip.set_return_scale(1e6, 1, 1)
    method = make_method("lire_insertion", seed=0)
    pool = _pool([float(i) for i in range(10)])
    collector = PreferenceCollector(method, RewardEnsemble(2, 2, num_members=3, num_cells=[8], seed=0), always_skip,
                                    graph=PreferenceGraph(equal_closure=True))
    for _ in range(8):
        collector.round(pool, max_queries=1)
    assert collector.counters.queries == collector.counters.skipped == 8  # a query every round
    assert method.acquisition.abandoned == 7 and method.acquisition.ranking() == [[method.acquisition.ranking()[0][0]]]


def test_insertion_resumes_mid_search_from_its_state_dict():
    returns = torch.randperm(24, generator=torch.Generator().manual_seed(3)).float().tolist()
    pool = _pool(returns)

    def collector():
        return PreferenceCollector(make_method("lire_insertion", seed=5),
                                   RewardEnsemble(2, 2, num_members=3, num_cells=[8], seed=0),
                                   ScriptedTeacher("oracle"), graph=PreferenceGraph(equal_closure=True))

    straight, first = collector(), collector()
    for _ in range(60):
        straight.round(pool, max_queries=1)
    for _ in range(23):
        first.round(pool, max_queries=1)
    assert first.method.acquisition.target is not None  # stopped in the middle of a search
    second = collector()
    second.load_state_dict(first.state_dict())
    for _ in range(60 - 23):
        second.round(pool, max_queries=1)
    assert second.method.acquisition.ranking() == straight.method.acquisition.ranking()
    assert second.counters.queries == straight.counters.queries


def test_closure_gain_never_asks_a_pair_the_graph_orders():
    pool = _pool(torch.randperm(40, generator=torch.Generator().manual_seed(4)).float().tolist())
    graph = PreferenceGraph(equal_closure=True)
    oracle = ScriptedTeacher("oracle")
    asked_ordered = []

    def teacher(seg_0, seg_1):
        for a, b in zip(seg_0["segment_id"][:, 0].tolist(), seg_1["segment_id"][:, 0].tolist(), strict=True):
            asked_ordered.append(graph.compared(a, b))
        return oracle(seg_0, seg_1)

    method = make_method("closure_gain", seed=0)
    collector = PreferenceCollector(method, RewardEnsemble(2, 2, num_members=3, num_cells=[8], seed=0), teacher,
                                    graph=graph)
    gen = torch.Generator().manual_seed(0)
    for _ in range(60):
        collector.round(pool[torch.randperm(40, generator=gen)[:8]], max_queries=1)
    assert len(asked_ordered) == 60 and not any(asked_ordered)
    assert graph.counts()["transitive"] > graph.counts()["human"]  # answers joined into the closure


def test_closure_gain_prefers_the_pair_whose_answer_orders_the_most():
    g = PreferenceGraph()
    for w, lo in [(1, 2), (2, 3), (3, 4), (5, 6)]:
        g.add_edge(w, lo)
    sel = ClosureGainPairs(seed=0).select(QueryContext(
        torch.tensor([], dtype=torch.long), torch.zeros(3, 0), graph=g,
        returns_of=lambda ids: torch.zeros(3, len(ids)) + torch.arange(3.0)[:, None]))
    # with P = 1/2 everywhere: joining the chain 1 > 2 > 3 > 4 and 5 > 6 at its ends adds the most pairs
    assert sorted(sel.queries["seg_0"].tolist() + sel.queries["seg_1"].tolist()) in ([1, 6], [4, 5])


def test_defender_family_does_not_ask_what_the_graph_knows_after_a_dethroning():
    """A pseudo-label dethrones defender 7 for candidate 1 mid-round; candidates 2 to 4 were
    already compared with 1, so the only question left is about candidate 5."""
    acq = DefenderChallengerAcquisition(UCBLCBFilter(beta=3.0), RandomChallenger(), epsilon=0.0, seed=0)
    defender = torch.tensor([0.0, 0.1, -0.1])
    near = [10.0, 10.5, 9.5]  # too close to the new defender (candidate 1) to decide
    cands = torch.tensor([[10.0, *near[:1] * 4], [10.1, *near[1:2] * 4], [9.9, *near[2:] * 4]])
    known = {frozenset((1, c)) for c in (2, 3, 4)}
    sel = acq.select(QueryContext(torch.tensor([1, 2, 3, 4, 5]), cands, defender_id=7, defender_returns=defender,
                                  compared=lambda a, b: frozenset((a, b)) in known))
    assert sel.defender == 1 and sel.auto["seg_1"].tolist() == [1]
    assert sel.info["n_uncertain"] == 1
    assert (sel.queries["seg_0"].tolist(), sel.queries["seg_1"].tolist()) == ([1], [5])


def test_disagreement_pivot_asks_the_group_the_members_disagree_about():
    # the target (segment 10) is open against all four groups; the members agree about groups 1-3
    # (far from the target) and split about group 0: the middle pivot asks group 2, the
    # disagreement pivot group 0, the question whose answer the ensemble cannot predict
    graph = PreferenceGraph(equal_closure=True)
    returns = {0: torch.tensor([-9.0, -5.0, 5.0, 9.0]), 1: torch.full((4,), 20.0), 2: torch.full((4,), 30.0),
               3: torch.full((4,), 40.0), 10: torch.zeros(4)}
    for sid in returns:
        graph.add_node(sid)

    def returns_of(ids):
        return torch.stack([returns[i] for i in ids], dim=1)

    asked = {}
    for pivot in ("middle", "disagreement"):
        acq = RankedInsertion(None, candidate_rule="random", epsilon=0.0, pivot=pivot, seed=0)
        acq.groups, acq.target, acq.lo, acq.hi = [[0], [1], [2], [3]], 10, 0, 4
        sel = acq.select(QueryContext(torch.tensor([10]), returns_of([10]), graph=graph, returns_of=returns_of,
                                      allow_auto=True))
        asked[pivot] = (int(sel.queries["seg_0"][0]), int(sel.queries["seg_1"][0]))
    assert asked == {"middle": (2, 10), "disagreement": (0, 10)}


def test_disagreement_pivot_still_inserts_every_segment_in_order():
    n = 30
    returns = torch.randperm(n, generator=torch.Generator().manual_seed(3)).float().tolist()
    method = make_method("insertion_disagreement", seed=0)
    method.acquisition.max_queries_per_target = None  # insert completely: the closure then orders every pair
    method.acquisition.confidence_filter = None  # every step asks (an untrained ensemble's pivots, oracle answers)
    collector = _insert_all(_pool(returns), method, allow_auto=True)
    g = collector.graph
    assert all(g.prefers(a, b) == (returns[a] > returns[b]) for a in range(n) for b in range(n) if a != b)
    assert collector.counters.queries <= n * (n - 1) // 2
