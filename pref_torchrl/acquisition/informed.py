"""A reference row, not a method: selection that knows where the model is wrong (it reads the true returns)."""
from __future__ import annotations

import torch

from .base import QueryContext, Selection, _pairs
from .selection import PairAcquisition

__all__ = ["InformedPairs"]


class InformedPairs(PairAcquisition):
    """Among PEBBLE disagreement's candidate pairs, the ones the ensemble orders wrongly, largest true gap first.

    Each round draws PEBBLE's ``num_queries * oversample`` random pairs of the candidates (its first
    round uniform, as PEBBLE's), and asks, among the pairs whose true returns differ and whose order
    the ensemble's mean gets wrong, those with the largest true return gap; the round's other queries
    are disagreement's best of the rest. It reads the candidates' true returns
    (``context.true_returns``), so it measures what selection that knows the model's errors buys (a
    greedy reference: asking about the worst error is not the best use of an answer, so it is no
    ceiling) and is refused with any teacher but a scripted one (``reads_true_reward``).

    Args:
        num_queries (int): pairs per round.
        oversample (int): candidate pairs per kept pair (PEBBLE: 10).
        uniform_first (bool): make the first round uniform (PEBBLE's).
        seed (int | None): seed.

    Examples:
        >>> import torch
        >>> from pref_torchrl.acquisition import InformedPairs, QueryContext
        >>> returns = torch.tensor([[3.0, 2.0, 1.0], [3.0, 2.0, 1.0]])    # the ensemble ranks 0 > 1 > 2
        >>> truth = torch.tensor([0.0, 1.0, 5.0])                          # the truth: 2 > 1 > 0
        >>> acq = InformedPairs(num_queries=1, oversample=20, uniform_first=False, seed=0)
        >>> q = acq.select(QueryContext(torch.arange(3), returns, true_returns=truth)).queries
        >>> sorted([int(q["seg_0"][0]), int(q["seg_1"][0])])               # its worst error, the largest gap
        [0, 2]
    """

    #: the rule reads the true reward: only a scripted teacher's runs may use it
    reads_true_reward = True

    def __init__(self, num_queries: int = 10, oversample: int = 10, uniform_first: bool = True,
                 seed: int | None = None) -> None:
        super().__init__("disagreement", num_queries=num_queries, oversample=oversample,
                         uniform_first=uniform_first, seed=seed)

    def select(self, context: QueryContext) -> Selection:
        """``num_queries`` pairs (reads ``candidate_ids``, ``candidate_returns`` and ``true_returns``)."""
        ids, returns = context.candidate_ids.long().reshape(-1), context.candidate_returns
        m = ids.shape[0]
        if m < 2:
            raise ValueError(f"need at least 2 candidate segments to form a pair, got {m}")
        truth = context.truth()
        if truth is None:
            raise ValueError("InformedPairs reads the candidates' true returns, and these carry no "
                             "('next', 'reward'): it is a reference for scripted teachers only")
        uniform = self.uniform_first and self.rounds == 0
        self.rounds += 1
        info = {"n_candidates": m, "mode": "uniform" if uniform else "informed"}
        if uniform:
            i, j = self._random_pairs(m, self.num_queries)
            return Selection(_pairs(ids[i].tolist(), ids[j].tolist()), _pairs([], [], []), None, info)
        if returns is None or returns.shape[-1] != m:
            raise ValueError(f"InformedPairs needs candidate_returns [K, {m}]")
        i, j = self._random_pairs(m, self.num_queries * self.oversample)
        mean = returns.mean(0)
        true_gap = truth[j].float() - truth[i].float()
        wrong = (true_gap != 0) & (torch.sign(mean[j] - mean[i]) != torch.sign(true_gap))
        disagreement = self.scores("disagreement", returns[:, i], returns[:, j])
        # wrong pairs first, by their true gap; then the rest by disagreement (scores in [0, 0.5])
        score = torch.where(wrong, 1.0 + true_gap.abs(), disagreement)
        top = torch.topk(score, k=min(self.num_queries, score.numel())).indices
        info["wrong_asked"] = int(wrong[top].sum())
        return Selection(_pairs(ids[i[top]].tolist(), ids[j[top]].tolist()), _pairs([], [], []), None, info)
