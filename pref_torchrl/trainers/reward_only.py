"""The reward-only loop on a fixed segment pool: acquisition -> teacher -> graph -> ensemble.

This is the fast benchmark of the design card (no SAC): it answers "how many queries
until the learned reward ranks segments like the true one?" for any method, with the same
:class:`~pref_torchrl.collectors.PreferenceCollector` and the same query-and-update step
(:func:`~pref_torchrl.collectors.query_and_update`) the SAC trainer uses. The true reward
is read by the evaluation only (:class:`~pref_torchrl.metrics.ground_truth.GroundTruthEvaluator`).
"""
from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import asdict, dataclass

import torch
from tensordict import TensorDictBase

from ..collectors import CALIBRATIONS, PreferenceCollector, query_and_update
from ..config.methods import Method
from ..metrics import label_coverage, pearson_r, spearman_rho
from ..metrics.ground_truth import GroundTruthEvaluator
from ..pools.splits import check_benchmark_pool, true_returns
from ..reward import EnsembleTrainer, RewardEnsemble
from ..teachers import Teacher

__all__ = ["RoundLog", "run_reward_learning", "top_half_rho", "CALIBRATIONS"]

logger = logging.getLogger(__name__)


@dataclass
class RoundLog:
    """Metrics after one ensemble update."""

    queries: int
    rho: float
    pearson: float
    human: int
    auto: int
    transitive: int
    equal: int
    skipped: int
    contradictions: int
    r_aug: float
    auto_precision: float
    n_auto_checked: int
    train_accuracy: float
    train_steps: int
    stale_defenders: int = 0
    beta: float = float("nan")  # the UCB/LCB filter's beta after this update
    std_scale: float = 1.0  # the temperature applied to ensemble stds
    ece: float = float("nan")  # ECE of P(win) on labels the ensemble had not seen yet
    reasked: int = 0  # contradicted answers asked again
    # wrong labels in the training set, judged by the true reward (GroundTruthEvaluator.label_errors)
    wrong_human: int = 0
    wrong_auto: int = 0
    wrong_transitive: int = 0
    wrong_transitive_mass: float = 0.0  # sum of weight x |label - truth|: soft labels count for less
    spread: float = float("nan")  # wrong transitive labels per wrong direct label
    saturation: float = 0.0  # share of the ensemble's per-step rewards at the tanh bound (EnsembleTrainer)
    rho_top: float = float("nan")  # rho among held-out segments in the upper half of the pool's return range
    # how widely the training labels spread over segments (metrics.label_coverage)
    labelled_segments: int = 0
    top_segment_share: float = float("nan")
    top5_segment_share: float = float("nan")

    def as_dict(self) -> dict:
        return asdict(self)


def top_half_rho(predicted: torch.Tensor, true: torch.Tensor, midpoint: float) -> float:
    """Spearman rho among the segments whose true return is above ``midpoint`` (the middle of the
    pool's return range): how well the model ranks the better behaviour, where a policy improves.
    NaN with fewer than 3 such segments.

    Examples:
        >>> import torch
        >>> from pref_torchrl.trainers.reward_only import top_half_rho
        >>> true = torch.arange(10.0)
        >>> round(top_half_rho(true.flip(0) * (true < 5) + true * (true >= 5), true, 4.5), 6)  # top half right
        1.0
    """
    top = true > midpoint
    if int(top.sum()) < 3:
        return float("nan")
    return spearman_rho(predicted[top], true[top])


def run_reward_learning(
    pool: TensorDictBase,
    method: Method,
    ensemble: RewardEnsemble,
    trainer: EnsembleTrainer,
    teacher: Teacher,
    *,
    budget: int = 50,
    num_candidates: int = 50,
    update_every: int = 5,
    update_at: list[int] | None = None,
    eval_size: int = 100,
    eval_bins: int = 10,
    eval_split: str = "episode",
    min_labels_for_auto: int = 10,
    calibration: str = "none",
    seed: int = 0,
    callback: Callable[[RoundLog], None] | None = None,
    collector: PreferenceCollector | None = None,
) -> list[RoundLog]:
    """Learns a reward from at most ``budget`` teacher queries on a segment pool.

    Args:
        pool: segments ``[N, H]`` with ``segment_id``, the ensemble's in_keys and the true
            reward ``("next", "reward")`` (read by the teacher and the metrics only).
        method: from :func:`~pref_torchrl.config.methods.make_method`.
        ensemble / trainer / teacher: the reward model, its trainer and the teacher.
        budget: teacher queries (a skipped query costs one).
        num_candidates: M, segments drawn per round.
        update_every: queries between ensemble updates (and evaluations).
        update_at: the query counts to update (and evaluate) at instead, e.g. every 2 queries
            early and every 10 later; the budget is always one, counts past it are not reached.
        eval_size / eval_bins: the held-out set, stratified by true return; it never
            reaches the teacher. The pool must hold ``max(2 x eval_size, eval_size +
            num_candidates)`` segments and vary in true return
            (:func:`~pref_torchrl.pools.splits.check_benchmark_pool`).
        min_labels_for_auto: human labels the graph must hold before pseudo-labels are
            allowed (an ensemble fitted on a handful of labels is confidently wrong: its
            members share the same few data, so their spread says little).
        calibration: ``"none"``, ``"temperature"`` (fit a temperature on the std of the
            ensemble's predictive P(win) and apply it to the UCB/LCB intervals and to
            dethroning) or ``"adaptive_beta"`` (anneal beta 4 -> 2 as ECE improves). Both are
            fitted *prequentially*: on each window's human labels as predicted by the
            ensemble before it trains on them, so the fit is not on memorised labels.
        seed: seed of the candidate draws and the split.
        callback: called with each :class:`RoundLog`.
        collector: a :class:`PreferenceCollector` over ``method``, ``ensemble`` and
            ``teacher`` to use instead of a new one (pass one to read its graph afterwards);
            ``min_labels_for_auto`` and ``calibration`` are then its own. Its pseudo-labels
            are checked against the true reward from this call on.

    Returns:
        One :class:`RoundLog` per ensemble update.
    """
    if budget < 1:
        raise ValueError(f"budget must be >= 1, got {budget}")
    if num_candidates < 2:
        raise ValueError(f"num_candidates (M) must be >= 2, got {num_candidates}")
    if update_every < 1:
        raise ValueError(f"update_every must be >= 1, got {update_every}")
    if update_at is not None and any(q < 1 for q in update_at):
        raise ValueError(f"update_at must hold query counts >= 1, got {update_at}")
    points = sorted({q for q in (update_at if update_at is not None else range(update_every, budget, update_every))
                     if q < budget} | {budget})
    split = check_benchmark_pool(pool, eval_size=eval_size, num_candidates=num_candidates, eval_bins=eval_bins,
                                 seed=seed, eval_split=eval_split)
    train_idx, eval_idx = split.train, split.eval
    if collector is None:
        collector = PreferenceCollector(method, ensemble, teacher, min_labels_for_auto=min_labels_for_auto,
                                        calibration=calibration)
    # the segments nobody labelled, for a method that learns from them: every training candidate
    # (never a held-out episode's)
    trainer.add_unlabelled(pool[train_idx])
    truth = GroundTruthEvaluator(collector.graph)
    watching = truth.watch(collector)  # auto-label precision: every pseudo-label as it is made
    returns_true = true_returns(pool)
    if hasattr(teacher, "set_return_scale"):
        # B-Pref scales eps_skip / eps_equal by mean episode return x H / episode length, the
        # expected return of a segment: on a fixed pool that is the pool's mean segment return
        teacher.set_return_scale(float(returns_true.mean()), 1, 1)
    eval_pool, eval_true = pool[eval_idx], returns_true[eval_idx]
    midpoint = float(returns_true.min() + returns_true.max()) / 2  # top-half rho: the upper half of the range
    gen = torch.Generator().manual_seed(seed)

    def draw() -> TensorDictBase:
        return pool[train_idx[torch.randperm(train_idx.numel(), generator=gen)[:num_candidates]]]

    logs: list[RoundLog] = []
    upcoming = list(points)
    rounds_left = 20 * budget  # rounds can be all pseudo-labels; never loop forever
    try:
        while rounds_left > 0 and collector.counters.queries < budget:
            # a session never runs past the next update: every method is evaluated at the same query counts
            session = query_and_update(collector, draw, trainer, max_queries=upcoming[0] - collector.counters.queries,
                                       max_rounds=rounds_left, update_when_short=False)
            rounds_left -= session.rounds
            while upcoming and upcoming[0] <= collector.counters.queries:
                upcoming.pop(0)
            if not session.updated:
                continue
            result = session.train
            with torch.no_grad():
                mu, _ = ensemble.segment_stats(eval_pool)
            c = collector.counts()
            prefs = session.preferences
            errors = truth.label_errors(prefs)
            coverage = label_coverage(prefs["seg_0"], prefs["seg_1"], prefs.get("weight", None))
            log = RoundLog(
                queries=c["queries"], rho=spearman_rho(mu, eval_true), pearson=pearson_r(mu, eval_true),
                human=c["human"], auto=c["auto"], transitive=c["transitive"], equal=c["equal"], skipped=c["skipped"],
                contradictions=c["contradictions"], r_aug=c["r_aug"], auto_precision=truth.auto_precision,
                n_auto_checked=truth.checked, train_accuracy=result.accuracy,
                train_steps=result.steps, stale_defenders=c["stale_defenders"], beta=c["beta"],
                std_scale=c["std_scale"], ece=c["ece"], reasked=c["reasked"],
                wrong_human=errors["wrong_human"], wrong_auto=errors["wrong_auto"],
                wrong_transitive=errors["wrong_transitive"], wrong_transitive_mass=errors["wrong_transitive_mass"],
                spread=errors["spread"], saturation=result.saturation,
                rho_top=top_half_rho(mu, eval_true, midpoint), **coverage,
            )
            logs.append(log)
            logger.info("queries %d: rho %.3f, R_aug %.2f, auto %d (precision %.3f)",
                        log.queries, log.rho, log.r_aug, log.auto, log.auto_precision)
            if callback is not None:
                callback(log)
    finally:
        watching.remove()
    return logs
