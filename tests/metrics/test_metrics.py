"""Metrics: correlations, augmentation ratio, precision, ECE, queries-to-threshold."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from pref_torchrl.metrics import (
    augmentation_ratio,
    auto_label_precision,
    expected_calibration_error,
    pearson_r,
    queries_to_threshold,
    spearman_rho,
)


def test_rank_and_linear_correlation():
    x = np.arange(20.0)
    assert spearman_rho(x, np.exp(x / 5)) == pytest.approx(1.0)
    assert pearson_r(x, np.exp(x / 5)) < 0.95
    assert spearman_rho(torch.tensor(x), torch.tensor(-x)) == pytest.approx(-1.0)
    assert math.isnan(spearman_rho([1.0, 1.0, 1.0], [1.0, 2.0, 3.0]))
    with pytest.raises(ValueError, match="length"):
        spearman_rho([1.0, 2.0], [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="NaN"):
        pearson_r([1.0, float("nan")], [1.0, 2.0])


def test_augmentation_ratio_breakdown():
    ratio, parts = augmentation_ratio({"human": 20, "auto": 12, "transitive": 32, "equal": 3})
    assert ratio == pytest.approx(3.2)
    assert parts == {"human": 1.0, "auto": 0.6, "transitive": 1.6}
    assert math.isnan(augmentation_ratio({"human": 0, "auto": 4})[0])


def test_precision_and_ece():
    assert auto_label_precision([1, 1, 0], [1, 0, 0]) == (pytest.approx(2 / 3), 3)
    p, n = auto_label_precision([], [])
    assert math.isnan(p) and n == 0
    rng = np.random.default_rng(0)
    probs = rng.uniform(0, 1, 20000)
    calibrated = (rng.uniform(0, 1, 20000) < probs).astype(float)
    assert expected_calibration_error(probs, calibrated) < 0.02
    overconfident = np.where(probs > 0.5, 0.99, 0.01)
    assert expected_calibration_error(overconfident, calibrated) > 0.2
    with pytest.raises(ValueError, match="n_bins"):
        expected_calibration_error(probs, calibrated, n_bins=0)


def test_queries_to_threshold():
    assert queries_to_threshold([5, 10, 15], [0.8, 0.91, 0.85], 0.9) == 10.0
    assert queries_to_threshold([5, 10], [0.1, float("nan")], 0.9) == math.inf


def test_iqm_bootstrap_and_t_intervals():
    import numpy as np
    from scipy import stats

    from pref_torchrl.metrics import bootstrap_ci, iqm, mean_ci

    x = np.array([0.0, 0.7, 0.75, 0.8, 0.85, 0.9, 0.95, 5.0])
    assert iqm(x) == pytest.approx(np.mean([0.75, 0.8, 0.85, 0.9]))  # the outliers do not move it
    lo, hi = bootstrap_ci(x, "iqm", seed=0)
    assert lo <= iqm(x) <= hi
    mlo, mhi = bootstrap_ci(x, "mean", seed=0)
    assert mhi - mlo > hi - lo  # the mean's interval feels the outlier
    tlo, thi = mean_ci([1.0, 2.0, 3.0, 4.0])
    half = stats.t.ppf(0.975, 3) * np.std([1, 2, 3, 4], ddof=1) / 2
    assert (tlo, thi) == pytest.approx((2.5 - half, 2.5 + half))
    assert bootstrap_ci([0.3]) == (0.3, 0.3) and mean_ci([0.3]) == (0.3, 0.3)
    with pytest.raises(ValueError, match="statistic"):
        bootstrap_ci(x, "median")


def _graph_with_returns(returns):
    """A preference graph whose store holds one-step segments with these true returns."""
    from tensordict import TensorDict

    from pref_torchrl.graph import PreferenceGraph

    n = len(returns)
    g = PreferenceGraph()
    g.add_segments(TensorDict({"observation": torch.zeros(n, 1, 2), "segment_id": torch.arange(n).unsqueeze(-1),
                               ("next", "reward"): torch.tensor(returns).reshape(n, 1, 1),
                               ("next", "other"): torch.tensor([5.0, 0.0, 1.0, 1.0][:n]).reshape(n, 1, 1)},
                              [n, 1]))
    return g


def test_ground_truth_evaluator_counts_pseudo_labels_as_made():
    from tensordict import TensorDict

    from pref_torchrl.graph import AddOutcome
    from pref_torchrl.metrics.ground_truth import GroundTruthEvaluator

    g = _graph_with_returns([0.0, 1.0, 2.0, 2.0])
    truth = GroundTruthEvaluator(g)
    assert math.isnan(truth.auto_precision) and truth.metrics()["n_auto_checked"] == 0
    # label = P(seg_1 wins): 0 > 1 is wrong, 2 > 1 right; on a tie (2, 3) "seg_0 wins" counts as right
    # and "seg_1 wins" as wrong, whichever way the graph stores the edge
    labels = TensorDict({"seg_0": torch.tensor([0, 1, 2, 2]), "seg_1": torch.tensor([1, 2, 3, 3]),
                         "label": torch.tensor([0.0, 1.0, 0.0, 1.0])}, [4])
    outcomes = [g.add_preference(s0, s1, lab, source="auto")
                for s0, s1, lab in zip(*(labels[k].tolist() for k in ("seg_0", "seg_1", "label")), strict=True)]
    # the last label contradicts the one before it: the graph rejects it, the evaluator still counts it
    assert outcomes[-1] is AddOutcome.CONTRADICTION and g.counts()["auto"] == 3
    truth.observe(labels)
    assert (truth.checked, truth.correct) == (4, 2) and truth.auto_precision == 0.5
    again = GroundTruthEvaluator(g)
    again.load_state_dict(truth.state_dict())
    assert (again.checked, again.correct) == (4, 2)
    # wrong labels of the training set (edges 0 > 1, 2 > 1, 2 > 3): 0 > 1 is wrong, a tie is never wrong
    errors = truth.label_errors(g.training_edges())
    assert (errors["labels_auto"], errors["wrong_auto"], errors["wrong_transitive"]) == (3, 1, 0)
    assert truth.label_errors(g.training_edges()[:0])["wrong_auto"] == 0
    # another ground truth, returns (5, 0, 1, 1): 3 of the 4 pseudo-labels right, no edge wrong
    other = GroundTruthEvaluator(g, reward_key=("next", "other"))
    other.observe(labels)
    assert (other.checked, other.correct) == (4, 3)
    assert other.label_errors(g.training_edges())["wrong_auto"] == 0
