"""Pseudo-labels spread over the pool (capped per segment), and the informed-selection reference."""
from __future__ import annotations

import pytest
import torch

from pref_torchrl.acquisition import InformedPairs, PairAcquisition, QueryContext, SpreadPseudoLabels, UCBLCBFilter
from pref_torchrl.metrics import label_coverage


def _sure_of(order: torch.Tensor, k: int = 5) -> torch.Tensor:
    """Per-member returns [K, M] that rank the candidates by ``order`` with a tiny spread."""
    return order.float().repeat(k, 1) * 10 + torch.randn(k, order.numel(), generator=torch.Generator().manual_seed(0))


def test_spread_labels_follow_the_filter_and_no_segment_passes_its_cap():
    true = torch.randperm(40, generator=torch.Generator().manual_seed(1))
    rule = SpreadPseudoLabels(PairAcquisition("uniform", num_queries=2, seed=0), UCBLCBFilter(beta=3.0),
                              pairs_per_round=100, max_per_segment=2, seed=0)
    labels = []
    for _ in range(5):
        sel = rule.select(QueryContext(torch.arange(40), _sure_of(true)))
        assert sel.queries.batch_size[0] == 2  # the base rule's queries, as they were
        labels.append(sel.auto)
    auto = torch.cat(labels)
    s0, s1, label = auto["seg_0"], auto["seg_1"], auto["label"]
    assert 36 <= auto.batch_size[0] <= 40  # nearly every segment at its cap of 2 (40 x 2 / 2 at most)
    assert torch.equal(label, (true[s1] > true[s0]).float())  # the filter was sure, and right
    counts = torch.bincount(torch.cat([s0, s1]), minlength=40)
    assert counts.max() <= 2
    coverage = label_coverage(s0, s1)
    # the share of the labels that name one of the 5 most named segments: 5 x 2 of at least 36
    assert coverage["labelled_segments"] >= 38 and coverage["top5_segment_share"] <= 5 * 2 / 36
    # a resumed rule makes the same next round (its base's state, its draws and its counts)
    state = rule.state_dict()
    fresh = torch.randperm(40, generator=torch.Generator().manual_seed(2))
    ids = torch.arange(40, 80)
    again = rule.select(QueryContext(ids, _sure_of(fresh)))
    restored = SpreadPseudoLabels(PairAcquisition("uniform", num_queries=2), UCBLCBFilter(beta=3.0),
                                  pairs_per_round=100, max_per_segment=2)
    restored.load_state_dict(state)
    twin = restored.select(QueryContext(ids, _sure_of(fresh)))
    assert again.auto.batch_size[0] > 0
    for key in ("seg_0", "seg_1", "label"):
        assert torch.equal(again.auto[key], twin.auto[key])
    assert torch.equal(again.queries["seg_0"], twin.queries["seg_0"])


def test_spread_labels_skip_what_is_known_asked_or_not_allowed():
    returns = _sure_of(torch.arange(6))
    rule = SpreadPseudoLabels(PairAcquisition("uniform", num_queries=1, seed=0), UCBLCBFilter(beta=3.0),
                              pairs_per_round=200, max_per_segment=10, seed=0)
    assert rule.select(QueryContext(torch.arange(6), returns, allow_auto=False)).auto.batch_size[0] == 0
    sel = rule.select(QueryContext(torch.arange(6), returns, compared=lambda a, b: {a, b} == {0, 1}))
    pairs = {frozenset(p) for p in zip(sel.auto["seg_0"].tolist(), sel.auto["seg_1"].tolist(), strict=True)}
    asked = frozenset((int(sel.queries["seg_0"][0]), int(sel.queries["seg_1"][0])))
    assert frozenset((0, 1)) not in pairs and asked not in pairs
    assert len(pairs) == 15 - 1 - (asked != frozenset((0, 1)))  # each open pair once
    with pytest.raises(ValueError, match="max_per_segment"):
        SpreadPseudoLabels(PairAcquisition(), UCBLCBFilter(), max_per_segment=0)


def test_informed_pairs_asks_the_models_worst_errors_first_then_disagreement():
    truth = torch.arange(8.0)                      # segment i's true return is i
    model = torch.arange(8.0).flip(0).repeat(3, 1)  # the ensemble ranks them backwards: every pair is wrong
    acq = InformedPairs(num_queries=3, oversample=30, uniform_first=False, seed=0)
    sel = acq.select(QueryContext(torch.arange(8), model, true_returns=truth))
    gaps = (truth[sel.queries["seg_1"]] - truth[sel.queries["seg_0"]]).abs()
    assert sel.info["wrong_asked"] == 3 and gaps.min() >= 6  # among 90 random pairs, the largest gaps (7, 6)
    # a model that is right everywhere: disagreement's choice among the same pairs
    right = torch.arange(8.0).repeat(3, 1) + 0.01 * torch.randn(3, 8, generator=torch.Generator().manual_seed(0))
    informed = InformedPairs(num_queries=2, oversample=10, uniform_first=False, seed=4)
    pebble = PairAcquisition("disagreement", num_queries=2, oversample=10, uniform_first=False, seed=4)
    ctx = QueryContext(torch.arange(8), right, true_returns=torch.arange(8.0))
    a, b = informed.select(ctx), pebble.select(ctx)
    assert a.info["wrong_asked"] == 0
    assert sorted(a.queries["seg_0"].tolist()) == sorted(b.queries["seg_0"].tolist())
    with pytest.raises(ValueError, match="true returns"):
        InformedPairs(uniform_first=False).select(QueryContext(torch.arange(4), torch.zeros(2, 4)))


@pytest.mark.parametrize("teacher", ["human", "replay"])
def test_the_informed_reference_is_refused_with_a_teacher_that_is_not_scripted(teacher, tmp_path):
    from pref_torchrl.config import check_benchmark_config

    (tmp_path / "preferences.jsonl").write_text("")
    given = {"preset": teacher, **({"path": str(tmp_path / "preferences.jsonl")} if teacher == "replay" else {})}
    cfg = {"method": {"name": "informed_oracle"}, "teacher": given,
           "pool": {"name": "navigation", "label": "navigation"}}
    with pytest.raises(ValueError, match=f"teacher.preset='{teacher}'.*reads the true returns"):
        check_benchmark_config(cfg)
    check_benchmark_config({**cfg, "teacher": {"preset": "mistake"}})  # any scripted preset is fine
