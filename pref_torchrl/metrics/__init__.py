"""Metrics of reward learning: correlation, augmentation, pseudo-label precision, calibration.

Plain functions on array-likes (numpy, lists or CPU tensors); no torch-heavy imports.
:class:`~pref_torchrl.metrics.ground_truth.GroundTruthEvaluator` (loaded on first use) judges
a preference graph's labels by the true reward.
:func:`strict_json` writes a dict of metrics as standard JSON.
"""
from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence

import numpy as np
from scipy import stats

from .labels import label_coverage, label_errors

__all__ = [
    "augmentation_ratio",
    "auto_label_precision",
    "bootstrap_ci",
    "expected_calibration_error",
    "GroundTruthEvaluator",
    "iqm",
    "normalized_auc",
    "largest_fall_after_best",
    "label_coverage",
    "label_errors",
    "mean_ci",
    "pearson_r",
    "queries_to_threshold",
    "spearman_rho",
    "strict_json",
]


def _flat(x, name: str) -> np.ndarray:
    arr = np.asarray(x.detach().cpu() if hasattr(x, "detach") else x, dtype=np.float64).reshape(-1)
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} holds NaN or inf")
    return arr


def _pair(pred, true) -> tuple[np.ndarray, np.ndarray]:
    p, t = _flat(pred, "predicted"), _flat(true, "true")
    if p.shape != t.shape:
        raise ValueError(f"predicted and true values differ in length: {p.size} vs {t.size}")
    if p.size < 2:
        raise ValueError("a correlation needs at least 2 values")
    return p, t


def spearman_rho(predicted, true) -> float:
    """Spearman rank correlation of predicted vs true segment returns (NaN if one is constant).

    Examples:
        >>> from pref_torchrl.metrics import spearman_rho
        >>> spearman_rho([1.0, 2.0, 3.0], [10.0, 20.0, 25.0])
        1.0
    """
    p, t = _pair(predicted, true)
    if np.ptp(p) == 0 or np.ptp(t) == 0:
        return float("nan")
    return float(stats.spearmanr(p, t).statistic)


def pearson_r(x, y) -> float:
    """Pearson correlation (NaN if one side is constant).

    Examples:
        >>> from pref_torchrl.metrics import pearson_r
        >>> round(pearson_r([1.0, 2.0, 3.0], [2.0, 4.0, 6.5]), 3)
        0.998
    """
    p, t = _pair(x, y)
    if np.ptp(p) == 0 or np.ptp(t) == 0:
        return float("nan")
    return float(stats.pearsonr(p, t).statistic)


def augmentation_ratio(counts: Mapping[str, int]) -> tuple[float, dict[str, float]]:
    """R_aug = (human + auto + transitive) / human, with the per-source ratios.

    Args:
        counts: label counts by source (``human``, ``auto``, ``transitive``), e.g.
            ``PreferenceGraph.counts()``; ``human`` may be the number of queries asked.

    Returns:
        ``(ratio, {"human": 1.0, "auto": auto/human, "transitive": transitive/human})``;
        ratio is NaN before the first human label.

    Examples:
        >>> from pref_torchrl.metrics import augmentation_ratio
        >>> augmentation_ratio({"human": 10, "auto": 5, "transitive": 17})
        (3.2, {'human': 1.0, 'auto': 0.5, 'transitive': 1.7})
    """
    human = int(counts.get("human", 0))
    parts = {src: int(counts.get(src, 0)) for src in ("human", "auto", "transitive")}
    if any(v < 0 for v in parts.values()):
        raise ValueError(f"label counts must be >= 0, got {parts}")
    if human == 0:
        return float("nan"), {src: float("nan") for src in parts}
    return sum(parts.values()) / human, {src: v / human for src, v in parts.items()}


def auto_label_precision(predicted_labels, true_labels) -> tuple[float, int]:
    """Share of pseudo-labels that match the truth, and how many there were.

    Labels are P(seg_1 > seg_0) in {0, 1}; NaN precision when there are none.

    Examples:
        >>> from pref_torchrl.metrics import auto_label_precision
        >>> auto_label_precision([0, 1, 1, 0], [0, 1, 0, 0])
        (0.75, 4)
    """
    p = np.asarray(predicted_labels, dtype=np.float64).reshape(-1)
    t = np.asarray(true_labels, dtype=np.float64).reshape(-1)
    if p.shape != t.shape:
        raise ValueError(f"predicted and true labels differ in length: {p.size} vs {t.size}")
    if p.size == 0:
        return float("nan"), 0
    return float(np.mean(p == t)), int(p.size)


def expected_calibration_error(probabilities, outcomes, n_bins: int = 10) -> float:
    """ECE of binary predictions (thesis eq. 3.19).

    Args:
        probabilities: predicted P(seg_1 > seg_0) per pair.
        outcomes: the true label per pair (0 or 1).
        n_bins: equal-width confidence bins over [0.5, 1].

    Examples:
        >>> from pref_torchrl.metrics import expected_calibration_error
        >>> expected_calibration_error([0.9, 0.9, 0.1, 0.1], [1, 1, 0, 0])  # right, but under-confident
        0.1
    """
    if n_bins < 1:
        raise ValueError(f"n_bins must be >= 1, got {n_bins}")
    p = _flat(probabilities, "probabilities")
    y = _flat(outcomes, "outcomes")
    if p.shape != y.shape:
        raise ValueError(f"probabilities and outcomes differ in length: {p.size} vs {y.size}")
    if p.size == 0:
        return float("nan")
    if ((p < 0) | (p > 1)).any():
        raise ValueError("probabilities must lie in [0, 1]")
    confidence = np.maximum(p, 1 - p)
    correct = ((p >= 0.5) == (y >= 0.5)).astype(np.float64)
    edges = np.linspace(0.5, 1.0, n_bins + 1)
    bins = np.clip(np.digitize(confidence, edges[1:-1], right=True), 0, n_bins - 1)
    ece = 0.0
    for b in range(n_bins):
        mask = bins == b
        if mask.any():
            ece += mask.mean() * abs(correct[mask].mean() - confidence[mask].mean())
    return round(float(ece), 12)


def queries_to_threshold(queries: Sequence[float], values: Sequence[float], threshold: float) -> float:
    """Queries at the first point where the curve exceeds ``threshold`` (inf if never).

    A NaN value (rho undefined at that evaluation) never exceeds it.

    Examples:
        >>> from pref_torchrl.metrics import queries_to_threshold
        >>> queries_to_threshold([10, 20, 30], [0.5, 0.92, 0.95], 0.9)
        20.0
    """
    q = np.asarray(queries, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    if q.shape != v.shape:
        raise ValueError(f"queries and values differ in length: {q.size} vs {v.size}")
    above = np.flatnonzero(np.nan_to_num(v, nan=-np.inf) > threshold)
    return float(q[above[0]]) if above.size else float("inf")


# ---------------------------------------------------------------------------- across seeds
def normalized_auc(queries: Sequence[float], values: Sequence[float], budget: float) -> float:
    """The area under a rho-vs-queries curve over ``[0, budget]`` queries, divided by ``budget``.

    The curve is a step function: the model evaluated after ``queries[i]`` answers holds until the
    next evaluation (the model a user would have had), and before the first evaluation it counts
    as 0 (nothing learnt from the teacher yet). A method that reaches rho 1 at once scores 1; one
    that gets there later scores less, so it goes on separating methods after both reach 0.9.
    A NaN value within the budget makes the area NaN (it is not skipped here: the tables'
    :func:`~pref_torchrl.evaluation.aggregate.load_runs` names such evaluations and decides).

    Examples:
        >>> from pref_torchrl.metrics import normalized_auc
        >>> normalized_auc([10, 50, 100], [0.5, 0.9, 1.0], budget=100)   # (40 x 0.5 + 50 x 0.9 + 0 x 1) / 100
        0.65
    """
    if not budget > 0:
        raise ValueError(f"budget must be > 0, got {budget}")
    q = np.asarray(queries, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    if q.shape != v.shape or q.ndim != 1:
        raise ValueError(f"queries and values must be 1-D of one length, got {q.shape} and {v.shape}")
    if np.any(np.diff(q) < 0):
        raise ValueError("queries must not decrease along the curve")
    keep = q <= budget
    q, v = q[keep], v[keep]
    if q.size == 0:
        return 0.0
    ends = np.append(q[1:], budget)
    return float(np.sum((ends - q) * v) / budget)


def largest_fall_after_best(values: Sequence[float]) -> float:
    """How far a learning curve falls after its best: ``max(v) - min(v[argmax(v):])``.

    0 for a curve whose best is its last point; the suite counts the runs where rho falls by more
    than 0.05 after its best (a later update unlearns what earlier answers taught). Dips before
    the best are not counted: early curves are noisy while few answers are in.

    Examples:
        >>> from pref_torchrl.metrics import largest_fall_after_best
        >>> round(largest_fall_after_best([0.5, 0.9, 0.8, 0.95, 0.7, 0.9]), 2)   # 0.95 -> 0.7
        0.25
        >>> largest_fall_after_best([0.4, 0.3, 0.9])   # the dip comes before the best
        0.0
    """
    v = np.asarray(values, dtype=np.float64)
    if v.size == 0:
        return 0.0
    best = int(np.argmax(v))
    return float(v[best] - v[best:].min())


def iqm(values) -> float:
    """Interquartile mean: the mean of the middle 50% (``scipy.stats.trim_mean(x, 0.25)``).

    B-Pref reports it (via rliable) because it is robust to the odd diverged seed yet uses
    more of the data than the median.

    Examples:
        >>> from pref_torchrl.metrics import iqm
        >>> iqm([0.0, 1.0, 2.0, 3.0, 100.0, 4.0, 5.0, 6.0])
        3.5
    """
    return float(stats.trim_mean(_flat(values, "values"), 0.25))


def bootstrap_ci(values, statistic: str = "iqm", level: float = 0.95, num_resamples: int = 2000,
                 seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap confidence interval of ``statistic`` (``"iqm"`` or ``"mean"``) over seeds.

    Uses ``scipy.stats.bootstrap``; with fewer than 2 values (or all equal) the interval
    collapses to the point estimate.

    Examples:
        >>> from pref_torchrl.metrics import bootstrap_ci
        >>> lo, hi = bootstrap_ci([0.8, 0.85, 0.9, 0.95, 0.7], "mean")
        >>> lo < 0.84 < hi
        True
    """
    if statistic not in ("iqm", "mean"):
        raise ValueError(f"statistic must be 'iqm' or 'mean', got {statistic!r}")
    x = _flat(values, "values")
    if not 0 < level < 1:
        raise ValueError(f"level must be in (0, 1), got {level}")
    point = iqm(x) if statistic == "iqm" else float(x.mean())
    if x.size < 2 or np.all(x == x[0]):
        return point, point

    def fn(a, axis):
        return stats.trim_mean(a, 0.25, axis=axis) if statistic == "iqm" else np.mean(a, axis=axis)

    res = stats.bootstrap((x,), fn, confidence_level=level, n_resamples=num_resamples, method="percentile",
                          random_state=np.random.default_rng(seed))
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def mean_ci(values, level: float = 0.95) -> tuple[float, float]:
    """Student-t confidence interval of the mean over seeds (half-width 0 for one value).

    Examples:
        >>> from pref_torchrl.metrics import mean_ci
        >>> lo, hi = mean_ci([1.0, 2.0, 3.0])
        >>> round(lo, 2), round(hi, 2)
        (-0.48, 4.48)
    """
    x = _flat(values, "values")
    m = float(x.mean())
    if x.size < 2:
        return m, m
    half = float(stats.t.ppf(0.5 + level / 2, x.size - 1) * x.std(ddof=1) / np.sqrt(x.size))
    return m - half, m + half


def _finite_or_none(value):
    if isinstance(value, Mapping):
        return {k: _finite_or_none(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite_or_none(v) for v in value]
    if hasattr(value, "item") and not isinstance(value, (str, bytes)):
        value = value.item()  # numpy scalars and one-element tensors -> Python numbers
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value  # json.dumps names what it cannot write


def strict_json(obj, **kwargs) -> str:
    """``json.dumps`` of ``obj`` with every NaN or infinite number written as ``null``.

    Python's ``json`` writes bare ``NaN`` and ``Infinity``, which are not JSON: strict readers
    (``jq``, JavaScript, Go) refuse the whole file. A metric that is undefined (rho against a
    constant) or never reached (queries to a threshold) reads as ``null`` instead. numpy scalars
    and one-element tensors are written as numbers.

    Args:
        obj: dicts, lists, tuples, strings, numbers, ``None``.
        **kwargs: passed to ``json.dumps`` (e.g. ``indent``).

    Examples:
        >>> from pref_torchrl.metrics import strict_json
        >>> strict_json({"final_rho": float("nan"), "queries_to_0.9": float("inf"), "queries": 100})
        '{"final_rho": null, "queries_to_0.9": null, "queries": 100}'
    """
    return json.dumps(_finite_or_none(obj), allow_nan=False, **kwargs)


def __getattr__(name: str):
    # the ground-truth evaluator reads segment stores (torch, tensordict): imported on first use
    if name == "GroundTruthEvaluator":
        from .ground_truth import GroundTruthEvaluator

        return GroundTruthEvaluator
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
