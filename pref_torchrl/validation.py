"""The thesis's validation checkpoints 1-4 (section 4.3) as functions that return their figures.

Tests assert the pass criteria on them and ``launch/checkpoints.py`` prints them; users can
run them on their own ensemble settings.
"""
from __future__ import annotations

import math
import random

import torch

from .acquisition import CHALLENGER_WINS, UNCERTAIN, ActiveDethroning, UCBLCBFilter, win_probability
from .graph import PreferenceGraph
from .metrics import auto_label_precision, pearson_r
from .pools.toy import make_pair_dataset
from .reward import EnsembleTrainer, RewardEnsemble

__all__ = ["calibration_check", "augmentation_check", "ucb_lcb_check", "dethroning_check"]


def _trained_ensemble(num_pairs: int, num_train: int, seed: int, max_steps: int = 150,
                      target_accuracy: float | None = 0.97):
    """The checkpoints' ensemble: trained with PEBBLE's stop at 97% train accuracy, as when the
    checkpoints were first measured. Trained all 150 steps instead (``target_accuracy=None``) it
    grows overconfident on 100 labels: checkpoint 3's precision falls to 0.948 / 0.868 / 0.996
    (seeds 0-2; docs/checkpoints.md)."""
    segs, pairs = make_pair_dataset(num_pairs=num_pairs, horizon=5, seed=seed)
    ens = RewardEnsemble(2, 1, num_members=5, seed=seed)
    EnsembleTrainer(ens, lr=1e-3, max_steps=max_steps, target_accuracy=target_accuracy,
                    seed=seed).train(pairs[:num_train], segs)
    with torch.no_grad():
        returns = ens.segment_returns(segs)
    return returns, pairs


def calibration_check(seed: int = 0, return_data: bool = False) -> dict:
    """Checkpoint 1: 1000 synthetic pairs, train on 80%, correlate uncertainty and error on 20%.

    Returns:
        ``pair_r``: Pearson r between the held-out comparisons' uncertainty
        P(win)(1 - P(win)) (P(win) = Phi(mu_Delta / s_Delta), eq. 3.15) and their error
        |mean_k P_k(seg_1 > seg_0) - y| (pass: > 0.5); ``segment_r``: the thesis's literal
        per-segment version, r between s(sigma) and |a * mu + b - R_true| with the affine map
        fitted on the training segments. With ``return_data``, also ``uncertainty`` and
        ``pair_error`` (the held-out pairs' arrays behind ``pair_r``, for the report's scatter).

    Examples:
        >>> from pref_torchrl.validation import calibration_check
        >>> calibration_check(seed=0)["pair_r"] > 0.5
        True
    """
    returns, pairs = _trained_ensemble(1000, 800, seed)
    train, test = pairs[:800], pairs[800:]
    r0, r1 = returns[:, test["seg_0"]], returns[:, test["seg_1"]]
    s_delta = torch.sqrt(r0.var(0) + r1.var(0))
    p_win = 0.5 * (1 + torch.erf((r1.mean(0) - r0.mean(0)) / s_delta / math.sqrt(2)))
    pair_error = (torch.sigmoid(r1 - r0).mean(0) - test["label"]).abs()
    mu, s = returns.mean(0), returns.std(0)
    true = torch.empty_like(mu)
    true[pairs["seg_0"]], true[pairs["seg_1"]] = pairs["return_0"], pairs["return_1"]
    tr = torch.cat([train["seg_0"], train["seg_1"]])
    te = torch.cat([test["seg_0"], test["seg_1"]])
    coef = torch.linalg.lstsq(torch.stack([mu[tr], torch.ones(len(tr))], 1), true[tr, None]).solution.squeeze()
    segment_error = (coef[0] * mu + coef[1] - true).abs()
    out = {"pair_r": pearson_r(p_win * (1 - p_win), pair_error), "segment_r": pearson_r(s[te], segment_error[te])}
    if return_data:
        out.update(uncertainty=(p_win * (1 - p_win)).numpy(), pair_error=pair_error.numpy())
    return out


def augmentation_check(num_insertions: int = 100, num_segments: int = 60, seed: int = 0) -> list[float]:
    """Checkpoint 2: closure edges / direct edges after each of ``num_insertions`` random answers.

    Answers are random pairs ordered by a hidden ranking (a consistent teacher). Pass: the
    last ratio > 1.5.

    Examples:
        >>> from pref_torchrl.validation import augmentation_check
        >>> augmentation_check()[-1] > 1.5
        True
    """
    rng = random.Random(seed)
    order = list(range(num_segments))
    rng.shuffle(order)
    rank = {v: i for i, v in enumerate(order)}
    g = PreferenceGraph()
    ratios = []
    while g.counts()["human"] < num_insertions:
        a, b = rng.sample(range(num_segments), 2)
        g.add_edge(*((a, b) if rank[a] < rank[b] else (b, a)))
        ratios.append(g.num_edges() / g.counts()["human"])
    return ratios


def ucb_lcb_check(seed: int = 0, beta: float = 3.0, rule: str = "thesis") -> tuple[float, int]:
    """Checkpoint 3: 500 pairs with known truth, ensemble trained on 100 of them.

    Returns:
        ``(precision, count)`` of the UCB/LCB auto-labels on the 400 held-out pairs (pass:
        precision > 0.95 with a non-zero count).

    Examples:
        >>> from pref_torchrl.validation import ucb_lcb_check
        >>> precision, count = ucb_lcb_check(seed=0)
        >>> precision > 0.95 and count > 0
        True
    """
    returns, pairs = _trained_ensemble(500, 100, seed)
    held = pairs[100:]
    decision = UCBLCBFilter(beta=beta, rule=rule).decide_pairs(returns[:, held["seg_0"]], returns[:, held["seg_1"]])
    decided = decision != UNCERTAIN
    return auto_label_precision((decision[decided] == CHALLENGER_WINS).float(), held["label"][decided])


def dethroning_check(num_candidates: int = 100, top: int = 10, seed: int = 0) -> torch.Tensor:
    """Checkpoint 4: P(win) of the ``top`` best-scored of candidates whose P(win) spans [0, 1].

    Candidates get exact ensemble means and stds so that P(win) runs evenly over
    [0.005, 0.995]. Pass: every returned value within 0.5 +- 0.1.

    Examples:
        >>> from pref_torchrl.validation import dethroning_check
        >>> bool(((dethroning_check() - 0.5).abs() <= 0.1).all())
        True
    """
    gen = torch.Generator().manual_seed(seed)
    target = torch.linspace(0.005, 0.995, num_candidates)[torch.randperm(num_candidates, generator=gen)]
    z = torch.erfinv(2 * target - 1) * math.sqrt(2)  # Phi^-1
    base = torch.randn(5, num_candidates + 1, generator=gen, dtype=torch.float64)
    base = ((base - base.mean(0)) / base.std(0)).float()  # exact mean 0, std 1 per segment
    defender = base[:, 0]
    # every s = 1, so s_Delta = sqrt(2) and mu_Delta = z * sqrt(2) gives P(win) = target
    candidates = base[:, 1:] + z * math.sqrt(2)
    p = win_probability(defender, candidates)
    best = torch.topk(ActiveDethroning().scores(defender, candidates), top).indices
    return p[best]
