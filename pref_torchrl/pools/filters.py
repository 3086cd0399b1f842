"""Which segments of a pool to keep: the upper returns (:func:`keep_upper_returns`), at most so many per
return bin (:func:`balance_pool`)."""
from __future__ import annotations

import torch
from tensordict import TensorDictBase

from .splits import _return_bins, true_returns

__all__ = ["balance_pool", "keep_upper_returns"]


def keep_upper_returns(pool: TensorDictBase, quantile: float) -> TensorDictBase:
    """The segments whose true return is at least the ``quantile`` quantile of the pool's (0: all of them).

    A pool of the better behaviour only: the ranking a policy's improvements depend on, without the
    gap between flailing and skill that any model (even an untrained one) finds at once.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from pref_torchrl.pools import keep_upper_returns
        >>> pool = TensorDict({"next": {"reward": torch.arange(10.0).view(10, 1, 1)}}, [10, 1])
        >>> keep_upper_returns(pool, 0.5)["next", "reward"].flatten().tolist()
        [5.0, 6.0, 7.0, 8.0, 9.0]
    """
    if not 0.0 <= quantile < 1.0:
        raise ValueError(f"quantile must be in [0, 1), got {quantile}")
    if quantile == 0:
        return pool
    returns = true_returns(pool)
    return pool[returns >= torch.quantile(returns, float(quantile))]


def balance_pool(pool: TensorDictBase, num_bins: int = 10, max_per_bin: int | None = None,
                 seed: int = 0) -> TensorDictBase:
    """Keeps at most ``max_per_bin`` segments per equal-width bin of true return.

    Rollout pools pile up at the extremes (CartPole: "balanced all 50 steps" and "already
    fell"); pairs drawn from such a pool are mostly exact ties, which say nothing about the
    ranking in between. Capping each bin keeps every return level present without letting
    one level dominate. ``max_per_bin=None`` returns the pool unchanged. Segment ids are kept.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from pref_torchrl.pools import balance_pool
        >>> r = torch.cat([torch.zeros(90), torch.linspace(0.1, 1, 10)]).view(100, 1, 1)
        >>> pool = TensorDict({"next": {"reward": r}}, batch_size=[100, 1])
        >>> balance_pool(pool, num_bins=10, max_per_bin=5).batch_size
        torch.Size([15, 1])
    """
    if max_per_bin is None:
        return pool
    if max_per_bin < 1 or num_bins < 1:
        raise ValueError(f"max_per_bin and num_bins must be >= 1, got {max_per_bin} and {num_bins}")
    bins = _return_bins(true_returns(pool), num_bins)
    gen = torch.Generator().manual_seed(seed)
    keep = []
    for b in range(num_bins):
        members = (bins == b).nonzero().squeeze(-1)
        keep.append(members[torch.randperm(members.numel(), generator=gen)[:max_per_bin]])
    return pool[torch.sort(torch.cat(keep)).values]
