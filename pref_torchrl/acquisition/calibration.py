"""Calibration mitigations of thesis section 3.5.3: temperature scaling and adaptive beta."""
from __future__ import annotations

import math

import torch

__all__ = ["TemperatureScaling", "AdaptiveBeta"]


def _phi(z: torch.Tensor) -> torch.Tensor:
    return 0.5 * (1.0 + torch.erf(z / math.sqrt(2.0)))


class TemperatureScaling:
    """Fits a temperature T on labelled pairs so that Phi(mu_Delta / (T * s_Delta)) is calibrated.

    ``T > 1`` means the ensemble was over-confident (its spread too small): the UCB/LCB
    intervals and P(win) should use ``T * s``; pass ``temperature`` as ``std_scale`` to
    :class:`UCBLCBFilter` / :class:`ActiveDethroning`. T is found by a bounded 1-D search
    on log T minimising the negative log-likelihood (``scipy.optimize.minimize_scalar``).

    Args:
        bounds (tuple): search range for T.

    Examples:
        >>> import torch
        >>> from pref_torchrl.acquisition import TemperatureScaling
        >>> g = torch.Generator().manual_seed(0)
        >>> delta = torch.randn(4000, generator=g) * 2          # true return gaps
        >>> mu = delta + torch.randn(4000, generator=g)          # estimate with error std 1 ...
        >>> s = torch.full((4000,), 0.25)                        # ... but a claimed std of 0.25
        >>> label = (delta > 0).float()                          # P(seg_1 wins) = 1 if Delta > 0
        >>> t = TemperatureScaling().fit(mu, s, label)
        >>> 2.0 < t < 8.0
        True
    """

    def __init__(self, bounds: tuple[float, float] = (0.05, 50.0)) -> None:
        if not 0 < bounds[0] < bounds[1]:
            raise ValueError(f"bounds must satisfy 0 < low < high, got {bounds}")
        self.bounds = bounds
        self.temperature = 1.0

    def probability(self, mu_delta: torch.Tensor, s_delta: torch.Tensor) -> torch.Tensor:
        return _phi(mu_delta / (self.temperature * s_delta).clamp_min(1e-12))

    def fit(self, mu_delta: torch.Tensor, s_delta: torch.Tensor, label: torch.Tensor) -> float:
        """Fits T on pairs: mu/s of Delta = R(seg_1) - R(seg_0), label = P(seg_1 wins) observed."""
        from scipy.optimize import minimize_scalar

        mu, s, y = (torch.as_tensor(x, dtype=torch.float64).reshape(-1) for x in (mu_delta, s_delta, label))
        if not (mu.shape == s.shape == y.shape) or mu.numel() == 0:
            raise ValueError("mu_delta, s_delta and label must be non-empty and of equal length")
        if (s <= 0).any():
            raise ValueError("s_delta must be > 0")
        keep = y != 0.5
        mu, s, y = mu[keep], s[keep], y[keep]

        def nll(log_t: float) -> float:
            p = _phi(mu / (math.exp(log_t) * s)).clamp(1e-9, 1 - 1e-9)
            return float(-(y * p.log() + (1 - y) * (1 - p).log()).mean())

        res = minimize_scalar(nll, bounds=(math.log(self.bounds[0]), math.log(self.bounds[1])), method="bounded")
        self.temperature = float(math.exp(res.x))
        return self.temperature


class AdaptiveBeta:
    """beta annealed from ``start`` (4.0) to ``end`` (2.0) as the ensemble's ECE improves.

    ``beta = end + (start - end) * clip((ece - ece_low) / (ece_high - ece_low), 0, 1)``, and it
    never rises again (an annealing schedule, not a controller): a temporary ECE spike does
    not re-widen the intervals.

    Args:
        start, end (float): widest and narrowest beta (start >= end > 0).
        ece_high (float): ECE at or above which beta stays at ``start``.
        ece_low (float): ECE at or below which beta reaches ``end``.

    Examples:
        >>> from pref_torchrl.acquisition import AdaptiveBeta
        >>> sched = AdaptiveBeta()
        >>> [sched.update(e) for e in (0.3, 0.10, 0.2, 0.02)]
        [4.0, 3.0, 3.0, 2.0]
    """

    def __init__(self, start: float = 4.0, end: float = 2.0, ece_high: float = 0.15, ece_low: float = 0.05) -> None:
        if not start >= end > 0:
            raise ValueError(f"need start >= end > 0, got start={start}, end={end}")
        if not ece_high > ece_low >= 0:
            raise ValueError(f"need ece_high > ece_low >= 0, got {ece_high}, {ece_low}")
        self.start, self.end, self.ece_high, self.ece_low = start, end, ece_high, ece_low
        self.beta = float(start)

    def update(self, ece: float) -> float:
        if not math.isfinite(ece):
            return self.beta
        frac = min(1.0, max(0.0, (ece - self.ece_low) / (self.ece_high - self.ece_low)))
        self.beta = min(self.beta, self.end + (self.start - self.end) * frac)
        return round(self.beta, 10)
