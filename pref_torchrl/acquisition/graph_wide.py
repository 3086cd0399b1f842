"""Graph-wide acquisition: queries chosen for what they add to the whole ranking, not its top.

The defender/challenger family asks near the champion, so its closure grows as a star and
the order of everything below the top stays free. The two rules here read the closure of
the whole preference graph instead:

* :class:`RankedInsertion` (LiRE, Choi et al., ICML 2024): keep the closure's ranking of the
  labelled segments as a list of tie groups and insert each new candidate by binary search,
  comparing it with the middle of the span the closure has not yet ordered it against. One
  answer orders the candidate against about half of that span, and the closure turns it into
  labels across the whole list. With a confidence filter, a search step the ensemble is
  already sure of becomes a pseudo-label instead of a query; the next candidate to insert is
  the one whose rank the ensemble is least sure of (Active Dethroning generalised from "beats
  the champion" to "where in the list"), with an ``epsilon`` share of random candidates.
* :class:`ClosureGainPairs`: among the pairs the closure does not order, ask the one that
  maximises ``P(1 - P)`` times the number of closure labels the answer is expected to add.

Both read the graph through its public methods only (``prefers``, ``tied``, ``order_matrix``,
``closure_counts``, ``nodes``: the context's ``graph``) and return the same :class:`Selection`
as the other families, from the same ``select(context)`` call.
"""
from __future__ import annotations

import math

import torch

from .base import QueryContext, Selection, _pairs
from .confidence import CHALLENGER_WINS, DEFENDER_WINS

__all__ = ["RankedInsertion", "ClosureGainPairs", "pairwise_win_probability", "position_entropy"]

CANDIDATE_RULES = ("uncertain", "disagreement", "random")
PIVOT_RULES = ("middle", "model", "disagreement")


def pairwise_win_probability(returns_a: torch.Tensor, returns_b: torch.Tensor) -> torch.Tensor:
    """``P[i, j] = P(a_i beats b_j) = Phi(mu_Delta / s_Delta)`` for every pair (thesis eq. 3.15).

    Args:
        returns_a: per-member returns ``[K, A]``; returns_b: ``[K, B]``.

    Returns:
        ``[A, B]``, with ``s_Delta = sqrt(s_a^2 + s_b^2)`` from each segment's own spread.

    Examples:
        >>> import torch
        >>> from pref_torchrl.acquisition import pairwise_win_probability
        >>> a = torch.tensor([[1.0], [2.0], [3.0]])
        >>> b = torch.tensor([[1.0, 10.0], [2.0, 11.0], [3.0, 12.0]])
        >>> [round(p, 3) for p in pairwise_win_probability(a, b)[0].tolist()]
        [0.5, 0.0]
    """
    mu_a, mu_b = returns_a.mean(0), returns_b.mean(0)
    var_a, var_b = returns_a.var(0, correction=1), returns_b.var(0, correction=1)
    z = (mu_a[:, None] - mu_b[None, :]) / (var_a[:, None] + var_b[None, :]).sqrt().clamp_min(1e-12)
    return 0.5 * (1.0 + torch.erf(z / math.sqrt(2.0)))


def _position_probabilities(beats: torch.Tensor) -> torch.Tensor:
    """``[M, n]`` P(beats group g), groups ascending -> ``[M, n + 1]`` P(position = gap)."""
    above = torch.cummin(beats, dim=1).values  # beating a group implies beating every group below it
    m = above.shape[0]
    bounds = torch.cat([torch.ones(m, 1), above, torch.zeros(m, 1)], dim=1)
    p = (bounds[:, :-1] - bounds[:, 1:]).clamp_min(0)
    return p / p.sum(1, keepdim=True).clamp_min(1e-12)


def _weighted_median_split(beats: torch.Tensor) -> int:
    """The group (index into ``beats [n]``) whose comparison splits an even mixture of the
    model's position belief and a uniform one closest to half and half."""
    n = beats.shape[0]
    q = 0.5 * _position_probabilities(beats[None])[0] + 0.5 / (n + 1)
    below = torch.cumsum(q, 0)[:n]  # mass on gaps 0..g: the target loses to group g
    return int(torch.argmin((below - 0.5).abs()))


def position_entropy(beats: torch.Tensor) -> torch.Tensor:
    """Entropy (bits) of where each candidate falls in an ascending list of ``n`` groups.

    Args:
        beats: ``[M, n]``, ``beats[m, g]`` = P(candidate m beats group g), groups ascending.

    Returns:
        ``[M]``: the entropy of the candidate's position among the ``n + 1`` gaps, with
        ``P(position > g) = beats[m, g]`` made non-increasing along the list.

    Examples:
        >>> import torch
        >>> from pref_torchrl.acquisition import position_entropy
        >>> sure = torch.tensor([[1.0, 1.0, 0.0, 0.0]])       # between groups 1 and 2
        >>> unsure = torch.tensor([[0.5, 0.5, 0.5, 0.5]])
        >>> round(position_entropy(sure).item(), 3), position_entropy(unsure).item() > 0.9
        (0.0, True)
    """
    p = _position_probabilities(beats)
    return (-(p * (p + 1e-12).log2()).sum(1)).clamp_min(0.0) + 0.0  # + 0.0: no -0.0


def _graph_of(context: QueryContext, rule) -> object:
    if context.graph is None:
        raise ValueError(f"{type(rule).__name__} reads the preference graph: the QueryContext has graph=None")
    return context.graph


class RankedInsertion:
    """Binary insertion of candidates into the closure's ranked list of tie groups.

    The list holds the segments inserted so far, ascending, in groups of segments answered
    "equal" (a :class:`~pref_torchrl.graph.PreferenceGraph` with ``equal_closure=True`` makes
    the closure order a new segment against a whole group from one answer). One round is one
    step of the search for the current target: if the graph already orders the target against
    the middle group of its open span, the span shrinks without a question; if the confidence
    filter decides the step, it becomes a pseudo-label; otherwise the teacher is asked about
    (middle group's representative, target). A target whose span closes (or that is answered
    "equal" to a group) is placed, and the next one is chosen from the round's candidates.

    Args:
        confidence_filter: a :class:`~pref_torchrl.acquisition.UCBLCBFilter` (pseudo-labels
            for the search steps it decides) or ``None`` (every step asks: LiRE).
        candidate_rule (str): ``"uncertain"`` inserts the candidate whose position in the list
            the ensemble is least sure of (entropy of its position under the thesis's P(win),
            see :func:`position_entropy`); ``"disagreement"`` the one whose position the
            members disagree most about (entropy of the members' votes: each member places it
            by its own returns); ``"random"`` a uniformly random one (LiRE).
        epsilon (float): share of uniformly random targets under ``"uncertain"`` (coverage).
        pivot (str): the group a search step compares with: ``"middle"`` of the open span
            (binary search), or ``"model"``: the weighted median of the span under an even
            mixture of the ensemble's belief about the target's position and a uniform one
            (a good model places a target in one or two questions; the uniform half bounds
            the cost of a wrong one); or ``"disagreement"``: the group of the span whose
            comparison with the target the members disagree most about (the std over members
            of ``P_k = sigmoid(R_k(target) - R_k(group))``, PEBBLE's score), the question whose
            answer the ensemble can least predict rather than the one that halves the span.
        max_queries_per_target (int | None): stop searching for a target after this many
            questions and move on to a new one, leaving it ordered against part of the list
            (it keeps those labels but does not join the list); trades the depth of the ranking
            for the number of segments labelled. ``None``: insert every target completely.
        seed (int | None): seed of the random choices.

    Examples:
        >>> import torch
        >>> from pref_torchrl.acquisition import QueryContext, RankedInsertion
        >>> from pref_torchrl.graph import PreferenceGraph
        >>> g, acq = PreferenceGraph(equal_closure=True), RankedInsertion(candidate_rule="random", seed=0)
        >>> true = {0: 1.0, 1: 5.0, 2: 3.0, 3: 4.0}
        >>> asked = 0
        >>> for _ in range(10):
        ...     sel = acq.select(QueryContext(torch.tensor(list(true)), torch.zeros(2, 4), graph=g, allow_auto=False))
        ...     for sid in sel.nodes:
        ...         _ = g.add_node(sid)
        ...     for a, b in zip(sel.queries["seg_0"].tolist(), sel.queries["seg_1"].tolist()):
        ...         asked += 1
        ...         _ = g.add_preference(a, b, float(true[b] > true[a]))
        >>> acq.ranking(), asked
        ([[0], [2], [3], [1]], 5)
    """

    def __init__(self, confidence_filter=None, candidate_rule: str = "uncertain", epsilon: float = 0.1,
                 pivot: str = "middle", max_queries_per_target: int | None = None,
                 seed: int | None = None) -> None:
        if candidate_rule not in CANDIDATE_RULES:
            raise ValueError(f"candidate_rule must be one of {list(CANDIDATE_RULES)}, got {candidate_rule!r}")
        if pivot not in PIVOT_RULES:
            raise ValueError(f"pivot must be one of {list(PIVOT_RULES)}, got {pivot!r}")
        self.pivot = pivot
        if max_queries_per_target is not None and max_queries_per_target < 1:
            raise ValueError(f"max_queries_per_target must be >= 1 or None, got {max_queries_per_target}")
        self.max_queries_per_target = max_queries_per_target
        if not 0.0 <= epsilon <= 1.0:
            raise ValueError(f"epsilon must be in [0, 1], got {epsilon}")
        self.confidence_filter = confidence_filter
        self.candidate_rule = candidate_rule
        self.epsilon = float(epsilon)
        self.generator = torch.Generator()
        self.generator.manual_seed(0 if seed is None else int(seed))
        self.groups: list[list[int]] = []  # ascending: groups[0] is the worst
        self.target: int | None = None
        self.lo = self.hi = 0  # the target's open span: groups[lo:hi] are not yet ordered against it
        self.asked: list[int] = []  # pivots asked about the current target
        self.inserted = 0  # targets placed in the list
        self.placed_free = 0  # ... of which without any teacher query
        self.abandoned = 0  # targets dropped after a skipped query
        self.parked = 0  # targets left partly ordered after max_queries_per_target questions
        self._target_queries = 0

    # ------------------------------------------------------------------ the list
    def ranking(self) -> list[list[int]]:
        """The ranked list: tie groups of segment ids, worst first."""
        return [list(g) for g in self.groups]

    def _narrow(self, graph) -> int | None:
        """Shrinks the target's span by what the graph knows; returns a group it is tied with."""
        t = self.target
        for g in range(self.lo, self.hi):
            rep = self.groups[g][0]
            if graph.tied(t, rep):
                return g
            if graph.prefers(t, rep):
                self.lo = max(self.lo, g + 1)
            elif graph.prefers(rep, t):
                self.hi = min(self.hi, g)
        return None

    def _choose(self, fresh: list[int], candidate_returns: torch.Tensor, returns_of, allow_auto: bool) -> int:
        """Index (into the round's candidates) of the next target among the ``fresh`` ones."""
        uniform = (self.candidate_rule == "random" or not allow_auto or not self.groups
                   or torch.rand((), generator=self.generator).item() < self.epsilon)
        if uniform:
            return fresh[int(torch.randint(0, len(fresh), (1,), generator=self.generator))]
        reps = returns_of([g[0] for g in self.groups])  # [K, n]
        if self.candidate_rule == "disagreement":
            # each member's position for each candidate: how many groups it beats by that member's returns
            votes = (candidate_returns[:, fresh, None] > reps[:, None, :]).sum(-1)  # [K, F]
            k, f = votes.shape
            hist = torch.zeros(f, len(self.groups) + 1).scatter_add_(1, votes.T, torch.ones(f, k)) / k
            spread = -(hist * (hist + 1e-12).log2()).sum(1)
            return fresh[int(torch.argmax(spread + 1e-6 * torch.rand(f, generator=self.generator)))]
        beats = pairwise_win_probability(candidate_returns[:, fresh], reps)  # [F, n]
        return fresh[int(torch.argmax(position_entropy(beats)))]

    def select(self, context: QueryContext) -> Selection:
        """One search step (at most one query; pseudo-labelled steps and placements are free).

        Args:
            context: reads ``graph`` (the :class:`~pref_torchrl.graph.PreferenceGraph`, read
                only), ``candidate_ids`` ``[M]``, ``candidate_returns`` ``[K, M]``, ``returns_of``
                (per-member returns ``[K, n]`` of segments already in the graph, by id) and
                ``allow_auto`` (pseudo-labels and the ensemble-guided choice of targets allowed).

        Returns:
            A :class:`Selection` whose ``nodes`` are candidates to copy into the graph even
            without a label (a new list's first segment, a target placed for free).
        """
        graph = _graph_of(context, self)
        candidate_returns, returns_of, allow_auto = context.candidate_returns, context.returns_of, context.allow_auto
        ids = context.candidate_ids.long().reshape(-1).tolist()
        known = set(graph.nodes)
        fresh = [j for j, sid in enumerate(ids) if sid not in known]
        auto_0, auto_1, auto_label, nodes = [], [], [], []
        info = {"n_candidates": len(ids), "placed": 0, "auto_steps": 0}
        column = {sid: j for j, sid in enumerate(ids)}

        def returns(seg_ids: list[int]) -> torch.Tensor:
            # this round's candidates are scored already (and a segment placed this round is not
            # in the graph's store until the collector copies it there)
            if all(sid in column for sid in seg_ids):
                return candidate_returns[:, [column[sid] for sid in seg_ids]]
            if not any(sid in column for sid in seg_ids):
                return returns_of(seg_ids)
            stored = [sid for sid in seg_ids if sid not in column]
            by_id = dict(zip(stored, returns_of(stored).unbind(1), strict=True))
            return torch.stack([candidate_returns[:, column[sid]] if sid in column else by_id[sid]
                                for sid in seg_ids], dim=1)

        target_returns = None
        if self.target is not None and self.confidence_filter is not None and allow_auto:
            target_returns = returns([self.target])[:, 0]
        for _ in range(4 * (len(self.groups) + len(ids)) + 4):  # every pass places, narrows or returns
            if self.target is None:
                if not fresh:
                    break
                j = self._choose(fresh, candidate_returns, returns, allow_auto)
                fresh.remove(j)
                nodes.append(ids[j])
                if not self.groups:  # the list's first segment needs no comparison
                    self.groups.append([ids[j]])
                    self.inserted += 1
                    self.placed_free += 1
                    continue
                self.target, self.asked, self._target_queries = ids[j], [], 0
                self.lo, self.hi = 0, len(self.groups)
                target_returns = candidate_returns[:, j]
            tied = self._narrow(graph)
            if tied is not None or self.lo >= self.hi:
                if tied is not None:
                    self.groups[tied].append(self.target)
                else:
                    self.groups.insert(self.lo, [self.target])
                self.inserted += 1
                self.placed_free += int(self._target_queries == 0)
                info["placed"] += 1
                self.target = None
                continue
            mid = (self.lo + self.hi) // 2
            if self.pivot != "middle" and allow_auto and self.hi - self.lo > 1:
                span = [g[0] for g in self.groups[self.lo:self.hi]]
                t_ret = target_returns[:, None] if target_returns is not None else returns([self.target])
                if self.pivot == "model":
                    mid = self.lo + _weighted_median_split(pairwise_win_probability(t_ret, returns(span))[0])
                else:  # disagreement: argmax over the span of std_k sigmoid(R_k(target) - R_k(group))
                    spread = torch.sigmoid(t_ret - returns(span)).std(0, correction=1)
                    mid = self.lo + int(torch.argmax(spread))
            pivot = self.groups[mid][0]
            if self.confidence_filter is not None and allow_auto:
                decision = int(self.confidence_filter.decide(returns([pivot])[:, 0], target_returns[:, None])[0])
                if decision in (DEFENDER_WINS, CHALLENGER_WINS):
                    auto_0.append(pivot), auto_1.append(self.target)
                    auto_label.append(0.0 if decision == DEFENDER_WINS else 1.0)
                    if decision == DEFENDER_WINS:
                        self.hi = mid
                    else:
                        self.lo = mid + 1
                    info["auto_steps"] += 1
                    continue
            if pivot in self.asked:  # asked, and the graph still does not order it: the teacher skipped
                self.abandoned += 1
                self.target = None
                continue
            if self.max_queries_per_target is not None and self._target_queries >= self.max_queries_per_target:
                self.parked += 1
                self.target = None
                continue
            self.asked.append(pivot)
            self._target_queries += 1
            info["list_size"] = sum(map(len, self.groups))
            return Selection(_pairs([pivot], [self.target]), _pairs(auto_0, auto_1, auto_label), None,
                             info, nodes=nodes)
        info["list_size"] = sum(map(len, self.groups))
        return Selection(_pairs([], []), _pairs(auto_0, auto_1, auto_label), None, info, nodes=nodes)

    def state_dict(self) -> dict:
        return {"generator": self.generator.get_state(), "groups": [list(g) for g in self.groups],
                "target": self.target, "lo": self.lo, "hi": self.hi, "asked": list(self.asked),
                "inserted": self.inserted, "placed_free": self.placed_free, "abandoned": self.abandoned,
                "parked": self.parked,
                "target_queries": self._target_queries}  # the settings (rules, epsilon) come from the config

    def load_state_dict(self, state: dict) -> None:
        self.generator.set_state(state["generator"])
        self.groups = [list(g) for g in state["groups"]]
        self.target, self.lo, self.hi = state["target"], state["lo"], state["hi"]
        self.asked = list(state["asked"])
        self.inserted, self.placed_free, self.abandoned = state["inserted"], state["placed_free"], state["abandoned"]
        self.parked = state.get("parked", 0)
        self._target_queries = state["target_queries"]


class ClosureGainPairs:
    """Ask the unordered pair with the largest ``P(1 - P)`` x expected closure gain.

    Candidates are the round's new segments and (up to ``max_nodes`` of) the graph's
    segments. For a pair (a, b) the closure does not order, an answer "a > b" adds at most
    ``(|beats a| + |tied with a|) x (|beaten by b| + |tied with b|)`` ordered pairs to the
    closure; the expected gain weighs both answers by the ensemble's ``P = P(a beats b)``
    (thesis eq. 3.15), and ``P(1 - P)`` keeps the question one the ensemble cannot answer.
    With a confidence filter, up to ``max_auto`` unordered pairs it decides, those of the
    largest expected gain, become pseudo-labels.

    Args:
        confidence_filter: a :class:`~pref_torchrl.acquisition.UCBLCBFilter` or ``None``.
        max_auto (int): pseudo-labels per round at most.
        max_nodes (int): graph segments considered per round (a random subset beyond it).
        uncertainty (str): ``"p1p"``: ``P(1 - P)`` with the thesis's ``P`` (the rule as
            stated); ``"disagreement"``: PEBBLE's std over members of ``P_k = sigmoid(R_k(a) -
            R_k(b))`` instead, what the members do not agree on.
        seed (int | None): seed of the subset and of tie-breaking.

    Examples:
        >>> import torch
        >>> from pref_torchrl.acquisition import ClosureGainPairs, QueryContext
        >>> from pref_torchrl.graph import PreferenceGraph
        >>> g = PreferenceGraph()
        >>> for w, l in [(1, 2), (2, 3)]:
        ...     _ = g.add_edge(w, l)
        >>> returns = {1: 3.0, 2: 2.0, 3: 1.0, 9: 2.0}
        >>> def returns_of(ids):
        ...     return torch.tensor([[returns[i] for i in ids]] * 2) + torch.tensor([[0.0], [1.0]])
        >>> sel = ClosureGainPairs(seed=0).select(QueryContext(torch.tensor([9]), returns_of([9]), graph=g,
        ...                                                    returns_of=returns_of))
        >>> sorted(sel.queries["seg_0"].tolist() + sel.queries["seg_1"].tolist())   # 9 against the chain's middle
        [2, 9]
    """

    def __init__(self, confidence_filter=None, max_auto: int = 10, max_nodes: int = 400,
                 uncertainty: str = "p1p", seed: int | None = None) -> None:
        if max_auto < 0 or max_nodes < 1:
            raise ValueError(f"need max_auto >= 0 and max_nodes >= 1, got {max_auto} and {max_nodes}")
        if uncertainty not in ("p1p", "disagreement"):
            raise ValueError(f"uncertainty must be 'p1p' or 'disagreement', got {uncertainty!r}")
        self.uncertainty = uncertainty
        self.confidence_filter = confidence_filter
        self.max_auto, self.max_nodes = int(max_auto), int(max_nodes)
        self.generator = torch.Generator()
        self.generator.manual_seed(0 if seed is None else int(seed))

    def select(self, context: QueryContext) -> Selection:
        """One query (the best pair) and up to ``max_auto`` pseudo-labels; see the class doc.

        Reads the context's ``graph``, ``candidate_ids``, ``candidate_returns``, ``returns_of``
        and ``allow_auto``.
        """
        graph = _graph_of(context, self)
        candidate_returns, returns_of, allow_auto = context.candidate_returns, context.returns_of, context.allow_auto
        cand = context.candidate_ids.long().reshape(-1).tolist()
        known = set(graph.nodes)
        fresh = [j for j, sid in enumerate(cand) if sid not in known]
        nodes = graph.nodes
        if len(nodes) > self.max_nodes:
            keep = torch.randperm(len(nodes), generator=self.generator)[: self.max_nodes]
            nodes = [nodes[i] for i in sorted(keep.tolist())]
        ids = nodes + [cand[j] for j in fresh]
        info = {"n_candidates": len(cand), "n_pairs": 0}
        if len(ids) < 2:
            return Selection(_pairs([], []), _pairs([], [], []), None, info)
        parts = []
        if nodes:
            parts.append(returns_of(nodes))
        if fresh:
            parts.append(candidate_returns[:, fresh])
        returns = torch.cat(parts, dim=1)  # [K, n]
        p = pairwise_win_probability(returns, returns).double()  # P(i beats j)
        order = torch.as_tensor(graph.order_matrix(ids))
        anc, desc, cls = (torch.as_tensor(x, dtype=torch.float64) for x in graph.closure_counts(ids))
        up, down = anc + cls, desc + cls  # a answered above b: up(a) x down(b) new ordered pairs at most
        gain = p * (up[:, None] * down[None, :]) + (1 - p) * (up[None, :] * down[:, None])
        n = len(ids)
        free = (order == 0) & torch.triu(torch.ones(n, n, dtype=torch.bool), diagonal=1)
        info["n_pairs"] = int(free.sum())
        if not free.any():
            return Selection(_pairs([], []), _pairs([], [], []), None, info)
        i, j = free.nonzero(as_tuple=True)
        auto_0, auto_1, auto_label = [], [], []
        if self.confidence_filter is not None and allow_auto and self.max_auto:
            decision = self.confidence_filter.decide_pairs(returns[:, i], returns[:, j])
            decided = (decision != 0).nonzero().squeeze(-1)
            if decided.numel():
                best = decided[torch.argsort(gain[i[decided], j[decided]], descending=True)[: self.max_auto]]
                for k in best.tolist():
                    auto_0.append(ids[int(i[k])]), auto_1.append(ids[int(j[k])])
                    auto_label.append(0.0 if int(decision[k]) == DEFENDER_WINS else 1.0)
                undecided = decision == 0
                i, j = i[undecided], j[undecided]
        query = _pairs([], [])
        if i.numel():
            pij = p[i, j]
            if self.uncertainty == "p1p":
                score = pij * (1 - pij) * gain[i, j]
            else:
                member_p = torch.sigmoid(returns[:, i] - returns[:, j]).double()  # [K, pairs]
                score = member_p.std(0, correction=1) * gain[i, j]
            score = score + 1e-9 * torch.rand(score.shape, generator=self.generator, dtype=score.dtype)  # random ties
            k = int(torch.argmax(score))
            query = _pairs([ids[int(i[k])]], [ids[int(j[k])]])
        return Selection(query, _pairs(auto_0, auto_1, auto_label), None, info)

    def state_dict(self) -> dict:
        return {"generator": self.generator.get_state()}

    def load_state_dict(self, state: dict) -> None:
        self.generator.set_state(state["generator"])
