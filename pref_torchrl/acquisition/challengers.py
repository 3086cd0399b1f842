"""Challenger selectors: which uncertain candidate the teacher is asked about.

Each follows :class:`~pref_torchrl.acquisition.ChallengerSelector`: ``select(defender_returns,
candidate_returns, generator, *, candidate_features=None, defender_features=None)`` returns
an index into the candidates' columns; ``needs_features`` asks for the segment features.
"""
from __future__ import annotations

import torch

from .confidence import win_probability

__all__ = ["ActiveDethroning", "RandomChallenger", "ProximityChallenger", "segment_features"]


def segment_features(observation: torch.Tensor) -> torch.Tensor:
    """Flattens per-step features ``[B, H, D]`` into one vector per segment ``[B, H*D]``."""
    if observation.ndim < 3:
        raise ValueError(f"expected segment features [B, H, D], got shape {tuple(observation.shape)}")
    return observation.reshape(observation.shape[0], -1).float()


class ActiveDethroning:
    """Max-entropy acquisition (thesis eq. 3.16): argmax P(win) * (1 - P(win)).

    Args:
        rule (str): how P(win) is computed, ``"thesis"`` or ``"paired"`` (see
            :func:`win_probability`).
        std_scale (float): temperature on s_Delta.

    Examples:
        >>> import torch
        >>> from pref_torchrl.acquisition import ActiveDethroning
        >>> d = torch.zeros(3)
        >>> c = torch.tensor([[4.0, 0.1, -4.0], [5.0, -0.1, -5.0], [6.0, 0.3, -6.0]])
        >>> ActiveDethroning().select(d, c, generator=torch.Generator())
        1
    """

    needs_features = False

    def __init__(self, rule: str = "thesis", std_scale: float = 1.0) -> None:
        self.rule, self.std_scale = rule, std_scale

    def scores(self, defender_returns: torch.Tensor, candidate_returns: torch.Tensor) -> torch.Tensor:
        p = win_probability(defender_returns, candidate_returns, rule=self.rule, std_scale=self.std_scale)
        return p * (1.0 - p)

    def select(self, defender_returns, candidate_returns, generator, *, candidate_features=None,
               defender_features=None) -> int:
        return int(torch.argmax(self.scores(defender_returns, candidate_returns)))


class RandomChallenger:
    """SeqRank's challenger: uniform among the candidates.

    Examples:
        >>> import torch
        >>> from pref_torchrl.acquisition import RandomChallenger
        >>> gen = torch.Generator().manual_seed(0)
        >>> RandomChallenger().select(torch.zeros(2), torch.zeros(2, 5), generator=gen) in range(5)
        True
    """

    needs_features = False

    def select(self, defender_returns, candidate_returns, generator, *, candidate_features=None,
               defender_features=None) -> int:
        m = candidate_returns.shape[1]
        return int(torch.randint(0, m, (1,), generator=generator))


class ProximityChallenger:
    """The candidate closest to the defender by cosine similarity of segment features.

    The thesis's foil for Active Dethroning: near-identical segments can straddle a
    reward cliff (the "CartPole trap"), and proximity keeps asking about near-ties.

    Examples:
        >>> import torch
        >>> from pref_torchrl.acquisition import ProximityChallenger
        >>> feats = torch.tensor([[1.0, 0.0], [0.0, 1.0], [0.9, 0.1]])
        >>> ProximityChallenger().select(None, torch.zeros(2, 3), generator=None,
        ...                              candidate_features=feats, defender_features=torch.tensor([1.0, 0.05]))
        0
    """

    needs_features = True

    def select(self, defender_returns, candidate_returns, generator, *, candidate_features=None,
               defender_features=None) -> int:
        if candidate_features is None or defender_features is None:
            raise ValueError("ProximityChallenger needs candidate_features and defender_features")
        sim = torch.nn.functional.cosine_similarity(candidate_features, defender_features.unsqueeze(0), dim=-1)
        return int(torch.argmax(sim))
