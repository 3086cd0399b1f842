"""Learning from the segments nobody labelled: SURF's confident pseudo-labels and temporal crops.

SURF (Park et al., ICLR 2022; github.com/alinlab/SURF, ``reward_model_semi_dataaug.py``) adds two
things to PEBBLE's reward training, both inside each gradient step:

* **Confident pseudo-labels** (:class:`ConfidentPairLabels`): each member draws its own batch of
  random *unlabelled* pairs, ``ratio`` times the labelled batch (SURF's ``mu``), predicts
  ``P(seg_1 > seg_0)`` on the whole segments, and keeps the pairs whose larger class probability is
  at least ``threshold`` (``threshold_u``, 0.95-0.99) as hard labels; their cross-entropy, averaged
  over the *whole* unlabelled batch (the unconfident ones count as zeros, as in SURF), is added with
  weight ``weight`` (``lambda_u``, 1).
* **Temporal cropping** (:class:`TemporalCrop`): both segments of every pair, labelled and
  unlabelled, are scored on a random window; the two windows of a pair have the same length and
  independent starts.

The segments come from :class:`UnlabelledSegments`, which the trainer fills with every candidate a
run has drawn (the pool's training candidates offline, the replay buffer's segments online).
"""
from __future__ import annotations

import torch
from tensordict import TensorDictBase

__all__ = ["ConfidentPairLabels", "TemporalCrop", "UnlabelledSegments"]


class TemporalCrop:
    """Random windows of a pair's two segments, SURF's "shifting & cropping time".

    SURF stores segments ``2 * window`` steps longer than the teacher's (``S = H + 2w``) and crops
    windows of ``H - crop_range .. H + crop_range`` steps, i.e. ``S - 2w - c .. S - 2w + c``. A pool's
    segments cannot be lengthened after they were cut, so this crops the same lengths out of the
    segments as they are: ``S - 2w - c .. min(S, S - 2w + c)`` steps of an ``S``-step segment (35-45
    of 50 with SURF's ``w = c = 5``). The teacher's label is about the whole segment, which the
    windows cover 70-90% of (in SURF the teacher saw the centre ``S - 2w`` steps).

    Args:
        window (int): SURF's ``dataaug_window`` (``w``).
        crop_range (int): SURF's ``crop_range`` (``c``).

    Examples:
        >>> import torch
        >>> from pref_torchrl.reward import TemporalCrop
        >>> m0, m1 = TemporalCrop(window=2, crop_range=1)(3, 4, 10, torch.Generator().manual_seed(0))
        >>> m0.shape, bool((m0.sum(-1) == m1.sum(-1)).all()), sorted(set(m0.sum(-1).flatten().tolist())) <= [5, 6, 7]
        (torch.Size([3, 4, 10]), True, True)
    """

    def __init__(self, window: int = 5, crop_range: int = 5) -> None:
        if window < 0 or crop_range < 0:
            raise ValueError(f"TemporalCrop window={window} and crop_range={crop_range} must be >= 0")
        self.window, self.crop_range = int(window), int(crop_range)

    def lengths(self, horizon: int) -> tuple[int, int]:
        """The shortest and the longest window of an ``horizon``-step segment."""
        centre = horizon - 2 * self.window
        low, high = centre - self.crop_range, min(horizon, centre + self.crop_range)
        if low < 1:
            raise ValueError(f"TemporalCrop(window={self.window}, crop_range={self.crop_range}) leaves no step of "
                             f"{horizon}-step segments: needs horizon > 2 * window + crop_range")
        return low, high

    def __call__(self, members: int, pairs: int, horizon: int,
                 generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
        """Float masks ``[members, pairs, horizon]`` of the first and the second segments' windows."""
        low, high = self.lengths(horizon)
        length = torch.randint(low, high + 1, (members, pairs, 1), generator=generator)
        steps = torch.arange(horizon)

        def window() -> torch.Tensor:
            start = (torch.rand(members, pairs, 1, generator=generator) * (horizon - length + 1)).long()
            return ((steps >= start) & (steps < start + length)).float()

        return window(), window()

    def __repr__(self) -> str:
        return f"TemporalCrop(window={self.window}, crop_range={self.crop_range})"


class ConfidentPairLabels:
    """SURF's semi-supervised term: hard pseudo-labels of the random unlabelled pairs a member is sure of.

    Args:
        threshold (float): the class probability a pseudo-label needs (SURF's ``threshold_u``).
        ratio (int): unlabelled pairs per labelled pair in a step (SURF's ``mu``).
        weight (float): the term's weight in the loss (SURF's ``lambda_u``).

    Examples:
        >>> import torch
        >>> from pref_torchrl.reward import ConfidentPairLabels
        >>> labels = ConfidentPairLabels(threshold=0.9)
        >>> clean_0, clean_1 = torch.tensor([[0.0, 0.0, 0.0]]), torch.tensor([[5.0, -5.0, 0.5]])
        >>> label, confident = labels.pseudo_labels(clean_0, clean_1)
        >>> label.tolist(), confident.tolist()   # sure of the first two pairs only
        ([[1.0, 0.0, 1.0]], [[True, True, False]])
    """

    def __init__(self, threshold: float = 0.95, ratio: int = 1, weight: float = 1.0) -> None:
        if not 0.5 < threshold < 1.0:
            raise ValueError(f"ConfidentPairLabels threshold={threshold}: must be in (0.5, 1)")
        if ratio < 1:
            raise ValueError(f"ConfidentPairLabels ratio={ratio}: must be >= 1 (unlabelled pairs per labelled pair)")
        if not weight > 0:
            raise ValueError(f"ConfidentPairLabels weight={weight}: must be > 0")
        self.threshold, self.ratio, self.weight = float(threshold), int(ratio), float(weight)

    def pseudo_labels(self, clean_0: torch.Tensor, clean_1: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(label, confident)`` from each member's returns of the whole segments ``[K, U]`` (no gradient)."""
        with torch.no_grad():
            p = torch.sigmoid(clean_1 - clean_0)
            return (p > 0.5).float(), torch.maximum(p, 1 - p) >= self.threshold

    def loss(self, returns_0: torch.Tensor, returns_1: torch.Tensor, label: torch.Tensor,
             confident: torch.Tensor) -> torch.Tensor:
        """``weight`` x the mean over the unlabelled batch of the confident pairs' cross-entropy (summed over
        members)."""
        per_pair = torch.nn.functional.binary_cross_entropy_with_logits(returns_1 - returns_0, label, reduction="none")
        return self.weight * (per_pair * confident.float()).mean(-1).sum()

    def __repr__(self) -> str:
        return f"ConfidentPairLabels(threshold={self.threshold}, ratio={self.ratio}, weight={self.weight})"


class UnlabelledSegments:
    """The segments a run has drawn, for the parts that learn from them (distinct ids, the newest kept).

    Args:
        capacity (int): segments kept at most; the oldest go first (a replay buffer's distribution drifts).
        keys (sequence of NestedKey): the entries kept (the reward model's inputs and ``segment_id``).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from pref_torchrl.reward import UnlabelledSegments
        >>> store = UnlabelledSegments(capacity=3, keys=("observation",))
        >>> segs = lambda ids: TensorDict({"observation": torch.zeros(len(ids), 4, 2),
        ...                                "segment_id": torch.tensor(ids)[:, None].expand(-1, 4)}, [len(ids), 4])
        >>> store.add(segs([1, 2])); store.add(segs([2, 3, 4]))
        >>> store.data.get("segment_id")[:, 0].tolist()
        [2, 3, 4]
    """

    def __init__(self, capacity: int = 10_000, keys=("observation", "action")) -> None:
        if capacity < 2:
            raise ValueError(f"UnlabelledSegments capacity={capacity}: must be >= 2")
        self.capacity = int(capacity)
        self.keys = list(keys)
        self.data: TensorDictBase | None = None

    def __len__(self) -> int:
        return 0 if self.data is None else self.data.batch_size[0]

    def add(self, segments: TensorDictBase) -> None:
        """Adds ``segments [N, H]`` (those whose id is already held are left out)."""
        from ..graph.segment_store import segment_ids_of

        ids = segment_ids_of(segments)
        keep = _first_of_each(ids)  # a draw may hold a segment twice
        if self.data is not None:
            keep = keep[~torch.isin(ids[keep], segment_ids_of(self.data))]
            if keep.numel() == 0:
                return  # nothing new: the store (and what was computed from it) stays as it is
        new = segments[keep].select(*self.keys, "segment_id", strict=False).clone()
        self.data = new if self.data is None else torch.cat([self.data, new], 0)[-self.capacity:]


def _first_of_each(ids: torch.Tensor) -> torch.Tensor:
    """The index of each distinct value's first occurrence, in order."""
    values, inverse = torch.unique(ids, return_inverse=True)
    first = torch.full((values.numel(),), ids.numel(), dtype=torch.long)
    first.scatter_reduce_(0, inverse, torch.arange(ids.numel()), reduce="amin")
    return first.sort().values
