from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict


def make_segments(n: int, horizon: int = 5, obs_dim: int = 3, act_dim: int = 2, seed: int = 0,
                  first_id: int = 0) -> TensorDict:
    """Random segments [n, horizon] with ids, and a true reward = first observation coordinate."""
    g = torch.Generator().manual_seed(seed)
    obs = torch.randn(n, horizon, obs_dim, generator=g)
    ids = torch.arange(first_id, first_id + n).unsqueeze(1).expand(n, horizon)
    return TensorDict(
        {"observation": obs, "action": torch.randn(n, horizon, act_dim, generator=g),
         "next": {"reward": obs[..., :1].clone()}, "segment_id": ids.clone()},
        batch_size=[n, horizon],
    )


@pytest.fixture
def segments():
    return make_segments(12)
