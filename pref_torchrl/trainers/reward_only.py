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

from ..acquisition import (AdaptiveBeta, DefenderChallengerAcquisition, TemperatureScaling, UCBLCBFilter,
                           delta_stats, segment_features)
from ..envs.pools import stratified_split, true_returns
from ..graph import PreferenceGraph
from ..metrics import augmentation_ratio, auto_label_precision, expected_calibration_error, pearson_r, spearman_rho
from ..reward import EnsembleTrainer, RewardEnsemble
from ..teachers import Teacher
from .methods import Method

__all__ = ["RoundLog", "run_reward_learning", "CALIBRATIONS"]

#: the thesis's calibration mitigations (section 3.5.3) the loop can apply
CALIBRATIONS = ("none", "temperature", "adaptive_beta")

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
    min_labels_for_auto: int = 10,
    calibration: str = "none",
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

    Returns:
        One :class:`RoundLog` per ensemble update.
    """
    if budget < 1:
        raise ValueError(f"budget must be >= 1, got {budget}")
    if num_candidates < 2:
        raise ValueError(f"num_candidates (M) must be >= 2, got {num_candidates}")
    if update_every < 1:
        raise ValueError(f"update_every must be >= 1, got {update_every}")
    if calibration not in CALIBRATIONS:
        raise ValueError(f"calibration must be one of {CALIBRATIONS}, got {calibration!r}")
    acq_filter = getattr(method.acquisition, "confidence_filter", None)
    if calibration != "none" and not isinstance(acq_filter, UCBLCBFilter):
        raise ValueError(f"calibration={calibration!r} needs a UCB/LCB method; {method.name!r} has none")
    returns_true = true_returns(pool)
    train_idx, eval_idx = stratified_split(returns_true, eval_size, eval_bins, seed=seed)
    if num_candidates > train_idx.numel():
        raise ValueError(f"num_candidates={num_candidates} exceeds the {train_idx.numel()} training segments")
    eval_pool, eval_true = pool[eval_idx], returns_true[eval_idx]
    true_by_id = dict(zip(pool.get("segment_id")[:, 0].tolist(), returns_true.tolist()))
    gen = torch.Generator().manual_seed(seed)
    graph = PreferenceGraph()
    acq, defender = method.acquisition, method.defender
    queries = skipped = since_update = stale_defenders = 0
    auto_pred: list[float] = []
    auto_true: list[float] = []
    logs: list[RoundLog] = []
    window: list[tuple[int, int, float]] = []  # human labels since the last update
    calib_mu: list[torch.Tensor] = []
    calib_s: list[torch.Tensor] = []
    calib_y: list[torch.Tensor] = []
    schedule = AdaptiveBeta() if calibration == "adaptive_beta" else None
    if schedule is not None:
        acq_filter.beta = schedule.beta
    ece = float("nan")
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
            if len(fresh) >= 2:
                cand = cand[torch.tensor(fresh)]
            else:  # the graph already ranks the defender against the whole draw: start a new chain
                defender.set_defender(None)
                d_id = None
                stale_defenders += 1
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
                                 defender_features=d_feat, allow_auto=trainer.total_steps > 0 and graph.counts()['human'] >= min_labels_for_auto)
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
                if lab != 0.5:
                    window.append((s0, s1, lab))
                if defender is not None:
                    defender.observe(graph, s0, s1, lab)

        if since_update >= update_every or (queries >= budget and since_update):
            since_update = 0
            edges = graph.training_edges(include_transitive=method.include_transitive)
            if edges.batch_size[0] == 0:
                continue
            if window and trainer.total_steps > 0:
                ece = _calibrate(ensemble, graph, window, method, acq_filter, calibration, schedule,
                                 calib_mu, calib_s, calib_y)
            window = []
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
                train_accuracy=result.accuracy, train_steps=result.steps, stale_defenders=stale_defenders,
                beta=acq_filter.beta if acq_filter is not None and hasattr(acq_filter, "beta") else float("nan"),
                std_scale=getattr(acq_filter, "std_scale", 1.0), ece=ece,
            )
            logs.append(log)
            logger.info("queries %d: rho %.3f, R_aug %.2f, auto %d (precision %.3f)",
                        queries, log.rho, log.r_aug, log.auto, precision)
            if callback is not None:
                callback(log)
    return logs


def _calibrate(ensemble, graph, window, method, acq_filter, calibration, schedule, calib_mu, calib_s, calib_y) -> float:
    """Scores the window's new labels with the not-yet-updated ensemble; refits the mitigation.

    Returns the ECE of P(win) over every label scored so far.
    """
    seg_0 = torch.tensor([w[0] for w in window])
    seg_1 = torch.tensor([w[1] for w in window])
    with torch.no_grad():
        r0 = ensemble.segment_returns(graph.store.get(seg_0))
        r1 = ensemble.segment_returns(graph.store.get(seg_1))
    rule = getattr(acq_filter, "rule", "thesis")
    mu, s = delta_stats(r0, r1, rule)
    calib_mu.append(mu)
    calib_s.append(s.clamp_min(1e-6))
    calib_y.append(torch.tensor([w[2] for w in window]))
    mu_all, s_all, y_all = torch.cat(calib_mu), torch.cat(calib_s), torch.cat(calib_y)
    scaler = TemperatureScaling()
    scaler.temperature = getattr(acq_filter, "std_scale", 1.0)
    ece = expected_calibration_error(scaler.probability(mu_all, s_all), y_all)
    if calibration == "temperature" and y_all.numel() >= 10:
        t = scaler.fit(mu_all, s_all, y_all)
        acq_filter.std_scale = t
        if hasattr(method.acquisition.selector, "std_scale"):
            method.acquisition.selector.std_scale = t
    elif calibration == "adaptive_beta":
        acq_filter.beta = schedule.update(ece)
    return ece
