"""One query session: query rounds until a number of teacher queries is asked, then one ensemble update.

The step both loops run: the SAC trainer (candidates from the replay buffer) and the
reward-only benchmark (candidates from a fixed pool) call :func:`query_and_update`.
"""
from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from tensordict import TensorDictBase

if TYPE_CHECKING:  # pragma: no cover
    from ..reward import EnsembleTrainer, TrainResult
    from .preference_collector import PreferenceCollector

__all__ = ["SessionResult", "query_and_update"]


@dataclass
class SessionResult:
    """What one :func:`query_and_update` call did.

    Attributes:
        queries: teacher queries asked in this session (a skipped or re-asked one counts).
        auto: pseudo-labels made in this session.
        rounds: query rounds run.
        train: the ensemble update's :class:`~pref_torchrl.reward.trainer.TrainResult`, or
            ``None`` when there was no update (see :func:`query_and_update`).
        seconds: wall time of the rounds and the update.
        preferences: the training batch of the update (``collector.preferences()``), or
            ``None`` when there was no update.
    """

    queries: int
    auto: int
    rounds: int
    train: TrainResult | None
    seconds: float
    preferences: TensorDictBase | None = None

    @property
    def updated(self) -> bool:
        """Whether the ensemble was updated."""
        return self.train is not None


def query_and_update(
    collector: PreferenceCollector,
    candidates: Callable[[], TensorDictBase],
    reward_trainer: EnsembleTrainer,
    *,
    max_queries: int,
    max_rounds: int | None = None,
    update_when_short: bool = True,
) -> SessionResult:
    """Runs query rounds until ``max_queries`` teacher queries are asked, then updates the ensemble.

    Each round draws fresh candidates (``candidates()``, e.g. ``BufferSegmentSampler.sample``)
    and runs :meth:`PreferenceCollector.round` with the queries still allowed, so a session
    never asks more than ``max_queries``. A round may ask nothing (all its pairs were
    pseudo-labelled), so the rounds are bounded by ``max_rounds``. Then the update: the
    collector's :meth:`~PreferenceCollector.before_update` (prequential calibration), one
    :meth:`EnsembleTrainer.train` call on :meth:`~PreferenceCollector.preferences` over the
    graph's segment store (``collector.graph.store.data``), and
    :meth:`~PreferenceCollector.after_update`. There is no update (``result.train is None``)
    when the graph holds no training label yet (every answer was skipped), or when
    ``update_when_short=False`` and the rounds ran out before ``max_queries`` were asked.
    Relabelling the replay buffer with the new ensemble is the caller's next step
    (``PreferenceReward.relabel``).

    Args:
        collector (PreferenceCollector): runs the rounds; its graph holds the labels.
        candidates (Callable[[], TensorDictBase]): returns ``[M, H]`` candidate segments
            with ``segment_id`` for one round.
        reward_trainer (EnsembleTrainer): trains the collector's ensemble.
        max_queries (int): teacher queries to ask (>= 1).
        max_rounds (int, optional): rounds at most. Defaults to ``50 * max_queries``.
        update_when_short (bool): update even when the rounds ran out before
            ``max_queries`` queries were asked. Defaults to ``True``.

    Returns:
        SessionResult: queries asked, pseudo-labels, rounds, the update's result, seconds.

    Examples:
        >>> import torch
        >>> from pref_torchrl.collectors import PreferenceCollector, query_and_update
        >>> from pref_torchrl.pools import make_navigation_pool
        >>> from pref_torchrl.reward import EnsembleTrainer, RewardEnsemble
        >>> from pref_torchrl.teachers import ScriptedTeacher
        >>> from pref_torchrl.config import make_method
        >>> pool = make_navigation_pool(num_segments=40, horizon=5)
        >>> ens = RewardEnsemble(2, 2, num_members=3, num_cells=[16], seed=0)
        >>> collector = PreferenceCollector(make_method("hybrid"), ens, ScriptedTeacher("oracle"))
        >>> draw = lambda: pool[torch.randperm(40)[:10]]
        >>> result = query_and_update(collector, draw, EnsembleTrainer(ens, max_steps=5), max_queries=3)
        >>> result.queries, result.updated, collector.ensemble_updates
        (3, True, 1)
        >>> len(collector.graph.store.get(collector.graph.nodes)) == len(collector.graph)  # the labelled segments
        True
    """
    if max_queries < 1:
        raise ValueError(f"max_queries must be >= 1, got {max_queries}")
    if max_rounds is None:
        max_rounds = 50 * max_queries
    elif max_rounds < 1:
        raise ValueError(f"max_rounds must be >= 1, got {max_rounds}")
    start = time.perf_counter()
    asked = auto = rounds = 0
    for _ in range(max_rounds):
        if asked >= max_queries:
            break
        batch = candidates()
        reward_trainer.add_unlabelled(batch)  # a method that learns from unlabelled segments sees every draw
        stats = collector.round(batch, max_queries=max_queries - asked)
        rounds += 1
        asked += stats["queries"]
        auto += stats["auto"]
    result = edges = None
    if asked >= max_queries or update_when_short:
        edges = collector.preferences()
        if edges.batch_size[0]:
            collector.before_update()
            result = reward_trainer.train(edges, collector.graph.store.data)
            collector.after_update()
        else:
            edges = None
    return SessionResult(queries=asked, auto=auto, rounds=rounds, train=result,
                         seconds=round(time.perf_counter() - start, 3), preferences=edges)
