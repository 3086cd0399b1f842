"""Pseudo-label rules: decide a defender/challenger pair without asking, or call it uncertain.

All rules read per-member segment returns ``[K, M]`` (e.g. ``RewardEnsemble.segment_returns``)
and return one decision per challenger: ``+1`` the defender wins, ``-1`` the challenger
wins, ``0`` uncertain (ask the teacher). Each rule follows
:class:`~pref_torchrl.acquisition.ConfidenceFilter` (``decide`` and ``decide_pairs``).
"""
from __future__ import annotations

import math

import torch

__all__ = ["UCBLCBFilter", "ThresholdFilter", "win_probability", "delta_stats", "DEFENDER_WINS", "CHALLENGER_WINS",
           "UNCERTAIN"]

DEFENDER_WINS, CHALLENGER_WINS, UNCERTAIN = 1, -1, 0
_RULES = ("thesis", "paired")


def _check_returns(defender: torch.Tensor, challengers: torch.Tensor) -> None:
    if challengers.ndim != 2 or defender.ndim != 1 or defender.shape[0] != challengers.shape[0]:
        raise ValueError(
            "expected per-member returns: defender [K] and challengers [K, M]; got "
            f"{tuple(defender.shape)} and {tuple(challengers.shape)}"
        )
    if challengers.shape[0] < 2:
        raise ValueError("uncertainty needs at least K=2 ensemble members")
    if not (torch.isfinite(defender).all() and torch.isfinite(challengers).all()):
        raise ValueError("ensemble returns hold NaN or inf: the reward model has diverged")


def delta_stats(defender: torch.Tensor, challengers: torch.Tensor,
                rule: str = "thesis") -> tuple[torch.Tensor, torch.Tensor]:
    """Mean and std of Delta = R(challenger) - R(defender), per challenger.

    Args:
        defender: per-member returns ``[K]`` (one defender) or ``[K, M]`` (aligned pairs).
        challengers: ``[K, M]``.
        rule: ``"thesis"`` (eq. 3.13-3.14: s_Delta = sqrt(s_c^2 + s_d^2)) or ``"paired"``
            (mean and std over members of d_k = R_k(chal) - R_k(def)).
    """
    if rule not in _RULES:
        raise ValueError(f"rule must be one of {_RULES}, got {rule!r}")
    d_ret = defender.unsqueeze(1) if defender.ndim == 1 else defender
    if rule == "thesis":
        mu_delta = challengers.mean(0) - d_ret.mean(0)
        s_delta = torch.sqrt(challengers.var(0, correction=1) + d_ret.var(0, correction=1))
    else:
        d = challengers - d_ret
        mu_delta, s_delta = d.mean(0), d.std(0, correction=1)
    return mu_delta, s_delta


def _decisions(wins_0: torch.Tensor, wins_1: torch.Tensor) -> torch.Tensor:
    out = torch.zeros(wins_0.shape, dtype=torch.long)
    out[wins_0] = DEFENDER_WINS
    out[wins_1] = CHALLENGER_WINS
    return out


def win_probability(defender: torch.Tensor, challengers: torch.Tensor, rule: str = "thesis",
                    std_scale: float = 1.0) -> torch.Tensor:
    """P(challenger beats defender) = Phi(mu_Delta / (std_scale * s_Delta)) (thesis eq. 3.15).

    Args:
        defender: per-member returns ``[K]``; challengers: ``[K, M]``.
        rule: ``"thesis"`` (s_Delta from each segment's own spread) or ``"paired"``
            (from the members' paired differences).
        std_scale: temperature applied to s_Delta (see ``TemperatureScaling``).

    Examples:
        >>> import torch
        >>> from pref_torchrl.acquisition import win_probability
        >>> d = torch.tensor([0.0, 0.0, 0.0])
        >>> c = torch.tensor([[1.0, -1.0], [2.0, -2.0], [3.0, -3.0]])
        >>> [round(p, 3) for p in win_probability(d, c).tolist()]
        [0.977, 0.023]
    """
    _check_returns(defender, challengers)
    mu_delta, s_delta = delta_stats(defender, challengers, rule)
    z = mu_delta / (std_scale * s_delta).clamp_min(1e-12)
    return 0.5 * (1.0 + torch.erf(z / math.sqrt(2.0)))


class _PairRule:
    """Shared by the rules: one defender against many challengers is a batch of aligned pairs."""

    def decide(self, defender: torch.Tensor, challengers: torch.Tensor) -> torch.Tensor:
        """One defender ``[K]`` against challengers ``[K, M]``: decisions ``[M]``."""
        _check_returns(defender, challengers)
        return self.decide_pairs(defender.unsqueeze(1).expand_as(challengers), challengers)

    def decide_pairs(self, returns_0: torch.Tensor, returns_1: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError


class UCBLCBFilter(_PairRule):
    """The UCB/LCB augmentation rule (thesis Algorithm 2).

    ``thesis`` rule: the defender wins if ``LCB(def) > UCB(chal)`` and the challenger if
    ``LCB(chal) > UCB(def)``, with ``UCB/LCB = mu +- beta * s`` from each segment's own
    ensemble spread (eq. 3.8-3.11). ``paired`` rule: decide when the interval
    ``mean(d) +- beta * std(d)`` of the members' paired differences ``d_k = R_k(def) -
    R_k(chal)`` excludes 0.

    Args:
        beta (float): interval width in standard deviations (> 0; thesis default 3).
        rule (str): ``"thesis"`` or ``"paired"``.
        std_scale (float): temperature multiplying every std (calibration, > 0).

    Examples:
        >>> import torch
        >>> from pref_torchrl.acquisition import UCBLCBFilter
        >>> defender = torch.tensor([10.0, 10.5, 9.5])
        >>> challengers = torch.tensor([[0.0, 9.0, 30.0], [0.5, 12.0, 30.5], [-0.5, 8.0, 29.5]])
        >>> UCBLCBFilter(beta=3.0).decide(defender, challengers).tolist()
        [1, 0, -1]
    """

    def __init__(self, beta: float = 3.0, rule: str = "thesis", std_scale: float = 1.0) -> None:
        if not beta > 0:
            raise ValueError(f"beta must be > 0 (interval half-width in stds), got {beta}")
        if rule not in _RULES:
            raise ValueError(f"rule must be one of {_RULES}, got {rule!r}")
        if not std_scale > 0:
            raise ValueError(f"std_scale must be > 0, got {std_scale}")
        self.beta, self.rule, self.std_scale = float(beta), rule, float(std_scale)

    def decide_pairs(self, returns_0: torch.Tensor, returns_1: torch.Tensor) -> torch.Tensor:
        """Aligned pairs ``[K, P]`` each: ``+1`` seg_0 wins, ``-1`` seg_1 wins, ``0`` uncertain."""
        if returns_0.shape != returns_1.shape or returns_0.ndim != 2:
            raise ValueError(f"expected two [K, P] tensors, got {tuple(returns_0.shape)} and {tuple(returns_1.shape)}")
        _check_returns(returns_0[:, 0], returns_1)
        b = self.beta * self.std_scale
        if self.rule == "thesis":
            mu_0, s_0 = returns_0.mean(0), returns_0.std(0, correction=1)
            mu_1, s_1 = returns_1.mean(0), returns_1.std(0, correction=1)
            wins_0 = (mu_0 - b * s_0) > (mu_1 + b * s_1)
            wins_1 = (mu_1 - b * s_1) > (mu_0 + b * s_0)
        else:
            d = returns_0 - returns_1
            mean, std = d.mean(0), d.std(0, correction=1)
            wins_0 = (mean - b * std) > 0
            wins_1 = (mean + b * std) < 0
        return _decisions(wins_0, wins_1)


class ThresholdFilter(_PairRule):
    """Margin pseudo-labels (ADPO/SURF style): decide when ``|mu(def) - mu(chal)| > gamma``.

    It ignores the ensemble's spread: the thesis's foil for the UCB/LCB rule.

    Args:
        gamma (float): margin on the mean segment returns (> 0).

    Examples:
        >>> import torch
        >>> from pref_torchrl.acquisition import ThresholdFilter
        >>> ThresholdFilter(gamma=1.0).decide(torch.tensor([2.0, 2.0]),
        ...                                   torch.tensor([[0.0, 2.5, 5.0], [0.0, 2.5, 5.0]])).tolist()
        [1, 0, -1]
    """

    def __init__(self, gamma: float) -> None:
        if not gamma > 0:
            raise ValueError(f"gamma must be > 0, got {gamma}")
        self.gamma = float(gamma)

    def decide_pairs(self, returns_0: torch.Tensor, returns_1: torch.Tensor) -> torch.Tensor:
        """Aligned pairs ``[K, P]`` each: ``+1`` seg_0 wins, ``-1`` seg_1 wins, ``0`` uncertain."""
        if returns_0.shape != returns_1.shape or returns_0.ndim != 2:
            raise ValueError(f"expected two [K, P] tensors, got {tuple(returns_0.shape)} and {tuple(returns_1.shape)}")
        margin = returns_0.mean(0) - returns_1.mean(0)
        return _decisions(margin > self.gamma, margin < -self.gamma)
