"""The cost of one reward-ensemble update under the fair protocol.

    python benchmarks/bench_reward_update.py            # ~3 min on 2 cores

Every method's model now trains a fixed number of gradient steps per update (no early stop
on train accuracy), so an update must be cheap. The labelled segments are windows cut from
CartPole episodes every ``--stride`` steps, as in the benchmark pools, so neighbouring
segments share most of their steps; the labels are a random closure over them (a graph
method's label set: a few hundred segments in thousands of pairs).

Four trainers take the same ``--steps`` steps on the same labels, K = 5 members:

* baseline: the thesis's 3 x 256 members, every step of every segment forwarded
  (``distinct_rows=False``): what an update cost before;
* + distinct rows: each distinct (observation, action) row forwarded once per step (exact);
* 3 x 64 members (the benchmark's reward model on this machine), without and with distinct rows.

Prints seconds per update and the ratio to the baseline, run in the same process.
"""
from __future__ import annotations

import argparse
import random
import time

import torch

from pref_torchrl.graph import PreferenceGraph
from pref_torchrl.pools import make_cartpole_pool
from pref_torchrl.reward import EnsembleTrainer, RewardEnsemble


def labelled_segments(num_segments: int, num_direct: int, stride: int, seed: int = 0):
    pool = make_cartpole_pool(episodes=max(2, num_segments // 10), horizon=200, segment_length=50, stride=stride,
                              seed=seed)
    rng = random.Random(seed)
    rows = sorted(rng.sample(range(pool.batch_size[0]), min(num_segments, pool.batch_size[0])))
    segments = pool[torch.tensor(rows)]
    ids = segments["segment_id"][:, 0].tolist()
    returns = segments["next", "reward"].sum((-1, -2)).tolist()
    g = PreferenceGraph(equal_closure=True)
    for _ in range(num_direct):
        a, b = rng.sample(range(len(ids)), 2)
        g.add_preference(ids[a], ids[b], 0.5 if returns[a] == returns[b] else float(returns[b] > returns[a]))
    return segments, g.training_edges()


def seconds_per_update(segments, edges, cells, distinct: bool, steps: int, batch: int) -> tuple[float, float]:
    ens = RewardEnsemble(4, 2, num_members=5, num_cells=cells, num_actions=2, seed=0)
    trainer = EnsembleTrainer(ens, lr=1e-3, batch_size=batch, max_steps=steps, distinct_rows=distinct, seed=0)
    start = time.perf_counter()
    result = trainer.train(edges, segments)
    elapsed = time.perf_counter() - start
    assert result.steps == steps
    return elapsed, trainer.rows_forwarded / steps


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--segments", type=int, default=150)
    p.add_argument("--direct", type=int, default=300, help="answers; the closure adds the rest")
    p.add_argument("--stride", type=int, default=5)
    p.add_argument("--steps", type=int, default=100, help="gradient steps per update (the protocol's max_steps)")
    p.add_argument("--batch", type=int, default=512)
    args = p.parse_args(argv)
    torch.set_num_threads(torch.get_num_threads())
    segments, edges = labelled_segments(args.segments, args.direct, args.stride)
    print(f"{segments.batch_size[0]} CartPole segments of {segments.batch_size[1]} steps (windows every "
          f"{args.stride} steps), {edges.batch_size[0]} labels, K=5, {args.steps} steps of <= {args.batch} labels")
    runs = [("3x256, every step (baseline)", [256] * 3, False), ("3x256, distinct rows", [256] * 3, True),
            ("3x64, every step", [64] * 3, False), ("3x64, distinct rows (benchmark)", [64] * 3, True)]
    base = None
    for name, cells, distinct in runs:
        t, rows = seconds_per_update(segments, edges, cells, distinct, args.steps, args.batch)
        base = base or t
        print(f"{name:>32}: {t:7.2f} s per update, {rows:8.0f} rows per step, {base / t:5.1f}x the baseline")


if __name__ == "__main__":
    main()
