"""Aggregates reward-benchmark runs into a results table (CSV + Markdown) and a learning-curve figure.

    pref-torchrl-aggregate results/quick/runs --out results/quick/h1_cartpole \
        --pool cartpole --teacher oracle --methods hybrid,pebble_uniform,seqrank_root --threshold 0.9
    pref-torchrl-aggregate ...     # the same; pref-torchrl-aggregate from a checkout

Reads every ``*/summary.json`` + ``*/curve.csv`` below the given directories (or
``history.csv`` of an online run of ``python -m pref_torchrl``, whose env stands for the pool;
multirun
directories from several machines can be mixed), keeps the runs of one pool and teacher
(and the listed methods), skips broken or incomplete runs with a listed warning
(``skipped.txt``: a summary without a method, a seed or a finite final rho, a curve cut short,
a job whose status file is unreadable, an online run stopped before its ``total_frames``
(``stop_after_checkpoint``); the other runs are kept), and writes into ``--out``:

* ``results.csv`` / ``results.md``: per method, final rho (mean, 95% t-CI, IQM with 95%
  bootstrap CI), runs reaching the threshold within the budget and queries to reach it
  (censored at ``budget + update_every`` when never reached), R_aug with its breakdown,
  auto-label precision, contradictions, and paired t-tests against ``--reference`` (paired by seed;
  only for rows run under the reference's settings: a sweep variant of another budget gets
  ``n/a`` there, and its ``not_compared_vs_<reference>`` cell says which settings differ);
* ``runs.csv``: one row per run;
* ``rho_vs_queries.pdf/.png``: mean rho vs queries with 95% bands and the threshold line
  (``--no-figure``: none).

A table compares like with like (:func:`incomparable`): the runs of a row must agree on every
setting but their seed, and two rows on every setting but their method and the ones their
names give (a sweep's variant, ``hybrid[graph=soft]``, differs from ``hybrid[graph=hard]`` in
``graph.*`` by name). :func:`~pref_torchrl.run_settings.comparison_settings` are those settings: the
budget, the teacher's knobs, the pool, the reward model... Runs that differ otherwise are refused (exit 2) with the
differing settings and the runs of each value named; ``--where KEY=VALUE`` keeps one group
(``--where budget=10``). The segment pool a run records (``summary.pool``, its source, and the
histogram of its true returns: :func:`~pref_torchrl.run_settings.pool_record`) is one of those settings: runs on another
pool of the same label never share a row.

An evaluation whose rho is NaN (the reward model's predictions on the held-out set were all
equal, so their rank correlation is undefined) is not an answer to table: such a run is kept,
tabled on its other evaluations, and named with a warning (how many, at which query counts).
A run is kept because leaving out the runs whose model collapsed would flatter the method.

The table itself is :func:`summarize` (one row per method) and :func:`write_table`; the
figure is :func:`pref_torchrl.viz.plot_learning_curves` (matplotlib, imported when drawn).

Examples:
    >>> from pref_torchrl.evaluation.aggregate import queries_to, summarize
    >>> curve = [{"queries": 10, "rho": 0.5}, {"queries": 20, "rho": 0.95}, {"queries": 50, "rho": 0.97}]
    >>> queries_to(curve, 0.9)
    20.0
    >>> runs = [{"method": "m", "seed": s, "final_rho": 0.95, "curve": curve, "r_aug": 1.0, "auto": 0,
    ...          "human": 20, "transitive": 0, "contradictions": 0, "auto_precision": float("nan")}
    ...         for s in range(3)]
    >>> row = summarize(runs, 0.9, "m")[0]
    >>> row["seeds"], row["reached_0.9"], row["queries_to_0.9_median"]
    (3, '3/3', 20.0)
"""
from __future__ import annotations

import argparse
import csv
import json
import logging
import math
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
from scipy import stats

from ..metrics import bootstrap_ci, iqm, mean_ci, normalized_auc, queries_to_threshold
from ..run_settings import _is_number, comparison_settings

__all__ = ["RUN_FIELDS", "base_method", "differing_settings", "group_by_settings", "load_runs",
           "main", "queries_to", "rho_at", "run_auc", "select_runs", "summarize", "write_runs",
           "write_table"]

logger = logging.getLogger(__name__)

RUN_FIELDS = ("pool_label", "teacher", "method", "seed", "final_rho", "queries", "human", "auto", "transitive",
              "equal", "skipped", "contradictions", "r_aug", "auto_precision", "wrong_human", "wrong_transitive",
              "wrong_transitive_mass", "spread")


_TEXT_FIELDS = ("pool_label", "teacher", "method", "env", "pool", "config")


#: the counts every table reads from a summary (each must be a number)
_COUNTS = ("human", "auto", "transitive")


def _numbers_from_null(summary: dict) -> dict:
    """A summary's top-level nulls as NaN: summary.json writes a metric that is not a finite number as null."""
    return {k: float("nan") if v is None and k not in _TEXT_FIELDS else v for k, v in summary.items()}


def _check_summary(summary: dict) -> None:
    """Raises ``ValueError`` naming what makes a summary unusable in a table (read before NaN-filling)."""
    if not isinstance(summary, dict):
        raise ValueError(f"summary.json holds a JSON {type(summary).__name__}, not an object")
    method, seed, rho = summary.get("method"), summary.get("seed"), summary.get("final_rho")
    if not (isinstance(method, str) and method):
        raise ValueError(f"summary.json has no method (method={method!r})")
    if not (isinstance(seed, int) and not isinstance(seed, bool)):
        raise ValueError(f"summary.json has no integer seed (seed={seed!r})")
    if not (_is_number(rho) and math.isfinite(rho)):
        why = "null: the run made no evaluation, or its rho was undefined" if rho is None else "not a finite number"
        raise ValueError(f"final_rho={rho!r} is {why}")
    for key in _COUNTS:
        if not _is_number(summary.get(key)):
            raise ValueError(f"summary.json lacks the count {key!r} ({key}={summary.get(key)!r})")


def _shortfall(summary: dict) -> str | None:
    """Why a run that wrote its summary stopped short of its settings, or ``None`` when it ran them out.

    An online run (``python -m pref_torchrl``) ends at ``total_frames``; one that wrote its summary
    with fewer frames was stopped (``stop_after_checkpoint``). Its queries are named too, but queries
    alone below ``feedback.budget`` are no shortfall: the frames may run out before the budget, and
    the bounds (``true_reward``, ``no_feedback``) ask nothing. A reward-benchmark job has no early
    stop: it asks queries until its budget, unless its query rounds run out first (every pair
    pseudo-labelled), which :func:`load_runs` names but keeps.
    """
    config = summary.get("config")
    if not isinstance(config, dict):
        return None
    total, frames = config.get("total_frames"), summary.get("frames")
    if not (_is_number(total) and _is_number(frames) and frames < total):
        return None
    budget, queries = (config.get("feedback") or {}).get("budget"), summary.get("queries")
    asked = f", queries {queries:g} of feedback.budget={budget:g}" if _is_number(budget) and _is_number(queries) \
        else ""
    return (f"incomplete (frames {frames:g} of total_frames={total:g}{asked}): the run stopped before its end "
            "(stop_after_checkpoint); resume=true in its directory finishes it")


def _undefined_rho(curve: list[dict]) -> list[float]:
    """The query counts of the evaluations of ``curve`` whose rho is NaN."""
    return [row.get("queries", float("nan")) for row in curve if "rho" in row and row["rho"] != row["rho"]]


def load_runs(dirs: list[Path]) -> tuple[list[dict], list[str]]:
    """Every complete run below ``dirs`` (summary + curve), and a line per skipped one.

    Skipped, each with its reason: a broken run (unreadable or incomplete summary, a curve cut
    short), a failed job, a started one without a summary, an online run stopped before its
    ``total_frames`` (frames and queries got against those asked), the same run twice. A kept run
    with evaluations whose rho is NaN is tabled on its other evaluations, and a warning names them
    (``nan_rho_at``: their query counts); a reward-benchmark run that asked fewer queries than its
    budget (its rounds ran out) is kept and named in a warning.
    """
    runs, skipped = [], []
    for d in dirs:
        if not d.exists():
            skipped.append(f"{d}: no such directory")
            continue
        for summary_path in sorted(d.rglob("summary.json")):
            curve_path = summary_path.parent / "curve.csv"
            if not curve_path.exists() and (summary_path.parent / "history.csv").exists():
                curve_path = summary_path.parent / "history.csv"  # an online run (python -m pref_torchrl)
            try:
                raw = json.loads(summary_path.read_text())
                short = _shortfall(raw) if isinstance(raw, dict) else None
                if short:  # stopped early: say so, whatever else it lacks
                    skipped.append(f"{summary_path.parent}: {short}")
                    continue
                _check_summary(raw)
                summary = _numbers_from_null(raw)
                summary.setdefault("pool_label", summary.get("env"))
                with open(curve_path) as f:
                    rows = [{k: float(v) for k, v in row.items() if v != ""} for row in csv.DictReader(f)]
                curve = [row for row in rows if "rho" in row and row["rho"] == row["rho"]]  # rows with a rho
                if not curve:
                    raise ValueError("empty curve")
                last = rows[-1].get("queries")  # the file's last row: one whose rho is NaN counts too
                if _is_number(summary.get("queries")) and last is not None and last < summary["queries"]:
                    raise ValueError(f"{curve_path.name} ends at {last:g} queries but summary.json counts "
                                     f"{summary['queries']:g}: the curve was cut short")
            except Exception as err:  # a broken run must not hide the others
                skipped.append(f"{summary_path.parent}: broken ({err})")
                continue
            undefined = _undefined_rho(rows)
            if undefined:  # a collapsed model is part of the method's record: named, not left out
                summary["nan_rho_at"] = undefined
                logger.warning("%s: rho is NaN at %d of its %d evaluations (queries %s): undefined, as the reward "
                               "model's predictions (or the true returns) on the held-out set were all equal there; "
                               "the run is tabled on its other %d evaluations", summary_path.parent, len(undefined),
                               len(undefined) + len(curve), ", ".join(f"{q:g}" for q in undefined), len(curve))
            budget = (summary.get("config") or {}).get("budget")
            if curve_path.name == "curve.csv" and _is_number(budget) and _is_number(summary.get("queries")) \
                    and summary["queries"] < budget:
                logger.warning("%s: asked %g of its budget=%g queries (its query rounds ran out: the pairs drawn "
                               "were pseudo-labelled); tabled as it ran", summary_path.parent, summary["queries"],
                               budget)
            # a hyperparameter sweep's runs sit in <method>/<overrides>/seed<k>: name the variant
            variant = summary_path.parent.parent.name
            if variant != summary.get("method") and "=" in variant:
                summary["method"] = f"{summary['method']}[{variant}]"
            # "rows": every row of the curve file, those whose rho is NaN too (an online run's evaluations of
            # the policy are scored on them all: a NaN reward rho does not make its true return missing)
            runs.append({**summary, "curve": curve, "rows": rows, "dir": str(summary_path.parent)})
        failed = set()
        for status_path in sorted(d.rglob("job_status.json")):  # written by the Hydra JobStatusCallback
            try:
                status = json.loads(status_path.read_text())
                if not isinstance(status, dict):
                    raise ValueError(f"a JSON {type(status).__name__}, not an object")
            except ValueError as err:  # cut short by a crash: say so, keep going
                skipped.append(f"{status_path.parent}: job_status.json is unreadable ({err}); the job's state is "
                               "unknown" + (" (its summary.json is read)" if (status_path.parent / "summary.json")
                                            .exists() else ""))
                continue
            if status.get("status") == "FAILED" and not (status_path.parent / "summary.json").exists():
                failed.add(status_path.parent)
                skipped.append(f"{status_path.parent}: failed ({status.get('error', 'no error recorded')})")
        for curve_path in sorted(d.rglob("curve.csv")):  # started but never finished
            if not (curve_path.parent / "summary.json").exists() and curve_path.parent not in failed:
                skipped.append(f"{curve_path.parent}: incomplete (curve.csv without summary.json)")
    return _drop_repeats(runs, skipped)


def group_by_settings(runs: list[dict]) -> list[tuple[dict, list[dict]]]:
    """``(settings, runs)`` per distinct :func:`comparison_settings`, in the order first seen."""
    groups: dict[str, tuple[dict, list[dict]]] = {}
    for r in runs:
        settings = comparison_settings(r)
        groups.setdefault(json.dumps(settings, sort_keys=True, default=str), (settings, []))[1].append(r)
    return list(groups.values())


def differing_settings(groups: list[tuple[dict, list[dict]]]) -> list[str]:
    """The keys whose values differ between the groups of :func:`group_by_settings`."""
    keys = set().union(*(s for s, _ in groups)) if groups else set()
    return sorted(k for k in keys if len({json.dumps(s.get(k, "(unset)"), default=str) for s, _ in groups}) > 1)


def _named_keys(label: str) -> list[str]:
    """The settings a sweep variant's name gives: ``hybrid[+teacher.eps_mistake=0.1,graph=soft]`` ->
    ``['teacher.eps_mistake', 'graph']`` (Hydra's override_dirname)."""
    inside = label.split("[", 1)[1].rstrip("]") if "[" in label else ""
    return [kv.split("=", 1)[0].lstrip("+~") for kv in inside.split(",") if "=" in kv]


def incomparable(runs: list[dict]) -> list[str]:
    """The settings that make ``runs`` unfit for one table, each ``"key"``; empty when they fit.

    A row's runs (one method label) must agree on :func:`comparison_settings`; two rows may differ
    only in settings their labels name (``graph`` names ``graph.max_depth`` and the group's
    other keys; a ``pool.*`` setting names the pool, ``pool``, too).

    Examples:
        >>> from pref_torchrl.evaluation.aggregate import incomparable
        >>> run = lambda method, budget: {"method": method, "config": {"budget": budget, "graph": {"max_depth": 2}}}
        >>> incomparable([run("hybrid", 10), run("pebble_uniform", 20)])
        ['budget']
        >>> incomparable([run("hybrid[budget=10]", 10), run("hybrid[budget=20]", 20)])
        []
    """
    rows: dict[str, list[dict]] = defaultdict(list)
    for r in runs:
        rows[r["method"]].append(r)
    bad: set[str] = set()
    for group in rows.values():  # a row never mixes settings
        bad |= set(differing_settings(group_by_settings(group)))
    labels = list(rows)
    for i, a in enumerate(labels):
        for b in labels[i + 1:]:
            named = _named_keys(a) + _named_keys(b)
            diff = differing_settings([(comparison_settings(rows[a][0]), []), (comparison_settings(rows[b][0]), [])])
            bad |= {k for k in diff if not any(k == n or k.startswith(n + ".") or k == "pool" and n.startswith("pool.")
                                               for n in named)}
    return sorted(bad)


def _where(runs: list[dict], conditions: list[str]) -> list[dict]:
    """The runs whose comparison settings match every ``KEY=VALUE`` (VALUE read as JSON, else as text)."""
    wanted = []
    for cond in conditions:
        key, sep, text = cond.partition("=")
        if not sep or not key:
            raise ValueError(f"--where {cond!r} is not KEY=VALUE (e.g. --where budget=10)")
        try:
            value = json.loads(text)
        except ValueError:
            value = text
        wanted.append((key, value, text))
    return [r for r in runs if all((got := comparison_settings(r).get(k, "(unset)")) == v or str(got) == t
                                   for k, v, t in wanted)]


def _drop_repeats(runs: list[dict], skipped: list[str]) -> tuple[list[dict], list[str]]:
    """One run per (pool, teacher, method, seed, settings): sweeps from several machines may share runs.

    The same settings twice (a job rerun elsewhere) counts once. The same method and seed under
    other settings is kept: :func:`incomparable` then refuses to table the two together (naming
    the settings), and the online table gives each its own row.
    """
    first: dict[tuple, dict] = {}
    kept = []
    for r in runs:
        key = (r.get("pool_label"), r.get("teacher"), r["method"], int(r["seed"]),
               json.dumps(comparison_settings(r), sort_keys=True, default=str))
        if key not in first:
            first[key] = r
            kept.append(r)
        else:
            skipped.append(f"{r['dir']}: duplicate of {first[key]['dir']} (same settings and seed), counted once")
    return kept, skipped


def base_method(name: str) -> str:
    """``"hybrid"`` for a sweep variant ``"hybrid[method.beta=2]"`` (and for ``"hybrid"``)."""
    return name.split("[")[0]


def select_runs(runs: list[dict], pool: str | None, teacher: str | None, methods: list[str] | None) -> list[dict]:
    """Runs of ``pool`` and ``teacher`` whose method (or ``method[variant]``) is in ``methods``."""
    return [r for r in runs if (pool is None or r.get("pool_label") == pool)
            and (teacher is None or r.get("teacher") == teacher)
            and (methods is None or r["method"] in methods or base_method(r["method"]) in methods)]


def rho_at(curve: list[dict], queries: int) -> float:
    """rho at the first evaluation with at least ``queries`` queries (nan if the run stopped before)."""
    return next((row["rho"] for row in curve if row["queries"] >= queries), float("nan"))


def queries_to(curve: list[dict], threshold: float) -> float:
    """Queries at the first evaluation with rho above ``threshold`` (inf if never)."""
    return queries_to_threshold([row["queries"] for row in curve], [row["rho"] for row in curve], threshold)


def run_auc(run: dict, budget: int) -> float:
    """A run's normalized AUC of rho vs queries: its summary's, else computed from its curve."""
    if _is_number(run.get("auc")) and run["auc"] == run["auc"]:
        return float(run["auc"])
    return normalized_auc([r["queries"] for r in run["curve"]], [r["rho"] for r in run["curve"]], budget)


def _nanmean(values) -> float:
    """The mean of the numbers of ``values`` that are not NaN; NaN, without numpy's empty-slice warning, when
    none is (rho at 50 queries of runs given 20)."""
    x = np.asarray(values, dtype=np.float64)
    return float(np.nanmean(x)) if np.any(x == x) else float("nan")


def _mean(values: list):
    """``np.mean(values)``; NaN, without numpy's empty-slice warning, for no values."""
    return np.mean(values) if values else float("nan")


def _apart(row: dict, reference: dict) -> list[str]:
    """The settings in which the runs of ``row`` differ from those of ``reference`` (both ``{seed: run}``),
    each ``"key=row value (reference value)"``; empty when they agree."""
    mine, theirs = comparison_settings(next(iter(row.values()))), comparison_settings(next(iter(reference.values())))
    return [f"{k}={mine.get(k, '(unset)')!r} ({theirs.get(k, '(unset)')!r})"
            for k in differing_settings([(mine, []), (theirs, [])])]


def summarize(runs: list[dict], threshold: float, reference: str, order: list[str] | None = None) -> list[dict]:
    """One row per method (see the module docstring).

    A row is compared with ``reference`` (the paired p-values and the queries ratio) only where
    its runs have the reference's settings (:func:`comparison_settings`): a sweep variant of
    another budget or pool gets ``"n/a"`` in those cells and, in ``not_compared_vs_<reference>``,
    the settings that differ.
    """
    by_method: dict[str, dict[int, dict]] = defaultdict(dict)
    for r in runs:
        by_method[r["method"]][int(r["seed"])] = r
    budget = _budget(runs)
    step = min(r["curve"][0]["queries"] for r in runs)
    censor = budget + step

    crossing = {id(r): queries_to(r["curve"], threshold) for r in runs}  # inf: never reached

    def q_of(r):
        return censor if math.isinf(crossing[id(r)]) else crossing[id(r)]

    if reference not in by_method:  # a sweep's variants: "hybrid[budget=40]" stands for "hybrid"
        same = [m for m in by_method if base_method(m) == reference]
        reference = same[0] if len(same) == 1 else reference
    ref = by_method.get(reference, {})
    order = order or []
    rows = []
    for method in sorted(by_method, key=lambda m: (order.index(base_method(m)) if base_method(m) in order
                                                    else len(order), m)):
        seeds = by_method[method]
        final = np.array([s["final_rho"] for s in seeds.values()])
        qs = np.array([q_of(s) for s in seeds.values()])
        reached = int(sum(math.isfinite(crossing[id(s)]) for s in seeds.values()))
        lo, hi = mean_ci(final)
        ilo, ihi = bootstrap_ci(final, "iqm")
        prec = [s["auto_precision"] for s in seeds.values()
                if s.get("auto") and s["auto_precision"] == s["auto_precision"]]
        within_half = int(sum(crossing[id(s)] <= budget / 2 for s in seeds.values()))
        row = {"method": method, "seeds": len(seeds), "budget": budget,
               "final_rho_mean": final.mean(), "final_rho_ci95": f"[{lo:.3f}, {hi:.3f}]",
               "final_rho_iqm": iqm(final), "final_rho_iqm_ci95": f"[{ilo:.3f}, {ihi:.3f}]",
               **{f"rho_at_{q}": _nanmean([rho_at(s["curve"], q) for s in seeds.values()]) for q in (10, 25, 50)},
               f"reached_{threshold:g}": f"{reached}/{len(seeds)}",
               f"reached_{threshold:g}_by_{budget // 2}": f"{within_half}/{len(seeds)}",
               f"queries_to_{threshold:g}_mean": qs.mean(), f"queries_to_{threshold:g}_median": float(np.median(qs)),
               "r_aug_mean": np.mean([s["r_aug"] for s in seeds.values()]),
               "auto_per_human": _mean([s["auto"] / s["human"] for s in seeds.values() if s["human"]]),
               "transitive_per_human": _mean([s["transitive"] / s["human"] for s in seeds.values() if s["human"]]),
               "auto_precision": float(np.mean(prec)) if prec else float("nan"),
               "contradictions_mean": np.mean([s.get("contradictions", np.nan) for s in seeds.values()])}
        if any("auc" in s for s in seeds.values()):  # runs since the episode split: the metrics that do not saturate
            auc = np.array([run_auc(s, budget) for s in seeds.values()])
            alo, ahi = bootstrap_ci(auc, "iqm")
            row.update({"auc_iqm": iqm(auc), "auc_iqm_ci95": f"[{alo:.3f}, {ahi:.3f}]",
                        "rho_top_final_mean": _nanmean([s.get("final_rho_top", np.nan) for s in seeds.values()])})
        # every training label (human, pseudo, transitive) judged by the true reward; exact ties are never wrong
        lp = [1 - (s["wrong_human"] + s["wrong_auto"] + s["wrong_transitive"]) / max(1, s["human"] + s["auto"]
                                                                                     + s["transitive"])
              for s in seeds.values() if isinstance(s.get("wrong_transitive"), (int, float))]
        if lp:
            row["label_precision"] = float(np.mean(lp))
        steps = [row_["train_steps"] for s in seeds.values() for row_ in s["curve"] if "train_steps" in row_]
        if steps:  # the protocol trains every update alike; PEBBLE's early stop does not
            row["steps_per_update_mean"] = float(np.mean(steps))
        # noisy teachers: wrong labels by source and how far the closure spread them (runs that record them)
        for key in ("skipped", "equal", "reasked", "wrong_human", "wrong_transitive", "wrong_transitive_mass",
                    "spread"):
            vals = [s[key] for s in seeds.values() if isinstance(s.get(key), (int, float)) and s[key] == s[key]]
            if vals and (key not in ("skipped", "equal", "reasked") or any(vals)):
                row[f"{key}_mean"] = float(np.mean(vals))
        for key in ("final_true_return", "success", "wall_time_s"):  # online runs
            vals = [s[key] for s in seeds.values() if isinstance(s.get(key), (int, float)) and s[key] == s[key]]
            if vals:
                row[f"{key}_mean"] = float(np.mean(vals))
        common = sorted(set(seeds) & set(ref))
        apart = _apart(seeds, ref) if method != reference and len(common) >= 2 else []
        if apart:  # rho at another budget, or on another pool, is no paired comparison
            name = base_method(reference)
            row.update({f"p_final_rho_vs_{name}": "n/a", f"p_queries_vs_{name}": "n/a",
                        f"queries_ratio_vs_{name}": "n/a",
                        f"not_compared_vs_{name}": f"other settings than {reference}'s: {'; '.join(apart)}"})
        elif method != reference and len(common) >= 2:
            a = np.array([ref[s]["final_rho"] for s in common])
            b = np.array([seeds[s]["final_rho"] for s in common])
            row[f"p_final_rho_vs_{base_method(reference)}"] = stats.ttest_rel(a, b).pvalue if np.any(a != b) else 1.0
            qa = np.array([q_of(ref[s]) for s in common])
            qb = np.array([q_of(seeds[s]) for s in common])
            row[f"p_queries_vs_{base_method(reference)}"] = stats.ttest_rel(qa, qb).pvalue if np.any(qa != qb) else 1.0
            # queries to the threshold relative to the reference, median over paired seeds (censored runs count
            # at the censoring value): <= 0.5 is "at most half the reference's queries"
            # a reference at 0 queries (an online bound, which asks none) has no ratio: NaN, not numpy's warning
            row[f"queries_ratio_vs_{base_method(reference)}"] = \
                float(np.median(qb / qa)) if np.all(qa > 0) else math.nan
        rows.append(row)
    return rows


def _budget(runs: list[dict]) -> int:
    """The query budget the runs were given (their config's), else the most queries any curve reached."""
    given = {(r.get("config") or {}).get("budget", ((r.get("config") or {}).get("feedback") or {}).get("budget"))
             for r in runs}
    if len(given) == 1 and _is_number(next(iter(given))):
        return int(next(iter(given)))
    return int(max(r["curve"][-1]["queries"] for r in runs))


def write_table(rows: list[dict], out: Path, note: str = "") -> str:
    """``results.csv`` and ``results.md`` (headed by ``note``) in ``out``; returns the Markdown."""
    keys = list(dict.fromkeys(k for row in rows for k in row))
    with open(out / "results.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)

    def fmt(v):
        return f"{v:.3g}" if isinstance(v, float) else str(v)

    md = ["| " + " | ".join(keys) + " |", "|" + " --- |" * len(keys)]
    md += ["| " + " | ".join(fmt(row.get(k, "")) for k in keys) + " |" for row in rows]
    text = (note + "\n\n" if note else "") + "\n".join(md) + "\n"
    (out / "results.md").write_text(text)
    return text


def _portable(path: str) -> str:
    """``path`` relative to the working directory when it lies below it (a run directory given as an absolute
    path): a tracked table never holds the path of the machine that made it, and a clone elsewhere writes the
    same file."""
    p = Path(path)
    if p.is_absolute():
        try:
            return str(p.relative_to(Path.cwd()))
        except ValueError:
            return str(p)
    return str(p)


def write_runs(runs: list[dict], out: Path, threshold: float) -> None:
    """``runs.csv`` in ``out``: one row per run (:data:`RUN_FIELDS`, queries to ``threshold``, its directory,
    relative to the working directory where it lies below it)."""
    with open(out / "runs.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=[*RUN_FIELDS, "queries_to_threshold", "dir"], extrasaction="ignore")
        w.writeheader()
        for r in sorted(runs, key=lambda r: (r["method"], int(r["seed"]))):
            w.writerow({**r, "queries_to_threshold": queries_to(r["curve"], threshold), "dir": _portable(r["dir"])})


def main(argv: list[str] | None = None) -> int:
    """``pref-torchrl-aggregate``: 0 when the tables were written, 1 without runs, 2 for mixed pools/teachers."""
    p = argparse.ArgumentParser(prog="pref-torchrl-aggregate", description=__doc__.splitlines()[0])
    p.add_argument("dirs", nargs="+", type=Path)
    p.add_argument("--out", type=Path, default=Path("results"))
    p.add_argument("--pool", default=None, help="keep runs of this pool label (default: all; they must agree)")
    p.add_argument("--teacher", default=None, help="keep runs of this teacher preset")
    p.add_argument("--methods", default=None, help="comma-separated methods, in table order")
    p.add_argument("--reference", default="hybrid")
    p.add_argument("--threshold", type=float, default=0.9)
    p.add_argument("--seeds", type=int, default=None,
                   help="keep seeds 0..N-1 only (runs shared with a bigger experiment have more)")
    p.add_argument("--where", action="append", default=[], metavar="KEY=VALUE",
                   help="keep runs with this setting (a dotted key of their config, e.g. budget=10 or "
                        "teacher.eps_mistake=0.3); repeatable")
    p.add_argument("--title", default="")
    p.add_argument("--no-figure", action="store_true", help="write the tables only (no rho_vs_queries figure)")
    args = p.parse_args(argv)
    methods = args.methods.split(",") if args.methods else None
    runs, skipped = load_runs(args.dirs)
    runs = select_runs(runs, args.pool, args.teacher, methods)
    if args.seeds is not None:
        runs = [r for r in runs if int(r["seed"]) < args.seeds]
    for s in skipped:
        print(f"warning: skipped {s}", file=sys.stderr)
    if not runs:
        print(f"no complete runs found for pool={args.pool} teacher={args.teacher} methods={methods}", file=sys.stderr)
        return 1
    try:
        runs = _where(runs, args.where)
    except ValueError as err:
        p.error(str(err))
    if not runs:
        print(f"no complete runs with {args.where}", file=sys.stderr)
        return 1
    mixed = {(r.get("pool_label"), r.get("teacher")) for r in runs}
    if len(mixed) > 1:
        print(f"runs mix pools/teachers {sorted(map(str, mixed))}; pass --pool and --teacher", file=sys.stderr)
        return 2
    keys = incomparable(runs)
    if keys:  # never one table over runs of other settings (a budget of 10 beside one of 20)
        groups = group_by_settings(runs)
        lines = [", ".join(f"{k}={s.get(k, '(unset)')!r}" for k in keys)
                 + f": {len(g)} runs ({', '.join(sorted({r['method'] for r in g}))})" for s, g in groups]
        print(f"runs differ in settings other than their method and seed ({', '.join(keys)}), so they are not "
              "compared in one table:\n  " + "\n  ".join(lines) + "\naggregate each group apart: --where KEY=VALUE "
              f"(e.g. --where {keys[0]}={groups[0][0].get(keys[0])})", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    rows = summarize(runs, args.threshold, args.reference, methods)
    pool, teacher = next(iter(mixed))
    note = f"{args.title} -- pool {pool}, teacher {teacher}, {len(runs)} runs".strip(" -")
    print(write_table(rows, args.out, note))  # the CLI's own output
    write_runs(runs, args.out, args.threshold)
    if not args.no_figure:
        from ..viz import plot_learning_curves, save_figure  # matplotlib, only when a figure is drawn

        save_figure(plot_learning_curves(runs, args.threshold, methods, title=note), args.out / "rho_vs_queries")
    if skipped:
        (args.out / "skipped.txt").write_text("\n".join(skipped) + "\n")
    return 0

