"""Defender strategies of SeqRank: who the next challenger is compared against.

A method config names its strategy by import path, ``defender: {_target_:
pref_torchrl.graph.RootPairwise, reset_every: ${..reset_every}}`` (``conf/method/``); the run's
seed goes to ``seed``. A strategy of your own subclasses :class:`DefenderStrategy`.
"""
from __future__ import annotations

import random

from .preference_graph import PreferenceGraph

__all__ = ["DefenderStrategy", "RootPairwise", "SequentialPairwise", "PageRankDefender", "make_defender"]


class DefenderStrategy:
    """Base class: holds the current defender and updates it after each comparison.

    Subclasses decide what happens after ``defender`` met ``challenger``. All strategies
    support the thesis's periodic reset (section 3.5.1): every ``reset_every`` comparisons
    the defender is re-drawn from the graph's PageRank top-``reset_top_k``.

    Args:
        reset_every (int | None): comparisons between resets; ``None`` or ``0`` disables it.
        reset_top_k (int): size of the top list a reset draws from.
        seed (int | None): seed of the reset draw.

    Examples:
        >>> from pref_torchrl.graph import PreferenceGraph, DefenderStrategy
        >>> class LoserStays(DefenderStrategy):   # a custom rule: keep the loser
        ...     def _update(self, defender, challenger, label):
        ...         self.defender = defender if label > 0.5 else challenger
        >>> g = PreferenceGraph()
        >>> for i in range(4):
        ...     _ = g.add_edge(i, i + 1)
        >>> d = LoserStays(reset_every=2, reset_top_k=1)
        >>> d.observe(g, defender=3, challenger=4, label=0.0)
        >>> d.defender
        4
        >>> d.observe(g, defender=4, challenger=2, label=1.0)   # 2nd comparison: reset to the top
        >>> d.defender, d.n_resets
        (0, 1)
    """

    def __init__(self, reset_every: int | None = None, reset_top_k: int = 3, seed: int | None = None) -> None:
        if reset_every is not None and reset_every < 0:
            raise ValueError(f"reset_every must be >= 0 or None, got {reset_every}")
        if reset_top_k < 1:
            raise ValueError(f"reset_top_k must be >= 1, got {reset_top_k}")
        self.reset_every = reset_every or 0
        self.reset_top_k = reset_top_k
        self.defender: int | None = None
        self.n_comparisons = 0
        self.n_resets = 0
        self._rng = random.Random(seed)

    def select(self, graph: PreferenceGraph) -> int | None:
        """The defender to use for the next comparison (``None`` before the first one)."""
        return self.defender

    def set_defender(self, segment_id: int | None) -> None:
        self.defender = None if segment_id is None else int(segment_id)

    def observe(self, graph: PreferenceGraph, defender: int, challenger: int, label: float) -> None:
        """Records the outcome of ``(defender, challenger)``; ``label`` = P(challenger wins)."""
        self._update(defender, challenger, float(label))
        self.n_comparisons += 1
        if self.reset_every and self.n_comparisons % self.reset_every == 0 and len(graph):
            self.defender = self._rng.choice(graph.top_k(self.reset_top_k))
            self.n_resets += 1

    def _update(self, defender: int, challenger: int, label: float) -> None:
        raise NotImplementedError

    def state_dict(self) -> dict:
        return {"defender": self.defender, "n_comparisons": self.n_comparisons,
                "n_resets": self.n_resets, "rng": self._rng.getstate()}

    def load_state_dict(self, state: dict) -> None:
        self.defender = state["defender"]
        self.n_comparisons = state["n_comparisons"]
        self.n_resets = state["n_resets"]
        self._rng.setstate(state["rng"])


class RootPairwise(DefenderStrategy):
    """Root pairwise (champion): the defender stays until a challenger beats it.

    Examples:
        >>> from pref_torchrl.graph import PreferenceGraph, RootPairwise
        >>> g, d = PreferenceGraph(), RootPairwise()
        >>> d.set_defender(0)
        >>> d.observe(g, defender=0, challenger=1, label=1.0)  # challenger wins
        >>> d.defender
        1
        >>> d.observe(g, defender=1, challenger=2, label=0.0)  # defender holds
        >>> d.defender
        1
    """

    def _update(self, defender: int, challenger: int, label: float) -> None:
        if label > 0.5:
            self.defender = int(challenger)
        elif self.defender is None:
            self.defender = int(defender)


class SequentialPairwise(DefenderStrategy):
    """Sequential pairwise: the next defender is the most recent segment (the challenger).

    Examples:
        >>> from pref_torchrl.graph import PreferenceGraph, SequentialPairwise
        >>> g, d = PreferenceGraph(), SequentialPairwise()
        >>> d.observe(g, defender=0, challenger=1, label=0.0)
        >>> d.defender
        1
    """

    def _update(self, defender: int, challenger: int, label: float) -> None:
        self.defender = int(challenger)


class PageRankDefender(DefenderStrategy):
    """The defender is the PageRank leader of the graph (thesis eq. 3.3), re-read each time.

    Before any edge exists it keeps whatever defender was set.

    Examples:
        >>> from pref_torchrl.graph import PreferenceGraph, PageRankDefender
        >>> g = PreferenceGraph()
        >>> _ = g.add_edge(5, 6); _ = g.add_edge(6, 7)
        >>> PageRankDefender().select(g)
        5
    """

    def select(self, graph: PreferenceGraph) -> int | None:
        if graph.num_edges():
            self.defender = graph.top_k(1)[0]
        return self.defender

    def _update(self, defender: int, challenger: int, label: float) -> None:
        if self.defender is None:
            self.defender = int(challenger if label > 0.5 else defender)


_STRATEGIES = {"root": RootPairwise, "sequential": SequentialPairwise, "pagerank": PageRankDefender}


def make_defender(name: str, **kwargs) -> DefenderStrategy:
    """Builds a defender strategy by name: ``root``, ``sequential`` or ``pagerank``."""
    if name not in _STRATEGIES:
        raise ValueError(f"unknown defender strategy {name!r}; allowed: {sorted(_STRATEGIES)}")
    return _STRATEGIES[name](**kwargs)
