"""Why a label set's shape matters: the experiments behind results/feedback/README.md.

    python launch/label_structure.py coverage --pool DIR [--seeds 3]  # order a few, or pair many?
    python launch/label_structure.py star --pool DIR [--seeds 10]     # a star as the first update
    python launch/label_structure.py old-pool --out DIR    # rebuild the quick scale's door-open pool
    python launch/label_structure.py trace --pool DIR --seed 9 [--old-src PATH] [--rule early|fixed]

(``launch/label_structure.py`` from a checkout is the same.)

* ``coverage``: a model trained to convergence (600 full-batch steps) on the complete order of
  N random training segments (N = 16, 32, 64: every pair labelled) against one trained on P
  random pairs (P = 50, 100, 200). Binary insertion of N segments costs about N log2 N
  answers, P pairs cost P: which buys the better held-out rho per answer?
* ``star``: the first update of a defender/challenger run, from scratch: 10 answers "champion
  > X" (a star over 11 segments, all correct) against 10 uniform pairs and against the full
  order of the same 11 segments; held-out rho, and rho within the lower half of the returns.
* ``old-pool``: the quick scale's door-open pool as it was built then (random episodes drew
  from the global RNG, seeded by the first job: seed 0; histogram [44, 37, 40, 41, 18, 12, 11,
  11, 11, 25]), so that a run of that time can be repeated.
* ``trace``: one hybrid run update by update: held-out rho overall and within each half of the
  returns, the share of training labels that touch the star's centre, train steps and accuracy.
  ``--old-src`` imports pref_torchrl from a checkout of another commit (``git worktree add
  /tmp/old e30d1c3``) to repeat a run of that time exactly; ``--rule fixed`` trains 100 steps per
  update instead of PEBBLE's early stop.

Each prints one JSON line per seed (or run): :func:`coverage` and :func:`star` yield one dict
per seed, :func:`old_pool` and :func:`trace` return one.

Examples:
    >>> from label_structure import trace
    >>> trace("no/pool", rule="sometimes")
    Traceback (most recent call last):
    ...
    ValueError: rule='sometimes' is not allowed: one of ['early', 'fixed']
"""
from __future__ import annotations

import argparse
import collections
import json
import random
import sys
from collections.abc import Iterator
from pathlib import Path

__all__ = ["coverage", "main", "old_pool", "star", "trace"]


def _label(returns, a: int, b: int) -> float:
    return 0.5 if returns[a] == returns[b] else float(returns[b] > returns[a])


def _fit(pool, pairs, seed: int, steps: int, cells=(64, 64, 64), lr: float = 1e-3):
    """A 5-member ensemble trained full-batch on ``pairs`` (pool row indices); its held-out returns."""
    import torch

    from pref_torchrl.pools.splits import true_returns
    from pref_torchrl.reward import RewardEnsemble

    r = true_returns(pool)
    act = pool["action"]
    discrete = act.shape[-1] == 2 and bool(((act == 0) | (act == 1)).all())
    ens = RewardEnsemble(pool["observation"].shape[-1], act.shape[-1], num_members=5, num_cells=list(cells),
                         num_actions=2 if discrete else None, seed=seed)
    x = ens.features_of(pool)
    i = torch.tensor([a for a, _ in pairs])
    j = torch.tensor([b for _, b in pairs])
    lab = torch.tensor([_label(r, a, b) for a, b in pairs])
    used, inv = torch.unique(torch.cat([i, j]), return_inverse=True)
    ii, jj = inv[: len(i)], inv[len(i):]
    opt = torch.optim.Adam(ens.member_parameters(), lr=lr)
    for _ in range(steps):
        ret = ens.member_rewards_from_features(x[used]).sum(-1)
        logits = ret[:, jj] - ret[:, ii]
        loss = torch.nn.functional.binary_cross_entropy_with_logits(logits, lab.expand_as(logits), reduction="none")
        opt.zero_grad()
        loss.mean(-1).sum().backward()
        opt.step()
    return ens, x, len(used)


def _seeded_splits(pool_path: str, seeds: int):
    """Per seed: the pool, its true returns, the benchmark's (train, held-out) split and an RNG."""
    from pref_torchrl.pools.format import load_pool
    from pref_torchrl.pools.splits import stratified_split, true_returns

    pool = load_pool(pool_path)
    r = true_returns(pool)
    for seed in range(seeds):
        train, held = stratified_split(r, 100, 10, seed=seed)
        yield seed, pool, r, train, held, random.Random(seed)


def coverage(pool_path: str, seeds: int = 3) -> Iterator[dict]:
    """Per seed: held-out rho of complete orders of 16/32/64 segments and of 50/100/200 random pairs."""
    import torch

    from pref_torchrl.metrics import spearman_rho

    for seed, pool, r, train, held, rng in _seeded_splits(pool_path, seeds):
        out = {"pool": Path(pool_path).name, "seed": seed}
        for kind, size in (("order", 16), ("order", 32), ("order", 64), ("pairs", 50), ("pairs", 100),
                           ("pairs", 200)):
            if kind == "order":
                segs = rng.sample(train.tolist(), size)
                pairs = [(a, b) for k, a in enumerate(segs) for b in segs[k + 1:]]
            else:
                pairs = [tuple(rng.sample(train.tolist(), 2)) for _ in range(size)]
            ens, x, n = _fit(pool, pairs, seed, steps=600)
            with torch.no_grad():
                rho = spearman_rho(ens.member_rewards_from_features(x[held]).sum(-1).mean(0), r[held])
            out[f"{kind}_{size}"] = {"labels": len(pairs), "segments": n, "rho": round(rho, 3)}
        yield out


def star(pool_path: str, seeds: int = 10, steps: int = 100) -> Iterator[dict]:
    """Per seed: held-out rho (overall, lower half) after one update on a star, uniform pairs, a chain."""
    import torch

    from pref_torchrl.metrics import spearman_rho

    for seed, pool, r, train, held, rng in _seeded_splits(pool_path, seeds):
        segs = rng.sample(train.tolist(), 11)
        champion = max(segs, key=lambda s: float(r[s]))
        order = sorted(segs, key=lambda s: float(r[s]))
        sets = {"star": [(champion, s) for s in segs if s != champion],
                "uniform": [tuple(rng.sample(train.tolist(), 2)) for _ in range(10)],
                "chain": [(order[a], order[b]) for a in range(11) for b in range(a + 1, 11)]}
        low = r[held] < r[held].median()
        out = {"pool": Path(pool_path).name, "seed": seed}
        for name, pairs in sets.items():
            ens, x, _ = _fit(pool, pairs, seed, steps=steps)
            with torch.no_grad():
                pred = ens.member_rewards_from_features(x[held]).sum(-1).mean(0)
            out[name] = round(spearman_rho(pred, r[held]), 3)
            out[f"{name}_lower_half"] = round(spearman_rho(pred[low], r[held][low]), 3)
        yield out


def old_pool(out: Path) -> dict:
    """make_metaworld_pool as the quick scale ran it: random episodes from torch's global RNG."""
    import torch

    from pref_torchrl.envs.make import make_env
    from pref_torchrl.pools.controllers import metaworld_expert_controller
    from pref_torchrl.pools.filters import balance_pool
    from pref_torchrl.pools.format import save_pool
    from pref_torchrl.pools.rollout import rollout_segments
    from pref_torchrl.pools.splits import true_returns

    torch.manual_seed(0)  # what the first job of the sweep had set (its seed) before building the pool
    env = make_env({"name": "metaworld", "task": "door-open-v3", "max_episode_steps": 150}, seed=0)
    gen = torch.Generator().manual_seed(0)
    controllers = [metaworld_expert_controller("door-open-v3", e / 39, gen) for e in range(40)] + [None] * 4
    pool = rollout_segments(env, controllers, max_steps=150, segment_length=50, stride=10)
    pool = balance_pool(pool, max_per_bin=40)
    save_pool(pool, out, env="door-open-v3", note="the quick scale's door-open pool, rebuilt")
    return {"out": str(out), "hist": torch.histc(true_returns(pool), bins=10).tolist()}


def trace(pool_path: str, seed: int = 9, method_name: str = "hybrid", rule: str = "early",
          old_src: str | None = None) -> dict:
    """One run update by update (see the module docstring); ``old_src`` imports pref_torchrl from there."""
    if rule not in ("early", "fixed"):
        raise ValueError(f"rule={rule!r} is not allowed: one of ['early', 'fixed']")
    if old_src:  # absolute imports below, so that the other checkout's pref_torchrl is the one used
        sys.path.insert(0, str(Path(old_src).resolve()))
        for name in [m for m in sys.modules if m == "pref_torchrl" or m.startswith("pref_torchrl.")]:
            del sys.modules[name]
    import torch

    import pref_torchrl
    from pref_torchrl.collectors import PreferenceCollector
    from pref_torchrl.config import make_method
    from pref_torchrl.metrics import spearman_rho
    from pref_torchrl.reward import EnsembleTrainer, RewardEnsemble
    from pref_torchrl.teachers import ScriptedTeacher
    from pref_torchrl.trainers import run_reward_learning

    try:
        from pref_torchrl.pools import load_pool, stratified_split, true_returns
    except ImportError:  # an --old-src checkout from before the pools had their own package
        from pref_torchrl.envs.pools import load_pool, stratified_split, true_returns

    torch.manual_seed(seed)
    pool = load_pool(pool_path)
    r = true_returns(pool)
    ens = RewardEnsemble(pool["observation"].shape[-1], pool["action"].shape[-1], num_members=5, seed=seed)
    steps = {"max_steps": 50, "target_accuracy": 0.97} if rule == "early" else {"max_steps": 100,
                                                                                       "target_accuracy": None}
    trainer = EnsembleTrainer(ens, lr=3e-4, batch_size=512, seed=seed, **steps)
    method = make_method(method_name, seed=seed)
    teacher = ScriptedTeacher("oracle", seed=seed)
    collector = PreferenceCollector(method, ens, teacher)
    _, held = stratified_split(r, 100, 10, seed=seed)
    low = r[held] < r[held].median()
    with torch.no_grad():
        rows = [{"queries": 0, "rho": round(spearman_rho(ens.segment_stats(pool[held])[0], r[held]), 3)}]

    def after_update(log) -> None:
        degree = collections.Counter()
        for w, lo, _, _ in collector.graph.direct_edges():
            degree[w] += 1
            degree[lo] += 1
        centre = degree.most_common(1)[0][0]
        edges = collector.preferences()
        with torch.no_grad():
            pred = ens.segment_stats(pool[held])[0]
        rows.append({"queries": log.queries, "rho": round(log.rho, 3),
                     "rho_lower_half": round(spearman_rho(pred[low], r[held][low]), 3),
                     "rho_upper_half": round(spearman_rho(pred[~low], r[held][~low]), 3),
                     "centre_share": round(float(((edges["seg_0"] == centre) | (edges["seg_1"] == centre))
                                                 .float().mean()), 3),
                     "human": log.human, "auto": log.auto, "transitive": log.transitive,
                     "train_steps": log.train_steps, "train_accuracy": round(log.train_accuracy, 3)})

    run_reward_learning(pool, method, ens, trainer, teacher, budget=100, update_every=10, seed=seed,
                        collector=collector, callback=after_update)
    return {"pool": Path(pool_path).name, "seed": seed, "method": method_name, "rule": rule,
            "code": str(Path(pref_torchrl.__file__).parents[1]), "rows": rows}


def main(argv: list[str] | None = None) -> int:
    """Runs one experiment; prints its JSON lines as they come."""
    p = argparse.ArgumentParser(prog="python launch/label_structure.py",
                                description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("coverage")
    c.add_argument("--pool", required=True)
    c.add_argument("--seeds", type=int, default=3)
    s = sub.add_parser("star")
    s.add_argument("--pool", required=True)
    s.add_argument("--seeds", type=int, default=10)
    s.add_argument("--steps", type=int, default=100, help="gradient steps (one update of the protocol)")
    o = sub.add_parser("old-pool")
    o.add_argument("--out", type=Path, required=True)
    t = sub.add_parser("trace")
    t.add_argument("--pool", required=True)
    t.add_argument("--seed", type=int, default=9)
    t.add_argument("--method", default="hybrid")
    t.add_argument("--rule", choices=["early", "fixed"], default="early")
    t.add_argument("--old-src", default=None, help="a checkout of another commit to import pref_torchrl from")
    args = p.parse_args(argv)
    if args.cmd == "coverage":
        lines = coverage(args.pool, args.seeds)
    elif args.cmd == "star":
        lines = star(args.pool, args.seeds, args.steps)
    elif args.cmd == "old-pool":
        lines = [old_pool(args.out)]
    else:
        lines = [trace(args.pool, args.seed, args.method, args.rule, args.old_src)]
    for line in lines:
        print(json.dumps(line), flush=True)  # the CLI's own output
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
