"""Held-out evaluation segments from an env: rollouts of a spread of behaviours.

The learned reward is scored by Spearman rho against the true reward on segments that
never reach the teacher. Their returns must spread: for CartPole a balancing controller
with several noise levels (from "balances" to "falls at once"), for Pendulum the swing-up
controller likewise (from "swings up and balances" to random torques), for other envs random
actions.
"""
from __future__ import annotations

import torch
from tensordict import TensorDict

from ..pools.controllers import cartpole_controller
from ..pools.rollout import rollout_segments
from ..pools.splits import stratified_split, true_returns

__all__ = ["make_heldout_segments"]


def make_heldout_segments(env, env_name: str, *, num_segments: int | None = None, segment_length: int = 50,
                          episodes: int = 12, max_steps: int = 200, seed: int = 0) -> TensorDict:
    """Rolls out ``episodes`` episodes of varied behaviour in ``env``, cuts them into segments of
    ``segment_length`` steps, and keeps ``num_segments`` of them (all of them: ``None``) spread evenly over the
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
    env.set_seed(seed)
    if env_name == "cartpole":  # noise 0 (balances) ... 1 (random)
        discrete = env_dims(env)["discrete"]
        policies = [cartpole_controller(ep / max(1, episodes - 1), gen, discrete) for ep in range(episodes)]
    elif env_name == "pendulum":  # noise 0 (swings up, balances) ... 1 (random torques)
        from ..pools.controllers import swing_up_controller

        policies = [swing_up_controller(ep / max(1, episodes - 1), gen) for ep in range(episodes)]
    else:
        policies = [None] * episodes  # random actions
    segments = rollout_segments(env, policies, max_steps=max_steps, segment_length=segment_length)
    if num_segments is not None and segments.batch_size[0] > num_segments:
        # a spread subset; the rest is not a candidate pool, so a bin may give all it has
        _, idx = stratified_split(true_returns(segments), eval_size=num_segments, seed=seed, max_share=1.0)
        segments = segments[idx]
    n = segments.batch_size[0]
    segments.set("segment_id", (-1 - torch.arange(n)).unsqueeze(1).expand(n, segment_length).clone())
    return segments.to_tensordict() if not isinstance(segments, TensorDict) else segments
