"""Helpers for fixed segment pools: true returns and a return-stratified held-out split."""
from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey

__all__ = ["true_returns", "stratified_split"]


def true_returns(segments: TensorDictBase, reward_key: NestedKey = ("next", "reward")) -> torch.Tensor:
    """Ground-truth segment returns ``[B]`` of a segment batch ``[B, H]``."""
    r = segments.get(reward_key)
    if r.ndim == segments.batch_dims + 1:
        r = r.squeeze(-1)
    return r.sum(-1)


def stratified_split(returns: torch.Tensor, eval_size: int, num_bins: int = 10,
                     seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    """Splits indices into (train, eval) with eval spread evenly over the return range.

    The return range is cut into ``num_bins`` equal-width bins and the eval set takes the
    same number of segments from each (all of a bin when it holds fewer). Without this,
    ties or a crowd at one return value dominate Spearman rho.

    Examples:
        >>> import torch
        >>> from pref_torchrl.envs.pools import stratified_split
        >>> train, ev = stratified_split(torch.arange(100.0), eval_size=20, num_bins=4)
        >>> len(train), len(ev)
        (80, 20)
    """
    n = returns.numel()
    if not 0 < eval_size < n:
        raise ValueError(f"eval_size must be in [1, {n - 1}], got {eval_size}")
    if num_bins < 1:
        raise ValueError(f"num_bins must be >= 1, got {num_bins}")
    gen = torch.Generator().manual_seed(seed)
    lo, hi = returns.min(), returns.max()
    bins = ((returns - lo) / (hi - lo).clamp_min(1e-12) * num_bins).long().clamp_max(num_bins - 1)
    per_bin = eval_size // num_bins
    chosen: list[torch.Tensor] = []
    for b in range(num_bins):
        members = (bins == b).nonzero().squeeze(-1)
        members = members[torch.randperm(members.numel(), generator=gen)]
        chosen.append(members[:per_bin])
    picked = torch.cat(chosen)
    # top up from the rest (uniformly) when bins were short or eval_size % num_bins != 0
    rest = torch.ones(n, dtype=torch.bool)
    rest[picked] = False
    spare = rest.nonzero().squeeze(-1)
    spare = spare[torch.randperm(spare.numel(), generator=gen)][: eval_size - picked.numel()]
    eval_idx = torch.sort(torch.cat([picked, spare])).values
    mask = torch.ones(n, dtype=torch.bool)
    mask[eval_idx] = False
    return mask.nonzero().squeeze(-1), eval_idx
