"""Segment store: the graph's own copy of every segment it has a label for.

Segments come out of a replay buffer whose ring storage overwrites old data; a label is
only useful while its segments exist, so the preference graph keeps its own copy here.
"""
from __future__ import annotations

from collections.abc import Iterable

import torch
from tensordict import TensorDict, TensorDictBase

__all__ = ["SegmentStore", "segment_ids_of", "check_finite"]

SEGMENT_ID_KEY = "segment_id"


def segment_ids_of(segments: TensorDictBase, key: str = SEGMENT_ID_KEY) -> torch.Tensor:
    """Returns the integer ids ``[B]`` of a segment batch ``[B, H]``.

    The id is stored per step (shape ``[B, H]``, constant along the time axis) so that the
    TensorDict keeps one batch shape; a ``[B]`` batch of ids is read as is.

    Raises:
        KeyError: if the batch has no ``segment_id`` entry.
        ValueError: if the id changes along a segment, or is not a whole number.
    """
    if key not in segments.keys():
        raise KeyError(
            f"segments have no {key!r} entry; every segment needs a stable integer id "
            f"(shape [B, H], constant along H). Keys present: {sorted(map(str, segments.keys()))}"
        )
    ids = segments.get(key)
    if ids.ndim == segments.batch_dims + 1 and ids.shape[-1] == 1:
        ids = ids.squeeze(-1)
    if torch.is_floating_point(ids):  # .long() would merge 1.0 and 1.5 into one segment
        wrong = ids[~torch.isfinite(ids) | (ids != ids.round())]
        if wrong.numel():
            raise ValueError(f"{key!r} must hold integers; got {wrong[0].item():g} ({ids.dtype})")
    if ids.ndim >= 2:
        if not (ids == ids[..., :1]).all():
            raise ValueError(f"{key!r} must be constant along a segment's time axis")
        ids = ids[..., 0]
    return ids.long()


def check_finite(segments: TensorDictBase, name: str = "segments", keys=None, index_key=None) -> None:
    """Raises ``ValueError`` naming the first floating entry that holds NaN or inf.

    Args:
        segments: any TensorDict (segments, a collected batch, a pool).
        name: what the data is, for the message.
        keys: the entries to check (default: every floating leaf).
        index_key: an entry whose value at the first bad position is named in the message
            (e.g. the env frame index of a collected batch).
    """
    items = (segments.items(include_nested=True, leaves_only=True) if keys is None
             else ((k, segments.get(k)) for k in keys if k in segments.keys(include_nested=True)))
    for key, value in items:
        if torch.is_floating_point(value) and not torch.isfinite(value).all():
            bad = (~torch.isfinite(value)).nonzero()[0].tolist()
            where = f"first at index {bad}"
            if index_key is not None and index_key in segments.keys(include_nested=True):
                where = f"first at {index_key}={segments.get(index_key)[tuple(bad[:segments.batch_dims])].item()}"
            raise ValueError(f"{name}: entry {key!r} holds NaN or inf ({where}); the data must be finite "
                             "before it is stored, scored or trained on")


class SegmentStore:
    """Growable table of fixed-length segments, indexed by ``segment_id``.

    Rows are kept in insertion order inside one preallocated TensorDict of batch
    ``[capacity, H]`` that doubles when full, so gathering a training batch is one
    indexing op. Every segment added must have the same keys, horizon and feature shapes
    as the first one.

    Args:
        initial_capacity (int): rows allocated on the first insertion.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from pref_torchrl.graph import SegmentStore
        >>> segs = TensorDict({"observation": torch.randn(3, 5, 2), "action": torch.randn(3, 5, 1),
        ...                    "segment_id": torch.arange(3)[:, None].expand(3, 5)}, batch_size=[3, 5])
        >>> store = SegmentStore()
        >>> store.add(segs).tolist()
        [0, 1, 2]
        >>> store.get(torch.tensor([2, 0]))["observation"].shape
        torch.Size([2, 5, 2])
    """

    def __init__(self, initial_capacity: int = 256) -> None:
        if initial_capacity < 1:
            raise ValueError(f"initial_capacity must be >= 1, got {initial_capacity}")
        self._initial_capacity = int(initial_capacity)
        self._data: TensorDictBase | None = None
        self._row_of: dict[int, int] = {}
        self._size = 0

    def __len__(self) -> int:
        return self._size

    def __contains__(self, segment_id: int) -> bool:
        return int(segment_id) in self._row_of

    @property
    def horizon(self) -> int | None:
        return None if self._data is None else self._data.batch_size[1]

    @property
    def data(self) -> TensorDictBase:
        """All stored segments, ``[len(self), H]`` (a view: do not modify in place)."""
        if self._data is None:
            raise RuntimeError("the segment store is empty")
        return self._data[: self._size]

    def ids(self) -> torch.Tensor:
        return segment_ids_of(self.data)

    def _check_compatible(self, segments: TensorDictBase) -> None:
        ref = self._data
        if segments.batch_dims != 2:
            raise ValueError(
                f"segments must have batch shape [B, H]; got batch_size {tuple(segments.batch_size)}"
            )
        if ref is None:
            return
        if segments.batch_size[1] != ref.batch_size[1]:
            raise ValueError(
                f"segment length mismatch: store holds H={ref.batch_size[1]}, "
                f"got H={segments.batch_size[1]}"
            )
        ref_keys = set(ref.keys(True, True))
        new_keys = set(segments.keys(True, True))
        if ref_keys != new_keys:
            raise ValueError(
                f"segment keys mismatch: missing {sorted(map(str, ref_keys - new_keys))}, "
                f"unexpected {sorted(map(str, new_keys - ref_keys))}"
            )
        for key in ref_keys:
            a, b = ref.get(key), segments.get(key)
            if a.shape[2:] != b.shape[2:] or a.dtype != b.dtype:
                raise ValueError(
                    f"segment entry {key!r}: store holds feature shape {tuple(a.shape[2:])} "
                    f"({a.dtype}), got {tuple(b.shape[2:])} ({b.dtype})"
                )

    def _grow(self, needed: int) -> None:
        assert self._data is not None
        capacity = self._data.batch_size[0]
        if needed <= capacity:
            return
        new_capacity = max(needed, 2 * capacity)
        horizon = self._data.batch_size[1]
        grown = self._data.apply(
            lambda x: x.new_zeros((new_capacity, *x.shape[1:])),
            batch_size=[new_capacity, horizon],
        )
        grown[: self._size] = self._data[: self._size]
        self._data = grown

    def add(self, segments: TensorDictBase) -> torch.Tensor:
        """Stores segments ``[B, H]`` that are not stored yet; returns the rows of all ``B``.

        Segments whose id is already stored are not copied again (the first copy wins).

        Raises:
            ValueError: on a batch of another horizon, key set or feature shape, or with
                NaN/inf in a floating entry.
        """
        self._check_compatible(segments)
        ids = segment_ids_of(segments)
        check_finite(segments)
        new_mask = torch.tensor([int(i) not in self._row_of for i in ids.tolist()], dtype=torch.bool)
        # a batch may repeat an id: keep its first occurrence only
        seen: set[int] = set()
        for j, i in enumerate(ids.tolist()):
            if new_mask[j] and i in seen:
                new_mask[j] = False
            seen.add(i)
        new = segments[new_mask]
        n_new = new.batch_size[0]
        if n_new:
            new = new.to_tensordict() if not isinstance(new, TensorDict) else new
            if self._data is None:
                cap = max(self._initial_capacity, n_new)
                self._data = new.apply(
                    lambda x: x.new_zeros((cap, *x.shape[1:])), batch_size=[cap, new.batch_size[1]]
                )
            else:
                self._grow(self._size + n_new)
            self._data[self._size : self._size + n_new] = new
            for offset, i in enumerate(ids[new_mask].tolist()):
                self._row_of[i] = self._size + offset
            self._size += n_new
        return self.rows(ids)

    def rows(self, segment_ids: torch.Tensor | Iterable[int]) -> torch.Tensor:
        """Maps segment ids to store rows; raises ``KeyError`` naming unknown ids."""
        ids = torch.as_tensor(segment_ids).long().reshape(-1).tolist()
        missing = [i for i in ids if i not in self._row_of]
        if missing:
            raise KeyError(f"segment ids not in the store: {missing[:10]}")
        return torch.tensor([self._row_of[i] for i in ids], dtype=torch.long)

    def get(self, segment_ids: torch.Tensor | Iterable[int]) -> TensorDictBase:
        """Returns a copy of the segments with these ids, ``[len(ids), H]``."""
        return self.data[self.rows(segment_ids)]

    def state_dict(self) -> dict:
        return {"data": None if self._data is None else self.data.clone(), "size": self._size}

    def load_state_dict(self, state: dict) -> None:
        self._data, self._row_of, self._size = None, {}, 0
        if state["data"] is not None:
            self.add(state["data"])
