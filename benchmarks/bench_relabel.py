"""Benchmark 3: relabeling a replay buffer with the reward ensemble.

    python benchmarks/bench_relabel.py                      # 1M transitions (~2.5 min on 2 cores)
    python benchmarks/bench_relabel.py --transitions 200000

Eager relabel (PEBBLE: rewrite every stored reward after each ensemble update) through
``PreferenceReward.relabel`` against the plain ensemble forward on the same tensors (the
floor: ``RewardEnsemble.member_rewards_from_features`` in the same chunks, mean and std, no
buffer); then the cost per SAC update of the lazy mode, which labels each sampled batch at
sample time instead. K = 5, 3x256 members, 39-D observations + 4-D actions.
"""
from __future__ import annotations

import argparse
import time

import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

from pref_torchrl.reward import RewardEnsemble
from pref_torchrl.transforms import PreferenceReward


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--transitions", type=int, default=1_000_000)
    p.add_argument("--chunk", type=int, default=65536)
    p.add_argument("--batch", type=int, default=256, help="SAC batch for the sample-time cost")
    args = p.parse_args(argv)
    n, g = args.transitions, torch.Generator().manual_seed(0)
    obs, act = torch.randn(n, 39, generator=g), torch.rand(n, 4, generator=g) * 2 - 1
    data = TensorDict({"observation": obs, "action": act,
                       "next": {"reward": torch.zeros(n, 1)}}, [n])
    ensemble = RewardEnsemble(39, 4, num_members=5, seed=0)

    start = time.perf_counter()  # the floor: the ensemble forward alone, same chunks
    with torch.no_grad():
        for i in range(0, n, args.chunk):
            r = ensemble.member_rewards_from_features(
                ensemble.features(data["observation"][i:i + args.chunk], data["action"][i:i + args.chunk]))
            r.mean(0), r.std(0)  # what the transform writes; discarded here
    t_plain = time.perf_counter() - start

    eager = PreferenceReward(ensemble, mode="eager", chunk_size=args.chunk)
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(n), transform=eager, batch_size=args.batch)
    rb.extend(data)
    start = time.perf_counter()
    assert eager.relabel(rb) == n
    t_eager = time.perf_counter() - start

    lazy = PreferenceReward(ensemble, mode="lazy")
    lazy_rb = TensorDictReplayBuffer(storage=LazyTensorStorage(n), transform=lazy, batch_size=args.batch)
    lazy_rb.extend(data)
    plain_rb = TensorDictReplayBuffer(storage=LazyTensorStorage(n), batch_size=args.batch)
    plain_rb.extend(data)
    reps = 200
    start = time.perf_counter()
    for _ in range(reps):
        plain_rb.sample()
    t_sample = (time.perf_counter() - start) / reps
    start = time.perf_counter()
    for _ in range(reps):
        lazy_rb.sample()
    t_lazy = (time.perf_counter() - start) / reps

    print(f"{n} transitions, K=5, chunks of {args.chunk}")
    print(f"plain ensemble forward : {t_plain:7.1f} s  {n / t_plain:10.0f} transitions/s")
    print(f"eager relabel (ours)   : {t_eager:7.1f} s  {n / t_eager:10.0f} transitions/s  "
          f"= {t_plain / t_eager:.2f} of the plain forward's rate")
    print(f"sample {args.batch}: plain {t_sample * 1e3:.2f} ms, lazy (labelled at sample time) {t_lazy * 1e3:.2f} ms, "
          f"+{(t_lazy - t_sample) * 1e3:.2f} ms per SAC update")
    print(f"eager relabel every U updates costs {t_eager * 1e3:.0f} ms / U per update: cheaper than lazy "
          f"when U > {t_eager / max(t_lazy - t_sample, 1e-9):.0f} updates between ensemble updates")


if __name__ == "__main__":
    main()
