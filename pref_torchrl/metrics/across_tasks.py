"""Statistics across tasks (pools), the way the field reports them: the rliable protocol.

Agarwal et al. (2021), "Deep RL at the edge of the statistical precipice": with a few seeds per
task, report the **interquartile mean** (IQM) of the scores of all (task, seed) runs, with a
**stratified bootstrap** interval (seeds resampled within each task, so every task keeps its
number of runs), the **probability of improvement** of one method over another (the mean over
tasks of P(X > Y), ties counting one half), and **performance profiles** (the share of runs
scoring above each threshold tau).

Tasks may hold different numbers of seeds. The IQM and the profiles pool the runs as they are
(a task with more runs weighs more; no run is repeated to even them out), and each resample
draws every task's runs from that task with its own size (a task with a single run is the
same in every resample). The probability of improvement is a mean over tasks by definition,
and the paired difference (:func:`iqm_difference_with_ci`) needs the same seeds of both methods
on each task. The resampling is ``scipy.stats.bootstrap`` with one sample per task (it
resamples each sample on its own: exactly the stratified bootstrap), not a hand-written loop;
the ``rliable`` package itself is not needed. The one exception is the paired difference of two
methods' IQMs (:func:`iqm_difference_with_ci`), whose per-task draw must be shared by both
methods, which scipy's ``paired=True`` does not do per task.

Scores are given per task: ``{task: array of per-seed scores}``.

Examples:
    >>> import numpy as np
    >>> from pref_torchrl.metrics.across_tasks import iqm_with_ci, probability_of_improvement
    >>> a = {"pool_a": np.array([0.6, 0.7, 0.8, 0.9]), "pool_b": np.array([0.2, 0.3, 0.4, 0.5])}
    >>> b = {"pool_a": np.array([0.1, 0.2, 0.3, 0.4]), "pool_b": np.array([0.0, 0.1, 0.2, 0.3])}
    >>> round(iqm_with_ci(a)[0], 3)          # the mean of the middle half of all 8 scores
    0.55
    >>> probability_of_improvement(a, b)[0]  # every run of a beats every run of b on pool_a, most on pool_b
    0.9375
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from scipy import stats

__all__ = ["iqm_difference_with_ci", "iqm_with_ci", "performance_profile", "probability_of_improvement"]


def _tasks(scores: Mapping[str, Sequence[float]], what: str) -> list[np.ndarray]:
    if not scores:
        raise ValueError(f"{what}: no tasks")
    out = []
    for task, values in scores.items():
        x = np.asarray(values, dtype=np.float64).reshape(-1)
        if x.size == 0:
            raise ValueError(f"{what}: task {task!r} has no scores")
        if not np.isfinite(x).all():
            raise ValueError(f"{what}: task {task!r} holds NaN or inf scores")
        out.append(x)
    return out


def _interval(samples: list[np.ndarray], statistic, level: float, num_resamples: int, seed: int):
    """Percentile stratified-bootstrap interval of ``statistic(*samples, axis=-1)``.

    Each sample is resampled on its own, with its own size. A sample of one run resamples to
    itself, so it is passed to ``statistic`` as it is (scipy resamples only samples of two or more).
    """
    if not 0 < level < 1:
        raise ValueError(f"level must be in (0, 1), got {level}")
    point = statistic(*samples, axis=-1)
    if all(s.size < 2 or np.all(s == s[0]) for s in samples):  # nothing to resample
        return point, point, point
    drawn = [i for i, s in enumerate(samples) if s.size > 1]
    resampled = statistic
    if len(drawn) < len(samples):

        def resampled(*xs, axis=-1):
            given = dict(zip(drawn, xs, strict=True))
            return statistic(*(given.get(i, s) for i, s in enumerate(samples)), axis=axis)

    res = stats.bootstrap([samples[i] for i in drawn], resampled, confidence_level=level, n_resamples=num_resamples,
                          method="percentile", vectorized=True, axis=-1, random_state=np.random.default_rng(seed))
    return point, res.confidence_interval.low, res.confidence_interval.high


def iqm_with_ci(scores: Mapping[str, Sequence[float]], level: float = 0.95, num_resamples: int = 2000,
                seed: int = 0) -> tuple[float, float, float]:
    """(IQM, low, high): the interquartile mean of every (task, seed) score and its stratified-bootstrap interval.

    The IQM is ``scipy.stats.trim_mean(x, 0.25)`` of all scores pooled (rliable's
    ``metrics.aggregate_iqm``): every run counts once, so a task with more seeds weighs more.
    The interval resamples each task's runs within the task, each task with its own number of
    runs (a task with one run is the same in every resample).

    Examples:
        >>> from pref_torchrl.metrics.across_tasks import iqm_with_ci
        >>> [round(v, 3) for v in iqm_with_ci({"p1": [0.9], "p2": [0.2, 0.2, 0.2, 0.2]})]  # the five runs' IQM
        [0.2, 0.2, 0.2]
    """
    samples = _tasks(scores, "iqm_with_ci")

    def statistic(*xs, axis=-1):
        return stats.trim_mean(np.concatenate(_batch(xs), axis=-1), 0.25, axis=-1)

    point, lo, hi = _interval(samples, statistic, level, num_resamples, seed)
    return float(point), float(lo), float(hi)


def iqm_difference_with_ci(x: Mapping[str, Sequence[float]], y: Mapping[str, Sequence[float]], level: float = 0.95,
                           num_resamples: int = 2000, seed: int = 0) -> tuple[float, float, float]:
    """(IQM(x) - IQM(y), low, high), seeds paired: the interval resamples each task's seeds, the
    same draw for both methods (run ``i`` of ``x`` and of ``y`` share seed ``i``: the same held-out
    split and candidates), so what the pool and seed make easy or hard cancels.

    Both must score the same tasks with the same number of seeds. Written by hand: scipy's
    ``bootstrap(paired=True)`` draws one set of indices for every sample at once, not one per task.

    Examples:
        >>> import numpy as np
        >>> from pref_torchrl.metrics.across_tasks import iqm_difference_with_ci
        >>> y = {"a": np.array([0.1, 0.5, 0.9]), "b": np.array([0.2, 0.4, 0.6])}
        >>> x = {t: v + 0.05 for t, v in y.items()}        # better by 0.05 on every seed
        >>> [round(v, 3) for v in iqm_difference_with_ci(x, y)]
        [0.05, 0.05, 0.05]
    """
    if set(x) != set(y):
        raise ValueError(f"iqm_difference_with_ci: the methods score different tasks ({sorted(set(x) ^ set(y))})")
    if not 0 < level < 1:
        raise ValueError(f"level must be in (0, 1), got {level}")
    tasks = sorted(x)
    xs = _tasks({t: x[t] for t in tasks}, "iqm_difference_with_ci")
    ys = _tasks({t: y[t] for t in tasks}, "iqm_difference_with_ci")
    for t, a, b in zip(tasks, xs, ys, strict=True):
        if a.size != b.size:
            raise ValueError(f"iqm_difference_with_ci: task {t!r} has {a.size} seeds of x and {b.size} of y; the "
                             "difference is paired by seed (run i of both shares seed i): pair them, the same seeds "
                             "of both methods on every task")
    point = stats.trim_mean(np.concatenate(xs), 0.25) - stats.trim_mean(np.concatenate(ys), 0.25)
    rng = np.random.default_rng(seed)
    idx = [rng.integers(0, a.size, (num_resamples, a.size)) for a in xs]  # one draw per task, both methods
    bx = np.concatenate([a[i] for a, i in zip(xs, idx, strict=True)], axis=1)
    by = np.concatenate([b[i] for b, i in zip(ys, idx, strict=True)], axis=1)
    diff = stats.trim_mean(bx, 0.25, axis=1) - stats.trim_mean(by, 0.25, axis=1)
    alpha = (1 - level) / 2
    return float(point), float(np.quantile(diff, alpha)), float(np.quantile(diff, 1 - alpha))


def _batch(xs):
    """Bootstrap batches give every sample the same leading shape; point estimates have none."""
    lead = np.broadcast_shapes(*(x.shape[:-1] for x in xs))
    return [np.broadcast_to(x, (*lead, x.shape[-1])) for x in xs]


def _p_greater(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """P(X > Y) + P(X = Y) / 2 over all pairs of the last axes (the Mann-Whitney U / (n m))."""
    diff = x[..., :, None] - y[..., None, :]
    return ((diff > 0) + 0.5 * (diff == 0)).mean(axis=(-2, -1))


def probability_of_improvement(x: Mapping[str, Sequence[float]], y: Mapping[str, Sequence[float]],
                               level: float = 0.95, num_resamples: int = 2000,
                               seed: int = 0) -> tuple[float, float, float]:
    """(P(X > Y), low, high): the mean over tasks of the chance that a run of ``x`` beats one of ``y``.

    Both must score the same tasks. Per task, P(X > Y) counts every pair of a run of ``x`` and a
    run of ``y`` (ties one half), whatever their numbers of runs; each task weighs alike (the
    mean over tasks is the statistic's definition). The interval resamples each method's seeds
    within each task, with their own sizes.
    0.5 is "no better"; an interval above 0.5 is an improvement (rliable's
    ``metrics.probability_of_improvement``).
    """
    if set(x) != set(y):
        raise ValueError(f"probability_of_improvement: the methods score different tasks ({sorted(set(x) ^ set(y))})")
    tasks = sorted(x)
    xs = _tasks({t: x[t] for t in tasks}, "probability_of_improvement")
    ys = _tasks({t: y[t] for t in tasks}, "probability_of_improvement")
    samples = [s for pair in zip(xs, ys, strict=True) for s in pair]

    def statistic(*s, axis=-1):
        s = _batch(s)
        return np.mean([_p_greater(s[2 * i], s[2 * i + 1]) for i in range(len(tasks))], axis=0)

    point, lo, hi = _interval(samples, statistic, level, num_resamples, seed)
    return float(point), float(lo), float(hi)


def performance_profile(scores: Mapping[str, Sequence[float]], taus: Sequence[float], level: float = 0.95,
                        num_resamples: int = 2000, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(share, low, high) per ``tau``: the share of all runs scoring above ``tau``, with
    stratified-bootstrap intervals (rliable's ``create_performance_profile``).

    Every run counts once, as in :func:`iqm_with_ci`: with as many runs in every task, that is
    the mean over tasks of each task's share.

    Examples:
        >>> from pref_torchrl.metrics.across_tasks import performance_profile
        >>> performance_profile({"p1": [0.9, 0.8], "p2": [0.2, 0.3, 0.4, 0.5]}, [0.25], num_resamples=100)[0]
        array([0.83333333])
    """
    samples = _tasks(scores, "performance_profile")
    taus = np.asarray(taus, dtype=np.float64)
    alike = len({s.size for s in samples}) == 1
    share, low, high = [], [], []
    for tau in taus:

        def statistic(*xs, axis=-1, tau=tau):
            xs = _batch(xs)
            if alike:  # the same share; this order of the sums keeps the figures of equal seeds as they were
                return np.mean([(x > tau).mean(axis=-1) for x in xs], axis=0)
            return (np.concatenate(xs, axis=-1) > tau).mean(axis=-1)

        point, lo, hi = _interval(samples, statistic, level, num_resamples, seed)
        share.append(point), low.append(lo), high.append(hi)
    return np.array(share, dtype=float), np.array(low, dtype=float), np.array(high, dtype=float)
