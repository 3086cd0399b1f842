"""The reward-only loop on a fixed segment pool: acquisition -> teacher -> graph -> ensemble.

This is the fast benchmark of the design card (no SAC): it answers "how many queries
until the learned reward ranks segments like the true one?" for any method.
"""
from __future__ import annotations

import logging
from dataclasses import asdict, dataclass
from typing import Callable

import torch
from tensordict import TensorDictBase

from ..acquisition import DefenderChallengerAcquisition, segment_features
from ..envs.pools import stratified_split, true_returns
from ..graph import PreferenceGraph
from ..metrics import augmentation_ratio, auto_label_precision, pearson_r, spearman_rho
from ..reward import EnsembleTrainer, RewardEnsemble
from ..teachers import Teacher
from .methods import Method

__all__ = ["RoundLog", "run_reward_learning"]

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

    def as_dict(self) -> dict:
        return asdict(self)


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
    eval_size: int = 100,
    eval_bins: int = 10,
    seed: int = 0,
    callback: Callable[[RoundLog], None] | None = None,
) -> list[RoundLog]:
    """Learns a reward from at most ``budget`` teacher queries on a segment pool.

    Args:
        pool: segments ``[N, H]`` with ``segment_id``, the ensemble's in_keys and the true
            reward ``("next", "reward")`` (read by the teacher and the metrics only).
        method: from :func:`~pref_torchrl.trainers.methods.make_method`.
        ensemble / trainer / teacher: the reward model, its trainer and the teacher.
        budget: teacher queries (a skipped query costs one).
        num_candidates: M, segments drawn per round.
        update_every: queries between ensemble updates (and evaluations).
        eval_size / eval_bins: the held-out set, stratified by true return; it never
            reaches the teacher.
        seed: seed of the candidate draws and the split.
        callback: called with each :class:`RoundLog`.

    Returns:
        One :class:`RoundLog` per ensemble update.
    """
    if budget < 1:
        raise ValueError(f"budget must be >= 1, got {budget}")
    if num_candidates < 2:
        raise ValueError(f"num_candidates (M) must be >= 2, got {num_candidates}")
    if update_every < 1:
        raise ValueError(f"update_every must be >= 1, got {update_every}")
    returns_true = true_returns(pool)
    train_idx, eval_idx = stratified_split(returns_true, eval_size, eval_bins, seed=seed)
    if num_candidates > train_idx.numel():
        raise ValueError(f"num_candidates={num_candidates} exceeds the {train_idx.numel()} training segments")
    eval_pool, eval_true = pool[eval_idx], returns_true[eval_idx]
    true_by_id = dict(zip(pool.get("segment_id")[:, 0].tolist(), returns_true.tolist()))
    gen = torch.Generator().manual_seed(seed)
    graph = PreferenceGraph()
    acq, defender = method.acquisition, method.defender
    queries = skipped = since_update = 0
    auto_pred: list[float] = []
    auto_true: list[float] = []
    logs: list[RoundLog] = []
    max_rounds = 20 * budget  # rounds can be all pseudo-labels; never loop forever

    for _ in range(max_rounds):
        if queries >= budget:
            break
        cand = train_idx[torch.randperm(train_idx.numel(), generator=gen)[:num_candidates]]
        d_id = defender.select(graph) if defender is not None else None
        if d_id is not None:
            # a pair the graph already orders (directly or by closure) would waste a query
            ids = pool.get("segment_id")[cand, 0].tolist()
            fresh = [j for j, c in enumerate(ids) if not (graph.prefers(d_id, c) or graph.prefers(c, d_id))]
            if len(fresh) < 2:
                continue
            cand = cand[torch.tensor(fresh)]
        candidates = pool[cand]
        ids = candidates.get("segment_id")[:, 0]
        with torch.no_grad():
            cand_returns = ensemble.segment_returns(candidates)
            if isinstance(acq, DefenderChallengerAcquisition):
                d_seg = graph.store.get([d_id]) if d_id is not None else None
                d_returns = ensemble.segment_returns(d_seg)[:, 0] if d_seg is not None else None
                feats = d_feat = None
                if getattr(acq.selector, "needs_features", False):
                    feats = segment_features(candidates.get("observation"))
                    d_feat = segment_features(d_seg.get("observation"))[0] if d_seg is not None else None
                sel = acq.select(d_id, d_returns, ids, cand_returns, candidate_features=feats,
                                 defender_features=d_feat, allow_auto=trainer.total_steps > 0)
            else:
                sel = acq.select(ids, cand_returns)
        used = set(sel.queries["seg_0"].tolist() + sel.queries["seg_1"].tolist()
                   + sel.auto["seg_0"].tolist() + sel.auto["seg_1"].tolist())
        rows = [i for i, sid in enumerate(ids.tolist()) if sid in used]
        if rows:
            graph.add_segments(candidates[torch.tensor(rows)])

        for s0, s1, lab in zip(sel.auto["seg_0"].tolist(), sel.auto["seg_1"].tolist(), sel.auto["label"].tolist()):
            graph.add_preference(s0, s1, lab, source="auto")
            auto_pred.append(lab)
            auto_true.append(float(true_by_id[s1] > true_by_id[s0]))
        if defender is not None:
            defender.set_defender(sel.defender)

        if sel.queries.batch_size[0]:
            q = sel.queries[: budget - queries]
            answer = teacher(graph.store.get(q["seg_0"]), graph.store.get(q["seg_1"]))
            for s0, s1, lab, skip in zip(q["seg_0"].tolist(), q["seg_1"].tolist(),
                                         answer["label"].tolist(), answer["skipped"].tolist()):
                queries += 1
                since_update += 1
                if skip:
                    skipped += 1
                    continue
                graph.add_preference(s0, s1, lab, source="human")
                if defender is not None:
                    defender.observe(graph, s0, s1, lab)

        if since_update >= update_every or (queries >= budget and since_update):
            since_update = 0
            edges = graph.training_edges(include_transitive=method.include_transitive)
            if edges.batch_size[0] == 0:
                continue
            result = trainer.train(edges, graph.store.data)
            with torch.no_grad():
                mu, _ = ensemble.segment_stats(eval_pool)
            counts = graph.counts()
            if not method.include_transitive:
                counts["transitive"] = 0
            r_aug, _ = augmentation_ratio(counts)
            precision, n_checked = auto_label_precision(auto_pred, auto_true)
            log = RoundLog(
                queries=queries, rho=spearman_rho(mu, eval_true), pearson=pearson_r(mu, eval_true),
                human=counts["human"], auto=counts["auto"], transitive=counts["transitive"],
                equal=counts["equal"], skipped=skipped, contradictions=counts["contradictions"],
                r_aug=r_aug, auto_precision=precision, n_auto_checked=n_checked,
                train_accuracy=result.accuracy, train_steps=result.steps,
            )
            logs.append(log)
            logger.info("queries %d: rho %.3f, R_aug %.2f, auto %d (precision %.3f)",
                        queries, log.rho, log.r_aug, log.auto, precision)
            if callback is not None:
                callback(log)
    return logs
