"""Benchmark 2: one epoch of reward-ensemble training over a closure's edge set.

    python benchmarks/bench_ensemble_training.py        # ~2 min on 2 cores

K = 5 members (3x256 LeakyReLU, tanh), segments of H = 50 steps with MetaWorld-sized inputs
(39-D observation + 4-D action), 512 pairs per member per step, one pass over every edge of
a preference graph's transitive closure (a random DAG over ``--segments`` segments, so the
same few hundred segments appear in thousands of pairs, as in a SeqRank run).

* ours: ``EnsembleTrainer`` (all members in one vmapped pass; each step forwards every
  *unique* segment of the members' batches once, ``[K, U, H, D]``);
* baseline: the thesis's ``RewardEnsemble`` snippet, a Python loop over members, each an
  ``nn.Sequential`` with its own Adam, forwarding both segments of every pair of its batch.

Both do the same number of optimiser steps on the same pairs; prints labelled pairs per
second (edges x members / time) and the ratio. Per-step memory of ours is bounded by
``K x min(2 x batch, N) x H x D`` features, not by edges x H.
"""
from __future__ import annotations

import argparse
import math
import random
import time

import torch
from tensordict import TensorDict
from torch import nn

from pref_torchrl.graph import PreferenceGraph
from pref_torchrl.reward import EnsembleTrainer, RewardEnsemble, bradley_terry_loss


def closure_edge_set(num_segments: int, num_direct: int, seed: int = 0) -> TensorDict:
    rng = random.Random(seed)
    rank = list(range(num_segments))
    rng.shuffle(rank)
    g = PreferenceGraph()
    for i in range(num_segments):
        g.add_node(i)
    for _ in range(num_direct):
        a, b = rng.sample(range(num_segments), 2)
        g.add_edge(*((a, b) if rank[a] > rank[b] else (b, a)))
    return g.training_edges(include_transitive=True)


def member_mlp(d: int) -> nn.Module:
    return nn.Sequential(nn.Linear(d, 256), nn.LeakyReLU(), nn.Linear(256, 256), nn.LeakyReLU(),
                         nn.Linear(256, 256), nn.LeakyReLU(), nn.Linear(256, 1), nn.Tanh())


def baseline_epoch(features: torch.Tensor, edges: TensorDict, k: int, batch: int, seed: int = 0) -> float:
    torch.manual_seed(seed)
    members = [member_mlp(features.shape[-1]) for _ in range(k)]
    opts = [torch.optim.Adam(m.parameters(), lr=3e-4) for m in members]
    s0, s1, label = edges["seg_0"].long(), edges["seg_1"].long(), edges["label"].float()
    start = time.perf_counter()
    for m, opt in zip(members, opts, strict=True):
        order = torch.randperm(label.shape[0])
        for i in range(0, label.shape[0], batch):
            idx = order[i:i + batch]
            r0 = m(features[s0[idx]]).squeeze(-1).sum(-1)  # [b, H, D] -> [b]
            r1 = m(features[s1[idx]]).squeeze(-1).sum(-1)
            loss = bradley_terry_loss(r0.unsqueeze(0), r1.unsqueeze(0), label[idx].unsqueeze(0))
            opt.zero_grad()
            loss.backward()
            opt.step()
    return time.perf_counter() - start


def ours_epoch(segments: TensorDict, edges: TensorDict, k: int, batch: int, seed: int = 0) -> float:
    ens = RewardEnsemble(39, 4, num_members=k, seed=seed)
    steps = math.ceil(edges.batch_size[0] / batch)
    trainer = EnsembleTrainer(ens, batch_size=batch, max_steps=steps, target_accuracy=None, seed=seed)
    start = time.perf_counter()
    result = trainer.train(edges, segments)
    elapsed = time.perf_counter() - start
    assert result.steps == steps
    return elapsed


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--segments", type=int, default=200)
    p.add_argument("--direct", type=int, default=1000, help="direct answers; the closure adds the rest")
    p.add_argument("--members", type=int, default=5)
    p.add_argument("--batch", type=int, default=512)
    p.add_argument("--horizon", type=int, default=50)
    args = p.parse_args(argv)
    edges = closure_edge_set(args.segments, args.direct)
    n, h = args.segments, args.horizon
    g = torch.Generator().manual_seed(0)
    obs, act = torch.randn(n, h, 39, generator=g), torch.rand(n, h, 4, generator=g) * 2 - 1
    segments = TensorDict({"observation": obs, "action": act,
                           "segment_id": torch.arange(n).unsqueeze(1).expand(n, h).clone()}, batch_size=[n, h])
    features = torch.cat([segments["observation"], segments["action"]], -1)
    e = edges.batch_size[0]
    print(f"{n} segments x {h} steps, {e} closure edges, K={args.members}, {args.batch} pairs per member per step, "
          f"{math.ceil(e / args.batch)} steps")
    t_ours = ours_epoch(segments, edges, args.members, args.batch)
    t_base = baseline_epoch(features, edges, args.members, args.batch)
    for name, t in (("per-member loop (thesis snippet)", t_base), ("EnsembleTrainer (vmapped, unique)", t_ours)):
        print(f"{name:>34}: {t:6.1f} s  {e * args.members / t:8.0f} labelled pairs/s")
    print(f"ratio: {t_base / t_ours:.1f}x")


if __name__ == "__main__":
    main()
