"""What learning from unlabelled segments costs: one reward update of SURF's and REED's trainers against the plain one.

    python benchmarks/bench_model_side.py          # ~2 min on 2 cores

The benchmark's fair protocol compares methods at equal answers, so a method that changes the model
(SURF's pseudo-labels and crops, REED's pretraining) pays in compute instead; this measures how much.
The labelled set is 100 random pairs of CartPole windows (the suite's budget), the unlabelled set the
pool's other windows, K = 5 members of 3 x 64, 100 gradient steps per update (the benchmark's):

* plain: PEBBLE's model, the reference;
* SURF: + confident pseudo-labels of as many random unlabelled pairs per step (ratio 1) and temporal crops;
* REED: the dynamics-aware networks, one epoch of self-future consistency over the unlabelled
  transitions before the update (REED's schedule), then the same 100 steps.

Prints seconds per update (the median of ``--repeats``, interleaved) and the ratio to plain, in one process.
"""
from __future__ import annotations

import argparse
import statistics
import time

import torch
from tensordict import TensorDict

from pref_torchrl.pools import make_cartpole_pool
from pref_torchrl.reward import ConfidentPairLabels, SelfFutureConsistency, TemporalCrop, make_reward_model


def setup(episodes: int, labels: int, seed: int = 0):
    pool = make_cartpole_pool(episodes=episodes, horizon=200, segment_length=50, stride=5, seed=seed)
    n = pool.batch_size[0]
    gen = torch.Generator().manual_seed(seed)
    i = torch.randint(0, n, (labels,), generator=gen)
    j = (i + torch.randint(1, n, (labels,), generator=gen)) % n
    ret = pool["next", "reward"].sum((-1, -2))
    ids = pool["segment_id"][:, 0]
    prefs = TensorDict({"seg_0": ids[i], "seg_1": ids[j], "label": (ret[j] > ret[i]).float()}, [labels])
    return pool, prefs


def trainer_of(kind: str, pool, seed: int = 0):
    act = pool["action"]
    args = {"observation_dim": pool["observation"].shape[-1], "action_dim": act.shape[-1], "num_members": 5,
            "num_cells": [64, 64, 64], "num_actions": act.shape[-1]}
    parts = {"plain": {}, "surf": {"semi_supervised": ConfidentPairLabels(), "augmentation": TemporalCrop()},
             "reed": {"representation": SelfFutureConsistency(seed=seed)}}[kind]
    _, trainer = make_reward_model(args, {"lr": 1e-3, "batch_size": 512, "max_steps": 100}, seed=seed, **parts)
    trainer.add_unlabelled(pool)
    return trainer


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=24, help="CartPole episodes of the pool (windows every 5 steps)")
    p.add_argument("--labels", type=int, default=100)
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args(argv)
    pool, prefs = setup(args.episodes, args.labels)
    kinds = ("plain", "surf", "reed")
    trainers = {k: trainer_of(k, pool) for k in kinds}
    times = {k: [] for k in kinds}
    for _ in range(args.repeats):
        for k in kinds:
            start = time.perf_counter()
            trainers[k].train(prefs, pool)
            times[k].append(time.perf_counter() - start)
    base = statistics.median(times["plain"])
    print(f"{pool.batch_size[0]} segments, {args.labels} labels, 100 steps per update, {args.repeats} repeats")
    for k in kinds:
        t = statistics.median(times[k])
        print(f"{k:6s} {t:7.3f} s/update   ratio to plain {t / base:5.2f}")


if __name__ == "__main__":
    main()
