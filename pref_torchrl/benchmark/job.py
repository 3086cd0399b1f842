"""The reward-learning benchmark, one job: one method, one seed, one segment pool; no RL.

    pref-torchrl-benchmark method=hybrid seed=0
    python -m pref_torchrl.benchmark -m method=hybrid,pebble_uniform,seqrank_root 'seed=range(10)'
    python launch/reward_benchmark.py ...     # the same, from a checkout

Each job writes ``curve.csv`` (one row per ensemble update: queries, rho, label counts by
source, R_aug, auto-label precision) and ``summary.json`` into its Hydra job directory;
``pref-torchrl-aggregate`` turns a multirun directory into the results tables. The pools are
made once and cached on disk in the pool format (:func:`get_pool`).
"""
from __future__ import annotations

import csv
import json
import logging
import os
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
    method_config,
    resolve_launch_paths,
    result_settings,
    settings_diff,
)
from ..config.schema import MADE_POOLS, check_pool_config, pool_defaults
from ..envs import make_navigation_pool
from ..envs.graded import KINDS, check_kinds, make_graded_pool
from ..envs.metaworld import normalize_task_name
from ..envs.pools import (
    balance_pool,
    keep_upper_returns,
    load_pool,
    make_cartpole_pool,
    make_metaworld_pool,
    save_pool,
    true_returns,
)
from ..metrics import normalized_auc, queries_to_threshold, strict_json
from ..reward import EnsembleTrainer, RewardEnsemble
from ..teachers import LoggedTeacher, make_teacher
from ..trainers import run_reward_learning
from ..trainers.checkpoint import save_checkpoint
from ..trainers.reward_only import check_benchmark_pool
from ..trainers.run_lock import RunDirLock

log = logging.getLogger("pref_torchrl.benchmark")




def _exact(x: float) -> str:
    """A number as a cache name holds it: every distinct value its own name (``repr``; ``:g`` kept 6 digits, so
    ``0.5000001`` and ``0.5`` shared a directory), the same text as before for the values the configs use."""
    return repr(float(x))


def pool_settings(p: dict) -> dict:
    """Every setting that changes a made pool, as its ``pool.json`` records them (``settings``)."""
    behaviour = p.get("behaviour", "noise_ladder")
    graded = behaviour == "graded"
    return {"name": p["name"], "task": normalize_task_name(p["task"]) if p["name"] == "metaworld" else None,
            "behaviour": behaviour, "episodes": p["episodes"],
            "random_episodes": p["random_episodes"] if p["name"] == "metaworld" and not graded else 0,
            "horizon": p["horizon"], "segment_length": p["segment_length"], "stride": p["stride"],
            "max_level": float(p.get("max_level", 1.0)) if graded else None,
            "kinds": list(check_kinds(p.get("kinds") or KINDS)) if graded else None,
            "min_return_quantile": float(p.get("min_return_quantile", 0.0)), "max_per_bin": p["max_per_bin"],
            "seed": 0}


def get_pool(cfg) -> tuple[torch.Tensor, str]:
    """The segment pool named by ``cfg.pool``, made once and cached on disk in the pool format.

    The pool settings are checked first (:func:`~pref_torchrl.config.schema.check_pool_config`). A
    made pool's cache directory under ``pool.cache_dir`` is named by every setting that changes it,
    exactly, and its ``pool.json`` records them (:func:`pool_settings`); a cached pool is used only
    if it was made with this run's settings (a pool copied under another name is refused, naming the
    setting). A cache of an earlier version, which records no ``settings``, is checked on what its
    ``pool.json`` does record (episodes, horizon, segment length, stride, bin cap, behaviour,
    quantile, and its controller, which names the ladder's kinds and level and the random episodes).
    ``pool.min_return_quantile`` and ``pool.max_per_bin`` apply to every pool, the one read from
    ``pool.path`` and the navigation pool too.
    """
    from omegaconf import DictConfig

    given = OmegaConf.to_container(cfg.pool, resolve=True) if isinstance(cfg.pool, DictConfig) else dict(cfg.pool)
    # the settings every pool option starts from where a config given as a dict leaves them out
    p = check_pool_config({**pool_defaults(), **given} if given.get("name") in MADE_POOLS else given)
    quantile = p.get("min_return_quantile", 0.0)

    def finish(pool):  # the upper returns, then at most max_per_bin per tenth of the return range
        return balance_pool(keep_upper_returns(pool, quantile), max_per_bin=p.get("max_per_bin"))

    if p["name"] == "path":
        return finish(load_pool(p["path"])), str(p["path"])
    if p["name"] == "navigation":
        return finish(make_navigation_pool(num_segments=400, horizon=p["segment_length"], seed=0)), "navigation"
    settings = pool_settings(p)
    env = settings["task"] if p["name"] == "metaworld" else p["name"]
    behaviour, level, kinds = settings["behaviour"], settings["max_level"], settings["kinds"]
    # every setting that changes the pool names its cache directory
    random_part = f"-r{settings['random_episodes']}" if p["name"] == "metaworld" and behaviour == "noise_ladder" else ""
    kind = ("-graded" + ("" if level == 1.0 else _exact(level))) if behaviour == "graded" else ""
    kind += f"-q{_exact(quantile)}" if quantile else ""
    kind += "-k" + "+".join(kinds) if kinds is not None and tuple(kinds) != KINDS else ""
    # a relative cache_dir is the launch directory's (main resolves it), not each job directory's
    root = Path(p["cache_dir"]).expanduser().absolute()
    # "-p3": pools that record each segment's episode (the episode split); the data of "-p2" pools, which
    # drew random episodes from the pool's seed, are unchanged
    cache = root / (f"{env}{kind}-e{p['episodes']}{random_part}-h{p['horizon']}-l{p['segment_length']}"
                    f"-s{p['stride']}-b{p['max_per_bin']}-p3")
    if behaviour == "graded":
        how = (f"graded skill (pref_torchrl.envs.graded): the scripted expert under {' / '.join(kinds)} "
               f"degradation, each over levels 0..{level:g}")
    elif p["name"] == "cartpole":
        how = "push toward theta + 0.5 theta_dot, random action with probability e/(episodes-1)"
    else:
        how = (f"metaworld.policies expert + N(0, 0.1), random action with probability e/(episodes-1); "
               f"{settings['random_episodes']} random episodes")
    # what a pool.json of an earlier version records (it names no settings entry): checked on those
    legacy = {"env": env, "controller": how, "behaviour": behaviour, "min_return_quantile": quantile,
              **{k: settings[k] for k in ("episodes", "horizon", "segment_length", "stride", "max_per_bin")}}
    if (cache / "pool.json").exists():
        return load_pool(cache, env=env, settings=settings, legacy=legacy), str(cache)
    if behaviour == "graded":
        pool = make_graded_pool(p["name"], env if p["name"] == "metaworld" else None, episodes=p["episodes"],
                                horizon=p["horizon"], segment_length=p["segment_length"], stride=p["stride"],
                                max_level=level, kinds=tuple(kinds), seed=0)
    elif p["name"] == "cartpole":
        pool = make_cartpole_pool(episodes=p["episodes"], horizon=p["horizon"], segment_length=p["segment_length"],
                                  stride=p["stride"], seed=0)
    else:
        pool = make_metaworld_pool(env, episodes=p["episodes"], horizon=p["horizon"],
                                   segment_length=p["segment_length"], stride=p["stride"],
                                   random_episodes=settings["random_episodes"], seed=0)
    pool = finish(pool)
    try:
        save_pool(pool, cache, env=env, settings=settings, episodes=p["episodes"], horizon=p["horizon"],
                  stride=p["stride"], max_per_bin=p["max_per_bin"], controller=how, behaviour=behaviour,
                  min_return_quantile=quantile)
    except FileExistsError:  # a parallel job of the sweep saved it first: the same seed, the same pool
        pass
    return pool, str(cache)


@hydra.main(version_base=None, config_path=CONF_DIR, config_name="reward_benchmark")
def main(cfg: DictConfig) -> float:
    # one job per directory: a second benchmark in this job's directory (two sweeps into one
    # hydra.sweep.dir) stops here instead of mixing preference logs
    # relative to where the command ran, not the job dir (a cache_dir of each job's own would make the pool again
    # in every job)
    resolve_launch_paths(cfg, "pool.path", "pool.cache_dir", "teacher.path")
    with RunDirLock(Path.cwd()):
        return run_job(cfg)


def make_reward_model(cfg, pool, seed: int) -> tuple[RewardEnsemble, EnsembleTrainer, dict]:
    """The benchmark's reward ensemble for ``pool`` (one-hot actions: a discrete head), its trainer,
    and the ensemble's constructor arguments (what ``model.pt`` records), seeded by ``seed``."""
    act = pool.get("action")
    discrete = not torch.is_floating_point(act) or ((act == 0) | (act == 1)).all() and act.shape[-1] > 1
    reward_model = OmegaConf.to_container(cfg.reward_model)
    ensemble_args = {"observation_dim": pool.get("observation").shape[-1], "action_dim": act.shape[-1],
                     "num_members": cfg.method.num_members, "num_actions": act.shape[-1] if discrete else None,
                     "num_cells": reward_model.pop("num_cells")}
    ensemble = RewardEnsemble(**ensemble_args, seed=seed)
    return ensemble, EnsembleTrainer(ensemble, seed=seed, **reward_model), ensemble_args


def job_settings(config: dict) -> dict:
    """The settings that decide a job's result (:func:`~pref_torchrl.config.result_settings`), as a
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
    pool, source = get_pool(cfg)
    # a pool too small or with constant true returns fails here, before the model and the teacher
    # (teacher=human opens the labeler) are built, not after
    split = check_benchmark_pool(pool, eval_size=cfg.eval_size, num_candidates=cfg.num_candidates,
                                 eval_bins=cfg.eval_bins, seed=cfg.seed, name=source, eval_split=cfg.eval_split)
    log.info("held-out split %s", split.summary())
    ensemble, trainer, ensemble_args = make_reward_model(cfg, pool, cfg.seed)
    m = cfg.method
    method = build_method(checked["method"], cfg.seed)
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

