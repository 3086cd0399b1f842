"""Candidate segments from a replay buffer: fixed-length slices inside one trajectory."""
from __future__ import annotations

from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import TensorDictReplayBuffer
from torchrl.data.replay_buffers import SliceSampler

__all__ = ["BufferSegmentSampler", "STEP_ID_KEY"]

#: a global, never-reused index of each transition; a segment's id is its first step's id
STEP_ID_KEY = "step_id"


class BufferSegmentSampler:
    """Draws ``num_segments`` random segments of ``segment_length`` steps from a buffer's storage.

    A second ``TensorDictReplayBuffer`` over the *same* storage with a ``SliceSampler``
    (``strict_length=True``: every slice lies inside one trajectory and is complete). Each
    transition must carry ``step_id``, a global counter that is never reused even when the
    ring storage overwrites old data; a segment's ``segment_id`` is the ``step_id`` of its
    first step, so the same slice always gets the same id and an overwritten one a new id.

    Args:
        storage: the replay buffer's storage (``rb.storage``).
        segment_length (int): H (PEBBLE and SeqRank: 50).
        num_segments (int): M candidates per draw (thesis: 50).
        traj_key (NestedKey): trajectory ids written by the collector.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
        >>> from pref_torchrl.collectors import BufferSegmentSampler
        >>> rb = TensorDictReplayBuffer(storage=LazyTensorStorage(100))
        >>> _ = rb.extend(TensorDict({"observation": torch.randn(40, 3), "step_id": torch.arange(40),
        ...                           ("collector", "traj_ids"): torch.arange(40) // 20}, [40]))
        >>> segs = BufferSegmentSampler(rb.storage, segment_length=5, num_segments=4).sample()
        >>> segs.batch_size, bool((segs["segment_id"] == segs["step_id"][:, :1]).all())
        (torch.Size([4, 5]), True)
    """

    def __init__(self, storage, segment_length: int = 50, num_segments: int = 50,
                 traj_key: NestedKey = ("collector", "traj_ids")) -> None:
        if segment_length < 1:
            raise ValueError(f"segment_length must be >= 1, got {segment_length}")
        if num_segments < 1:
            raise ValueError(f"num_segments must be >= 1, got {num_segments}")
        self.segment_length = int(segment_length)
        self.num_segments = int(num_segments)
        self._view = TensorDictReplayBuffer(
            storage=storage,
            sampler=SliceSampler(slice_len=self.segment_length, traj_key=traj_key, strict_length=True,
                                 cache_values=False),
            batch_size=self.segment_length * self.num_segments,
        )

    def sample(self) -> TensorDictBase:
        """``[M, H]`` segments with ``segment_id`` (constant along H)."""
        flat = self._view.sample()
        segs = flat.reshape(-1, self.segment_length)
        if STEP_ID_KEY not in segs.keys():
            raise KeyError(f"buffer transitions need a {STEP_ID_KEY!r} entry (a global step counter)")
        first = segs.get(STEP_ID_KEY)[:, :1]
        segs.set("segment_id", first.expand(-1, self.segment_length).clone())
        return segs
