"""Acquisition: from candidate segments and ensemble returns to queries and pseudo-labels.

Two families share one call, ``select(context: QueryContext) -> Selection`` (``base.py``):

* :class:`DefenderChallengerAcquisition` (SeqRank family): candidates are compared with a
  defender; a confidence filter may decide some pairs on its own (pseudo-labels, with
  dethroning when a challenger provably wins) and a selector picks the challenger to ask
  about. Hybrid = UCB/LCB filter + Active Dethroning; SeqRank = no filter + random
  challenger; ablations swap either part.
* :class:`PairAcquisition` (PEBBLE family): free pairs, uniform or ranked by ensemble
  disagreement or entropy after oversampling.
"""
from __future__ import annotations

import torch

from .base import ChallengerSelector, ConfidenceFilter, QueryContext, Selection, _pairs
from .challengers import ActiveDethroning
from .confidence import CHALLENGER_WINS, DEFENDER_WINS

__all__ = ["Selection", "DefenderChallengerAcquisition", "PairAcquisition"]


class DefenderChallengerAcquisition:
    """Defender/challenger acquisition: filter, then select (thesis Algorithm 3, steps 2-3).

    Candidates are visited in order. Each is compared with the current defender by the
    ``confidence_filter``: a decided pair becomes a pseudo-label, and a challenger that
    provably wins dethrones the defender for the candidates after it. Among the
    undecided candidates the ``selector`` picks one challenger to ask about, compared
    with the final defender. With probability ``epsilon`` the filter is bypassed and a
    uniformly random candidate is asked about (section 3.5.1).

    It reads the context's defender (``defender_id``, ``defender_returns``; ``None`` draws
    one at random from the candidates: thesis "select initial defender randomly"), the
    candidates, ``allow_auto``, ``compared`` (a challenger the graph already has an answer for
    against the round's defender, a redrawn one or one a pseudo-label dethroned mid-round, is
    neither asked about nor pseudo-labelled) and, for a selector that needs them, the
    segment features.

    Args:
        confidence_filter: a :class:`ConfidenceFilter`: :class:`UCBLCBFilter`,
            :class:`ThresholdFilter` or ``None`` (no pseudo-labels: the "no UCB/LCB" ablation
            and SeqRank).
        selector: a :class:`ChallengerSelector`: :class:`ActiveDethroning` (default),
            :class:`RandomChallenger` or :class:`ProximityChallenger`.
        epsilon (float): probability of the random bypass, in [0, 1].
        seed (int | None): seed of the acquisition's randomness.

    Examples:
        >>> import torch
        >>> from pref_torchrl.acquisition import DefenderChallengerAcquisition, QueryContext, UCBLCBFilter
        >>> acq = DefenderChallengerAcquisition(UCBLCBFilter(beta=3.0), epsilon=0.0, seed=0)
        >>> defender = torch.tensor([10.0, 10.5, 9.5])
        >>> cands = torch.tensor([[0.0, 9.0, 11.0], [0.5, 12.0, 10.0], [-0.5, 8.0, 12.0]])
        >>> sel = acq.select(QueryContext(torch.tensor([1, 2, 3]), cands, defender_id=7, defender_returns=defender))
        >>> sel.auto["seg_1"].tolist(), sel.auto["label"].tolist()   # 7 beats 1
        ([1], [0.0])
        >>> sel.queries["seg_0"].tolist(), sel.queries["seg_1"].tolist()
        ([7], [2])
    """

    def __init__(self, confidence_filter: ConfidenceFilter | None = None, selector: ChallengerSelector | None = None,
                 epsilon: float = 0.1, seed: int | None = None) -> None:
        if not 0.0 <= epsilon <= 1.0:
            raise ValueError(f"epsilon must be in [0, 1], got {epsilon}")
        self.confidence_filter = confidence_filter
        self.selector = selector if selector is not None else ActiveDethroning()
        self.epsilon = float(epsilon)
        self.generator = torch.Generator()
        self.generator.manual_seed(0 if seed is None else int(seed))

    def select(self, context: QueryContext) -> Selection:
        """Runs one round (see the class doc for what it reads from ``context``)."""
        ids = context.candidate_ids.long().reshape(-1)
        returns = context.candidate_returns
        defender_id, defender_returns = context.defender_id, context.defender_returns
        allow_auto, compared = context.allow_auto, context.compared
        if returns is None or returns.ndim != 2 or returns.shape[1] != ids.shape[0]:
            raise ValueError(f"candidate_returns must be [K, M] with M={ids.shape[0]} candidates, got "
                             f"{None if returns is None else tuple(returns.shape)}")
        feats = defender_features = None
        if getattr(self.selector, "needs_features", False):
            feats, defender_features = context.features()
        info = {"n_candidates": int(ids.shape[0]), "bypass": False, "n_uncertain": 0, "dethroned": 0}
        if defender_id is None:
            first = int(torch.randint(0, ids.shape[0], (1,), generator=self.generator))
            defender_id, defender_returns = int(ids[first]), returns[:, first]
            defender_features = None if feats is None else feats[first]
            info["initial_defender"] = defender_id
        keep = ids != int(defender_id)
        ids, returns = ids[keep], returns[:, keep]
        feats = None if feats is None else feats[keep]
        empty_auto = _pairs([], [], [])
        if ids.numel() == 0:
            return Selection(_pairs([], []), empty_auto, int(defender_id), info)

        def new_to(defender: int) -> torch.Tensor:  # candidates the graph has no answer for against `defender`
            if compared is None:
                return torch.ones(ids.shape[0], dtype=torch.bool)
            return torch.tensor([not compared(defender, int(c)) for c in ids.tolist()], dtype=torch.bool)

        if torch.rand((), generator=self.generator).item() < self.epsilon:
            info["bypass"] = True
            fresh = new_to(int(defender_id)).nonzero().squeeze(-1)
            if fresh.numel() == 0:
                return Selection(_pairs([], []), empty_auto, int(defender_id), info)
            j = int(fresh[int(torch.randint(0, fresh.numel(), (1,), generator=self.generator))])
            return Selection(_pairs([int(defender_id)], [int(ids[j])]), empty_auto, int(defender_id), info)

        auto_0, auto_1, auto_label = [], [], []
        d_id, d_ret = int(defender_id), defender_returns
        uncertain = new_to(d_id)
        d_feat = defender_features
        if self.confidence_filter is not None and allow_auto:
            start = 0
            while start < ids.shape[0]:
                decision = self.confidence_filter.decide(d_ret, returns[:, start:])
                decision[~uncertain[start:]] = 0  # already answered against this defender: leave it
                wins = (decision == CHALLENGER_WINS).nonzero()
                stop = ids.shape[0] - start if wins.numel() == 0 else int(wins[0]) + 1
                for offset in range(stop):
                    j = start + offset
                    if decision[offset] == DEFENDER_WINS:
                        auto_0.append(d_id), auto_1.append(int(ids[j])), auto_label.append(0.0)
                        uncertain[j] = False
                    elif decision[offset] == CHALLENGER_WINS:
                        auto_0.append(d_id), auto_1.append(int(ids[j])), auto_label.append(1.0)
                        uncertain[j] = False
                        d_id, d_ret = int(ids[j]), returns[:, j]
                        d_feat = None if feats is None else feats[j]
                        info["dethroned"] += 1
                        # what the graph already knows about the new defender is not asked again
                        uncertain &= new_to(d_id)
                start += stop
        info["n_uncertain"] = int(uncertain.sum())
        queries = _pairs([], [])
        if uncertain.any():
            pool = uncertain.nonzero().squeeze(-1)
            j = self.selector.select(
                d_ret, returns[:, pool], self.generator,
                candidate_features=None if feats is None else feats[pool], defender_features=d_feat,
            )
            queries = _pairs([d_id], [int(ids[pool[j]])])
        return Selection(queries, _pairs(auto_0, auto_1, auto_label), d_id, info)

    def state_dict(self) -> dict:
        return {"generator": self.generator.get_state()}

    def load_state_dict(self, state: dict) -> None:
        self.generator.set_state(state["generator"])


def _binary_entropy(p: torch.Tensor) -> torch.Tensor:
    """Entropy (nats) of a Bernoulli(p), elementwise."""
    eps = 1e-12
    return -(p * (p + eps).log() + (1 - p) * (1 - p + eps).log())


def _expected_predictive_information_gain(p: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
    """EPIG of binary answers: ``mean_t I(y_n; y_t)``, ensemble members as posterior samples.

    Args:
        p: ``[K, N]`` each member's P(y_n = 1) for the candidate pairs.
        q: ``[K, T]`` each member's P(y_t = 1) for the target pairs.

    Returns:
        ``[N]``: the mutual information (nats) between a candidate's answer and a target's, under
        the joint predictive ``p(y_n, y_t) = mean_k p_k(y_n) q_k(y_t)``, averaged over the targets.
    """
    k = p.shape[0]
    eps = 1e-12
    p_marg, q_marg = p.mean(0), q.mean(0)  # [N], [T]
    mi = torch.zeros(p.shape[1], q.shape[1], dtype=p.dtype)
    for a_n, m_n in ((p, p_marg), (1 - p, 1 - p_marg)):
        for b_t, m_t in ((q, q_marg), (1 - q, 1 - q_marg)):
            joint = a_n.T @ b_t / k  # [N, T]
            mi += joint * ((joint + eps).log() - (m_n[:, None] * m_t[None, :] + eps).log())
    return mi.clamp_min(0.0).mean(1)


def _best_disjoint(score: torch.Tensor, i: torch.Tensor, j: torch.Tensor, n: int) -> torch.Tensor:
    """Indices of up to ``n`` pairs taken in order of ``score``, skipping a pair that shares a
    segment with one already taken (greedy; the pairs are few, so a Python loop)."""
    used: set[int] = set()
    keep = []
    for k in torch.argsort(score, descending=True).tolist():
        a, b = int(i[k]), int(j[k])
        if a in used or b in used:
            continue
        keep.append(k)
        used.update((a, b))
        if len(keep) == n:
            break
    return torch.tensor(keep, dtype=torch.long)


class PairAcquisition:
    """PEBBLE's query selection over free pairs (B-Pref ``feed_type`` 0, 1, 2).

    ``uniform`` draws ``num_queries`` random pairs. ``disagreement`` and ``entropy`` draw
    ``num_queries * oversample`` pairs (B-Pref's ``large_batch``) and keep the
    ``num_queries`` with the largest std over members of ``P_k(seg_1 > seg_0)``, or the
    largest mean over members of the entropy of ``P_k``. B-Pref's first query batch is
    uniform whatever the mode (``uniform_first``).

    Two information-gain modes score the same oversampled pairs, with the K members as
    samples of the reward's posterior (``P_k = sigmoid(R_k(seg_1) - R_k(seg_0))``):
    ``bald`` (Houlsby et al., 2011) is the mutual information between the answer and the
    reward, ``H(mean_k P_k) - mean_k H(P_k)``: what the members disagree about, not what
    each finds a coin toss; ``epig`` (Bickford Smith et al., AISTATS 2023) is the expected
    information the answer gives about the answers to ``num_targets`` random pairs of the
    round's candidates (the pool's unlabelled segments): ``mean_t I(y; y_t)`` under the
    members' joint predictive ``p(y, y_t) = mean_k P_k(y) P_k(y_t)``, so a pair is worth
    asking when its answer predicts how the rest of the pool ranks.

    Args:
        mode (str): ``"uniform"``, ``"disagreement"``, ``"entropy"``, ``"bald"`` or ``"epig"``.
        num_queries (int): pairs per round (B-Pref's ``reward_batch``).
        oversample (int): candidate pairs per kept pair for the ranked modes (B-Pref: 10).
        uniform_first (bool): make the first round uniform.
        skip_compared (bool): draw only pairs the graph has no answer for yet (neither ordered,
            directly or by the closure, nor tied: ``context.compared``), and no pair twice in a
            round; PEBBLE draws free pairs, some of which the closure already orders. Composed
            with ``include_transitive``, this is PEBBLE disagreement plus the graph.
        distinct_segments (bool): keep the best-scoring pairs greedily such that no segment is in two
            of a round's pairs (diversity across a session's queries: each answer is about new
            segments, and the closure links more of them).
        num_targets (int): target pairs of ``epig`` (drawn afresh each round among the candidates).
        seed (int | None): seed.

    Examples:
        >>> import torch
        >>> from pref_torchrl.acquisition import PairAcquisition, QueryContext
        >>> acq = PairAcquisition("disagreement", num_queries=2, oversample=5, uniform_first=False, seed=0)
        >>> sel = acq.select(QueryContext(torch.arange(10), torch.randn(3, 10)))
        >>> sel.queries.batch_size
        torch.Size([2])
    """

    MODES = ("uniform", "disagreement", "entropy", "bald", "epig")

    def __init__(self, mode: str = "uniform", num_queries: int = 1, oversample: int = 10,
                 uniform_first: bool = True, skip_compared: bool = False, distinct_segments: bool = False,
                 num_targets: int = 200, seed: int | None = None) -> None:
        if mode not in self.MODES:
            raise ValueError(f"mode must be one of {self.MODES}, got {mode!r}")
        if num_queries < 1:
            raise ValueError(f"num_queries must be >= 1, got {num_queries}")
        if oversample < 1:
            raise ValueError(f"oversample must be >= 1, got {oversample}")
        if num_targets < 1:
            raise ValueError(f"num_targets must be >= 1, got {num_targets}")
        self.mode, self.num_queries, self.oversample = mode, int(num_queries), int(oversample)
        self.num_targets = int(num_targets)
        self.uniform_first, self.skip_compared = bool(uniform_first), bool(skip_compared)
        self.distinct_segments = bool(distinct_segments)
        self.rounds = 0
        self.generator = torch.Generator()
        self.generator.manual_seed(0 if seed is None else int(seed))

    def _random_pairs(self, m: int, n: int) -> tuple[torch.Tensor, torch.Tensor]:
        i = torch.randint(0, m, (n,), generator=self.generator)
        j = (i + torch.randint(1, m, (n,), generator=self.generator)) % m  # j != i
        return i, j

    def _open_pairs(self, ids: torch.Tensor, n: int, compared) -> tuple[torch.Tensor, torch.Tensor]:
        """Up to ``n`` distinct random pairs (as candidate indices) the graph has no answer for.

        Drawn from all the candidates' open pairs without replacement (M is tens of segments, so
        the M(M-1)/2 pairs are few); fewer than ``n`` when fewer are open."""
        m = ids.shape[0]
        i, j = torch.triu_indices(m, m, offset=1)
        a, b = ids[i].tolist(), ids[j].tolist()
        keep = torch.tensor([not compared(x, y) for x, y in zip(a, b, strict=True)], dtype=torch.bool)
        i, j = i[keep], j[keep]
        order = torch.randperm(i.numel(), generator=self.generator)[:n]
        flip = torch.rand(order.numel(), generator=self.generator) < 0.5  # which segment is seg_0: random
        i, j = i[order], j[order]
        return torch.where(flip, j, i), torch.where(flip, i, j)

    @staticmethod
    def scores(mode: str, returns_0: torch.Tensor, returns_1: torch.Tensor,
               target_0: torch.Tensor | None = None, target_1: torch.Tensor | None = None) -> torch.Tensor:
        """Per-pair score from per-member returns ``[K, N]`` (higher = more informative).

        ``epig`` also needs the target pairs' per-member returns ``target_0``, ``target_1`` ``[K, T]``.
        """
        p = torch.sigmoid(returns_1 - returns_0)  # [K, N]
        if mode == "disagreement":
            return p.std(0, correction=1)
        if mode == "entropy":
            return _binary_entropy(p).mean(0)
        if mode == "bald":
            return (_binary_entropy(p.mean(0)) - _binary_entropy(p).mean(0)).clamp_min(0.0)
        if mode == "epig":
            if target_0 is None or target_1 is None:
                raise ValueError("mode 'epig' needs the target pairs' returns (target_0, target_1)")
            return _expected_predictive_information_gain(p, torch.sigmoid(target_1 - target_0))
        raise ValueError(f"no score for mode {mode!r}")

    def select(self, context: QueryContext) -> Selection:
        """``num_queries`` pairs of the context's candidates (reads ``candidate_ids`` and ``candidate_returns``)."""
        ids, candidate_returns = context.candidate_ids.long().reshape(-1), context.candidate_returns
        m = ids.shape[0]
        if m < 2:
            raise ValueError(f"need at least 2 candidate segments to form a pair, got {m}")
        uniform = self.mode == "uniform" or (self.uniform_first and self.rounds == 0)
        self.rounds += 1
        info = {"n_candidates": m, "mode": "uniform" if uniform else self.mode}
        open_only = self.skip_compared and context.compared is not None
        if not uniform and (candidate_returns is None or candidate_returns.shape[-1] != m):
            raise ValueError(f"mode {self.mode!r} needs candidate_returns [K, {m}]")
        n = self.num_queries if uniform else self.num_queries * self.oversample
        i, j = self._open_pairs(ids, n, context.compared) if open_only else self._random_pairs(m, n)
        if not uniform:
            targets = {}
            if self.mode == "epig":  # random pairs of the candidates: what the answer should predict
                ti, tj = self._random_pairs(m, self.num_targets)
                targets = {"target_0": candidate_returns[:, ti], "target_1": candidate_returns[:, tj]}
            score = self.scores(self.mode, candidate_returns[:, i], candidate_returns[:, j], **targets)
            if self.distinct_segments:
                top = _best_disjoint(score, i, j, self.num_queries)
            else:
                top = torch.topk(score, k=min(self.num_queries, score.numel())).indices
            i, j = i[top], j[top]
        return Selection(_pairs(ids[i].tolist(), ids[j].tolist()), _pairs([], [], []), None, info)

    def state_dict(self) -> dict:
        return {"generator": self.generator.get_state(), "rounds": self.rounds}

    def load_state_dict(self, state: dict) -> None:
        self.generator.set_state(state["generator"])
        self.rounds = state["rounds"]
