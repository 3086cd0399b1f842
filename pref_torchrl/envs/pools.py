"""Helpers for fixed segment pools: true returns and a return-stratified held-out split."""
from __future__ import annotations

from collections.abc import Mapping

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey

from ..graph.segment_store import segment_ids_of

__all__ = [
    "balance_pool",
    "cartpole_controller",
    "check_pool",
    "check_pool_settings",
    "episode_split",
    "keep_upper_returns",
    "load_pool",
    "make_cartpole_pool",
    "make_metaworld_pool",
    "pool_episodes",
    "metaworld_expert_controller",
    "random_controller",
    "rollout_segments",
    "save_pool",
    "scripted_expert",
    "shared_steps",
    "stratified_split",
    "true_returns",
]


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
        >>> from pref_torchrl.envs.pools import stratified_split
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
        >>> from pref_torchrl.envs.pools import episode_split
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
        >>> from pref_torchrl.envs.pools import shared_steps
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


def keep_upper_returns(pool: TensorDictBase, quantile: float) -> TensorDictBase:
    """The segments whose true return is at least the ``quantile`` quantile of the pool's (0: all of them).

    A pool of the better behaviour only: the ranking a policy's improvements depend on, without the
    gap between flailing and skill that any model (even an untrained one) finds at once.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from pref_torchrl.envs.pools import keep_upper_returns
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
        >>> from pref_torchrl.envs.pools import balance_pool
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


# ---------------------------------------------------------------------------- pools on disk
POOL_FORMAT = "pref_torchrl.segment_pool"
POOL_VERSION = 1
POOL_REQUIRED_KEYS = ("observation", "action", ("next", "reward"), "segment_id")


def check_pool(pool: TensorDictBase, *, env: str | None = None, meta: dict | None = None,
               observation_dim: int | None = None) -> None:
    """Raises ``ValueError`` naming what is wrong with a segment pool (empty, keys, shapes, ids, NaN, env)."""
    if pool.batch_dims != 2:
        raise ValueError(f"a segment pool has batch shape [N, H]; got {tuple(pool.batch_size)}")
    if pool.batch_size[0] == 0:
        raise ValueError(f"the segment pool is empty (batch shape {tuple(pool.batch_size)}); a pool needs at "
                         "least 1 segment")
    keys = set(pool.keys(include_nested=True))
    missing = [k for k in POOL_REQUIRED_KEYS if k not in keys]
    if missing:
        raise ValueError(f"segment pool lacks {missing}; a pool needs {list(POOL_REQUIRED_KEYS)}")
    ids = segment_ids_of(pool)  # whole numbers, constant along each segment: the graph's own reading
    if ids.unique().numel() != ids.numel():
        raise ValueError("'segment_id' must be unique across segments")
    for key in ("observation", "action", ("next", "reward")):
        value = pool.get(key)
        if torch.is_floating_point(value) and not torch.isfinite(value).all():
            raise ValueError(f"segment pool entry {key!r} holds NaN or inf")
    if observation_dim is not None and pool.get("observation").shape[-1] != observation_dim:
        raise ValueError(f"pool observations have dim {pool.get('observation').shape[-1]}, "
                         f"the env/ensemble expects {observation_dim}")
    if env is not None and meta is not None and meta.get("env") != env:
        raise ValueError(f"pool was made for env {meta.get('env')!r}, not {env!r}")


def save_pool(pool: TensorDictBase, path, *, env: str, settings: Mapping | None = None, **meta) -> None:
    """Saves a pool as a TensorDict memory-mapped directory plus ``pool.json`` (format, version, env).

    ``settings``: what the pool was made with (the benchmark's pool settings), recorded as
    ``pool.json``'s ``settings`` and checked by :func:`load_pool` (``settings=``) before the pool
    is used again. ``meta``: more entries of ``pool.json`` (a description of its controller...).

    The format: ``path/`` is ``TensorDict.memmap`` output (one ``.memmap`` file per entry and
    tensordict's ``meta.json``) with batch ``[N, H]`` and at least ``observation``, ``action``,
    ``("next", "reward")`` (the true per-step reward, ``[N, H, 1]``) and ``segment_id``
    (``[N, H]``, constant per segment); ``path/pool.json`` holds
    ``{"format": "pref_torchrl.segment_pool", "version": 1, "env": ..., "num_segments": N,
    "segment_length": H, ...}``. Any data written this way can be benchmarked (given enough
    segments: see :func:`~pref_torchrl.trainers.reward_only.check_benchmark_pool`). An empty pool,
    or one whose ``segment_id`` is not whole numbers, is refused (:func:`check_pool`).

    Examples:
        >>> import tempfile
        >>> from pref_torchrl.envs import make_navigation_pool
        >>> from pref_torchrl.envs.pools import save_pool, load_pool
        >>> d = tempfile.mkdtemp()
        >>> save_pool(make_navigation_pool(num_segments=6, horizon=4), d, env="navigation")
        >>> load_pool(d, env="navigation").batch_size
        torch.Size([6, 4])
    """
    import json
    import os
    import shutil
    import tempfile
    from pathlib import Path

    check_pool(pool)
    path = Path(path)
    if (path / "pool.json").exists():
        raise FileExistsError(f"{path} already holds a segment pool; remove it or pick another path")
    path.parent.mkdir(parents=True, exist_ok=True)
    # written next to its target and renamed into place, so a reader (or a second sweep job
    # making the same pool) never sees half a pool
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))
    pool.to_tensordict().memmap(tmp / "data")
    info = {"format": POOL_FORMAT, "version": POOL_VERSION, "env": env, "num_segments": pool.batch_size[0],
            "segment_length": pool.batch_size[1], **meta}
    if settings is not None:
        info["settings"] = dict(settings)
    (tmp / "pool.json").write_text(json.dumps(info, indent=2, default=str))
    if path.exists() and not any(path.iterdir()):
        path.rmdir()
    try:
        os.rename(tmp, path)
    except OSError:  # another writer got there first: theirs is a complete pool too
        shutil.rmtree(tmp, ignore_errors=True)
        if not (path / "pool.json").exists():
            raise


def _read_json_object(path, what: str) -> dict:
    """The JSON object in ``path``; a ``ValueError`` naming the file if it is missing, cut or not an object."""
    import json

    try:
        text = path.read_bytes().decode("utf-8")
        value = json.loads(text)
    except FileNotFoundError:
        raise ValueError(f"{path} is missing; {what}") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as err:  # cut short, zeroed, or another file
        raise ValueError(f"{path} is not valid JSON ({err}); {what}") from None
    if not isinstance(value, dict):
        raise ValueError(f"{path} holds a JSON {type(value).__name__}, not an object; {what}")
    return value


def _check_memmap_files(prefix) -> None:
    """Checks every ``.memmap`` file below ``prefix`` against the shape and dtype in its ``meta.json``.

    ``TensorDict.load_memmap`` maps whatever is on disk: a file cut short reads as zeros past
    its end, and a missing one silently drops the entry.
    """
    import math

    meta_path = prefix / "meta.json"
    meta = _read_json_object(meta_path, "it is tensordict's description of the pool data (write pools with save_pool)")
    for key, entry in meta.items():
        if not isinstance(entry, dict):
            continue  # the TensorDict's own batch shape, device and type
        if "type" in entry:  # a nested TensorDict: a folder with its own meta.json
            _check_memmap_files(prefix / key)
            continue
        shape, dtype_name = entry.get("shape"), entry.get("dtype")
        dtype = getattr(torch, str(dtype_name).removeprefix("torch."), None)
        if (not isinstance(shape, list) or not all(isinstance(d, int) and d >= 0 for d in shape)
                or not isinstance(dtype, torch.dtype) or entry.get("is_nested")):
            raise ValueError(f"{meta_path}: entry {key!r} has shape {shape!r} and dtype {dtype_name!r}; a pool "
                             "entry is a dense tensor with a list of sizes and a torch dtype")
        f = prefix / f"{key}.memmap"
        need = math.prod(shape) * dtype.itemsize
        where = f"its entry in {meta_path} (shape {shape}, {dtype_name}) needs {need} bytes"
        if not f.exists():
            if need:  # tensordict writes no file for an entry with no elements
                raise ValueError(f"{f} is missing; {where}")
            continue
        size = f.stat().st_size
        if size != need:
            raise ValueError(f"{f} holds {size} bytes; {where} (the file is damaged or was cut short)")


def check_pool_settings(info: Mapping, path, settings: Mapping, legacy: Mapping | None = None) -> None:
    """Checks that the pool at ``path`` (its ``pool.json`` read as ``info``) was made with ``settings``.

    A pool saved with ``settings`` (:func:`save_pool`) records them: each of ``settings`` must equal
    its record. A ``pool.json`` without them (written before pools recorded their settings) is
    checked on what it does record: each key of ``legacy`` it holds must equal its top-level entry
    (without ``legacy``, such a pool is refused).

    Raises:
        ValueError: one line naming each setting that differs (recorded, then asked for), the pool's
            directory, and that deleting it has the pool made again.

    Examples:
        >>> from pref_torchrl.envs.pools import check_pool_settings
        >>> check_pool_settings({"settings": {"episodes": 32}}, "pools/p", {"episodes": 64})
        Traceback (most recent call last):
        ...
        ValueError: pools/p was made with other settings (pool.episodes: 32 there, 64 asked for; ...
    """
    recorded = info.get("settings")
    if isinstance(recorded, Mapping):
        wanted = settings
    elif legacy is not None:  # what it records (an entry added to pool.json later was not yet a setting)
        recorded, wanted = info, {k: v for k, v in legacy.items() if k in info}
    else:
        raise ValueError(f"{path}/pool.json records no settings (a pool of an earlier version, or one not saved "
                         f"with save_pool(settings=...)), so it cannot be checked against this run's; delete the "
                         f"directory {path} to have the pool made again")
    missing = object()
    differ = [f"pool.{k}: {'(unset)' if recorded.get(k, missing) is missing else repr(recorded[k])} there, "
              f"{v!r} asked for" for k, v in wanted.items() if recorded.get(k, missing) != v]
    if differ:
        raise ValueError(f"{path} was made with other settings ({'; '.join(differ)}; recorded in its pool.json): "
                         f"a pool copied or left under this name; delete the directory {path} to have the pool "
                         "made again, or set pool.cache_dir to another directory")


def load_pool(path, *, env: str | None = None, observation_dim: int | None = None,
              settings: Mapping | None = None, legacy: Mapping | None = None) -> TensorDictBase:
    """Loads a pool written by :func:`save_pool`, checking format, version, env, settings and contents.

    Every file is checked before it is read: ``pool.json`` must be a JSON object of this format
    and version whose ``num_segments`` (>= 1) and ``segment_length`` match the data, and every
    data file must have the size its ``meta.json`` shape and dtype give. Each ``ValueError``
    names the file. With ``settings`` (and ``legacy``), the pool must have been made with them
    (:func:`check_pool_settings`), checked before its data is read.
    """
    from pathlib import Path

    from tensordict import TensorDict

    path = Path(path)
    info_path = path / "pool.json"
    if not info_path.exists():
        raise ValueError(f"{path} is not a segment pool: no pool.json (write pools with save_pool)")
    info = _read_json_object(info_path, f"a segment pool's pool.json is a JSON object with format {POOL_FORMAT!r} "
                                        "(write pools with save_pool)")
    if info.get("format") != POOL_FORMAT or info.get("version") != POOL_VERSION:
        raise ValueError(f"{path}: pool format {info.get('format')!r} version {info.get('version')!r}; "
                         f"this library reads {POOL_FORMAT!r} version {POOL_VERSION}")
    for key in ("num_segments", "segment_length"):
        value = info.get(key)
        if not isinstance(value, int) or isinstance(value, bool) or value < 1:
            empty = " (a pool with no segments cannot be benchmarked or labelled)" if value == 0 else ""
            raise ValueError(f"{info_path}: {key}={value!r} is not allowed: must be an integer >= 1{empty}")
    if settings is not None:
        check_pool_settings(info, path, settings, legacy)
    _check_memmap_files(path / "data")
    pool = TensorDict.load_memmap(path / "data").to_tensordict()
    if tuple(pool.batch_size[:2]) != (info["num_segments"], info["segment_length"]) or pool.batch_dims != 2:
        raise ValueError(f"{info_path} says num_segments={info['num_segments']}, segment_length="
                         f"{info['segment_length']}, but its data holds {pool.batch_size[0]} segments of length "
                         f"{pool.batch_size[1] if pool.batch_dims > 1 else None} (batch shape "
                         f"{tuple(pool.batch_size)} in {path / 'data'})")
    check_pool(pool, env=env, meta=info, observation_dim=observation_dim)
    return pool


def rollout_segments(env, policies, *, max_steps: int, segment_length: int, stride: int | None = None,
                     first_id: int = 0) -> TensorDictBase:
    """One episode per entry of ``policies`` (a callable ``td -> td``, or ``None`` for random
    actions) in a TorchRL env, cut into windows of ``segment_length`` steps every ``stride``
    steps (default: non-overlapping). Overlapping windows add the segments that straddle an
    event (a fall), whose returns lie between the extremes.

    Each segment records the episode it was cut from (``episode`` ``[N, H]``, the index of its
    policy) and the episode step it starts at (``start_step`` ``[N, H]``): windows of one episode
    share steps, so a held-out set that must share none with the candidates is split by
    episode (:func:`episode_split`).

    Examples:
        >>> from pref_torchrl.envs import make_env
        >>> from pref_torchrl.envs.pools import rollout_segments
        >>> env = make_env({"name": "cartpole", "horizon": 20})
        >>> segs = rollout_segments(env, [None, None], max_steps=20, segment_length=10, stride=5)
        >>> segs["episode"][:, 0].tolist(), segs["start_step"][:, 0].tolist()
        ([0, 0, 0, 1, 1, 1], [0, 5, 10, 0, 5, 10])
    """
    stride = segment_length if stride is None else int(stride)
    if stride < 1:
        raise ValueError(f"stride must be >= 1, got {stride}")
    pieces, episode, start_step = [], [], []
    for e, policy in enumerate(policies):
        rollout = env.rollout(max_steps, policy, break_when_any_done=False)
        starts = torch.arange(0, rollout.batch_size[0] - segment_length + 1, stride)
        rollout.names = None  # rollouts name their dim "time"; windows make it 2-D
        if starts.numel():
            pieces.append(rollout[starts.unsqueeze(1) + torch.arange(segment_length)])
            episode.append(torch.full((starts.numel(),), e))
            start_step.append(starts)
    if not pieces:
        raise ValueError(f"no episode reached segment_length={segment_length} steps")
    segments = torch.cat(pieces).select("observation", "action", ("next", "reward"), ("next", "observation"))
    n = segments.batch_size[0]
    segments.set("segment_id", (first_id + torch.arange(n)).unsqueeze(1).expand(n, segment_length).clone())
    segments.set("episode", torch.cat(episode).unsqueeze(1).expand(n, segment_length).clone())
    segments.set("start_step", torch.cat(start_step).unsqueeze(1).expand(n, segment_length).clone())
    return segments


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


def make_cartpole_pool(episodes: int = 40, horizon: int = 200, segment_length: int = 50, stride: int = 10,
                       seed: int = 0) -> TensorDictBase:
    """Segments of the fixed-horizon CartPole from a balancing controller at noise levels 0..1.

    Episode ``e`` uses noise ``e / (episodes - 1)``, so returns run from "balanced the whole
    segment" to "fell at once": the spread a reward model must rank.

    Examples:
        >>> from pref_torchrl.envs.pools import make_cartpole_pool
        >>> pool = make_cartpole_pool(episodes=3, horizon=40, segment_length=10, stride=5)
        >>> pool.batch_size
        torch.Size([21, 10])
    """
    from .make import make_env

    env = make_env({"name": "cartpole", "horizon": horizon}, seed=seed)
    gen = torch.Generator().manual_seed(seed)
    controllers = [cartpole_controller(e / max(1, episodes - 1), gen) for e in range(episodes)]
    return rollout_segments(env, controllers, max_steps=horizon, segment_length=segment_length, stride=stride)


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

    from .metaworld import normalize_task_name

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


def make_metaworld_pool(task: str = "door-open-v3", episodes: int = 40, horizon: int = 150,
                        segment_length: int = 50, stride: int = 10, random_episodes: int = 4,
                        seed: int = 0) -> TensorDictBase:
    """Segments of a MetaWorld task from its scripted expert at noise levels 0..1 plus random actions.

    Episode ``e < episodes`` uses :func:`metaworld_expert_controller` with noise
    ``e / (episodes - 1)``; ``random_episodes`` more take uniform random actions. Each
    episode starts from one of the task's goal variations (MetaWorld draws one per reset).
    The true reward is MetaWorld's dense v3 reward (0-10 per step).

    Examples:
        >>> from pref_torchrl.envs.pools import make_metaworld_pool
        >>> pool = make_metaworld_pool("drawer-open", episodes=2, horizon=20, segment_length=10,
        ...                            random_episodes=1)
        >>> pool.batch_size, pool["observation"].shape[-1]
        (torch.Size([6, 10]), 39)
    """
    from .make import make_env

    if episodes < 1 or random_episodes < 0:
        raise ValueError(f"need episodes >= 1 and random_episodes >= 0, got {episodes} and {random_episodes}")
    env = make_env({"name": "metaworld", "task": task, "max_episode_steps": horizon}, seed=seed)
    gen = torch.Generator().manual_seed(seed)
    controllers = [metaworld_expert_controller(task, e / max(1, episodes - 1), gen) for e in range(episodes)]
    # seeded random actions: env.rollout(policy=None) draws from torch's global RNG, so the pool
    # would depend on whatever ran before it (a benchmark run seeds it with its own seed)
    controllers += [random_controller(env.action_spec, gen)] * random_episodes
    return rollout_segments(env, controllers, max_steps=horizon, segment_length=segment_length, stride=stride)
