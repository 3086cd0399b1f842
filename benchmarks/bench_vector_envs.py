"""Collection throughput with 1, 2 and 4 parallel envs (``num_envs``), as ratios to one env.

    python benchmarks/bench_vector_envs.py                 # MetaWorld door-open, ~2 min on 2 cores
    python benchmarks/bench_vector_envs.py --env cartpole

What the trainer's collector does per batch, timed: ``torchrl.collectors.Collector`` over
``pref_torchrl.envs.make_parallel_env`` (one env: the plain env in this process; N > 1:
``ParallelEnv`` with N worker processes), the SAC actor of ``conf/agent/sac.yaml`` choosing the
actions, a reset at each batch, batches of one episode per env. Worker start-up is not timed
(the first batch is a warm-up). The env counts alternate in blocks so machine noise hits all.

Collection is only part of a training step: with ``utd_ratio`` 1 every frame also costs one SAC
update. The second table combines the measured collection rate with the SAC update rate
measured here (the trainer's ``_sac_update``, batch 256) into frames/s of a training loop:
``1 / (1 / collect + utd / updates)``.
"""
from __future__ import annotations

import argparse

import torch

from pref_torchrl.trainers.throughput import collection_rate, sac_update_rate

ENVS = {"door_open": {"name": "metaworld", "task": "door-open", "max_episode_steps": 150},
        "cartpole": {"name": "cartpole", "horizon": 200, "continuous": False}}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", choices=sorted(ENVS), default="door_open")
    p.add_argument("--num-envs", type=int, nargs="+", default=[1, 2, 4])
    p.add_argument("--batches", type=int, default=2, help="timed batches per env count per block")
    p.add_argument("--blocks", type=int, default=3)
    p.add_argument("--updates", type=int, default=300, help="SAC updates timed")
    p.add_argument("--utd", type=float, default=1.0)
    args = p.parse_args(argv)
    env_cfg = ENVS[args.env]
    rates = {n: [] for n in args.num_envs}
    for _ in range(args.blocks):  # alternate so that noise hits every env count
        for n in args.num_envs:
            rates[n].append(collection_rate(env_cfg, n, batches=args.batches))
    fps = {n: sorted(r)[len(r) // 2] for n, r in rates.items()}  # median block
    base = fps[args.num_envs[0]]
    print(f"{args.env}: collection with the SAC actor, one episode per env per batch, median of {args.blocks} blocks, "
          f"{torch.get_num_threads()} torch threads")
    for n in args.num_envs:
        print(f"  num_envs={n}: {fps[n]:7.0f} frames/s  = {fps[n] / base:.2f}x num_envs={args.num_envs[0]}")
    ups = sac_update_rate(env_cfg, updates=args.updates)
    print(f"SAC updates (batch 256, 2x256): {ups:.0f} updates/s; a training loop at utd {args.utd:g}:")
    train = {n: 1.0 / (1.0 / fps[n] + args.utd / ups) for n in args.num_envs}
    for n in args.num_envs:
        print(f"  num_envs={n}: {train[n]:7.0f} frames/s  = {train[n] / train[args.num_envs[0]]:.2f}x "
              f"num_envs={args.num_envs[0]}")


if __name__ == "__main__":
    main()
