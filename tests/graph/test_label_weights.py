"""Label weights by source (the suite's lead 4: the hybrid's balanced batches) and label coverage."""
from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

from pref_torchrl.collectors import PreferenceCollector
from pref_torchrl.config import build_method, make_method
from pref_torchrl.graph import SOURCE_CODES, EdgeSource, PreferenceGraph, SourceWeights
from pref_torchrl.metrics import label_coverage
from pref_torchrl.pools import make_navigation_pool, true_returns
from pref_torchrl.reward import bradley_terry_loss
from pref_torchrl.teachers import ScriptedTeacher

HUMAN, AUTO, TRANSITIVE = (SOURCE_CODES[s] for s in (EdgeSource.HUMAN, EdgeSource.AUTO, EdgeSource.TRANSITIVE))


def _batch(sources, weights=None):
    n = len(sources)
    td = TensorDict({"seg_0": torch.arange(n), "seg_1": torch.arange(n) + 100, "label": torch.zeros(n),
                     "source": torch.tensor(sources)}, [n])
    if weights is not None:
        td["weight"] = torch.tensor(weights, dtype=torch.float32)
    return td


def test_factors_multiply_the_graphs_weights_by_source():
    batch = _batch([HUMAN, AUTO, TRANSITIVE, TRANSITIVE], [1.0, 1.0, 0.8, 0.8])  # soft transitivity 0.8
    out = SourceWeights(human=2.0, auto=0.5, transitive=0.5)(batch)
    assert out["weight"].tolist() == pytest.approx([2.0, 0.5, 0.4, 0.4])
    assert batch["weight"].tolist() == pytest.approx([1.0, 1.0, 0.8, 0.8])  # the input is left as it was
    assert SourceWeights()(_batch([HUMAN, AUTO]))["weight"].tolist() == [1.0, 1.0]  # no weight entry: ones


def test_human_share_balances_direct_answers_against_derived_labels():
    # 2 answers, 1 pseudo-label (x 0.5) and 7 closure labels: derived weight 7.5
    batch = _batch([HUMAN, HUMAN, AUTO] + [TRANSITIVE] * 7)
    w = SourceWeights(auto=0.5, human_share=0.5)(batch)["weight"]
    human = batch["source"] == HUMAN
    assert w[human].sum().item() == pytest.approx(w[~human].sum().item()) == pytest.approx(7.5)
    w = SourceWeights(human_share=0.25)(batch)["weight"]
    assert (w[human].sum() / w.sum()).item() == pytest.approx(0.25)
    # the Bradley-Terry loss of a balanced batch: the answers' mean loss and the derived labels' count alike
    r0, r1 = torch.zeros(1, 10), torch.tensor([[3.0, 3.0] + [0.0] * 8])  # the model gets both answers wrong
    balanced = bradley_terry_loss(r0, r1, batch["label"], SourceWeights(human_share=0.5)(batch)["weight"])
    plain = bradley_terry_loss(r0, r1, batch["label"])
    wrong, unsure = torch.nn.functional.softplus(torch.tensor(3.0)).item(), torch.log(torch.tensor(2.0)).item()
    assert balanced.item() == pytest.approx(0.5 * wrong + 0.5 * unsure, rel=1e-5)  # half the loss is the answers'
    assert plain.item() == pytest.approx(0.2 * wrong + 0.8 * unsure, rel=1e-5)  # 2 labels of 10
    only_answers = _batch([HUMAN, HUMAN])
    assert SourceWeights(human_share=0.5)(only_answers)["weight"].tolist() == [1.0, 1.0]  # nothing to balance


@pytest.mark.parametrize("kwargs,message", [({"auto": 0.0}, "auto=0.0"), ({"human": -1}, "human=-1"),
                                            ({"human_share": 1.0}, "human_share=1.0")])
def test_bad_weights_are_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        SourceWeights(**kwargs)


def test_hybrid_balanced_trains_on_the_weighted_batch_the_hybrid_asks_for():
    pool = make_navigation_pool(num_segments=60, horizon=4, seed=2)

    class Members:  # true returns plus member offsets: the filter decides some pairs
        num_members = 3

        def segment_returns(self, segments):
            ret = true_returns(segments)
            return ret[None] * (1 + 0.05 * torch.arange(3.0)[:, None]) + 0.3 * torch.arange(3.0)[:, None]

    batches = {}
    for name in ("hybrid", "hybrid_balanced"):
        collector = PreferenceCollector(make_method(name, seed=1), Members(), ScriptedTeacher("oracle", seed=0),
                                        min_labels_for_auto=2)
        collector.ensemble_updates = 1
        gen = torch.Generator().manual_seed(0)
        for _ in range(8):
            collector.round(pool[torch.randperm(60, generator=gen)[:12]], max_queries=3)
        batches[name] = collector.preferences()
    plain, balanced = batches["hybrid"], batches["hybrid_balanced"]
    assert plain["seg_0"].tolist() == balanced["seg_0"].tolist()  # the same labels ...
    human = balanced["source"] == HUMAN
    assert 0 < int(human.sum()) < balanced.batch_size[0]
    assert balanced["weight"][human].sum().item() == pytest.approx(balanced["weight"][~human].sum().item())
    auto = balanced["source"] == AUTO
    assert (balanced["weight"][auto] == 0.5).all() and (plain["weight"] == 1.0).all()  # ... weighted


def test_label_weights_must_be_a_callable_part():
    with pytest.raises(ValueError, match="method.label_weights._target_='pref_torchrl.graph.PreferenceGraph'"):
        build_method({"name": "hybrid_balanced", "label_weights": {"_target_": "pref_torchrl.graph.PreferenceGraph"}})
    with pytest.raises(ValueError, match="method.label_weights"):
        build_method({"name": "hybrid_balanced", "label_weights": 0.5})
    assert make_method("hybrid").label_weights is None


def test_label_coverage_of_a_star_and_of_a_chain():
    graph = PreferenceGraph()
    for loser in range(1, 11):  # a star: segment 0 beats ten others
        graph.add_edge(0, loser)
    star = graph.training_edges()
    chain = PreferenceGraph()
    for w in range(10):
        chain.add_edge(w, w + 1)
    direct = chain.training_edges(include_transitive=False)
    s = label_coverage(star["seg_0"], star["seg_1"], star["weight"])
    c = label_coverage(direct["seg_0"], direct["seg_1"])
    assert s["labelled_segments"] == c["labelled_segments"] == 11
    assert s["top_segment_share"] == 1.0 and c["top_segment_share"] == pytest.approx(0.2)
    assert c["top5_segment_share"] == pytest.approx(0.6)  # segments 1-5 (two labels each) name 6 of the 10
    with pytest.raises(ValueError, match="differ in length"):
        label_coverage([1, 2], [3])
