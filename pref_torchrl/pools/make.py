"""Made pools: episodes of a controller at noise levels 0..1 in CartPole, MetaWorld or Pendulum, cut into
windows (:func:`~pref_torchrl.pools.rollout.rollout_segments`); not yet balanced."""
from __future__ import annotations

import torch
from tensordict import TensorDictBase

from .controllers import cartpole_controller, metaworld_expert_controller, random_controller, swing_up_controller
from .rollout import rollout_segments

__all__ = ["make_cartpole_pool", "make_metaworld_pool", "make_pendulum_pool"]


def make_cartpole_pool(episodes: int = 40, horizon: int = 200, segment_length: int = 50, stride: int = 10,
                       seed: int = 0) -> TensorDictBase:
    """Segments of the fixed-horizon CartPole from a balancing controller at noise levels 0..1.

    Episode ``e`` uses noise ``e / (episodes - 1)``, so returns run from "balanced the whole
    segment" to "fell at once": the spread a reward model must rank.

    Examples:
        >>> from pref_torchrl.pools import make_cartpole_pool
        >>> pool = make_cartpole_pool(episodes=3, horizon=40, segment_length=10, stride=5)
        >>> pool.batch_size
        torch.Size([21, 10])
    """
    from ..envs.make import make_env

    env = make_env({"name": "cartpole", "horizon": horizon}, seed=seed)
    gen = torch.Generator().manual_seed(seed)
    controllers = [cartpole_controller(e / max(1, episodes - 1), gen) for e in range(episodes)]
    return rollout_segments(env, controllers, max_steps=horizon, segment_length=segment_length, stride=stride)


def make_metaworld_pool(task: str = "door-open-v3", episodes: int = 40, horizon: int = 150,
                        segment_length: int = 50, stride: int = 10, random_episodes: int = 4,
                        seed: int = 0) -> TensorDictBase:
    """Segments of a MetaWorld task from its scripted expert at noise levels 0..1 plus random actions.

    Episode ``e < episodes`` uses :func:`metaworld_expert_controller` with noise
    ``e / (episodes - 1)``; ``random_episodes`` more take uniform random actions. Each
    episode starts from one of the task's goal variations (MetaWorld draws one per reset).
    The true reward is MetaWorld's dense v3 reward (0-10 per step).

    Examples:
        >>> from pref_torchrl.pools import make_metaworld_pool
        >>> pool = make_metaworld_pool("drawer-open", episodes=2, horizon=20, segment_length=10,
        ...                            random_episodes=1)
        >>> pool.batch_size, pool["observation"].shape[-1]
        (torch.Size([6, 10]), 39)
    """
    from ..envs.make import make_env

    if episodes < 1 or random_episodes < 0:
        raise ValueError(f"need episodes >= 1 and random_episodes >= 0, got {episodes} and {random_episodes}")
    env = make_env({"name": "metaworld", "task": task, "max_episode_steps": horizon}, seed=seed)
    gen = torch.Generator().manual_seed(seed)
    controllers = [metaworld_expert_controller(task, e / max(1, episodes - 1), gen) for e in range(episodes)]
    # seeded random actions: env.rollout(policy=None) draws from torch's global RNG, so the pool
    # would depend on whatever ran before it (a benchmark run seeds it with its own seed)
    controllers += [random_controller(env.action_spec, gen)] * random_episodes
    return rollout_segments(env, controllers, max_steps=horizon, segment_length=segment_length, stride=stride)


def make_pendulum_pool(episodes: int = 100, horizon: int = 200, segment_length: int = 50, stride: int = 5,
                       max_noise: float = 0.25, seed: int = 0) -> TensorDictBase:
    """Segments of ``episodes`` Pendulum-v1 episodes under :func:`swing_up_controller` (episode e: noise
    ``max_noise * e / (episodes - 1)``), cut by ``rollout_segments``; not yet balanced."""
    from torchrl.envs import DoubleToFloat, GymEnv, TransformedEnv

    env = TransformedEnv(GymEnv("Pendulum-v1"), DoubleToFloat())
    env.set_seed(seed)
    gen = torch.Generator().manual_seed(seed)
    controllers = [swing_up_controller(max_noise * e / max(1, episodes - 1), gen) for e in range(episodes)]
    return rollout_segments(env, controllers, max_steps=horizon, segment_length=segment_length, stride=stride)
