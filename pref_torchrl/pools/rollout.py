"""Episodes of a TorchRL env cut into the windows of a segment pool (:func:`rollout_segments`)."""
from __future__ import annotations

import torch
from tensordict import TensorDictBase

__all__ = ["rollout_segments"]


def rollout_segments(env, policies, *, max_steps: int, segment_length: int, stride: int | None = None,
                     first_id: int = 0) -> TensorDictBase:
    """One episode per entry of ``policies`` (a callable ``td -> td``, or ``None`` for random
    actions) in a TorchRL env, cut into windows of ``segment_length`` steps every ``stride``
    steps (default: non-overlapping). Overlapping windows add the segments that straddle an
    event (a fall), whose returns lie between the extremes.

    Each segment records the episode it was cut from (``episode`` ``[N, H]``, the index of its
    policy) and the episode step it starts at (``start_step`` ``[N, H]``): windows of one episode
    share steps, so a held-out set that must share none with the candidates is split by
    episode (:func:`~pref_torchrl.pools.splits.episode_split`).

    Examples:
        >>> from pref_torchrl.envs import make_env
        >>> from pref_torchrl.pools import rollout_segments
        >>> env = make_env({"name": "cartpole", "horizon": 20})
        >>> segs = rollout_segments(env, [None, None], max_steps=20, segment_length=10, stride=5)
        >>> segs["episode"][:, 0].tolist(), segs["start_step"][:, 0].tolist()
        ([0, 0, 0, 1, 1, 1], [0, 5, 10, 0, 5, 10])
    """
    stride = segment_length if stride is None else int(stride)
    if stride < 1:
        raise ValueError(f"stride must be >= 1, got {stride}")
    pieces, episode, start_step = [], [], []
    from ..envs.plain_loop import rollout_of

    rollout_fn = rollout_of(env)
    for e, policy in enumerate(policies):
        rollout = rollout_fn(max_steps, policy, break_when_any_done=False)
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
