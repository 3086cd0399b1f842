"""The held-out set of a segment pool: true returns, the return-stratified and episode splits, and the
benchmark's held-out split (:func:`split_pool`) with its check (:func:`check_benchmark_pool`)."""
from __future__ import annotations

import logging
from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey

__all__ = [
    "EVAL_SPLITS",
    "HeldOutSplit",
    "check_benchmark_pool",
    "episode_split",
    "pool_episodes",
    "shared_steps",
    "split_pool",
    "stratified_split",
    "true_returns",
]

EVAL_SPLITS = ("episode", "window")

logger = logging.getLogger(__name__)


def true_returns(segments: TensorDictBase, reward_key: NestedKey = ("next", "reward")) -> torch.Tensor:
    """Ground-truth segment returns ``[B]`` of a segment batch ``[B, H]``."""
    r = segments.get(reward_key)
    if r.ndim == segments.batch_dims + 1:
        r = r.squeeze(-1)
    return r.sum(-1)


def _return_bins(returns: torch.Tensor, num_bins: int) -> torch.Tensor:
    """The equal-width bin (0 .. num_bins - 1) of each return over the returns' range."""
    lo, hi = returns.min(), returns.max()
    return ((returns - lo) / (hi - lo).clamp_min(1e-12) * num_bins).long().clamp_max(num_bins - 1)


def stratified_split(returns: torch.Tensor, eval_size: int, num_bins: int = 10, seed: int = 0,
                     max_share: float = 0.5) -> tuple[torch.Tensor, torch.Tensor]:
    """Splits indices into (train, eval) with eval spread evenly over the return range.

    The return range is cut into ``num_bins`` equal-width bins and the eval set takes the
    same number of segments from each. Without this, ties or a crowd at one return value
    dominate Spearman rho. No bin gives more than ``max_share`` of its segments to the eval
    set (rounded down), so every return level the eval set ranks also has candidates a
    method can ask about; where thin bins fall short of their share, the rest is drawn
    uniformly from what the other bins keep above that share. ``max_share=1`` only picks an
    evenly spread subset (the rest is not used as candidates).

    Examples:
        >>> import torch
        >>> from pref_torchrl.pools import stratified_split
        >>> train, ev = stratified_split(torch.arange(100.0), eval_size=20, num_bins=4)
        >>> len(train), len(ev)
        (80, 20)
        >>> r = torch.cat([torch.zeros(40), torch.full((3,), 5.0), torch.full((40,), 9.0)])
        >>> train, ev = stratified_split(r, eval_size=20, num_bins=10)
        >>> int((r[ev] == 5).sum()), int((r[train] == 5).sum())   # the thin middle keeps 2 of 3 candidates
        (1, 2)
    """
    n = returns.numel()
    if not 0 < eval_size < n:
        raise ValueError(f"eval_size must be in [1, {n - 1}], got {eval_size}")
    if num_bins < 1:
        raise ValueError(f"num_bins must be >= 1, got {num_bins}")
    if not 0.0 < max_share <= 1.0:
        raise ValueError(f"max_share must be in (0, 1], got {max_share}")
    gen = torch.Generator().manual_seed(seed)
    bins = _return_bins(returns, num_bins)
    per_bin = eval_size // num_bins
    chosen: list[torch.Tensor] = []
    spare: list[torch.Tensor] = []  # beyond each bin's share: what a top-up may take
    for b in range(num_bins):
        members = (bins == b).nonzero().squeeze(-1)
        members = members[torch.randperm(members.numel(), generator=gen)]
        cap = int(members.numel() * max_share)
        take = min(per_bin, cap)
        chosen.append(members[:take])
        spare.append(members[take:cap])
    picked = torch.cat(chosen)
    spare_idx = torch.cat(spare)
    missing = eval_size - picked.numel()
    if missing > spare_idx.numel():
        raise ValueError(f"eval_size={eval_size} needs more than max_share={max_share} of the pool's {n} segments "
                         f"in its return bins; use a smaller eval_size or a larger pool")
    spare_idx = spare_idx[torch.randperm(spare_idx.numel(), generator=gen)][:missing]
    eval_idx = torch.sort(torch.cat([picked, spare_idx])).values
    mask = torch.ones(n, dtype=torch.bool)
    mask[eval_idx] = False
    return mask.nonzero().squeeze(-1), eval_idx


def pool_episodes(pool: TensorDictBase) -> torch.Tensor | None:
    """The episode of each segment ``[N]`` (the pool's ``episode`` entry), or ``None`` if it records none."""
    if "episode" not in pool.keys():
        return None
    ep = pool.get("episode")
    return ep[:, 0] if ep.ndim > 1 else ep


def episode_split(returns: torch.Tensor, episodes: torch.Tensor, eval_size: int, num_bins: int = 10,
                  seed: int = 0, eval_share: float | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """Splits segment indices into (train, eval) by whole episodes: no held-out step is ever a candidate.

    Windows cut from one episode share steps, so a held-out segment beside a candidate of the
    same episode is partly a segment the teacher answered about. Here the episodes are sorted by
    their mean segment return and cut into consecutive blocks of ``round(1 / eval_share)``; one
    episode of each block, drawn at random, is held out, so the held-out episodes spread over
    the range of skill like the rest. The eval set is ``eval_size`` segments of the held-out
    episodes spread evenly over the return range (:func:`stratified_split` with
    ``max_share=1``); the held-out episodes' other segments are neither evaluated nor ever
    candidates. The train set is every segment of the other episodes.

    Args:
        returns: true segment returns ``[N]``.
        episodes: the episode of each segment ``[N]`` (:func:`pool_episodes`).
        eval_size / num_bins / seed: as in :func:`stratified_split`.
        eval_share: the share of episodes held out; ``None``: a third, or half where a third of the
            episodes holds fewer than ``eval_size`` segments (a pool of one segment per episode).

    Raises:
        ValueError: fewer than 2 episodes, or held-out episodes with fewer than ``eval_size`` segments.

    Examples:
        >>> import torch
        >>> from pref_torchrl.pools import episode_split
        >>> episodes = torch.arange(30).repeat_interleave(10)        # 30 episodes of 10 segments
        >>> returns = episodes.float() + torch.rand(300)
        >>> train, ev = episode_split(returns, episodes, eval_size=50)
        >>> len(ev), set(episodes[ev].tolist()) & set(episodes[train].tolist())
        (50, set())
    """
    if returns.shape != episodes.shape:
        raise ValueError(f"returns and episodes differ in shape: {tuple(returns.shape)} vs {tuple(episodes.shape)}")
    if eval_share is not None and not 0.0 < eval_share < 1.0:
        raise ValueError(f"eval_share must be in (0, 1), got {eval_share}")
    names, of_segment = torch.unique(episodes, return_inverse=True)
    if names.numel() < 2:
        raise ValueError(f"an episode split needs at least 2 episodes; the pool's segments come from {names.numel()}")
    mean = torch.zeros(names.numel()).index_add_(0, of_segment, returns.float()) / torch.bincount(of_segment)
    order = torch.argsort(mean)
    for share in ([eval_share] if eval_share is not None else [1 / 3, 1 / 2]):
        gen = torch.Generator().manual_seed(seed)
        block = max(2, round(1 / share))
        held = [order[s:s + block][torch.randint(order[s:s + block].numel(), (1,), generator=gen)]
                for s in range(0, order.numel(), block)]
        held_out = torch.zeros(names.numel(), dtype=torch.bool)
        held_out[torch.cat(held)] = True
        in_held = held_out[of_segment]
        held_idx = in_held.nonzero().squeeze(-1)
        if held_idx.numel() >= eval_size:
            break
    if held_idx.numel() < eval_size:
        raise ValueError(f"the {int(held_out.sum())} held-out episodes hold {held_idx.numel()} segments, fewer than "
                         f"eval_size={eval_size}; use a smaller eval_size or a pool with more episodes")
    if held_idx.numel() > eval_size:
        _, pick = stratified_split(returns[held_idx], eval_size, num_bins, seed=seed, max_share=1.0)
        held_idx = held_idx[pick]
    return (~in_held).nonzero().squeeze(-1), torch.sort(held_idx).values


def shared_steps(pool: TensorDictBase, train_idx: torch.Tensor, eval_idx: torch.Tensor) -> tuple[int, int]:
    """(distinct held-out steps that are also a step of some training segment, distinct held-out steps).

    A step is (episode, episode step) where the pool records ``episode`` and ``start_step`` (made
    pools do): windows of one episode share those. Otherwise a step is its (observation, action)
    row, which two windows of one episode share and two different steps of a continuous-state env
    practically never do (except identical states, e.g. the same start of two MetaWorld episodes).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from pref_torchrl.pools import shared_steps
        >>> obs = torch.arange(12.0).view(1, 12, 1)
        >>> windows = torch.stack([obs[0, s:s + 4] for s in (0, 2, 8)])   # windows 0 and 1 overlap
        >>> pool = TensorDict({"observation": windows, "action": torch.zeros(3, 4, 1)}, [3, 4])
        >>> first = torch.tensor([0])
        >>> shared_steps(pool, first, torch.tensor([1])), shared_steps(pool, first, torch.tensor([2]))
        ((2, 4), (0, 4))
        >>> pool["episode"] = torch.zeros(3, 4, dtype=torch.long)
        >>> pool["start_step"] = torch.tensor([0, 2, 8]).unsqueeze(1).expand(3, 4)
        >>> shared_steps(pool, first, torch.tensor([1]))   # the same, from the steps' records
        (2, 4)
    """
    keys = set(pool.keys())
    by_record = "episode" in keys and "start_step" in keys

    def rows(idx):
        seg = pool[idx]
        if by_record:
            h = seg.batch_size[1]
            step = seg.get("start_step")[:, :1] + torch.arange(h)
            x = torch.stack([seg.get("episode").long(), step.long()], -1)
        else:
            x = torch.cat([seg.get("observation").float(), seg.get("action").float()], -1)
        return torch.unique(x.reshape(-1, x.shape[-1]), dim=0)

    held, train = rows(eval_idx), rows(train_idx)
    _, inverse, counts = torch.unique(torch.cat([held, train]), dim=0, return_inverse=True, return_counts=True)
    return int((counts[inverse[: held.shape[0]]] > 1).sum()), int(held.shape[0])


@dataclass
class HeldOutSplit:
    """Which segments of a pool are candidates (``train``) and which are held out (``eval``), and how.

    Attributes:
        train / eval: segment indices into the pool.
        split: the split made, ``"episode"`` or ``"window"``; ``requested``: the one asked for
            (they differ when a pool records no episodes).
        shared_steps: distinct held-out steps that are also steps of a candidate
            (:func:`shared_steps`; 0 under the episode split);
            ``heldout_steps``: distinct held-out steps.
    """

    train: torch.Tensor
    eval: torch.Tensor
    split: str
    requested: str
    shared_steps: int
    heldout_steps: int

    def __iter__(self):  # ``train, ev = check_benchmark_pool(...)``, as before the split had a record
        return iter((self.train, self.eval))

    def summary(self) -> dict:
        """The split as summary.json records it."""
        return {"split": self.split, "split_requested": self.requested, "shared_steps": self.shared_steps,
                "heldout_steps": self.heldout_steps, "candidates": int(self.train.numel())}


def split_pool(pool: TensorDictBase, *, eval_size: int, eval_bins: int = 10, seed: int = 0,
               split: str = "episode", name: str | None = None) -> HeldOutSplit:
    """The held-out split of a benchmark pool, with the number of held-out steps it shares with candidates.

    ``split="episode"`` holds out whole episodes (:func:`episode_split`),
    so no held-out step is ever a candidate; a pool that records no ``episode`` entry (one made
    before pools recorded them, or a user's own) falls back to ``"window"``, with a warning.
    ``"window"`` holds out any windows, stratified by return (:func:`stratified_split`;
    at most half of each return bin), the protocol before the episode split.

    Examples:
        >>> from pref_torchrl.envs import make_env
        >>> from pref_torchrl.pools import make_graded_pool, split_pool
        >>> pool = make_graded_pool("cartpole", episodes=12, horizon=60, segment_length=20, stride=5)
        >>> s = split_pool(pool, eval_size=20, split="episode")
        >>> s.split, s.shared_steps, s.heldout_steps > 0
        ('episode', 0, True)
        >>> split_pool(pool, eval_size=20, split="window").shared_steps > 0
        True
    """
    if split not in EVAL_SPLITS:
        raise ValueError(f"eval_split={split!r} is not allowed: one of {list(EVAL_SPLITS)}")
    returns = true_returns(pool)
    episodes = pool_episodes(pool)
    made = split
    if split == "episode" and episodes is None:
        made = "window"
        logger.warning("%s records no episodes (no 'episode' entry): the held-out set falls back to the window "
                       "split, whose segments share steps with candidates of the same episodes (remake the pool "
                       "to split by episode)", "the pool" if name is None else f"pool {name}")
    if made == "episode":
        train_idx, eval_idx = episode_split(returns, episodes, eval_size, eval_bins, seed=seed)
    else:
        train_idx, eval_idx = stratified_split(returns, eval_size, eval_bins, seed=seed)
    shared, held = shared_steps(pool, train_idx, eval_idx)
    return HeldOutSplit(train_idx, eval_idx, made, split, shared, held)


def check_benchmark_pool(pool: TensorDictBase, *, eval_size: int, num_candidates: int, eval_bins: int = 10,
                         seed: int = 0, name: str | None = None, eval_split: str = "episode") -> HeldOutSplit:
    """Checks that a segment pool can be benchmarked; returns its held-out split (:func:`split_pool`).

    Cheap (no model, no teacher), so a launcher calls it before building anything. The
    held-out set takes at most half of each return bin (:func:`stratified_split`),
    so the pool needs ``2 x eval_size`` segments, and ``num_candidates`` more than ``eval_size``
    to draw candidates from. A pool whose held-out true returns are all equal is refused:
    Spearman rho against a constant is undefined, so every evaluation would be NaN.

    Args:
        pool: segments ``[N, H]`` with the true reward ``("next", "reward")``.
        eval_size / eval_bins / seed / eval_split: the held-out split, as in
            :func:`~pref_torchrl.trainers.reward_only.run_reward_learning`.
        num_candidates: M, segments drawn per round from the rest.
        name: how the pool is named in the errors (its path, for a saved pool).

    Raises:
        ValueError: naming the pool, its size and what the settings need.

    Examples:
        >>> from pref_torchrl.pools import check_benchmark_pool, make_navigation_pool
        >>> split = check_benchmark_pool(make_navigation_pool(num_segments=60), eval_size=20, num_candidates=10)
        >>> len(split.train), len(split.eval), split.split
        (40, 20, 'episode')
    """
    n = pool.batch_size[0]
    what = "the pool" if name is None else f"pool {name}"
    need = max(2 * eval_size, eval_size + num_candidates)
    if n < 2 * eval_size:
        raise ValueError(f"{what} holds {n} segment{'' if n == 1 else 's'}; the benchmark needs at least {need} "
                         f"= max(2 x eval_size, eval_size + num_candidates) for eval_size={eval_size} and "
                         f"num_candidates={num_candidates} (the held-out set takes at most half of the pool, the "
                         "candidates are drawn from the rest): use a larger pool or a smaller eval_size")
    returns_true = true_returns(pool)
    try:
        split = split_pool(pool, eval_size=eval_size, eval_bins=eval_bins, seed=seed, split=eval_split, name=name)
    except ValueError as err:
        raise ValueError(f"{what}: {err}") from None
    if num_candidates > split.train.numel():
        raise ValueError(f"{what}: num_candidates={num_candidates} exceeds the {split.train.numel()} training "
                         f"segments of its {split.split} split")
    held_out = returns_true[split.eval]
    if bool((held_out == held_out[0]).all()):
        raise ValueError(f"{what}: the true returns of the {split.eval.numel()} held-out segments are all "
                         f"{held_out[0].item():g}, so the rank correlation rho with them is undefined; use a pool "
                         "whose true reward varies between segments")
    return split
