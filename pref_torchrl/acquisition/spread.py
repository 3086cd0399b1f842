"""Pseudo-labels spread across the pool: the UCB/LCB filter on random pairs, capped per segment."""
from __future__ import annotations

from collections import Counter

import torch

from .base import ConfidenceFilter, QueryContext, Selection, _pairs
from .confidence import CHALLENGER_WINS, DEFENDER_WINS

__all__ = ["SpreadPseudoLabels"]


class SpreadPseudoLabels:
    """Another rule's queries, plus confident pseudo-labels of random pairs of the round's candidates.

    The thesis's pseudo-labels compare every challenger with the defender, so their weight gathers on
    a few champions (on the suite, 52-61% of it names one of 5 segments). Here the confidence filter
    (UCB/LCB) decides ``pairs_per_round`` random pairs of the round's candidates, pairs the graph has
    no answer for, and a segment takes part in at most ``max_per_segment`` pseudo-labels over the
    run: the labels spread over the pool, and no segment dominates. The queries are ``base``'s.

    Args:
        base (Acquisition): the rule whose queries are asked (e.g. PEBBLE disagreement's
            :class:`~pref_torchrl.acquisition.PairAcquisition`).
        confidence_filter (ConfidenceFilter): decides pairs without asking (``decide_pairs``).
        pairs_per_round (int): random pairs offered to the filter per round.
        max_per_segment (int): pseudo-labels a segment may take part in over the run.
        seed (int | None): seed of the pairs.

    Examples:
        >>> import torch
        >>> from pref_torchrl.acquisition import PairAcquisition, QueryContext, SpreadPseudoLabels, UCBLCBFilter
        >>> rule = SpreadPseudoLabels(PairAcquisition("uniform", num_queries=1, seed=0), UCBLCBFilter(beta=1.0),
        ...                           pairs_per_round=50, max_per_segment=1, seed=0)
        >>> returns = torch.arange(6.0).repeat(3, 1) * 10 + torch.randn(3, 6) * 0.1   # sure of every order
        >>> sel = rule.select(QueryContext(torch.arange(6), returns))
        >>> sel.queries.batch_size[0], sel.auto.batch_size[0]    # 6 segments, one label each: 3 pairs
        (1, 3)
    """

    def __init__(self, base, confidence_filter: ConfidenceFilter, pairs_per_round: int = 200,
                 max_per_segment: int = 3, seed: int | None = None) -> None:
        if pairs_per_round < 1:
            raise ValueError(f"SpreadPseudoLabels pairs_per_round={pairs_per_round}: must be >= 1")
        if max_per_segment < 1:
            raise ValueError(f"SpreadPseudoLabels max_per_segment={max_per_segment}: must be >= 1")
        self.base, self.confidence_filter = base, confidence_filter
        self.pairs_per_round, self.max_per_segment = int(pairs_per_round), int(max_per_segment)
        self.generator = torch.Generator().manual_seed(0 if seed is None else int(seed))
        self.labels_of: Counter = Counter()  # pseudo-labels each segment has taken part in

    def select(self, context: QueryContext) -> Selection:
        """``base``'s selection, with the round's spread pseudo-labels as its ``auto``."""
        selection = self.base.select(context)
        ids, returns = context.candidate_ids.long().reshape(-1), context.candidate_returns
        m = ids.shape[0]
        if not context.allow_auto or returns is None or m < 2:
            return selection
        i = torch.randint(0, m, (self.pairs_per_round,), generator=self.generator)
        j = (i + torch.randint(1, m, (self.pairs_per_round,), generator=self.generator)) % m
        decision = self.confidence_filter.decide_pairs(returns[:, i], returns[:, j])
        asked = {frozenset(p) for p in zip(selection.queries["seg_0"].tolist(), selection.queries["seg_1"].tolist(),
                                           strict=True)}
        seen: set = set()
        auto_0, auto_1, label = [], [], []
        for a, b, d in zip(ids[i].tolist(), ids[j].tolist(), decision.tolist(), strict=True):
            pair = frozenset((a, b))
            if d == 0 or pair in seen or pair in asked:
                continue
            if self.labels_of[a] >= self.max_per_segment or self.labels_of[b] >= self.max_per_segment:
                continue
            if context.compared is not None and context.compared(a, b):
                continue
            seen.add(pair)
            self.labels_of[a] += 1
            self.labels_of[b] += 1
            auto_0.append(a), auto_1.append(b)
            label.append(0.0 if d == DEFENDER_WINS else 1.0 if d == CHALLENGER_WINS else 0.5)
        selection.auto = _pairs(auto_0, auto_1, label)
        selection.info = {**selection.info, "spread_auto": len(label)}
        return selection

    def state_dict(self) -> dict:
        return {"base": self.base.state_dict(), "generator": self.generator.get_state(),
                "labels_of": dict(self.labels_of)}

    def load_state_dict(self, state: dict) -> None:
        self.base.load_state_dict(state["base"])
        self.generator.set_state(state["generator"])
        self.labels_of = Counter({int(k): v for k, v in state["labels_of"].items()})
