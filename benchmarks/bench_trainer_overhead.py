"""Benchmark 5: SAC updates per second, our trainer's update step vs a plain TorchRL SAC loop.

    python benchmarks/bench_trainer_overhead.py        # ~1.5 min on 2 cores

MetaWorld door-open dims (39-D observation, 4-D action), batch 256, 2x256 actor and critics
(``conf/agent/sac.yaml``), a 50,000-transition buffer. Ours is the trainer's phase-3 update
exactly: the buffer relabelled once by ``PreferenceReward`` (eager), then per update
``rb.sample()`` and ``pref_torchrl.trainers.pbrl._sac_update`` on ``("next", "pref_reward")``.
The baseline is the sota-implementations SAC loop on the env reward: the same networks and
``SACLoss``, ``rb.sample()``, one backward of the summed losses, the steps, ``SoftUpdate``. Teacher and ensemble
training are excluded (the relabel happens once, before timing). The two loops alternate in
blocks so machine noise hits both.
"""
from __future__ import annotations

import argparse
import time

import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

from pref_torchrl.envs import env_dims, make_env
from pref_torchrl.reward import RewardEnsemble
from pref_torchrl.trainers.agent import AgentConfig, make_agent, make_loss, make_optimizers, make_qvalue
from pref_torchrl.trainers.pbrl import _compiler, _sac_update
from pref_torchrl.transforms import PreferenceReward


def build(env, dims, reward_key: str, seed: int = 0):
    torch.manual_seed(seed)
    cfg = AgentConfig()
    actor = make_agent(cfg, env.action_spec, dims)
    loss, target = make_loss(cfg, actor, make_qvalue(cfg, dims), dims, reward_key=reward_key)
    # ours: what the trainer's update calls by default (agent.update=plain, agent.critics=separate); the
    # baseline: TorchRL's module
    forward = _compiler(False, cfg.update, cfg.critics)(loss) if reward_key == "pref_reward" else loss
    return forward, make_optimizers(cfg, loss), target  # the argument order of _sac_update


def plain_update(loss, optimizer, target, batch) -> None:
    """The sota-implementations SAC update (``(actor + q + alpha).sum().backward()``, then step)."""
    out = loss(batch)
    (out["loss_actor"] + out["loss_qvalue"] + out["loss_alpha"]).sum().backward()
    optimizer.step()
    optimizer.zero_grad(set_to_none=True)
    target.step()


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--updates", type=int, default=300, help="per loop per block")
    p.add_argument("--blocks", type=int, default=3)
    args = p.parse_args(argv)
    env = make_env({"name": "metaworld", "task": "door-open", "max_episode_steps": 500}, seed=0)
    dims = env_dims(env)
    n, g = 50_000, torch.Generator().manual_seed(0)
    obs = torch.randn(n, 39, generator=g)
    data = TensorDict({"observation": obs, "action": torch.rand(n, 4, generator=g) * 2 - 1,
                       "next": {"observation": obs + 0.01, "reward": torch.randn(n, 1, generator=g),
                                "done": torch.zeros(n, 1, dtype=torch.bool),
                                "terminated": torch.zeros(n, 1, dtype=torch.bool)}}, [n])
    pref = PreferenceReward(RewardEnsemble(39, 4, num_members=5, seed=0), mode="eager")
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(n), batch_size=256)
    rb.extend(pref.add_placeholder(data))
    pref.relabel(rb)  # once, as after a reward update; not timed
    ours, plain = build(env, dims, "pref_reward"), build(env, dims, "reward")
    for loop in (ours, plain):  # warm up
        for _ in range(10):
            (_sac_update if loop is ours else plain_update)(*loop, rb.sample())
    t = {"ours": 0.0, "plain": 0.0}
    for _ in range(args.blocks):
        for name, loop, step in (("ours", ours, _sac_update), ("plain", plain, plain_update)):
            start = time.perf_counter()
            for _ in range(args.updates):
                step(*loop, rb.sample())
            t[name] += time.perf_counter() - start
    total = args.updates * args.blocks
    print(f"door-open dims, batch 256, 2x256 networks, {total} updates per loop in {args.blocks} alternating blocks")
    print(f"plain TorchRL SAC loop : {total / t['plain']:6.1f} updates/s")
    print(f"our trainer's update   : {total / t['ours']:6.1f} updates/s  = "
          f"{t['plain'] / t['ours']:.2f}x the plain loop")


if __name__ == "__main__":
    main()
