"""Benchmark 6: where the time of one query round goes (M = 50 candidates, K = 5).

    python benchmarks/bench_query_round.py        # ~1 min

A replay buffer of 100,000 MetaWorld-sized transitions (39-D observation, 4-D action, 500-step
episodes), a trained-once ensemble, the hybrid method and the oracle teacher. Each of
``--rounds`` rounds draws M = 50 segments of 50 steps with ``BufferSegmentSampler`` and runs
``PreferenceCollector.round``. The parts are timed by wrapping them:

* candidate sampling: ``BufferSegmentSampler.sample``;
* ensemble statistics: ``RewardEnsemble.segment_returns`` (candidates and the defender);
* acquisition: ``DefenderChallengerAcquisition.select`` (UCB/LCB filter + Active Dethroning);
* teacher: the scripted teacher;
* graph update: ``PreferenceGraph.add_segments`` / ``add_preference`` (segment store + closure);
* the rest of ``round`` (bookkeeping).

Prints each part's share of the round: no part should dominate. The ensemble update that
follows a query session is a separate cost (see ``bench_ensemble_training.py``).
"""
from __future__ import annotations

import argparse
import functools
import time
from collections import defaultdict

import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

from pref_torchrl.acquisition import DefenderChallengerAcquisition
from pref_torchrl.collectors import BufferSegmentSampler, PreferenceCollector
from pref_torchrl.config import make_method
from pref_torchrl.graph import PreferenceGraph
from pref_torchrl.reward import EnsembleTrainer, RewardEnsemble
from pref_torchrl.teachers import ScriptedTeacher

TIMES: dict[str, float] = defaultdict(float)


def timed(owner, name: str, part: str) -> None:
    """Replaces ``owner.name`` by a wrapper that adds its wall time to ``TIMES[part]``."""
    original = getattr(owner, name)

    @functools.wraps(original)
    def wrapper(*args, **kwargs):
        start = time.perf_counter()
        try:
            return original(*args, **kwargs)
        finally:
            TIMES[part] += time.perf_counter() - start

    setattr(owner, name, wrapper)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--transitions", type=int, default=100_000)
    p.add_argument("--rounds", type=int, default=100)
    p.add_argument("--candidates", type=int, default=50)
    args = p.parse_args(argv)
    n, g = args.transitions, torch.Generator().manual_seed(0)
    obs = torch.randn(n, 39, generator=g)
    data = TensorDict({"observation": obs, "action": torch.rand(n, 4, generator=g) * 2 - 1,
                       "next": {"reward": obs[:, :1].clone()}, "step_id": torch.arange(n),
                       ("collector", "traj_ids"): torch.arange(n) // 500}, [n])
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(n))
    rb.extend(data)
    sampler = BufferSegmentSampler(rb.storage, segment_length=50, num_segments=args.candidates)
    ensemble = RewardEnsemble(39, 4, num_members=5, seed=0)
    collector = PreferenceCollector(make_method("hybrid", seed=0), ensemble, ScriptedTeacher("oracle", seed=0))
    # a first session and update so that pseudo-labels and dethroning are live, as after warm-up
    for _ in range(12):
        collector.round(sampler.sample(), max_queries=1)
    collector.before_update()
    EnsembleTrainer(ensemble, batch_size=512, max_steps=30, seed=0).train(collector.preferences(),
                                                                           collector.graph.store.data)
    collector.after_update()

    timed(BufferSegmentSampler, "sample", "candidate sampling")
    timed(RewardEnsemble, "segment_returns", "ensemble statistics")
    timed(DefenderChallengerAcquisition, "select", "acquisition")
    timed(ScriptedTeacher, "__call__", "teacher")
    for name in ("add_segments", "add_preference"):
        timed(PreferenceGraph, name, "graph update")
    timed(PreferenceCollector, "round", "whole round")
    for _ in range(args.rounds):
        collector.round(sampler.sample(), max_queries=1)
    whole = TIMES.pop("whole round")
    total = whole + TIMES["candidate sampling"]  # sampling happens outside round()
    parts = dict(TIMES)
    parts["rest of round()"] = whole - sum(v for k, v in parts.items() if k != "candidate sampling")
    print(f"{args.rounds} rounds of M={args.candidates} candidates, {n} transitions in the buffer, "
          f"{len(collector.graph)} graph nodes at the end, {collector.counts()['auto']} auto labels")
    print(f"{'part':>22} {'ms per round':>13} {'share':>7}")
    for part, t in sorted(parts.items(), key=lambda kv: -kv[1]):
        print(f"{part:>22} {t / args.rounds * 1e3:>13.2f} {t / total:>6.0%}")
    print(f"{'total':>22} {total / args.rounds * 1e3:>13.2f}")


if __name__ == "__main__":
    main()
