"""Statistics across pools with unequal seeds: runs pooled as they are, each pool resampled with its own size."""
from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from pref_torchrl.metrics.across_tasks import (
    iqm_difference_with_ci,
    iqm_with_ci,
    performance_profile,
    probability_of_improvement,
)

# one fixed input with five seeds on each of three pools, and what 86115ea gave for it (the tracked suite tables
# are computed so): pools with equal seeds must keep these numbers to the last bit
X = {"a": [0.61, 0.72, 0.55, 0.93, 0.48], "b": [0.31, 0.44, 0.29, 0.52, 0.38], "c": [0.81, 0.77, 0.9, 0.69, 0.85]}
Y = {"a": [0.58, 0.64, 0.57, 0.81, 0.5], "b": [0.33, 0.35, 0.3, 0.41, 0.36], "c": [0.8, 0.7, 0.88, 0.71, 0.79]}


def _bootstrap(samples, statistic, seed):
    res = stats.bootstrap(samples, statistic, n_resamples=300, method="percentile", vectorized=True, axis=-1,
                          random_state=np.random.default_rng(seed))
    return res.confidence_interval.low, res.confidence_interval.high


def test_a_pool_of_one_seed_is_pooled_as_one_run_not_repeated():
    """The IQM of the five runs is 0.2; repeating the single-seed pool's run four times gave 0.55."""
    assert iqm_with_ci({"p1": [0.9], "p2": [0.2] * 4}) == pytest.approx((0.2, 0.2, 0.2))
    # 5 and 10 seeds ("shape mismatch" before): the IQM of the 15 runs, each pool resampled with its own size
    five, ten = np.array([0.9, 0.8, 0.7, 0.6, 0.5]), np.array([0.2, 0.3] * 5)
    point, lo, hi = iqm_with_ci({"p1": five, "p2": ten}, num_resamples=300, seed=2)
    assert point == pytest.approx(stats.trim_mean(np.concatenate([five, ten]), 0.25))
    assert (lo, hi) == pytest.approx(_bootstrap(
        [five, ten], lambda a, b, axis: stats.trim_mean(np.concatenate([a, b], -1), 0.25, axis=-1), 2))
    # a single run resamples to itself: the interval is the other pool's resampling beside that one run
    four = np.array([0.2, 0.3, 0.4, 0.5])
    point, lo, hi = iqm_with_ci({"p1": [0.9], "p2": four}, num_resamples=300, seed=2)
    assert point == pytest.approx(stats.trim_mean([0.9, 0.2, 0.3, 0.4, 0.5], 0.25))
    fixed = lambda b, axis: stats.trim_mean(np.concatenate([np.full((*b.shape[:-1], 1), 0.9), b], -1), 0.25, axis=-1)  # noqa: E731
    assert (lo, hi) == pytest.approx(_bootstrap([four], fixed, 2))


def test_profiles_count_every_run_once_and_single_seed_pools_are_resampled_without_error():
    x = {"p1": [0.9], "p2": [0.2, 0.3, 0.4, 0.5]}
    y = {"p1": [0.5], "p2": [0.1, 0.2, 0.3, 0.3]}
    # "each sample in `data` must contain two or more observations" before
    share, low, high = performance_profile(x, [0.25, 0.6], num_resamples=300)
    assert share.tolist() == pytest.approx([4 / 5, 1 / 5])  # runs above 0.25: 0.9, 0.3, 0.4, 0.5
    assert np.all(low <= share) and np.all(share <= high)
    # the share of all six runs, not the mean of the pools' shares (1 and 3/4: 0.875)
    assert performance_profile({"p1": [0.9, 0.8], "p2": [0.2, 0.3, 0.4, 0.5]}, [0.25])[0].tolist() == \
        pytest.approx([5 / 6])
    # P(X > Y) is a mean over pools by definition: p1 1 (0.9 > 0.5); p2 (1.5 + 3 + 4 + 4) / 16 over its 16 pairs
    point, lo, hi = probability_of_improvement(x, y, num_resamples=300)
    assert point == pytest.approx((1 + 12.5 / 16) / 2) and lo <= point <= hi
    # the paired difference needs the same seeds of both methods on each pool
    with pytest.raises(ValueError, match=r"^iqm_difference_with_ci: task 'p1' has 3 seeds of x and 2 of y; the "
                                         r"difference is paired by seed \(run i of both shares seed i\): pair them"):
        iqm_difference_with_ci({"p1": [0.1, 0.2, 0.3]}, {"p1": [0.15, 0.25]})
    # pools of unequal sizes, each paired: the difference of the pooled IQMs
    d = iqm_difference_with_ci(x, y, num_resamples=300)
    assert d[0] == pytest.approx(stats.trim_mean([0.9, 0.2, 0.3, 0.4, 0.5], 0.25)
                                 - stats.trim_mean([0.5, 0.1, 0.2, 0.3, 0.3], 0.25))
    # equal seeds: the numbers of 86115ea, exactly
    assert iqm_with_ci(X, num_resamples=300, seed=5) == (0.6211111111111111, 0.5521666666666667, 0.6895277777777777)
    assert iqm_difference_with_ci(X, Y, num_resamples=300, seed=5) == (0.036666666666666625, 0.007194444444444477,
                                                                        0.061111111111111005)
    assert probability_of_improvement(X, Y, num_resamples=300, seed=5) == (0.5733333333333334, 0.3530000000000001,
                                                                            0.7733333333333334)
    assert [v.tolist() for v in performance_profile(X, [0.4, 0.7], num_resamples=300, seed=5)] == [
        [0.7999999999999999, 0.4000000000000001], [0.6666666666666666, 0.2], [0.9333333333333332, 0.5333333333333333]]
