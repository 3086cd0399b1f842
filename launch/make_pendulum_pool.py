"""A segment pool of your own, in the pool format: Pendulum-v1 swing-up (what ``pool=path`` reads).

    python launch/make_pendulum_pool.py --out pools/pendulum    # ~20 s
    pref-torchrl-benchmark pool=path pool.path=pools/pendulum method=ranked_insertion

Any data with observations, actions, a true per-step reward and per-segment ids can be
benchmarked; this script is the worked example. Episodes of gymnasium's Pendulum-v1 (the
env's own reward, -(theta^2 + 0.1 theta_dot^2 + 0.001 u^2), is the ground truth) under an
energy-pumping swing-up controller with a balancing PD law near the top; episode ``e`` takes
a uniformly random torque with probability ``max_noise * e / (episodes - 1)`` per step, so
swing-ups come early, late or never (``pref_torchrl.pools.make_pendulum_pool``). Windows of
``--segment-length`` steps every ``--stride`` steps are cut from each episode (``rollout_segments``),
balanced to at most ``--max-per-bin`` segments per tenth of the return range (``balance_pool``) and
written with ``save_pool`` (atomic; an existing pool is never overwritten). It prints the pool's size
and its returns per tenth.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import torch

from pref_torchrl.pools import balance_pool, make_pendulum_pool, save_pool, true_returns

p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
p.add_argument("--out", type=Path, required=True, help="directory to write (must not hold a pool yet)")
p.add_argument("--episodes", type=int, default=100)
p.add_argument("--horizon", type=int, default=200)
p.add_argument("--segment-length", type=int, default=50)
p.add_argument("--stride", type=int, default=5)
p.add_argument("--max-noise", type=float, default=0.25)
p.add_argument("--max-per-bin", type=int, default=60)
p.add_argument("--seed", type=int, default=0)
args = p.parse_args()

pool = make_pendulum_pool(args.episodes, args.horizon, args.segment_length, args.stride, args.max_noise, args.seed)
pool = balance_pool(pool, max_per_bin=args.max_per_bin)
save_pool(pool, args.out, env="pendulum", episodes=args.episodes, horizon=args.horizon, stride=args.stride,
          max_per_bin=args.max_per_bin, seed=args.seed,
          controller=f"energy swing-up + PD near the top, random torque with probability "
                     f"{args.max_noise} e/(episodes-1)")
hist = torch.histc(true_returns(pool), bins=10).long().tolist()
print(f"{args.out}: {pool.batch_size[0]} segments of {pool.batch_size[1]} steps; returns per tenth: {hist}")
