"""The pool screen: which pools can tell methods apart, and the most any method could get from each.

    pref-torchrl-screen graded_cartpole graded_door_open ... --out results/suite/screen.json
    pref-torchrl-screen ...            # the same

A pool enters the benchmark suite only if it is not learnt before the question is asked:

- **untrained**: the median over ``--seeds`` seeds of ``|rho|`` of a freshly initialised reward
  ensemble (the benchmark's, seeded by the run's seed) on the held-out set must be <= 0.5; a pool
  whose state features already order its segments is ranked by any model;
- **uniform@10**: the median over the seeds of PEBBLE uniform's rho after ``--queries`` (10)
  queries, under the benchmark's protocol, must be <= 0.8; a pool learnt from 10 random pairs
  leaves nothing for an acquisition rule to gain.

Pools that fail are "easy": still runnable, reported apart. For each pool the screen also
measures the **ceiling**, the best held-out rho of the same reward model trained on true labels of
the training candidates, every pair of them and random subsets the size of the budget
(:func:`ceiling_rho`; the most an acquisition rule could get from this model on this pool), over
``--ceiling-seeds`` seeds, and the held-out steps shared with candidates
under the episode and the window split. Every pool is made (and cached) as the benchmark makes
it; each figure is printed as it is measured, and the whole screen is written to ``--out``.

Each row records what it was measured under: ``screen_settings`` (the ``--override`` list,
``--seeds``, ``--queries``, the pool as a run records it in ``summary.json``: its source, ``pool``,
and its true-return histogram, ``pool_returns_hist``,
and the resolved benchmark settings as dotted keys, as :func:`~pref_torchrl.run_settings.comparison_settings`
gives them for a run) and ``ceiling_settings`` (the same for the ceiling, with ``--ceiling-seeds``
and ``--ceiling-steps``; ``--ceiling-only`` rewrites it). ``pref-torchrl-suite`` checks them
against the runs it tables.
"""
from __future__ import annotations

import argparse
import json
import logging
import os
import statistics
import sys
from pathlib import Path

import torch

from ..metrics import spearman_rho, strict_json

__all__ = ["UNIFORM_MAX", "UNTRAINED_MAX", "ceiling_rho", "ceilings", "main", "read_screen", "screen_pool"]

log = logging.getLogger(__name__)

UNTRAINED_MAX = 0.5  # the untrained ensemble's median |rho| a suite pool may have
UNIFORM_MAX = 0.8  # PEBBLE uniform's median rho after 10 queries a suite pool may have
#: how the ceiling's training stops (recorded with every ceiling; a screen without it used the first
#: rule, which read held-out rho, and is marked in the table)
CEILING_RULE = "best held-out rho over every pair and 3 x budget random pairs, read every 100 steps"


#: what every screen row holds (``passes`` a bool, ``pool`` the pool config's name)
ROW_KEYS = ("pool", "passes")
#: what a row needs to be shown as a line of the table (:func:`format_row`)
SHOWN_KEYS = ("pool", "segments", "episodes", "untrained_median", "uniform_median", "shared_steps", "heldout_steps",
              "window_shared_steps", "window_heldout_steps", "passes")


def read_screen(path: Path, required: tuple[str, ...] = ROW_KEYS) -> dict[str, dict]:
    """The rows of a screen JSON written by ``pref-torchrl-screen --out``, keyed by pool config.

    Raises:
        ValueError: one line naming ``path`` when it is not a screen: not JSON (a file cut short), not
            an object of rows, or a row without one of ``required``.
    """
    try:
        rows = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError) as err:
        raise ValueError(f"{path}: cannot be read ({err})") from None
    except json.JSONDecodeError as err:
        raise ValueError(f"{path}: not a screen JSON (cut short or not JSON: {err})") from None
    if not isinstance(rows, dict):
        raise ValueError(f"{path}: not a screen JSON (a JSON {type(rows).__name__}, not an object of pool rows)")
    for name, row in rows.items():
        if not isinstance(row, dict):
            raise ValueError(f"{path}: the row of {name!r} is a JSON {type(row).__name__}, not an object")
        lacking = [k for k in required if k not in row]
        if lacking:
            raise ValueError(f"{path}: the row of {name!r} lacks {lacking}")
        if "passes" in required and not isinstance(row["passes"], bool):
            raise ValueError(f"{path}: the row of {name!r} has passes={row['passes']!r}, not true or false")
        if "pool" in required and not isinstance(row["pool"], str):
            raise ValueError(f"{path}: the row of {name!r} has pool={row['pool']!r}, not a pool config's name")
    return rows


def measured_settings(cfg, pool, source: str, overrides) -> dict:
    """What a screen figure was measured under: the overrides, the pool as a run records it (its source,
    ``summary.pool``, and the histogram of its true returns, ``summary.pool_returns_hist``) and the
    resolved settings as dotted keys (a run's :func:`~pref_torchrl.run_settings.comparison_settings`)."""
    from omegaconf import OmegaConf

    from ..pools.splits import true_returns
    from ..run_settings import comparison_settings
    from .job import job_settings

    config = comparison_settings({"config": job_settings(OmegaConf.to_container(cfg, resolve=True))})
    return {"overrides": list(overrides), "source": source,
            "pool_returns_hist": torch.histc(true_returns(pool), bins=10).tolist(), "config": config}


def _compose(pool: str, overrides: list[str]):
    from hydra import compose, initialize_config_dir

    from ..config import CONF_DIR

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return compose("reward_benchmark", overrides=[f"pool={pool}", *overrides])


def _ensemble(cfg, pool, seed: int):
    """The benchmark job's own reward model and trainer (:func:`~pref_torchrl.evaluation.job.make_reward_model`)."""
    from .job import make_reward_model

    return make_reward_model(cfg, pool, seed)[:2]


def ceiling_rho(cfg, pool, split, seed: int, *, steps: int = 1000, check_every: int = 100,
                subsets: int = 3, subset_size: int | None = None) -> tuple[float, int, str]:
    """(rho, gradient steps, label set): the best held-out rho the benchmark's reward model reaches
    with true labels of the training candidates, an optimistic ceiling.

    Every method of the benchmark trains this model on some of the training pairs, so its best is
    the best over label sets, not only over all of them: the model is trained on every pair of the
    training candidates (true labels, ties 0.5), and on ``subsets`` draws of ``subset_size`` random
    pairs (default: the run's budget), each for ``steps`` steps, and rho on the held-out set is read
    every ``check_every`` steps; the ceiling is the largest. (Training on every pair overfits the
    training episodes: on the suite's CartPole pool, seed 0, its held-out rho peaks at 0.75 after 200
    steps and falls to 0.62 by 3,000, while 100 labels of PEBBLE uniform end at 0.81.) The stop reads
    the held-out set, so this is a ceiling, never a score."""
    from tensordict import TensorDict

    from ..pools.splits import true_returns

    train = pool[split.train]
    ids = train.get("segment_id")[:, 0]
    ret = true_returns(train)
    i, j = torch.triu_indices(ids.numel(), ids.numel(), offset=1)
    label = (ret[j] > ret[i]).float() + 0.5 * (ret[j] == ret[i]).float()
    held = pool[split.eval]
    held_true = true_returns(held)
    gen = torch.Generator().manual_seed(seed)
    size = int(cfg.budget if subset_size is None else subset_size)
    label_sets = {"every pair": torch.arange(i.numel())}
    for draw in range(subsets):
        label_sets[f"{size} random pairs ({draw})"] = torch.randperm(i.numel(), generator=gen)[:size]
    best = (-2.0, 0, "")
    for name, pick in label_sets.items():
        ensemble, trainer = _ensemble(cfg, pool, seed)
        trainer.max_steps = check_every
        prefs = TensorDict({"seg_0": ids[i[pick]], "seg_1": ids[j[pick]], "label": label[pick]}, [pick.numel()])
        for done in range(check_every, steps + 1, check_every):
            trainer.train(prefs, train)
            with torch.no_grad():
                rho = spearman_rho(ensemble.segment_stats(held)[0], held_true)
            if rho > best[0]:
                best = (rho, done, name)
    return best


def screen_pool(name: str, *, seeds: int = 10, queries: int = 10, ceiling_seeds: int = 3,
                ceiling_steps: int = 1000, overrides: list[str] = ()) -> dict:
    """The screen's figures for the pool config ``name`` (``conf/pool/<name>.yaml``)."""
    from ..collectors import PreferenceCollector
    from ..config import build_method, check_benchmark_config, make_graph, make_teacher
    from ..pools.cache import get_pool
    from ..pools.splits import check_benchmark_pool, pool_episodes, true_returns
    from ..trainers import run_reward_learning

    cfg = _compose(name, ["method=pebble_uniform", f"budget={queries}", *overrides])
    checked = check_benchmark_config(cfg)
    pool, source = get_pool(checked["pool"])
    episodes = pool_episodes(pool)
    out = {"pool": name, "source": source, "segments": int(pool.batch_size[0]),
           "episodes": None if episodes is None else int(episodes.unique().numel()), "eval_split": cfg.eval_split,
           "untrained_abs_rho": [], "uniform_rho": []}
    for seed in range(seeds):
        split = check_benchmark_pool(pool, eval_size=cfg.eval_size, num_candidates=cfg.num_candidates,
                                     eval_bins=cfg.eval_bins, seed=seed, name=source, eval_split=cfg.eval_split)
        ensemble, trainer = _ensemble(cfg, pool, seed)
        with torch.no_grad():
            untrained = spearman_rho(ensemble.segment_stats(pool[split.eval])[0], true_returns(pool[split.eval]))
        out["untrained_abs_rho"].append(abs(untrained))
        torch.manual_seed(seed)
        method = build_method(checked["method"], seed)
        teacher = make_teacher(checked["teacher"], seed=seed, env_name=cfg.pool.name, budget=queries)
        collector = PreferenceCollector(method, ensemble, teacher, graph=make_graph(checked["graph"]),
                                        min_labels_for_auto=cfg.min_labels_for_auto, calibration=cfg.calibration)
        logs = run_reward_learning(pool, method, ensemble, trainer, teacher, budget=queries,
                                   num_candidates=cfg.num_candidates, update_every=cfg.update_every,
                                   update_at=None if cfg.update_at is None else list(cfg.update_at),
                                   eval_size=cfg.eval_size, eval_bins=cfg.eval_bins, eval_split=cfg.eval_split,
                                   seed=seed, collector=collector)
        out["uniform_rho"].append(logs[-1].rho)
        log.info("%s seed %d: untrained |rho| %.3f, uniform@%d %.3f", name, seed, abs(untrained), queries,
                 logs[-1].rho)
    measured = measured_settings(cfg, pool, source, overrides)  # the verdict's and the ceiling's: one pool, one cfg
    out["screen_settings"] = {"seeds": seeds, "queries": queries, **measured}
    out.update(ceilings(cfg, pool, source, ceiling_seeds, ceiling_steps, overrides=overrides, measured=measured))
    out.update(split_figures(cfg, pool, source))
    out.update({
        "untrained_median": statistics.median(out["untrained_abs_rho"]),
        "uniform_median": statistics.median(out["uniform_rho"]),
    })
    out["passes"] = bool(out["untrained_median"] <= UNTRAINED_MAX and out["uniform_median"] <= UNIFORM_MAX)
    return out


def split_figures(cfg, pool, source: str) -> dict:
    """The held-out steps shared with candidates under the configured split and under the window split (seed 0)."""
    from ..pools.splits import check_benchmark_pool

    kw = {"eval_size": cfg.eval_size, "num_candidates": cfg.num_candidates, "eval_bins": cfg.eval_bins, "seed": 0,
          "name": source}
    split = check_benchmark_pool(pool, eval_split=cfg.eval_split, **kw)
    window = check_benchmark_pool(pool, eval_split="window", **kw)
    return {"split": split.split, "shared_steps": split.shared_steps, "heldout_steps": split.heldout_steps,
            "window_shared_steps": window.shared_steps, "window_heldout_steps": window.heldout_steps}


def ceilings(cfg, pool, source: str, seeds: int, steps: int, overrides=(), measured: dict | None = None) -> dict:
    """The ceiling on the splits of seeds ``0 .. seeds - 1``: ``ceiling``, ``ceiling_steps``, ``ceiling_mean``,
    and ``ceiling_settings``, what it was measured under (``overrides``: those ``cfg`` was composed with;
    ``measured``: :func:`measured_settings` of them, where the caller has it)."""
    from ..pools.splits import check_benchmark_pool

    out = {"ceiling": [], "ceiling_steps": [], "ceiling_labels": []}
    for seed in range(seeds):
        split = check_benchmark_pool(pool, eval_size=cfg.eval_size, num_candidates=cfg.num_candidates,
                                     eval_bins=cfg.eval_bins, seed=seed, name=source, eval_split=cfg.eval_split)
        rho, done, labels = ceiling_rho(cfg, pool, split, seed, steps=steps, check_every=min(100, steps))
        out["ceiling"].append(rho)
        out["ceiling_steps"].append(done)
        out["ceiling_labels"].append(labels)
        log.info("%s seed %d: ceiling %.3f after %d steps on %s", source, seed, rho, done, labels)
    out["ceiling_mean"] = statistics.fmean(out["ceiling"]) if out["ceiling"] else None
    out["ceiling_rule"] = CEILING_RULE
    out["ceiling_settings"] = {"ceiling_seeds": seeds, "ceiling_steps": steps,
                               **(measured or measured_settings(cfg, pool, source, overrides))}
    return out


def format_row(r: dict) -> str:
    """One pool's line of the screen table (Markdown)."""
    ceiling = "n/a" if r.get("ceiling_mean") is None else f"{r['ceiling_mean']:.3f}"
    if r.get("ceiling_mean") is not None and r.get("ceiling_rule") != CEILING_RULE:
        ceiling += " (earlier rule)"  # measured under another rule: not comparable
    return (f"| {r['pool']} | {r['segments']} | {r['episodes']} | {r['untrained_median']:.3f} | "
            f"{r['uniform_median']:.3f} | {ceiling} | {r['shared_steps']}/{r['heldout_steps']} | "
            f"{r['window_shared_steps']}/{r['window_heldout_steps']} | {'suite' if r['passes'] else 'easy'} |")


HEADER = ("| pool | segments | episodes | untrained median abs rho (<= 0.5) | uniform median rho@10 (<= 0.8) | "
          "ceiling | shared held-out steps, episode split | shared, window split | verdict |\n"
          "| --- | --- | --- | --- | --- | --- | --- | --- | --- |")


def main(argv: list[str] | None = None) -> int:
    """``pref-torchrl-screen``: prints each pool's figures as measured; 0 when every pool was screened."""
    p = argparse.ArgumentParser(prog="pref-torchrl-screen", description=__doc__.splitlines()[0])
    p.add_argument("pools", nargs="*", help="pool configs (conf/pool/<name>.yaml)")
    p.add_argument("--show", type=Path, nargs="+", default=None, metavar="SCREEN_JSON",
                   help="print the table of screens written earlier (no pool is screened)")
    p.add_argument("--splits-only", type=Path, default=None, metavar="SCREEN_JSON",
                   help="recount the shared held-out steps of a saved screen's pools in place (seconds per pool)")
    p.add_argument("--ceiling-only", type=Path, default=None, metavar="SCREEN_JSON",
                   help="measure the ceiling of a saved screen's pools (those named, if any) again, in place")
    p.add_argument("--seeds", type=int, default=10)
    p.add_argument("--queries", type=int, default=10, help="PEBBLE uniform's queries before its rho is read")
    p.add_argument("--ceiling-seeds", type=int, default=3, help="seeds (splits) the ceiling is measured on")
    p.add_argument("--ceiling-steps", type=int, default=1000,
                   help="gradient steps of each of the ceiling's trainings (held-out rho read every 100)")
    p.add_argument("--out", type=Path, default=None, help="write the screen as JSON here (kept pools are merged)")
    p.add_argument("--override", nargs="*", default=[], metavar="KEY=VALUE",
                   help="benchmark settings for every pool, e.g. eval_size=50")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s", stream=sys.stderr)
    try:
        return _run(p, args)
    except ValueError as err:  # refused input (a screen JSON that is not one, a setting refused): one line
        print(f"{p.prog}: {err}", file=sys.stderr)
        return 2


def _run(p: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    if args.show:
        rows = {}
        for path in args.show:
            rows.update(read_screen(path, SHOWN_KEYS))
        print(HEADER + "\n" + "\n".join(format_row(r) for r in rows.values()))  # the command's own output
        return 0
    if args.ceiling_only:
        from ..config import check_benchmark_config
        from ..pools.cache import get_pool

        rows = read_screen(args.ceiling_only, SHOWN_KEYS)
        for name, row in rows.items():
            if args.pools and name not in args.pools:  # pools named: only those
                continue
            cfg = _compose(name, list(args.override))
            pool, source = get_pool(check_benchmark_config(cfg)["pool"])
            row.update(ceilings(cfg, pool, source, args.ceiling_seeds, args.ceiling_steps, overrides=args.override))
            tmp = args.ceiling_only.with_suffix(".tmp")
            tmp.write_text(strict_json(rows, indent=2))
            os.replace(tmp, args.ceiling_only)
        print(HEADER + "\n" + "\n".join(format_row(r) for r in rows.values()))  # the command's own output
        return 0
    if args.splits_only:
        from ..config import check_benchmark_config
        from ..pools.cache import get_pool

        rows = read_screen(args.splits_only, SHOWN_KEYS)
        for name, row in rows.items():
            cfg = _compose(name, list(args.override))
            pool, source = get_pool(check_benchmark_config(cfg)["pool"])
            row.update(split_figures(cfg, pool, source))
        tmp = args.splits_only.with_suffix(".tmp")
        tmp.write_text(strict_json(rows, indent=2))
        os.replace(tmp, args.splits_only)
        print(HEADER + "\n" + "\n".join(format_row(r) for r in rows.values()))  # the command's own output
        return 0
    if not args.pools:
        p.error("name the pool configs to screen (or --show SCREEN_JSON)")
    for key in ("seeds", "queries"):
        if getattr(args, key) < 1:
            p.error(f"--{key} must be >= 1, got {getattr(args, key)}")
    if args.ceiling_seeds < 0:
        p.error(f"--ceiling-seeds must be >= 0, got {args.ceiling_seeds}")
    if args.ceiling_steps < 1:
        p.error(f"--ceiling-steps must be >= 1, got {args.ceiling_steps}")
    from ..config import conf_file

    unknown = [n for n in args.pools if not conf_file("pool", n).exists()]
    if unknown:
        allowed = sorted(f.stem for f in conf_file("pool", "x").parent.glob("*.yaml"))
        p.error(f"unknown pool config(s) {unknown}; allowed: {allowed}")
    torch.set_num_threads(int(os.environ.get("OMP_NUM_THREADS", torch.get_num_threads())))
    done = read_screen(args.out) if args.out is not None and args.out.exists() else {}
    print(HEADER, flush=True)  # the command's own output: the table, a line per pool as it is screened
    for name in args.pools:
        row = screen_pool(name, seeds=args.seeds, queries=args.queries, ceiling_seeds=args.ceiling_seeds,
                          ceiling_steps=args.ceiling_steps, overrides=list(args.override))
        print(format_row(row), flush=True)
        done[name] = row
        if args.out is not None:  # after every pool: a killed screen keeps what it measured
            args.out.parent.mkdir(parents=True, exist_ok=True)
            tmp = args.out.with_suffix(".tmp")
            tmp.write_text(strict_json(done, indent=2))
            os.replace(tmp, args.out)
    return 0

