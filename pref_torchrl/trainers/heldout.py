"""Held-out evaluation segments from an env: rollouts of a spread of behaviours.

The learned reward is scored by Spearman rho against the true reward on segments that
never reach the teacher. Their returns must spread: for CartPole a balancing controller
with several noise levels (from "balances" to "falls at once"), for other envs random
actions (issue 4 brings MetaWorld's scripted policies).
"""
from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase

from ..envs.pools import stratified_split, true_returns

__all__ = ["make_heldout_segments", "cartpole_controller"]


def cartpole_controller(noise: float, generator: torch.Generator, discrete: bool):
    """A policy for CartPole: push toward the pole's lean (theta + 0.5 theta_dot), with
    probability ``noise`` a random action instead."""

    def policy(td: TensorDictBase) -> TensorDictBase:
        obs = td.get("observation")
        push_right = (obs[..., 2] + 0.5 * obs[..., 3]) > 0
        rand = torch.rand(push_right.shape, generator=generator) < noise
        coin = torch.rand(push_right.shape, generator=generator) < 0.5
        right = torch.where(rand, coin, push_right)
        if discrete:
            td.set("action", torch.nn.functional.one_hot(right.long(), 2))
        else:
            td.set("action", (right.float() * 2 - 1).unsqueeze(-1))
        return td

    return policy


def make_heldout_segments(env, env_name: str, *, num_segments: int = 200, segment_length: int = 50,
                          episodes: int = 12, max_steps: int = 200, seed: int = 0) -> TensorDict:
    """Rolls out ``episodes`` episodes of varied behaviour in ``env``, cuts them into segments of
    ``segment_length`` steps, and keeps ``num_segments`` of them spread evenly over the
    true-return range (ids are negative so they never clash with buffer step ids).

    Examples:
        >>> from pref_torchrl.envs import make_env
        >>> from pref_torchrl.trainers.heldout import make_heldout_segments
        >>> env = make_env({"name": "cartpole", "horizon": 40})
        >>> segs = make_heldout_segments(env, "cartpole", num_segments=8, segment_length=10, episodes=4,
        ...                              max_steps=40)
        >>> segs.batch_size
        torch.Size([8, 10])
    """
    from ..envs import env_dims

    gen = torch.Generator().manual_seed(seed)
    discrete = env_dims(env)["discrete"]
    pieces = []
    env.set_seed(seed)
    for ep in range(episodes):
        if env_name == "cartpole":
            noise = ep / max(1, episodes - 1)  # 0 (balances) ... 1 (random)
            policy = cartpole_controller(noise, gen, discrete)
            rollout = env.rollout(max_steps, policy, break_when_any_done=False)
        else:
            rollout = env.rollout(max_steps, break_when_any_done=False)  # random actions
        steps = rollout.batch_size[0] // segment_length * segment_length
        if steps:
            pieces.append(rollout[:steps].reshape(-1, segment_length))
    segments = torch.cat(pieces)
    keep = {k for k in ("observation", "action", ("next", "reward"), ("next", "observation"))}
    segments = segments.select(*keep)
    if segments.batch_size[0] > num_segments:
        _, idx = stratified_split(true_returns(segments), eval_size=num_segments, seed=seed)
        segments = segments[idx]
    n = segments.batch_size[0]
    segments.set("segment_id", (-1 - torch.arange(n)).unsqueeze(1).expand(n, segment_length).clone())
    return segments.to_tensordict() if not isinstance(segments, TensorDict) else segments
