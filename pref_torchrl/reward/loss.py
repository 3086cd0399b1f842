"""Bradley-Terry preference loss on summed segment rewards (thesis eq. 3.6-3.7)."""
from __future__ import annotations

import torch
from tensordict import TensorDictBase

__all__ = ["bradley_terry_loss", "preference_accuracy", "check_preferences"]

def check_preferences(preferences: TensorDictBase) -> None:
    """Validates a preference batch ``[B]``: keys ``seg_0``, ``seg_1``, ``label`` (+ optional ``weight``).

    Raises:
        KeyError: a required key is missing.
        ValueError: labels outside [0, 1] (a label is the probability that seg_1 is
            preferred: 0, 1, 0.5 for "equal", or a soft label from rating propagation),
            non-positive or non-finite weights, or a segment compared with itself.
    """
    for key in ("seg_0", "seg_1", "label"):
        if key not in preferences.keys():
            raise KeyError(f"preference batch has no {key!r} entry (needs seg_0, seg_1, label[, weight])")
    label = preferences.get("label").float()
    bad = ~((label >= 0) & (label <= 1))  # also catches NaN
    if bad.any():
        raise ValueError(
            f"label must be in [0, 1]: 0 (seg_0 preferred), 0.5 (equal), 1 (seg_1 preferred) or a "
            f"probability in between; got {label[bad][:5].tolist()}"
        )
    if (preferences.get("seg_0") == preferences.get("seg_1")).any():
        raise ValueError("a preference compares a segment with itself (seg_0 == seg_1)")
    if "weight" in preferences.keys():
        w = preferences.get("weight")
        if not (torch.isfinite(w).all() and (w > 0).all()):
            raise ValueError("weight must be finite and > 0 for every preference")


def bradley_terry_loss(
    returns_0: torch.Tensor,
    returns_1: torch.Tensor,
    label: torch.Tensor,
    weight: torch.Tensor | None = None,
) -> torch.Tensor:
    """Cross-entropy of the Bradley-Terry model, one independent term per member.

    ``P(seg_1 > seg_0) = sigmoid(R(seg_1) - R(seg_0))``; ``label`` is the target
    probability (0, 0.5 for "equal", 1). The weighted mean over pairs is taken per
    member and the members' losses are summed, so each member's gradient does not
    depend on K.

    Args:
        returns_0, returns_1: summed predicted rewards ``[K, B]`` (or ``[B]``).
        label: ``[B]`` or ``[K, B]``.
        weight: per-pair weights, same shape as ``label`` (default 1).

    Examples:
        >>> import torch
        >>> from pref_torchrl.reward import bradley_terry_loss
        >>> r0, r1 = torch.tensor([[2.0, 0.0]]), torch.tensor([[0.0, 0.0]])
        >>> round(bradley_terry_loss(r0, r1, torch.tensor([0.0, 0.5])).item(), 4)
        0.41
    """
    logits = returns_1 - returns_0
    label = label.to(logits).expand_as(logits)
    per_pair = torch.nn.functional.binary_cross_entropy_with_logits(logits, label, reduction="none")
    if weight is None:
        per_member = per_pair.mean(-1)
    else:
        weight = weight.to(logits).expand_as(logits)
        per_member = (per_pair * weight).sum(-1) / weight.sum(-1).clamp_min(1e-12)
    return per_member.sum()


def preference_accuracy(returns_0: torch.Tensor, returns_1: torch.Tensor, label: torch.Tensor) -> torch.Tensor:
    """Share of non-equal pairs whose preferred segment has the larger return (per member)."""
    label = label.to(returns_0).expand_as(returns_0)
    strict = label != 0.5
    correct = ((returns_1 > returns_0) == (label > 0.5)) & strict
    return correct.sum(-1).float() / strict.sum(-1).clamp_min(1).float()
