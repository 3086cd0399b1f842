"""Named methods: which acquisition, defender and label set each PbRL method uses.

One place that says what "hybrid", "seqrank_root" or "pebble_disagreement" means, so the
reward-only loop, the SAC trainer and the Hydra method configs agree.
"""
from __future__ import annotations

from dataclasses import dataclass

from ..acquisition import (ActiveDethroning, ClosureGainPairs, DefenderChallengerAcquisition, PairAcquisition,
                           ProximityChallenger, RandomChallenger, RankedInsertion, ThresholdFilter, UCBLCBFilter)
from ..graph import DefenderStrategy, make_defender

__all__ = ["Method", "make_method", "METHODS"]


@dataclass
class Method:
    """A method's parts.

    Attributes:
        name: the method's name.
        acquisition: a :class:`DefenderChallengerAcquisition` or :class:`PairAcquisition`.
        defender: the defender strategy (``None`` for free-pair methods).
        include_transitive: train on the closure's transitive labels too.
    """

    name: str
    acquisition: DefenderChallengerAcquisition | PairAcquisition | RankedInsertion | ClosureGainPairs
    defender: DefenderStrategy | None
    include_transitive: bool

    @property
    def uses_defender(self) -> bool:
        return self.defender is not None


METHODS = (
    "hybrid", "hybrid_paired", "seqrank_root", "seqrank_sequential", "proximity", "threshold",
    "no_transitivity", "no_ucb_lcb", "no_dethroning",
    "pebble_uniform", "pebble_disagreement", "pebble_entropy",
    "ranked_insertion", "lire_insertion", "closure_gain",
)


def make_method(
    name: str,
    *,
    beta: float = 3.0,
    epsilon: float = 0.1,
    reset_every: int = 50,
    reset_top_k: int = 3,
    gamma: float = 1.0,
    queries_per_round: int = 1,
    oversample: int = 10,
    seed: int = 0,
) -> Method:
    """Builds a method by name (see :data:`METHODS`).

    Args:
        beta: UCB/LCB width (hybrid family). epsilon: random-bypass probability.
        reset_every / reset_top_k: periodic defender reset (0 disables).
        gamma: margin of the ``threshold`` pseudo-label rule.
        queries_per_round / oversample: PEBBLE's batch of queries and its oversampling.
        seed: seed of the acquisition and the defender resets.

    Examples:
        >>> from pref_torchrl.trainers.methods import make_method
        >>> m = make_method("hybrid")
        >>> type(m.acquisition.confidence_filter).__name__, type(m.acquisition.selector).__name__
        ('UCBLCBFilter', 'ActiveDethroning')
        >>> make_method("pebble_uniform").include_transitive
        False
    """
    if name not in METHODS:
        raise ValueError(f"unknown method {name!r}; allowed: {list(METHODS)}")
    if name == "ranked_insertion":
        # LiRE's insertion with the thesis's parts: UCB/LCB pseudo-labels for the search steps it
        # decides; next, the candidate whose rank the members disagree most about (epsilon of them
        # random); each step compares with the model's weighted median of the open span; at most 3
        # questions per candidate (more segments labelled for the same queries; docs/feedback_efficiency.md)
        acq = RankedInsertion(UCBLCBFilter(beta=beta), candidate_rule="disagreement", epsilon=epsilon,
                              pivot="model", max_queries_per_target=3, seed=seed)
        return Method(name, acq, None, include_transitive=True)
    if name == "lire_insertion":  # LiRE as published: random candidates, plain binary search to the end
        return Method(name, RankedInsertion(None, candidate_rule="random", epsilon=0.0, seed=seed), None,
                      include_transitive=True)
    if name == "closure_gain":
        # the rule as stated, no pseudo-labels: with UCB/LCB ones (ClosureGainPairs(UCBLCBFilter())) the
        # pairs of largest gain it labels itself joined big components wrongly (docs/feedback_efficiency.md)
        return Method(name, ClosureGainPairs(None, seed=seed), None, include_transitive=True)
    if name.startswith("pebble_"):
        acq = PairAcquisition(name.removeprefix("pebble_"), num_queries=queries_per_round,
                              oversample=oversample, seed=seed)
        return Method(name, acq, None, include_transitive=False)

    def root() -> DefenderStrategy:
        return make_defender("root", reset_every=reset_every, reset_top_k=reset_top_k, seed=seed)

    ucb = UCBLCBFilter(beta=beta, rule="paired" if name == "hybrid_paired" else "thesis")
    selector = ActiveDethroning(rule="paired" if name == "hybrid_paired" else "thesis")
    if name in ("hybrid", "hybrid_paired", "no_transitivity"):
        acq = DefenderChallengerAcquisition(ucb, selector, epsilon=epsilon, seed=seed)
        return Method(name, acq, root(), include_transitive=name != "no_transitivity")
    if name == "no_ucb_lcb":
        return Method(name, DefenderChallengerAcquisition(None, selector, epsilon=epsilon, seed=seed), root(), True)
    if name == "no_dethroning":
        return Method(name, DefenderChallengerAcquisition(ucb, RandomChallenger(), epsilon=0.0, seed=seed), root(), True)
    if name == "threshold":
        acq = DefenderChallengerAcquisition(ThresholdFilter(gamma), RandomChallenger(), epsilon=0.0, seed=seed)
        return Method(name, acq, root(), True)
    if name == "proximity":
        return Method(name, DefenderChallengerAcquisition(None, ProximityChallenger(), epsilon=0.0, seed=seed), root(), True)
    # SeqRank: random challenger, no pseudo-labels, no resets
    kind = "root" if name == "seqrank_root" else "sequential"
    acq = DefenderChallengerAcquisition(None, RandomChallenger(), epsilon=0.0, seed=seed)
    return Method(name, acq, make_defender(kind, seed=seed), True)
