"""The behaviour a made pool's episodes are rolled out with: policies ``td -> td`` for ``env.rollout``
(CartPole's balancing controller, Pendulum's swing-up, MetaWorld's scripted experts, random actions).
"""
from __future__ import annotations

import torch
from tensordict import TensorDictBase

__all__ = [
    "cartpole_controller",
    "metaworld_expert_controller",
    "random_controller",
    "scripted_expert",
    "swing_up_controller",
]


def cartpole_controller(noise: float, generator: torch.Generator, discrete: bool = True):
    """CartPole policy: push toward the pole's lean (theta + 0.5 theta_dot); with probability
    ``noise`` a uniformly random action instead (0: balances, 1: random)."""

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


def random_controller(action_spec, generator: torch.Generator):
    """Uniform random actions in a bounded (Box) ``action_spec``, drawn from ``generator``."""
    low, high = action_spec.space.low, action_spec.space.high

    def policy(td: TensorDictBase) -> TensorDictBase:
        u = torch.rand(low.shape, generator=generator)
        td.set("action", (low + u * (high - low)).to(action_spec.dtype))
        return td

    return policy


def scripted_expert(task: str):
    """The scripted expert of a MetaWorld v3 task (``metaworld.policies``: ``get_action(obs)``)."""
    from metaworld import policies  # lazy: pulls in mujoco

    from ..envs.metaworld import normalize_task_name

    words = normalize_task_name(task).removesuffix("-v3").split("-")
    name = "Sawyer" + "".join(w.capitalize() for w in words) + "V3Policy"
    if name == "SawyerPegInsertSideV3Policy":  # the one task whose policy is named apart
        name = "SawyerPegInsertionSideV3Policy"
    if not hasattr(policies, name):
        raise ValueError(f"metaworld.policies has no scripted expert {name!r} for task {task!r}")
    return getattr(policies, name)()


def metaworld_expert_controller(task: str, noise: float, generator: torch.Generator, action_std: float = 0.1):
    """MetaWorld policy: the task's scripted expert (``metaworld.policies``) plus Gaussian
    noise ``action_std``; with probability ``noise`` per step a uniform random action
    instead (0: the expert solves the task, 1: random flailing). Actions are clipped to [-1, 1]."""
    import numpy as np

    expert = scripted_expert(task)

    def policy(td: TensorDictBase) -> TensorDictBase:
        obs = td.get("observation").double().numpy()
        action = torch.as_tensor(np.asarray(expert.get_action(obs)), dtype=torch.float32)
        action = action + action_std * torch.randn(action.shape, generator=generator)
        if torch.rand((), generator=generator) < noise:
            action = torch.rand(action.shape, generator=generator) * 2 - 1
        td.set("action", action.clamp(-1, 1))
        return td

    return policy


def swing_up_controller(noise: float, generator: torch.Generator):
    """Energy pumping far from the top, PD balancing near it; a random torque with probability ``noise``.

    A policy (TensorDict in, TensorDict out with ``action``) for ``env.rollout``: the pools' episodes
    and the trainer's held-out segments on ``env=pendulum`` (noise 0: swings up and balances; 1: random).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from pref_torchrl.pools import swing_up_controller
        >>> policy = swing_up_controller(noise=0.0, generator=torch.Generator().manual_seed(0))
        >>> td = policy(TensorDict({"observation": torch.tensor([1.0, 0.0, 0.0])}))  # upright, at rest
        >>> td["action"]
        tensor([-0.])
    """
    from ..envs.pendulum import MAX_TORQUE, swing_up_torque

    def policy(td: TensorDictBase) -> TensorDictBase:
        torque = swing_up_torque(td.get("observation"))
        if torch.rand((), generator=generator) < noise:
            torque = torch.rand((), generator=generator) * 2 * MAX_TORQUE - MAX_TORQUE
        td.set("action", torque.clamp(-MAX_TORQUE, MAX_TORQUE).reshape(1))
        return td

    return policy
