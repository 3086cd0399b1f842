"""The online table of results/feedback/README.md: SAC runs from preferences, one row per method.

    pref-torchrl-online results/feedback/runs_online_cartpole
    pref-torchrl-online results/feedback/runs_online_cartpole \
        --out results/feedback/online_cartpole/online.md

Reads the runs of a ``python -m pref_torchrl -m ... 'hydra.sweep.subdir=${method.name}/seed${seed}'``
multirun (``<runs>/<method>/seed<k>/summary.json`` and ``history.csv``). Columns: the final true
return of each seed and their mean; the mean over seeds of the last three evaluations (one
evaluation of a policy that is still learning swings widely); the final reward rho; the teacher's
strict and "equal" answers; pseudo- plus transitive labels; the wall time of a run; and the paired
t-test p (by seed) of the final true return and of the last-three mean against ``--reference``
(``n/a`` where fewer than two seeds pair up: a t-test needs two).
``pref-torchrl-aggregate`` tables the reward side of the same runs (rho against queries).

:func:`scores_table` (``--scores``) puts each run between the online bounds: its score is the
mean of its last three evaluations (success rate where the env reports success, else true
return), and its **normalized score** is ``(score - lower) / (upper - lower)``, with ``upper``
and ``lower`` the mean scores over seeds of ``true_reward`` (SAC on the env's reward) and
``no_feedback`` (SAC on a frozen, untrained reward ensemble). Columns: the normalized score of
each seed, their IQM with a 95% bootstrap interval, the mean, the seeds at 0.9 or more, the
queries the first evaluation at 0.9 had asked (median over seeds; "-" where most seeds never got
there; the bounds ask none), the normalized AUC (the mean normalized score over all evaluations: how
early a run learns, not only where it ends; added after the first CartPole curves showed methods
that end alike but learn at different speeds), and paired t-tests by seed of the score and of the
AUC against each baseline. Its first line states the bounds and
their margin, which decides whether the task separates anything.

The bounds normalize a row only where they were run as the row was (:func:`run_scores`): in every
setting but those of the query loop (:data:`QUERY_LOOP_SETTINGS`), which only the preference learner
reads, since a bound asks no query and never trains its ensemble:

* ``feedback.*``: when, how many and from which candidates queries are asked (budget,
  ``query_every``, ``queries_per_session``, ``num_candidates``, ``min_labels_for_auto``,
  ``calibration``, QPA's ``recent_episodes``; ``segment_length`` also cuts the held-out segments,
  which only rho reads, never a score);
* ``teacher.*``: the teacher is never asked;
* ``graph.*``: the preference graph gets no answer;
* ``reward_model.lr``, ``batch_size``, ``max_steps``, ``target_accuracy`` and ``weight_decay``: how
  an update trains the ensemble, which a bound never updates (``reward_model.num_cells`` must match:
  ``no_feedback`` trains SAC on the untrained ensemble of that shape);
* ``agent.recent_share``: QPA's share of each SAC batch is drawn from the recent episodes only while
  query budget is left, and a bound has none;
* ``checkpoint_every_queries``: query sessions between checkpoints (a bound checkpoints at its end).

Every other setting must agree, the env (``env.name`` from the summary where a run records no
config), ``total_frames``, the warm-up, the agent, ``relabel``, the entropy reward and the
evaluation (``eval.episodes``) among them. Rows of settings no bound was run under are left out of
the scores, each listed with the settings that differ; runs whose settings hold no pair of bounds
(a ``true_reward`` run at ``total_frames=5000`` beside ``no_feedback`` and the methods at 15000), or
hold two pairs (Pendulum's bounds beside CartPole's), are refused. So is a margin that does not
separate the bounds: a normalized score divides by ``upper - lower``, and a margin that is noise
or next to nothing turns any difference into a huge score. The bounds must bound (``upper >
lower``), have two or more seeds each, differ by a Welch t-test on their per-seed scores at ``p <``
:data:`MARGIN_ALPHA` (0.05), and their margin must be at least :data:`MIN_MARGIN_SHARE` (1%) of the
bounds' scale, ``max(|upper|, |lower|)``: a margin that is significant but tiny (seeds that agree to
the last digit, 500.0 against 499.5) says that the env's reward teaches the agent next to nothing
more than none, and a score 0.1% above the upper bound would read as 2.0. Each refusal names the
bounds' runs, their seeds and scores and the p.

:func:`evaluations_table` (``--evaluations``) gives every evaluation's raw score, seed by seed.

Runs that differ in a setting other than their method and seed (another teacher, budget or
schedule; :func:`~pref_torchrl.run_settings.comparison_settings`) never replace each other
or share a row: each group of settings gets rows of its own, named by the settings that tell the
groups apart (``hybrid (teacher.preset='mistake')``), and is compared with the reference's row of
the same group.

A run that cannot be tabled (a broken summary, a history without one evaluation, an unfinished run)
never hides the others: each table ends with a "Left out" list naming it and why. A method asked
for (``--methods``) that has no run is refused, in every table.

Examples:
    >>> import json, tempfile
    >>> from pathlib import Path
    >>> from pref_torchrl.evaluation.online import online_table
    >>> runs = Path(tempfile.mkdtemp())
    >>> for method, returns in {"a": [10, 20], "b": [30, 45]}.items():
    ...     for seed, ret in enumerate(returns):
    ...         run = runs / method / f"seed{seed}"
    ...         run.mkdir(parents=True)
    ...         summary = {"method": method, "seed": seed, "final_true_return": ret, "final_rho": 0.9,
    ...                    "human": 6, "equal": 4,
    ...                    "auto": 1, "transitive": 2, "wall_time_s": 60.0}
    ...         _ = (run / "summary.json").write_text(json.dumps(summary))
    ...         _ = (run / "history.csv").write_text(f"frames,rho,true_return\\n1000,0,0\\n2000,0.9,{ret}\\n")
    >>> print(online_table(runs, reference="b").splitlines()[2])
    | a | 0-1 | 10 / 20 | 15 | 7.5 | 0.900 | 6 / 4 | 3 | 1.0 min | 0.07 | 0.07 |
"""
from __future__ import annotations

import argparse
import json
import logging
import math
from pathlib import Path

import numpy as np
from scipy import stats

from ..run_settings import comparison_settings
from .aggregate import differing_settings, group_by_settings, load_runs

__all__ = ["BOUNDS_OF", "MARGIN_ALPHA", "MIN_MARGIN_SHARE", "QUERY_LOOP_SETTINGS", "bound_settings",
           "evaluations_table", "load_online_runs", "main", "online_table", "plot_online_curves", "run_scores",
           "scores_table"]

LAST = 3  # evaluations averaged in the "last 3" column

#: the settings of the query loop, as dotted keys or groups: the bounds need not share them with the rows
#: they normalize (the module docstring says why each is here)
QUERY_LOOP_SETTINGS = ("feedback", "teacher", "graph", "reward_model.lr", "reward_model.batch_size",
                       "reward_model.max_steps", "reward_model.target_accuracy", "reward_model.weight_decay",
                       "agent.recent_share", "checkpoint_every_queries")

#: the bounds' margin must be significant: Welch's t-test of their per-seed scores below this p
MARGIN_ALPHA = 0.05

#: ... and at least this share of the bounds' scale, max(|upper|, |lower|)
MIN_MARGIN_SHARE = 0.01

logger = logging.getLogger(__name__)


def load_online_runs(runs: Path | list[Path], left_out: list[str] | None = None) -> dict[str, dict[int, dict]]:
    """``{row: {seed: run + {"last_mean": ..., "group": ...}}}`` for every complete run under ``runs``.

    A row is a method, or, when the runs differ in settings other than method and seed, a method
    and the settings of its group (``"hybrid (teacher.preset='mistake')"``; ``group`` holds the
    part in brackets). The runs are read by :func:`~pref_torchrl.evaluation.aggregate.load_runs`
    (summary plus ``history.csv``); a broken or incomplete run, or one whose history holds no
    evaluation (no ``true_return``), is logged and left out, its line (``"<dir>: <why>"``) appended
    to ``left_out``.

    Raises:
        FileNotFoundError: no run is left to table (naming those left out).
    """
    dirs = [Path(r) for r in runs] if isinstance(runs, (list, tuple)) else [Path(runs)]
    found, skipped = load_runs(dirs)
    groups = group_by_settings(found)
    keys = differing_settings(groups)
    out: dict[str, dict[int, dict]] = {}
    for settings, members in groups:
        group = ", ".join(f"{k}={settings.get(k, '(unset)')!r}" for k in keys)
        for run in members:
            evals = [r["true_return"] for r in _history(run) if not math.isnan(r.get("true_return", math.nan))]
            if not evals:  # one run without an evaluation must not hide the others
                skipped.append(f"{run['dir']}: holds no evaluation (column true_return of history.csv)")
                continue
            out.setdefault(_row_name(run["method"], group), {})[int(run["seed"])] = {
                **run, "group": group, "settings": {k: json.dumps(settings.get(k, "(unset)"), default=str)
                                                    for k in keys},
                "last_mean": float(np.mean(evals[-LAST:]))}
    for line in skipped:
        logger.warning("run left out: %s", line)
    if left_out is not None:
        left_out.extend(skipped)
    if not out:
        raise FileNotFoundError(f"no complete run (summary.json and history.csv) under {_where(dirs)}"
                                + (f"; left out: {'; '.join(skipped)}" if skipped else ""))
    for seeds in out.values():
        for run in seeds.values():
            run["score_curve"] = _score_curve(run)
            run["score"] = float(np.mean([v for _, _, v in run["score_curve"][-LAST:]]))
    return out


def bound_settings(run: dict) -> dict:
    """The settings a bound must share with ``run`` to normalize it: its
    :func:`~pref_torchrl.run_settings.comparison_settings` but those of the query loop
    (:data:`QUERY_LOOP_SETTINGS`), and its env (the summary's where the run records no config).

    Examples:
        >>> from pref_torchrl.evaluation.online import bound_settings
        >>> bound_settings({"env": "cartpole", "config": {"total_frames": 15000, "feedback": {"budget": 20},
        ...                                               "reward_model": {"lr": 0.001, "num_cells": [64]}}})
        {'total_frames': 15000, 'reward_model.num_cells': [64], 'env.name': 'cartpole'}
    """
    out = {k: v for k, v in comparison_settings(run).items()
           if not any(k == q or k.startswith(q + ".") for q in QUERY_LOOP_SETTINGS)}
    out.setdefault("env.name", run.get("env", "(unset)"))
    return out


def _where(runs) -> str:
    """``runs`` (a directory or several) as a message names them."""
    dirs = runs if isinstance(runs, (list, tuple)) else [runs]
    return ", ".join(str(d) for d in dirs)


def _check_methods(found: dict[str, dict[int, dict]], methods: list[str] | None, runs) -> list[str]:
    """``methods`` (default: every method found, sorted), each of which must have runs."""
    have = set(_method_of(found).values())
    methods = methods or sorted(have)
    missing = [m for m in methods if m not in have]
    if missing:
        raise ValueError(f"no runs under {_where(runs)} for method(s) {missing}; found {sorted(have)}")
    return methods


def _left_out_lines(left_out: list[str]) -> str:
    """The lines a table ends with: each run (or row) that was not tabled, and why; none if none was."""
    if not left_out:
        return ""
    return "\n\nLeft out:\n" + "\n".join(f"- {line}" for line in left_out)


#: the online bounds, (upper, lower): SAC on the env's reward, and on a frozen untrained ensemble
BOUNDS_OF = ("true_reward", "no_feedback")


def _row_field(found: dict[str, dict[int, dict]], key: str) -> dict:
    """Each row's ``key`` (``"method"``, ``"group"``, ``"settings"``: a row is a method and a settings group,
    so every seed of a row shares them)."""
    return {row: next(iter(seeds.values()))[key] for row, seeds in found.items()}


def _settings_of(found: dict[str, dict[int, dict]]) -> dict[str, dict[str, str]]:
    """Each row's settings (the keys that differ between groups)."""
    return _row_field(found, "settings")


def _method_of(found: dict[str, dict[int, dict]]) -> dict[str, str]:
    """Each row's method."""
    return _row_field(found, "method")


def _rows_in_order(found: dict[str, dict[int, dict]], methods: list[str]) -> list[str]:
    """The rows of ``methods``, in that order; a method's settings groups in the order they were found."""
    method_of = _method_of(found)
    return [row for m in methods for row in found if method_of[row] == m]


def _history(run: dict) -> list[dict]:
    """Every row of a run's ``history.csv``: the policy's evaluations count where the reward's rho is NaN too
    (:func:`~pref_torchrl.evaluation.aggregate.load_runs`' ``curve`` keeps the rows with a rho)."""
    return run["rows"]


def _score_curve(run: dict) -> list[tuple[float, float, float]]:
    """``(frames, queries, score)`` of each evaluation: its success rate where the env reports one, else its
    true return."""
    key = "success" if any("success" in r for r in _history(run)) else "true_return"
    return [(r["frames"], r.get("queries", 0.0), r[key]) for r in _history(run)
            if not math.isnan(r.get(key, math.nan))]


def run_scores(found: dict[str, dict[int, dict]], upper: str = BOUNDS_OF[0], lower: str = BOUNDS_OF[1]
               ) -> tuple[dict[str, dict[int, float]], dict]:
    """``({row: {seed: normalized score}}, bounds)`` for the rows of :func:`load_online_runs` that share the
    bounds' settings.

    A bound normalizes the rows run as it was, in every setting but those of the query loop
    (:func:`bound_settings`); the runs must hold exactly one such set of settings with both bounds. The
    rows of other settings get no score: ``bounds["left_out"]`` holds ``{row: why}``. ``bounds`` also
    holds ``upper`` and ``lower`` (the mean score over each bound's seeds), their per-seed scores
    (merged over the bound's rows, which differ only in settings of the query loop), ``upper_row`` (a row
    of the upper bound, in the bounds' settings group), the margin ``upper - lower`` and the Welch t-test
    ``p`` of the per-seed scores.

    Raises:
        ValueError: a bound has no runs; no settings hold both bounds, or several do; the bounds do not
            bound (upper <= lower), have fewer than two seeds each, or their margin is not significant
            (Welch p >= :data:`MARGIN_ALPHA`) or tiny (below :data:`MIN_MARGIN_SHARE` of max(|upper|, |lower|)).
    """
    method_of = _method_of(found)
    for name in (upper, lower):
        if name not in method_of.values():
            raise ValueError(f"no runs of the bound {name!r}; the rows found: {sorted(found)}")
    # the rows by the settings a bound must share with them, in the order found
    parts: dict[str, list[str]] = {}
    settings_of: dict[str, dict] = {}
    for row, seeds in found.items():
        settings = bound_settings(next(iter(seeds.values())))  # the rows' runs agree on every setting
        key = json.dumps(settings, sort_keys=True, default=str)
        parts.setdefault(key, []).append(row)
        settings_of[key] = settings
    complete = [k for k, rows in parts.items() if {upper, lower} <= {method_of[r] for r in rows}]
    keys = differing_settings([(settings_of[k], []) for k in parts])

    def describe(k: str) -> str:
        return ", ".join(f"{key}={settings_of[k].get(key, '(unset)')!r}" for key in keys)

    where = _where(sorted({str(Path(run["dir"]).parent.parent) for seeds in found.values() for run in seeds.values()}))
    if len(complete) != 1:
        groups = "; ".join(f"{describe(k)}: {', '.join(parts[k])}" for k in parts)
        if not complete:
            raise ValueError(f"no settings hold both bounds {upper!r} and {lower!r} among the runs under {where}: "
                             "a bound normalizes only rows run as it was, in every setting but those of the query "
                             f"loop, and these runs differ in {', '.join(keys)} ({groups}); run the missing bound "
                             "under the rows' settings")
        raise ValueError(f"the runs under {where} hold the bounds {upper!r} and {lower!r} under {len(complete)} "
                         f"settings ({groups}): one scores table normalizes by one pair of bounds, table each "
                         "settings' runs apart")
    main = complete[0]
    rows = parts[main]

    def bound(name: str) -> dict[int, float]:
        names = [r for r in rows if method_of[r] == name]
        merged: dict[int, float] = {}
        for row in names:
            for seed, run in found[row].items():
                if seed in merged and merged[seed] != run["score"]:
                    raise ValueError(f"the bound {name!r} has runs of seed {seed} in several settings groups with "
                                     f"different scores ({names}): table each group's runs apart")
                merged[seed] = run["score"]
        return merged

    up, low = bound(upper), bound(lower)
    u, lo = float(np.mean(list(up.values()))), float(np.mean(list(low.values())))

    def seen(name: str, scores: dict[int, float]) -> str:
        return (f"{name} {np.mean(list(scores.values())):.6g} (seed{'s' * (len(scores) > 1)} {_seeds(scores)}: "
                f"{', '.join(f'{scores[s]:.6g}' for s in sorted(scores))})")

    bounds = f"{seen(upper, up)} and {seen(lower, low)}, runs under {where}"
    if not u > lo:
        raise ValueError(f"the bounds do not bound: {upper} scores {u:g} on average, {lower} {lo:g} ({bounds})")
    if len(up) < 2 or len(low) < 2:
        raise ValueError(f"the bounds' margin cannot be tested with fewer than two seeds of each bound ({bounds}): "
                         "a normalized score divides by it, so run two or more seeds of each")
    if np.ptp(list(up.values())) == 0 and np.ptp(list(low.values())) == 0:
        p = 0.0  # every seed alike on both sides: the margin is exact (Welch's test has no variance to use)
    else:
        p = float(stats.ttest_ind(list(up.values()), list(low.values()), equal_var=False).pvalue)
    if not p < MARGIN_ALPHA:
        raise ValueError(f"the bounds do not separate: {bounds}; margin {u - lo:.3g}, Welch p {p:.2g} >= "
                         f"{MARGIN_ALPHA:g}: a normalized score would divide by noise")
    scale = max(abs(u), abs(lo))
    if u - lo < MIN_MARGIN_SHARE * scale:
        raise ValueError(f"the bounds' margin is tiny: {bounds}; margin {u - lo:.3g} (Welch p {p:.2g}) is below "
                         f"{MIN_MARGIN_SHARE:.0%} of their scale max(|upper|, |lower|) = {scale:.4g}: the env's reward "
                         "teaches next to nothing more than none, and a normalized score would blow up any difference")
    scores = {row: {seed: (run["score"] - lo) / (u - lo) for seed, run in found[row].items()} for row in rows}
    left_out = {}
    for k, others in parts.items():
        if k != main:
            diff = [key for key in keys if settings_of[k].get(key, "(unset)") != settings_of[main].get(key, "(unset)")]
            why = ", ".join(f"{key}={settings_of[k].get(key, '(unset)')!r} (the bounds': "
                            f"{settings_of[main].get(key, '(unset)')!r})" for key in diff)
            for row in others:
                left_out[row] = f"no bounds were run under its settings: {why}"
    return scores, {"upper": u, "lower": lo, "margin": u - lo, "upper_scores": up, "lower_scores": low,
                    "upper_name": upper, "lower_name": lower, "p": p,
                    "upper_row": next(r for r in rows if method_of[r] == upper), "left_out": left_out}


def _normalized_auc(run: dict, lo: float, hi: float) -> float:
    """The mean normalized score over a run's evaluations: the area under its normalized learning curve
    per frame (evaluations are evenly spaced), which credits learning early as well as ending high."""
    return float(np.mean([(value - lo) / (hi - lo) for _, _, value in run["score_curve"]]))


def _queries_to(run: dict, lo: float, hi: float, level: float) -> float:
    """Queries asked by the first evaluation whose normalized score reaches ``level``; NaN if none does."""
    for _, queries, value in run["score_curve"]:
        if (value - lo) / (hi - lo) >= level:
            return queries
    return math.nan


def scores_table(runs: Path | list[Path], methods: list[str] | None = None,
                 baselines: tuple[str, ...] = ("pebble_uniform", "pebble_disagreement"), level: float = 0.9) -> str:
    """The normalized-score table of the online runs under ``runs`` (one directory or several).

    Args:
        runs: sweep directories (``<runs>/<method>/seed<k>/``); runs of one task.
        methods: the rows, in order (each row of every settings group); default: every method found.
        baselines: the methods the paired tests compare with, those of them with runs (in the same
            settings group, else the nearest group that has the baseline: the fewest settings that differ, ties to the
            bounds' group; ``n/a`` where fewer than two seeds pair up). With several settings groups,
            a last column tests each row outside the bounds' group against the same method in the
            nearest other group (QPA's options against the method without them; QPA's options at
            budget 20 against budget 20 without them).
        level: the normalized score the "at level" columns count.
    """
    from ..metrics.across_tasks import iqm_with_ci

    left_out: list[str] = []
    found = load_online_runs(runs, left_out)
    methods = _check_methods(found, methods, runs)
    scores, b = run_scores(found)
    # the rows the bounds normalize; the others are listed at the end, with the settings that differ
    left_out += [f"{row} ({len(found[row])} runs): {why}" for row, why in b["left_out"].items()
                 if _method_of(found)[row] in methods]
    found = {row: seeds for row, seeds in found.items() if row in scores}
    method_of = _method_of(found)
    group_of = _row_field(found, "group")
    rows = _rows_in_order(found, methods)
    baselines = tuple(x for x in baselines if x in method_of.values())  # no column for a baseline the task did not run
    settings_of = _settings_of(found)
    # several settings groups (QPA's options, a smaller budget, both, beside the task's own runs): each row of
    # another group is also tested against the same method in the nearest other group, the one whose settings
    # differ from the row's in the fewest keys (ties to the bounds' group, the settings the task runs under)
    main_group = group_of[b["upper_row"]]
    groups = len(set(group_of.values())) > 1
    up, low = list(b["upper_scores"].values()), list(b["lower_scores"].values())
    lines = [f"Bounds: {b['upper_name']} {b['upper']:.3g} (sd {np.std(up):.3g}, {len(up)} seeds), {b['lower_name']} "
             f"{b['lower']:.3g} (sd {np.std(low):.3g}, {len(low)} seeds); margin {b['margin']:.3g} "
             f"(Welch p {b['p']:.2g}). Score: the mean of the last {LAST} evaluations.", "",
             f"| method | seeds | normalized score per seed | IQM [95% CI] | mean | seeds >= {level:g} | "
             f"median queries to {level:g} | raw score (mean) | queries | normalized AUC (mean) | " + " | ".join(
                 f"p vs {x} (score / AUC)" for x in baselines)
             + (" | p vs the same method in the nearest settings (score / AUC)" if groups else "") + " |",
             "|" + " --- |" * (10 + len(baselines) + groups)]
    auc = {row: {s: _normalized_auc(run, b["lower"], b["upper"]) for s, run in seeds.items()}
           for row, seeds in found.items()}

    def nearest(method: str, row: str, other_group: bool = False) -> str | None:
        """The row of ``method`` whose settings differ least from ``row``'s (``row`` itself if it qualifies)."""
        rows_of = [r for r in found if method_of[r] == method and not (other_group and group_of[r] == group_of[row])]
        return min(rows_of, default=None, key=lambda r: (
            sum(settings_of[r][k] != settings_of[row][k] for k in settings_of[row]), group_of[r] != main_group))

    for row in rows:
        seeds = sorted(found[row])
        x = [scores[row][s] for s in seeds]
        iqm, lo_ci, hi_ci = iqm_with_ci({"task": x})
        to = [_queries_to(found[row][s], b["lower"], b["upper"], level) for s in seeds]
        reached = [q for q in to if not math.isnan(q)]
        tests = []
        refs = [nearest(x, row) for x in baselines]
        if groups:
            refs.append(None if group_of[row] == main_group else nearest(method_of[row], row, other_group=True))
        for ref in refs:
            if ref is None or ref == row:
                tests.append("")
                continue
            paired = [s for s in seeds if s in scores[ref]]
            tests.append(_p([scores[row][s] for s in paired], [scores[ref][s] for s in paired]) + " / " +
                         _p([auc[row][s] for s in paired], [auc[ref][s] for s in paired]))
        lines.append("| " + " | ".join([
            row, _seeds(found[row]), " / ".join(f"{v:.2f}" for v in x), f"{iqm:.2f} [{lo_ci:.2f}, {hi_ci:.2f}]",
            f"{np.mean(x):.2f}", f"{sum(v >= level for v in x)}/{len(x)}",
            "(bound)" if method_of[row] in BOUNDS_OF else f"{np.median(reached):g}" if len(reached) * 2 > len(to)
            else "-",
            f"{np.mean([found[row][s]['score'] for s in seeds]):.3g}",
            f"{np.mean([found[row][s].get('queries', 0) for s in seeds]):.0f}",
            f"{np.mean([auc[row][s] for s in seeds]):.2f}", *tests]) + " |")
    return "\n".join(lines) + _left_out_lines(left_out)


def evaluations_table(runs: Path | list[Path], methods: list[str] | None = None) -> str:
    """Every evaluation's raw score (success rate where the env reports one, else true return), row by row
    and seed by seed: what the last-three score and the AUC summarize (on 5 episodes a MetaWorld
    evaluation swings between 0 and 1, which a mean over seeds hides).

    Args:
        runs: sweep directories (``<runs>/<method>/seed<k>/``) of one task.
        methods: the rows, in order (each row of every settings group); default: every method found.
    """
    left_out: list[str] = []
    found = load_online_runs(runs, left_out)
    rows = _rows_in_order(found, _check_methods(found, methods, runs))
    seeds = sorted({s for row in rows for s in found[row]})
    first = found[rows[0]][min(found[rows[0]])]["score_curve"]
    lines = [f"Score at each evaluation, at {', '.join(f'{f:,.0f}' for f, _, _ in first)} frames "
             f"(the first complete run's schedule).", "",
             "| method | " + " | ".join(f"seed {s}" for s in seeds) + " |", "|" + " --- |" * (1 + len(seeds))]
    for row in rows:
        cells = [", ".join(f"{v:.3g}" for _, _, v in found[row][s]["score_curve"]) if s in found[row] else ""
                 for s in seeds]
        lines.append(f"| {row} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + _left_out_lines(left_out)


def plot_online_curves(runs: Path | list[Path], out: Path, methods: list[str] | None = None,
                       title: str = "") -> list[Path]:
    """Figure: the raw score (left) and the normalized score (right) against env frames, the mean over
    seeds of each row (the bounds dashed), shaded by the standard error; written as ``out`` .png and .pdf."""
    from .. import viz

    found = load_online_runs(runs)
    methods = _check_methods(found, methods, runs)
    scores, b = run_scores(found)
    for row, why in b["left_out"].items():
        logger.warning("%s not drawn: %s", row, why)
    found = {row: seeds for row, seeds in found.items() if row in scores}  # the rows the bounds normalize
    method_of = _method_of(found)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    # one colour per method, one line style per settings group (the bounds dashed); a legend label names only
    # the settings that differ from the bounds' group, so that a dozen rows stay readable in one legend
    settings_of = _settings_of(found)
    main = settings_of[b["upper_row"]]
    groups = list(dict.fromkeys(json.dumps(settings_of[r], sort_keys=True) for r in found))
    main_at = groups.index(json.dumps(main, sort_keys=True))
    colours = {m: f"C{i % 10}" for i, m in enumerate(methods)}
    fig, (raw_ax, ax) = plt.subplots(1, 2, figsize=(11, 3.8))
    for row in _rows_in_order(found, methods):
        curves = [c for c in (found[row][s]["score_curve"] for s in sorted(found[row])) if c]
        n = min(len(c) for c in curves)
        frames = [c[i][0] for c in curves[:1] for i in range(n)]
        raw = np.array([[c[i][2] for i in range(n)] for c in curves])
        at = (groups.index(json.dumps(settings_of[row], sort_keys=True)) - main_at) % len(groups)
        style = "--" if method_of[row] in BOUNDS_OF else ["-", "-.", ":", (0, (5, 1, 1, 1, 1, 1))][at % 4]
        extra = ", ".join(f"{k}={v}" for k, v in settings_of[row].items() if v != main[k])
        label = f"{method_of[row]}{f' ({extra})' if extra else ''}, {len(raw)} seeds"
        for axis, values in ((raw_ax, raw), (ax, (raw - b["lower"]) / b["margin"])):
            mean, se = values.mean(0), values.std(0) / np.sqrt(len(values))
            axis.plot(frames, mean, linestyle=style, color=colours[method_of[row]], label=label)
            axis.fill_between(frames, mean - se, mean + se, alpha=0.15, color=colours[method_of[row]])
    key = "success" if any("success" in r for seeds in found.values() for run in seeds.values()
                           for r in _history(run)) else "true_return"
    raw_ax.set(xlabel="env frames", ylabel="success rate" if key == "success" else "true return",
               title="raw (mean of the evaluation's episodes)")
    ax.axhline(0.9, color="grey", lw=0.7, ls=":")
    ax.set(xlabel="env frames", ylabel="normalized score", title=title or "online: normalized score")
    # the legend below both panels, two columns, the figure taller by its rows
    handles, labels = ax.get_legend_handles_labels()
    legend_in = 0.2 + 0.17 * math.ceil(len(labels) / 2)
    fig.set_size_inches(11, 3.8 + legend_in)
    fig.legend(handles, labels, loc="lower center", ncol=2, fontsize=7, frameon=False)
    fig.tight_layout(rect=(0, legend_in / (3.8 + legend_in), 1, 1))
    return viz.save_figure(fig, Path(out))


def _row_name(method: str, group: str) -> str:
    """A row's name: the method, and the settings of its group where the runs have several groups."""
    return f"{method} ({group})" if group else method


def _p(a: list[float], b: list[float]) -> str:
    """Paired t-test p of ``a`` against ``b``; ``1`` when they are equal seed by seed; ``n/a`` for fewer
    than two pairs (no test)."""
    a_, b_ = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a_.size < 2:
        return "n/a"
    return f"{stats.ttest_rel(a_, b_).pvalue:.2g}" if np.any(a_ != b_) else "1"


def online_table(runs: Path, methods: list[str] | None = None, reference: str = "pebble_uniform") -> str:
    """The markdown table of the online runs under ``runs``, methods in the given order (default: sorted).

    Args:
        runs: the multirun's sweep directory (``<runs>/<method>/seed<k>/``).
        methods: the rows, in order; each must have runs. Default: every method found.
        reference: the method the paired tests compare with, paired on the seeds both have (in
            the same group of settings; ``n/a`` where the group has no reference run).
    """
    left_out: list[str] = []
    found = load_online_runs(runs, left_out)
    method_of = _method_of(found)
    group_of = _row_field(found, "group")
    methods = methods or sorted(set(method_of.values()))
    _check_methods(found, [*methods, reference], runs)
    # group by group, in the order given within each
    rows_of = [row for group in dict.fromkeys(group_of.values()) for m in methods
               if (row := _row_name(m, group)) in found]
    lines = [f"| method | seeds | final true return per seed | mean | last {LAST} evaluations "
             "(mean over seeds) | final reward rho | strict / \"equal\" answers | pseudo + transitive labels | "
             f"wall time per run | p final vs {reference} | p last {LAST} vs {reference} |",
             "|" + " --- |" * 11]
    for row in rows_of:
        rows, method = found[row], method_of[row]
        ref = found.get(_row_name(reference, group_of[row]), {})
        seeds = sorted(rows)
        paired = [s for s in seeds if s in ref]
        finals = [rows[s]["final_true_return"] for s in seeds]
        lines.append("| " + " | ".join([
            row,
            _seeds(rows),
            " / ".join(f"{v:g}" for v in finals),
            f"{np.mean(finals):.0f}",
            f"{np.mean([rows[s]['last_mean'] for s in seeds]):.1f}",
            f"{np.mean([rows[s]['final_rho'] for s in seeds]):.3f}",
            f"{np.mean([rows[s]['human'] for s in seeds]):.0f} / {np.mean([rows[s]['equal'] for s in seeds]):.0f}",
            f"{np.mean([rows[s]['auto'] + rows[s]['transitive'] for s in seeds]):,.0f}",
            f"{np.mean([rows[s]['wall_time_s'] for s in seeds]) / 60:.1f} min",
            *(("", "") if method == reference else (  # the reference's own row: no test
                _p([rows[s]["final_true_return"] for s in paired], [ref[s]["final_true_return"] for s in paired]),
                _p([rows[s]["last_mean"] for s in paired], [ref[s]["last_mean"] for s in paired]))),
        ]) + " |")
    return "\n".join(lines) + _left_out_lines(left_out)


def _seeds(rows: dict[int, dict]) -> str:
    seeds = sorted(rows)
    if len(seeds) == 1:
        return str(seeds[0])
    return f"{seeds[0]}-{seeds[-1]}" if seeds == list(range(seeds[0], seeds[-1] + 1)) else ", ".join(map(str, seeds))


def main(argv: list[str] | None = None) -> int:
    """Prints the online table, or writes it to ``--out``."""
    p = argparse.ArgumentParser(prog="pref-torchrl-online", description=__doc__.splitlines()[0])
    p.add_argument("runs", type=Path, nargs="+", help="the multirun's sweep directory (<runs>/<method>/seed<k>/), "
                   "or several (--scores: runs of one task)")
    p.add_argument("--methods", default=None, help="comma-separated rows, in order (default: every method found)")
    p.add_argument("--reference", default="pebble_uniform", help="the method of the paired tests")
    p.add_argument("--out", type=Path, default=None, help="write the table here instead of printing it")
    p.add_argument("--scores", action="store_true",
                   help="the normalized-score table between the bounds (true_reward, no_feedback) instead")
    p.add_argument("--baselines", default="pebble_uniform,pebble_disagreement",
                   help="--scores: comma-separated methods of the paired tests")
    p.add_argument("--evaluations", action="store_true",
                   help="every evaluation's raw score, row by row and seed by seed, instead")
    args = p.parse_args(argv)
    methods = args.methods.split(",") if args.methods else None
    try:
        if args.evaluations:
            text = evaluations_table(args.runs, methods)
        elif args.scores:
            text = scores_table(args.runs, methods, tuple(args.baselines.split(",")))
        else:
            text = online_table(args.runs if len(args.runs) > 1 else args.runs[0], methods, args.reference)
    except (FileNotFoundError, ValueError) as e:
        p.error(str(e))
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + "\n")
    else:
        print(text)  # the CLI's own output
    return 0

