"""A 2-D navigation segment pool: the thesis's integration-test task (reward = -||s - goal||).

Small, fast and with a known reward, so every piece of reward learning can be checked on
it without a simulator.
"""
from __future__ import annotations

import torch
from tensordict import TensorDict

__all__ = ["make_navigation_pool", "make_pair_dataset"]


def make_navigation_pool(
    num_segments: int = 400,
    horizon: int = 20,
    goal: tuple[float, float] = (0.5, 0.5),
    step_size: float = 0.1,
    seed: int = 0,
) -> TensorDict:
    """Segments of point-mass walks in [-1, 1]^2 by policies of varied skill.

    Each segment starts at a uniform random state and follows a policy that moves
    towards the goal with a skill in [-1, 1] (1: straight at it, -1: straight away) plus
    noise, so segment returns spread widely. The true per-step reward is
    ``-||s_t + a_t - goal||`` (the distance after the move), a function of (s, a).

    Returns:
        TensorDict ``[num_segments, horizon]`` with ``observation`` and ``action`` (2-D),
        ``("next", "observation")``, ``("next", "reward")`` ``[..., 1]`` and ``segment_id``.

    Examples:
        >>> from pref_torchrl.pools import make_navigation_pool
        >>> pool = make_navigation_pool(num_segments=8, horizon=5)
        >>> pool.batch_size, pool["next", "reward"].shape
        (torch.Size([8, 5]), torch.Size([8, 5, 1]))
    """
    if num_segments < 2 or horizon < 1:
        raise ValueError(f"need num_segments >= 2 and horizon >= 1, got {num_segments}, {horizon}")
    gen = torch.Generator().manual_seed(seed)
    g = torch.tensor(goal, dtype=torch.float32)
    state = torch.rand(num_segments, 2, generator=gen) * 2 - 1
    skill = torch.rand(num_segments, 1, generator=gen) * 2 - 1
    noise_level = torch.rand(num_segments, 1, generator=gen)
    obs, act, nxt, rew = [], [], [], []
    for _ in range(horizon):
        to_goal = g - state
        direction = to_goal / to_goal.norm(dim=-1, keepdim=True).clamp_min(1e-6)
        a = skill * direction + noise_level * torch.randn(num_segments, 2, generator=gen)
        a = step_size * a.clamp(-1, 1)
        new_state = (state + a).clamp(-1, 1)
        obs.append(state), act.append(a), nxt.append(new_state)
        rew.append(-(state + a - g).norm(dim=-1, keepdim=True))
        state = new_state
    ids = torch.arange(num_segments).unsqueeze(1).expand(num_segments, horizon)
    return TensorDict(
        {
            "observation": torch.stack(obs, 1),
            "action": torch.stack(act, 1),
            "next": {"observation": torch.stack(nxt, 1), "reward": torch.stack(rew, 1)},
            "segment_id": ids.clone(),
            "episode": ids.clone(),  # every segment is a walk of its own: the episode split holds out whole walks
        },
        batch_size=[num_segments, horizon],
    )


def make_pair_dataset(
    num_pairs: int = 1000,
    horizon: int = 5,
    observation_dim: int = 2,
    far_fraction: float = 0.15,
    goal: float = 0.3,
    seed: int = 0,
) -> tuple[TensorDict, TensorDict]:
    """Synthetic preference set: ``num_pairs`` pairs of fresh segments with true labels.

    Segment centres are drawn from N(0, 0.5^2) ("core"), or with probability
    ``far_fraction`` from N(0, 2.5^2) ("far": sparsely covered, where an ensemble should be
    unsure); each segment jitters around its centre. True per-step reward:
    ``-||s - goal||``. Pair ``p`` compares segments ``2p`` and ``2p + 1``.

    Returns:
        ``(segments [2 * num_pairs, horizon], pairs [num_pairs])``; pairs hold ``seg_0``,
        ``seg_1``, the rational ``label`` (1 if seg_1 has the larger true return) and both
        true returns ``return_0`` / ``return_1``.

    Examples:
        >>> from pref_torchrl.pools import make_pair_dataset
        >>> segs, pairs = make_pair_dataset(num_pairs=4, horizon=3)
        >>> segs.batch_size, pairs.batch_size
        (torch.Size([8, 3]), torch.Size([4]))
    """
    if num_pairs < 1 or horizon < 1:
        raise ValueError(f"need num_pairs >= 1 and horizon >= 1, got {num_pairs}, {horizon}")
    gen = torch.Generator().manual_seed(seed)
    n = 2 * num_pairs
    far = (torch.rand(n, generator=gen) < far_fraction).float().view(n, 1, 1)
    scale = 0.5 + 2.0 * far
    obs = torch.randn(n, 1, observation_dim, generator=gen) * scale
    obs = obs + 0.05 * torch.randn(n, horizon, observation_dim, generator=gen)
    reward = -(obs - goal).norm(dim=-1, keepdim=True)
    ids = torch.arange(n).unsqueeze(1).expand(n, horizon)
    segments = TensorDict(
        {"observation": obs, "action": torch.zeros(n, horizon, 1), "next": {"reward": reward},
         "segment_id": ids.clone()},
        batch_size=[n, horizon],
    )
    ret = reward.squeeze(-1).sum(-1)
    i, j = torch.arange(0, n, 2), torch.arange(1, n, 2)
    pairs = TensorDict(
        {"seg_0": i, "seg_1": j, "label": (ret[j] > ret[i]).float(), "return_0": ret[i], "return_1": ret[j]},
        batch_size=[num_pairs],
    )
    return segments, pairs
