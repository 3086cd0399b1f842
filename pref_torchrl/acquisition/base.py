"""What every acquisition rule reads and returns, and the protocols of its parts.

One query round hands an acquisition rule a :class:`QueryContext` (the round's candidates,
their per-member returns, the preference graph, the defender if the method has one) and
gets back a :class:`Selection` (queries for the teacher, pseudo-labels, the new defender).
All families share the one call ``acquisition.select(context)``, so the collector calls any
rule, the packaged ones and a user's own, the same way:

* :class:`Acquisition`: ``select(context) -> Selection``, ``state_dict()``, ``load_state_dict(state)``.
* :class:`ChallengerSelector`: which undecided candidate a defender/challenger rule asks about.
* :class:`ConfidenceFilter`: which pairs a rule decides without asking (pseudo-labels).
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import torch
from tensordict import TensorDict

__all__ = ["QueryContext", "Selection", "Acquisition", "ChallengerSelector", "ConfidenceFilter"]


def _pairs(seg_0: list[int], seg_1: list[int], label: list[float] | None = None) -> TensorDict:
    data = {"seg_0": torch.tensor(seg_0, dtype=torch.long), "seg_1": torch.tensor(seg_1, dtype=torch.long)}
    if label is not None:
        data["label"] = torch.tensor(label, dtype=torch.float32)
    return TensorDict(data, batch_size=[len(seg_0)])


@dataclass
class Selection:
    """One query round's decisions.

    Attributes:
        queries: pairs to ask the teacher, ``[Q]`` with ``seg_0``, ``seg_1`` (for the
            defender family, ``seg_0`` is the defender and ``seg_1`` the challenger, so
            the teacher's label is P(challenger wins)).
        auto: pseudo-labelled pairs ``[A]`` with ``seg_0``, ``seg_1``, ``label``.
        defender: the defender after the round's dethronings (``None`` for free pairs).
        info: counters (uncertain candidates, epsilon bypass, ...).
        nodes: candidate ids to copy into the graph even if no label names them (a ranked
            list's first segment).
    """

    queries: TensorDict
    auto: TensorDict
    defender: int | None = None
    info: dict = field(default_factory=dict)
    nodes: list[int] = field(default_factory=list)


@dataclass
class QueryContext:
    """What an acquisition rule may read in one query round (built once by the collector).

    Attributes:
        candidate_ids: ``[M]`` segment ids of the round's candidates.
        candidate_returns: their per-member returns ``[K, M]`` (``None`` only for a rule that
            needs no model, e.g. uniform pairs).
        graph: the :class:`~pref_torchrl.graph.PreferenceGraph` (read only), or ``None``.
        defender_id: the method's current defender, or ``None`` (no defender yet, or a method
            without one: a defender/challenger rule then draws one from the candidates).
        defender_returns: the defender's per-member returns ``[K]`` (``None`` without one).
        returns_of: per-member returns ``[K, n]`` of segments already in the graph, by id.
        candidate_features / defender_features: segment features ``[M, F]`` and ``[F]`` (for
            proximity), as tensors or as callables that compute them on first use (most rules
            never read them); read them through :meth:`features`.
        allow_auto: ``False`` disables pseudo-labels this round (e.g. before the ensemble has
            been trained on any label).
        compared: ``compared(a, b)`` is true when the graph already has an answer for the pair;
            defaults to ``graph.compared`` when a graph is given.
        true_returns: the candidates' true returns ``[M]`` (a tensor, or a callable computing them on
            first use), for reference rules that read the truth (:class:`~pref_torchrl.acquisition.InformedPairs`,
            refused with any teacher but a scripted one); ``None`` where the segments carry no reward.

    Examples:
        >>> import torch
        >>> from pref_torchrl.acquisition import QueryContext
        >>> calls = []
        >>> ctx = QueryContext(torch.tensor([3, 4]), torch.zeros(2, 2),
        ...                    candidate_features=lambda: calls.append(1) or torch.eye(2))
        >>> ctx.features()[0].tolist(), ctx.features()[1], len(calls)   # computed once, on first use
        ([[1.0, 0.0], [0.0, 1.0]], None, 1)
    """

    candidate_ids: torch.Tensor
    candidate_returns: torch.Tensor | None
    graph: Any = None
    defender_id: int | None = None
    defender_returns: torch.Tensor | None = None
    returns_of: Callable[[list[int]], torch.Tensor] | None = None
    candidate_features: torch.Tensor | Callable[[], torch.Tensor] | None = None
    defender_features: torch.Tensor | Callable[[], torch.Tensor | None] | None = None
    allow_auto: bool = True
    compared: Callable[[int, int], bool] | None = None
    true_returns: torch.Tensor | Callable[[], torch.Tensor | None] | None = None

    def __post_init__(self) -> None:
        if self.compared is None and self.graph is not None:
            self.compared = self.graph.compared

    def features(self) -> tuple[torch.Tensor | None, torch.Tensor | None]:
        """``(candidate_features, defender_features)``, computing lazy ones once."""
        if callable(self.candidate_features):
            self.candidate_features = self.candidate_features()
        if callable(self.defender_features):
            self.defender_features = self.defender_features()
        return self.candidate_features, self.defender_features

    def truth(self) -> torch.Tensor | None:
        """:attr:`true_returns`, computing a lazy one once."""
        if callable(self.true_returns):
            self.true_returns = self.true_returns()
        return self.true_returns


@runtime_checkable
class Acquisition(Protocol):
    """An acquisition rule: one query round's decisions from a :class:`QueryContext`.

    Any class with these three methods plugs into a method config by its import path
    (``method.acquisition._target_: mypkg.MyRule``); a constructor argument named ``seed``
    receives the run's seed when the method is built. ``state_dict`` holds what a resumed run
    needs (random generators, lists being built), not the settings, which come from the config.
    """

    def select(self, context: QueryContext) -> Selection:
        """The round's queries, pseudo-labels and defender."""
        ...

    def state_dict(self) -> dict:
        ...

    def load_state_dict(self, state: dict) -> None:
        ...


@runtime_checkable
class ChallengerSelector(Protocol):
    """Picks the challenger to ask about among a defender's undecided candidates.

    ``select`` returns an index into the columns of ``candidate_returns``. ``needs_features``
    tells the acquisition to pass segment features (computed only then).
    """

    needs_features: bool

    def select(self, defender_returns: torch.Tensor | None, candidate_returns: torch.Tensor,
               generator: torch.Generator | None, *, candidate_features: torch.Tensor | None = None,
               defender_features: torch.Tensor | None = None) -> int:
        ...


@runtime_checkable
class ConfidenceFilter(Protocol):
    """Decides pairs without asking: ``+1`` the first (defender) wins, ``-1`` the second, ``0`` uncertain."""

    def decide(self, defender: torch.Tensor, challengers: torch.Tensor) -> torch.Tensor:
        """One defender ``[K]`` against challengers ``[K, M]``: decisions ``[M]``."""
        ...

    def decide_pairs(self, returns_0: torch.Tensor, returns_1: torch.Tensor) -> torch.Tensor:
        """Aligned pairs ``[K, P]`` each: decisions ``[P]``."""
        ...
