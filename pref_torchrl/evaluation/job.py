"""The reward-learning benchmark, one job: one method, one seed, one segment pool; no RL.

    pref-torchrl-benchmark method=hybrid seed=0
    pref-torchrl-benchmark -m method=hybrid,pebble_uniform,seqrank_root 'seed=range(10)'
    pref-torchrl-benchmark ...     # the same, from a checkout

Each job writes ``curve.csv`` (one row per ensemble update: queries, rho, label counts by
source, R_aug, auto-label precision) and ``summary.json`` into its Hydra job directory;
``pref-torchrl-aggregate`` turns a multirun directory into the results tables. The pools are
made once and cached on disk in the pool format (:func:`~pref_torchrl.pools.cache.get_pool`).
"""
from __future__ import annotations

import csv
import json
import logging
import os
import time
from pathlib import Path

import hydra
import torch
from omegaconf import DictConfig, OmegaConf

from ..collectors import PreferenceCollector
from ..config import (  # CONF_DIR: pref_torchrl/conf in a wheel, the repository's conf/ in a checkout
    CONF_DIR,
    GRAPH_DEFAULTS,
    build_method,
    check_benchmark_config,
    make_graph,
    make_teacher,
    method_config,
    resolve_launch_paths,
)
from ..config.methods import MODEL_PARTS
from ..metrics import normalized_auc, queries_to_threshold, strict_json
from ..pools.cache import get_pool
from ..pools.splits import check_benchmark_pool, true_returns
from ..reward import EnsembleTrainer, RewardEnsemble
from ..reward import make_reward_model as build_reward_model
from ..run_settings import result_settings, settings_diff
from ..teachers import LoggedTeacher
from ..trainers import run_reward_learning
from ..trainers.checkpoint import save_checkpoint
from ..trainers.run_lock import RunDirLock

log = logging.getLogger("pref_torchrl.evaluation")


@hydra.main(version_base=None, config_path=CONF_DIR, config_name="reward_benchmark")
def main(cfg: DictConfig) -> float:
    # one job per directory: a second benchmark in this job's directory (two sweeps into one
    # hydra.sweep.dir) stops here instead of mixing preference logs
    # relative to where the command ran, not the job dir (a cache_dir of each job's own would make the pool again
    # in every job)
    resolve_launch_paths(cfg, "pool.path", "pool.cache_dir", "teacher.path")
    with RunDirLock(Path.cwd()):
        return run_job(cfg)


def make_reward_model(cfg, pool, seed: int, parts: dict | None = None) -> tuple[RewardEnsemble, EnsembleTrainer, dict]:
    """The benchmark's reward ensemble for ``pool`` (one-hot actions: a discrete head), its trainer,
    and the ensemble's constructor arguments (what ``model.pt`` records), seeded by ``seed``; ``parts``:
    the method's model parts (:func:`~pref_torchrl.config.build_model_parts`; none: the plain model)."""
    act = pool.get("action")
    discrete = not torch.is_floating_point(act) or ((act == 0) | (act == 1)).all() and act.shape[-1] > 1
    reward_model = OmegaConf.to_container(cfg.reward_model)
    ensemble_args = {"observation_dim": pool.get("observation").shape[-1], "action_dim": act.shape[-1],
                     "num_members": cfg.method.num_members, "num_actions": act.shape[-1] if discrete else None,
                     "num_cells": reward_model.pop("num_cells")}
    ensemble, trainer = build_reward_model(ensemble_args, reward_model, seed=seed, segment_length=pool.batch_size[1],
                                           **(parts or {}))
    return ensemble, trainer, ensemble_args


def job_settings(config: dict) -> dict:
    """The settings that decide a job's result (:func:`~pref_torchrl.run_settings.result_settings`), as a
    summary.json records them, completed for runs of earlier versions: before the graph group
    existed a run used what is now its default, and before methods named their parts, a method
    had the parts its packaged yaml gives it."""
    # before the episode split every run held out windows of the candidates' episodes
    out = {"graph": dict(GRAPH_DEFAULTS), "eval_split": "window", **result_settings(config)}
    if isinstance(out.get("method"), dict) and "acquisition" not in out["method"]:
        try:
            out["method"] = method_config(out["method"])
        except ValueError:
            pass
    return out


def run_job(cfg: DictConfig) -> float:
    """One benchmark job in the current directory (Hydra's job directory)."""
    checked = check_benchmark_config(cfg)  # every key, before the pool is made or loaded
    settings = job_settings(OmegaConf.to_container(cfg, resolve=True))
    if cfg.skip_done and Path("summary.json").exists():
        done = json.loads(Path("summary.json").read_text())
        differ = settings_diff(job_settings(done.get("config") or {}), settings)
        if differ:
            raise ValueError(f"{Path.cwd()} holds a finished run with other settings ({'; '.join(differ)}; "
                             "finished -> this run); use another hydra.sweep.dir, or skip_done=false to run this one "
                             "there (the finished run's answers are then set aside, not replayed)")
        log.info("%s already holds summary.json; skipping (skip_done=false reruns it)", Path.cwd())
        return float("nan") if done["final_rho"] is None else float(done["final_rho"])  # null: not a number
    torch.manual_seed(cfg.seed)
    pool, source = get_pool(checked["pool"])
    # a pool too small or with constant true returns fails here, before the model and the teacher
    # (teacher=human opens the labeler) are built, not after
    split = check_benchmark_pool(pool, eval_size=cfg.eval_size, num_candidates=cfg.num_candidates,
                                 eval_bins=cfg.eval_bins, seed=cfg.seed, name=source, eval_split=cfg.eval_split)
    log.info("held-out split %s", split.summary())
    m = cfg.method
    method = build_method(checked["method"], cfg.seed)
    parts = {key: getattr(method, key) for key in MODEL_PARTS}
    ensemble, trainer, ensemble_args = make_reward_model(cfg, pool, cfg.seed, parts)
    started = time.perf_counter()
    # answers go to preferences.jsonl as they come; a rerun of a killed job with the same settings replays
    # them (the run is seeded); a log made under other settings is set aside, never replayed
    log_path = Path("preferences.jsonl").resolve()  # Hydra chdirs into the job's directory
    answerer = make_teacher(checked["teacher"], seed=cfg.seed, log_path=log_path, env_name=cfg.pool.name,
                            budget=cfg.budget)
    teacher = LoggedTeacher(answerer, log_path, resume=True, settings=settings)
    collector = PreferenceCollector(method, ensemble, teacher, graph=make_graph(checked["graph"]),
                                    min_labels_for_auto=cfg.min_labels_for_auto, calibration=cfg.calibration,
                                    reask_contradictions=checked["graph"]["reask_contradictions"])
    try:
        logs = run_reward_learning(pool, method, ensemble, trainer, teacher, budget=cfg.budget,
                                   num_candidates=cfg.num_candidates, update_every=cfg.update_every,
                                   update_at=None if cfg.update_at is None else list(cfg.update_at),
                                   eval_size=cfg.eval_size, eval_bins=cfg.eval_bins, eval_split=cfg.eval_split,
                                   seed=cfg.seed, collector=collector)
    finally:
        if hasattr(answerer, "close"):  # teacher=human: the labeler's web server (and its log lock)
            answerer.close()
    if cfg.save_model:  # for the report's decision-boundary and graph figures
        save_checkpoint(Path("model.pt"), {"ensemble": ensemble.state_dict(), "ensemble_args": ensemble_args,
                                           "graph": collector.graph.state_dict(), "pool": source})
    rows = [r.as_dict() for r in logs]
    with open("curve.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    q = [r["queries"] for r in rows]
    rho = [r["rho"] for r in rows]
    summary = {"method": m.name, "teacher": cfg.teacher.preset, "pool_label": cfg.pool.label, "seed": cfg.seed,
               "pool": source,
               "pool_returns_hist": torch.histc(true_returns(pool), bins=10).tolist(),
               "final_rho": rho[-1], "queries": q[-1], "final_rho_top": rows[-1]["rho_top"],
               # the area under rho-vs-queries over the budget, / budget: it keeps separating after 0.9
               "auc": normalized_auc(q, rho, cfg.budget),
               "queries_to_0.9": queries_to_threshold(q, rho, 0.9),
               "queries_to_0.95": queries_to_threshold(q, rho, 0.95),
               "queries_to_0.85": queries_to_threshold(q, rho, 0.85), **split.summary(), **{k: rows[-1][k] for k in
               ("human", "auto", "transitive", "equal", "skipped", "contradictions", "r_aug", "auto_precision",
                "reasked", "wrong_human", "wrong_auto", "wrong_transitive", "wrong_transitive_mass", "spread",
                "labelled_segments", "top_segment_share", "top5_segment_share")},
               "reward_saturation": rows[-1]["saturation"],  # > 0.5: a warning in the log (learning rate)
               # the compute a method spends besides its answers (a run resumed from its log counts its rest)
               "seconds": round(time.perf_counter() - started, 1), "train_steps": trainer.total_steps,
               "pretrain_steps": 0 if method.representation is None else method.representation.total_steps,
               "rows_forwarded": trainer.rows_forwarded,
               "replayed": teacher.num_replayed, "replay_mismatches": teacher.replay_mismatches,
               "set_aside_logs": [p.name for p in teacher.set_aside_logs],
               "config": settings}
    # summary.json marks the job done (skip_done): write it last, atomically; strict JSON, so a
    # metric that is not a finite number (auto_precision with no pseudo-label, a threshold never
    # reached) is null, not a bare NaN / Infinity that other JSON readers refuse
    Path("summary.json.tmp").write_text(strict_json(summary, indent=2))
    os.replace("summary.json.tmp", "summary.json")
    log.info("summary %s", strict_json(summary))
    return float(rho[-1])

