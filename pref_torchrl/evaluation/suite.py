"""The benchmark suite's table across pools: IQM of the normalized AUC, probability of improvement, profiles.

    pref-torchrl-suite results/suite/runs --screen results/suite/screen.json --out results/suite/suite
    pref-torchrl-suite ...     # the same

Each run's score is its **normalized AUC** (the area under rho-vs-queries over the budget,
divided by the budget: :func:`~pref_torchrl.metrics.normalized_auc`), which keeps separating
methods after they pass rho 0.9. Over all (pool, seed) runs of the pools that passed the screen
(``screen.json``, :mod:`pref_torchrl.evaluation.screen`; the others are tabled apart as "easy"),
each method gets (:mod:`pref_torchrl.metrics.across_tasks`, the rliable protocol):

- the IQM of the normalized AUC with its stratified-bootstrap 95% interval;
- the IQM of the final rho, and of the final rho as a share of the pool's ceiling;
- the median over pools of the median queries to rho 0.9 and 0.95 (a seed that never gets there
  counts as budget + 2);
- the probability of improvement over each baseline (in normalized AUC) with its interval, and the
  difference of the IQMs with its paired (seed by seed) stratified-bootstrap interval;

and ``performance_profile.pdf/.png`` draws the share of runs whose normalized AUC exceeds each
tau, with bands.

A table compares like with like, and says what it leaves out. Refused (exit 2, naming what
differs): runs of one pool that differ in settings other than their method and seed
(:func:`~pref_torchrl.evaluation.aggregate.incomparable`); pools run under other settings than one
another, beside their own ``pool.*`` (:func:`settings_across_pools`: a budget, a teacher, a
learning rate); a screen row measured on another pool or held-out split than its runs
(:func:`screen_differences`; a row of an earlier screen, which records no settings, is checked by
its pool's source only, with a warning); methods that ran other seeds of a pool; a method or
baseline without runs. Pools may hold different numbers of seeds: the runs are pooled as they are
(a pool of one seed is noted: its spread is not in the intervals). Left out, with a line on stderr
and below the table: a listed method without runs of the table's pools, a pool not run by every
method (for every method), runs of pools no screen lists. A pool whose ceiling is below what the
methods reach (shares of it above 1) is named there too.
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import statistics
import sys
import textwrap
from collections import defaultdict
from pathlib import Path

import numpy as np

from ..metrics import largest_fall_after_best
from ..metrics.across_tasks import iqm_difference_with_ci, iqm_with_ci, performance_profile, probability_of_improvement
from ..run_settings import comparison_settings, hist_text, pool_name
from .aggregate import (
    _budget,
    _is_number,
    incomparable,
    load_runs,
    queries_to,
)
from .aggregate import run_auc as auc_of

__all__ = ["SCREEN_KEYS", "auc_of", "main", "narrow", "plot_performance_profile", "screen_differences",
           "settings_across_pools", "suite_rows"]


#: how far below its best a run's rho may fall before it counts as unlearning
FALL = 0.05


def _queries(run: dict, threshold: float, budget: int) -> float:
    q = queries_to(run["curve"], threshold)
    return budget + 2 if math.isinf(q) else q


def _fmt(point, lo, hi) -> str:
    return f"{point:.3f} [{lo:.3f}, {hi:.3f}]"


def suite_rows(runs: list[dict], methods: list[str], baselines: list[str], ceilings: dict[str, float] | None = None,
               seed: int = 0) -> tuple[list[dict], dict[str, dict[str, np.ndarray]]]:
    """The suite table's rows (one per method) and each method's AUC scores per pool.

    Args:
        runs: runs of :func:`~pref_torchrl.evaluation.aggregate.load_runs` (pool in ``pool_label``).
        methods: the methods, in table order. baselines: those the probability of improvement compares with.
        ceilings: each pool's ceiling rho (``screen.json``), for the final rho as a share of it.

    Raises:
        ValueError: naming what is missing or unlike: a method or baseline without runs, a pool not run
            by every method (:func:`narrow` leaves such pools out, saying so), a pool whose methods ran
            other seeds.
    """
    by = defaultdict(lambda: defaultdict(dict))  # method -> pool -> seed -> run
    for r in runs:
        by[r["method"]][r["pool_label"]][int(r["seed"])] = r
    outside = [b for b in baselines if b not in methods]
    if outside:
        raise ValueError(f"baseline(s) {outside} are not among the methods {methods}")
    missing = [m for m in methods if m not in by]
    if missing:
        raise ValueError(f"no runs of method(s) {missing}; found {sorted(by)}")
    pools = sorted(set().union(*(set(by[m]) for m in methods)))
    for pool in pools:
        lacking = [m for m in methods if pool not in by[m]]
        if lacking:
            raise ValueError(f"pool {pool} has no runs of {lacking}: every method must run every pool of the table")
    for pool in pools:
        seeds = {m: sorted(by[m][pool]) for m in methods}
        if len({tuple(s) for s in seeds.values()}) > 1:
            raise ValueError(f"pool {pool}: the methods ran different seeds ({seeds}); run the same seeds of each")
    budget = _budget(runs)
    auc = {m: {p: np.array([auc_of(by[m][p][s], budget) for s in sorted(by[m][p])]) for p in pools}
           for m in methods}
    rows = []
    for m in methods:
        final = {p: np.array([by[m][p][s]["final_rho"] for s in sorted(by[m][p])]) for p in pools}
        row = {"method": m, "pools": len(pools), "runs": sum(len(v) for v in auc[m].values()), "budget": budget,
               "auc_iqm": _fmt(*iqm_with_ci(auc[m], seed=seed)),
               "final_rho_iqm": _fmt(*iqm_with_ci(final, seed=seed))}
        if ceilings and all(_is_ceiling(ceilings.get(p)) for p in pools):
            row["share_of_ceiling_iqm"] = _fmt(*iqm_with_ci({p: final[p] / ceilings[p] for p in pools}, seed=seed))
        for t in (0.9, 0.95):
            med = [statistics.median(_queries(by[m][p][s], t, budget) for s in by[m][p]) for p in pools]
            row[f"queries_to_{t:g}_median_over_pools"] = statistics.median(med)
        for b in baselines:
            if b != m:
                row[f"p_improvement_vs_{b}"] = _fmt(*probability_of_improvement(auc[m], auc[b], seed=seed))
                # a method ahead of a baseline: the IQM AUC above the baseline's, the interval of the difference above 0
                row[f"auc_iqm_diff_vs_{b}"] = _fmt(*iqm_difference_with_ci(auc[m], auc[b], seed=seed))
                # and how many queries it needs: the paired per-seed ratio to 0.9 (<= 0.5: at most half)
                ratio = [statistics.median(_queries(by[m][p][s], 0.9, budget) / _queries(by[b][p][s], 0.9, budget)
                                           for s in by[m][p]) for p in pools]
                row[f"queries_ratio_to_0.9_vs_{b}_median_over_pools"] = round(statistics.median(ratio), 3)
        # stability: runs whose rho falls by more than 0.05 below its best after reaching it
        falls = [largest_fall_after_best([c["rho"] for c in by[m][p][s]["curve"]]) for p in pools for s in by[m][p]]
        row["falls_after_best_over_0.05"] = f"{sum(f > FALL for f in falls)}/{len(falls)}"
        row.update(_labels_and_compute([by[m][p][s] for p in pools for s in by[m][p]]))
        rows.append(row)
    return rows, auc


def _median_of(runs: list[dict], key: str, digits: int = 3):
    """The median of ``key`` over the runs that record it as a number ("" when none does)."""
    values = [r[key] for r in runs if isinstance(r.get(key), (int, float)) and math.isfinite(r[key])]
    return round(statistics.median(values), digits) if values else ""


def _labels_and_compute(runs: list[dict]) -> dict:
    """What a method's labels cover, how right its pseudo-labels are, and what it computes besides them:
    medians over its runs of the distinct labelled segments, the share of the training labels that name
    one of the 5 most named segments, the pseudo-labels' precision (runs that made any), and the
    representation's pretraining steps and the run's seconds (runs that record them; seconds are wall
    time on whatever machine ran them, so compare them within one sweep)."""
    return {"labelled_segments_median": _median_of(runs, "labelled_segments", 1),
            "top5_share_median": _median_of(runs, "top5_segment_share"),
            "auto_precision_median": _median_of([r for r in runs if r.get("auto")], "auto_precision"),
            "pretrain_steps_median": _median_of(runs, "pretrain_steps", 0),
            "seconds_median": _median_of(runs, "seconds", 0)}


def _is_ceiling(value) -> bool:
    return _is_number(value) and math.isfinite(value) and value > 0


def narrow(runs: list[dict], methods: list[str], baselines: list[str], what: str = "these"
           ) -> tuple[list[dict], list[str], list[str], list[str]]:
    """What a table over ``runs`` can hold: ``(runs, methods, baselines, notes)``, each note one line
    naming what was left out and why: a listed method without runs of these pools, a pool not run by
    every method that has runs (for every method), a baseline left without runs.

    Raises:
        ValueError: when no pool was run by every method that has runs (naming each method's pools).
    """
    notes = []
    present = [m for m in methods if any(r["method"] == m for r in runs)]
    absent = [m for m in methods if m not in present]
    if absent:
        notes.append(f"left out: method(s) {', '.join(absent)}, with no runs of the {what} pools")
    pools_of = {m: {r["pool_label"] for r in runs if r["method"] == m} for m in present}
    if not present:
        return [], [], [], notes
    common = set.intersection(*pools_of.values())
    if not common:
        raise ValueError("no pool was run by every method (" + "; ".join(f"{m}: {', '.join(sorted(pools_of[m]))}"
                                                                        for m in present) + ")")
    lacking: dict[tuple[str, ...], list[str]] = defaultdict(list)  # methods without runs -> pools
    for pool in sorted(set().union(*pools_of.values()) - common):
        lacking[tuple(m for m in present if pool not in pools_of[m])].append(pool)
    for without, pools in lacking.items():
        notes.append(f"left out: pool(s) {', '.join(pools)}, for every method: no runs of {', '.join(without)} there")
    kept_baselines = [b for b in baselines if b in present]
    if len(kept_baselines) < len(baselines):
        gone = [b for b in baselines if b not in present]
        notes.append(f"no comparison with baseline(s) {', '.join(gone)}: no runs of the {what} pools")
    return [r for r in runs if r["pool_label"] in common], present, kept_baselines, notes


def _own_setting(key: str) -> bool:
    """A setting a pool has of its own (its config's ``pool.*``, its source): pools of a table may differ in it."""
    return key == "pool" or key.startswith("pool.")


def _value(v) -> str:
    return json.dumps(v, sort_keys=True, default=str)


def settings_across_pools(runs: list[dict]) -> list[str]:
    """Each setting, other than the pools' own (``pool.*``), in which one method's runs differ between
    pools, as ``"key=value on pools; key=other on pools (methods)"``; empty when the pools were run alike.

    Runs of one pool are assumed alike (:func:`~pref_torchrl.evaluation.aggregate.incomparable`, checked first).
    """
    by: dict[str, dict[str, dict]] = defaultdict(dict)  # method -> pool -> one run's settings
    for r in runs:
        by[r["method"]].setdefault(r["pool_label"], comparison_settings(r))
    found: dict[str, list[str]] = defaultdict(list)  # the differing values -> the methods that show them
    for method, per_pool in by.items():
        keys = sorted({k for s in per_pool.values() for k in s if not _own_setting(k)})
        for k in keys:
            values: dict[str, list[str]] = defaultdict(list)
            for pool in sorted(per_pool):
                values[_value(per_pool[pool].get(k, "(unset)"))].append(pool)
            if len(values) > 1:
                found["; ".join(f"{k}={v} on {', '.join(ps)}" for v, ps in values.items())].append(method)
    return [f"{desc} ({', '.join(methods)})" for desc, methods in found.items()]


#: the settings a screen row's figures depend on beside the pool's own: the held-out split and the candidates
SCREEN_KEYS = ("eval_size", "eval_bins", "eval_split", "num_candidates")


def screen_differences(row: dict, runs: list[dict]) -> tuple[list[str], list[str]]:
    """``(differences, unchecked)`` between a screen row and the runs of its pool.

    A difference, ``"key=screen value in the screen's verdict, run value in the runs"``, is a pool
    setting (``pool.*``, the pool's source, a run's ``summary.pool``, by its name, and its true-return
    histogram, ``summary.pool_returns_hist``) or a :data:`SCREEN_KEYS` setting
    in which the row's ``screen_settings`` or ``ceiling_settings`` (:mod:`~pref_torchrl.evaluation.screen`)
    differ from a run's. ``unchecked`` names the figures whose row records no settings (a screen
    written before they were recorded); its ``source`` alone is checked then.
    """
    diffs, unchecked = [], []
    run_settings = [comparison_settings(r) for r in runs]  # once per run, not once per figure
    for key, what in (("screen_settings", "verdict"), ("ceiling_settings", "ceiling")):
        recorded = row.get(key)
        if not isinstance(recorded, dict):
            unchecked.append(what)
            recorded = {"source": row.get("source"), "config": None}
        config, source = recorded.get("config"), recorded.get("source")
        seen = set()
        for r, settings in zip(runs, run_settings, strict=True):
            if isinstance(config, dict):
                for k in sorted({k for k in (*config, *settings) if k != "pool"
                                 and (_own_setting(k) or k in SCREEN_KEYS)}):
                    a, b = config.get(k, "(unset)"), settings.get(k, "(unset)")
                    if _value(a) != _value(b) and (k, _value(b)) not in seen:
                        seen.add((k, _value(b)))
                        diffs.append(f"{k}={_value(a)} in the screen's {what}, {_value(b)} in runs of {r['method']}")
            if source is not None and r.get("pool") is not None and pool_name(source) != pool_name(r["pool"]):
                if ("pool", pool_name(r["pool"])) not in seen:
                    seen.add(("pool", pool_name(r["pool"])))
                    diffs.append(f"source {pool_name(source)} in the screen's {what}, {pool_name(r['pool'])} "
                                 f"in runs of {r['method']}")
            hist, theirs = recorded.get("pool_returns_hist"), r.get("pool_returns_hist")
            if isinstance(hist, list) and isinstance(theirs, list) and hist != theirs and ("hist", what) not in seen:
                seen.add(("hist", what))  # one name, another pool (a pool copied under another's name)
                diffs.append(f"true-return histogram {hist_text(hist)} in the screen's {what}, {hist_text(theirs)} "
                             f"in runs of {r['method']}")
    return list(dict.fromkeys(diffs)), unchecked


def plot_performance_profile(auc: dict[str, dict[str, np.ndarray]], title: str = "", seed: int = 0):
    """The share of runs whose normalized AUC exceeds tau, per method, with 95% stratified-bootstrap bands."""
    from ..viz.curves import _pyplot

    plt = _pyplot()
    taus = np.linspace(0.0, 1.0, 51)
    fig, ax = plt.subplots(figsize=(6, 4))
    for method, scores in auc.items():
        share, lo, hi = performance_profile(scores, taus, seed=seed)
        (line,) = ax.plot(taus, share, label=method)
        ax.fill_between(taus, lo, hi, color=line.get_color(), alpha=0.2)
    ax.set_xlabel(r"normalized AUC of rho vs queries $\tau$")
    ax.set_ylabel(r"share of (pool, seed) runs with score $> \tau$")
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(textwrap.fill(title, 70), fontsize=9)  # a long list of pools wraps inside the figure
    fig.tight_layout()
    return fig


def _markdown(rows: list[dict], heading: str, notes: list[str] = ()) -> str:
    keys = list(dict.fromkeys(k for row in rows for k in row))
    lines = ["| " + " | ".join(keys) + " |", "|" + " --- |" * len(keys)]
    lines += ["| " + " | ".join(f"{row.get(k, ''):.3g}" if isinstance(row.get(k), float) else str(row.get(k, ''))
                                for k in keys) + " |" for row in rows]
    text = (heading + "\n\n" if heading else "") + "\n".join(lines) + "\n"
    return text + ("\n" + "\n".join(f"- {n}" for n in notes) + "\n" if notes else "")


PROG = "pref-torchrl-suite"


def _refuse(message: str) -> int:
    print(f"{PROG}: {message}", file=sys.stderr)
    return 2


def main(argv: list[str] | None = None) -> int:
    """``pref-torchrl-suite``: 0 when the table was written, 1 without runs or screen, 2 for refused input
    (unlike runs, a screen row of another pool, a screen file that is not one, a method or baseline without runs).

    What a table leaves out (a method without runs of its pools, a pool not run by every method, runs
    of pools no screen lists) is printed to stderr and noted below the table.
    """
    p = argparse.ArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    p.add_argument("dirs", nargs="+", type=Path)
    p.add_argument("--screen", type=Path, nargs="+", required=True,
                   help="the screen(s) of pref-torchrl-screen (JSON files, merged)")
    p.add_argument("--methods", required=True, help="comma-separated methods, in table order")
    p.add_argument("--baselines", default="pebble_uniform,pebble_disagreement")
    p.add_argument("--teacher", default="oracle")
    p.add_argument("--seeds", type=int, default=None, help="keep seeds 0..N-1 only")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--title", default="the benchmark suite")
    args = p.parse_args(argv)
    methods, baselines = args.methods.split(","), args.baselines.split(",")
    from .screen import read_screen

    screen, origin = {}, {}
    for path in args.screen:
        if not path.exists():
            print(f"{path}: no such file (run pref-torchrl-screen first)", file=sys.stderr)
            return 1
        try:
            rows = read_screen(path)
        except ValueError as err:
            return _refuse(str(err))
        for name, row in rows.items():
            if name in screen and screen[name] != row:
                print(f"warning: pool {name} is screened in {origin[name]} and in {path}; {path}'s row is used",
                      file=sys.stderr)
            screen[name], origin[name] = row, path
    outside = [b for b in baselines if b not in methods]
    if outside:
        return _refuse(f"baseline(s) {', '.join(outside)} (--baselines) not in --methods {args.methods}: list each "
                       "baseline among the methods, or pass --baselines")
    runs, skipped = load_runs(args.dirs)
    for s in skipped:
        print(f"warning: skipped {s}", file=sys.stderr)
    runs = [r for r in runs if r.get("teacher") == args.teacher and r["method"] in methods
            and (args.seeds is None or int(r["seed"]) < args.seeds)]
    none = [m + (" (a baseline)" if m in baselines else "") for m in methods if not any(r["method"] == m for r in runs)]
    if none:
        return _refuse(f"no runs of {', '.join(none)} (teacher {args.teacher}"
                       + ("" if args.seeds is None else f", seeds < {args.seeds}") + f") below "
                       f"{', '.join(map(str, args.dirs))}; runs found of {sorted({r['method'] for r in runs})}")
    labels = {row["pool"]: row for row in screen.values()}  # a pool config's label is its name
    origin = {row["pool"]: origin[name] for name, row in screen.items()}
    unscreened = defaultdict(int)
    for r in runs:
        if r.get("pool_label") not in labels:
            unscreened[str(r.get("pool_label"))] += 1
    common_notes = [f"left out: {n} runs of pool {pool}, which no --screen file lists" for pool, n in
                    sorted(unscreened.items())]
    for note in common_notes:
        print(note, file=sys.stderr)
    args.out.mkdir(parents=True, exist_ok=True)
    written = []
    for part, keep in (("suite", True), ("easy", False)):
        chosen = [r for r in runs if r.get("pool_label") in labels and labels[r["pool_label"]]["passes"] is keep]
        if not chosen:
            continue
        try:
            chosen, part_methods, part_baselines, notes = narrow(chosen, methods, baselines, part)
        except ValueError as err:
            return _refuse(f"{part} table: {err}")
        pools = sorted({r["pool_label"] for r in chosen})
        unlike = [f"{pool} ({', '.join(keys)})" for pool in pools
                  if (keys := incomparable([r for r in chosen if r["pool_label"] == pool]))]
        if unlike:
            return _refuse(f"{part} table: runs of a pool differ in settings other than method and seed: "
                           f"{'; '.join(unlike)}")
        across = settings_across_pools(chosen)
        if across:
            return _refuse(f"{part} table: the pools were run under other settings (only a pool's own, pool.*, may "
                           f"differ between pools): {' | '.join(across)}; table each group of pools apart")
        for pool in pools:
            diffs, unchecked = screen_differences(labels[pool], [r for r in chosen if r["pool_label"] == pool])
            if diffs:
                return _refuse(f"{part} table: the screen row of pool {pool} ({origin[pool]}) was measured on another "
                               f"pool or split than its runs: {'; '.join(diffs)}; screen it again with the runs' "
                               "settings (pref-torchrl-screen --override)")
            if unchecked:
                print(f"warning: the screen row of pool {pool} ({origin[pool]}) records no settings of its "
                      f"{' or '.join(unchecked)} (an earlier screen): unchecked against the runs but for its pool's "
                      "source", file=sys.stderr)
        ceilings = {pool: row.get("ceiling_mean") for pool, row in labels.items()}
        try:
            rows, auc = suite_rows(chosen, part_methods, part_baselines, ceilings)
        except ValueError as err:
            return _refuse(f"{part} table: {err}")
        single = sorted(pool for pool in pools if len({r["seed"] for r in chosen if r["pool_label"] == pool}) == 1)
        if single:  # pools of unequal seed counts are pooled as they are; a pool of one run is never resampled
            notes.append(f"one seed of pool(s) {', '.join(single)} per method: the same in every bootstrap resample, "
                         "so its seed-to-seed spread is not in the intervals")
        no_ceiling = [pool for pool in pools if not _is_ceiling(ceilings.get(pool))]
        if no_ceiling:
            notes.append(f"no share_of_ceiling_iqm: the screen gives no ceiling of {', '.join(no_ceiling)}")
        for pool in pools:  # a ceiling below what methods reach: the share of it is no share (say so)
            of_pool = [r for r in chosen if r["pool_label"] == pool]
            medians = {m: statistics.median(r["final_rho"] for r in of_pool if r["method"] == m) for m in part_methods}
            top = max(medians, key=medians.get)
            if _is_ceiling(ceilings.get(pool)) and medians[top] > ceilings[pool]:
                best = max(of_pool, key=lambda r: r["final_rho"])
                notes.append(f"{pool}: its ceiling, {ceilings[pool]:.3f}, is below what the methods reach (median "
                             f"final rho {medians[top]:.3f}, {top}; best run {best['final_rho']:.3f}, {best['method']} "
                             f"seed {best['seed']}): its shares of the ceiling exceed 1")
        for note in notes:
            print(f"{part}: {note}", file=sys.stderr)
        notes = common_notes + notes
        heading = (f"#### {args.title}: {part} pools ({', '.join(pools)}), teacher {args.teacher}; IQM over (pool, "
                   "seed) runs with 95% stratified-bootstrap intervals")
        text = _markdown(rows, heading, notes)
        print(text)  # the CLI's own output
        (args.out / f"{part}.md").write_text(text)
        with open(args.out / f"{part}.csv", "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(dict.fromkeys(k for row in rows for k in row)))
            w.writeheader()
            w.writerows(rows)
        from ..viz import save_figure

        names = ", ".join(p.removeprefix("graded_") for p in pools)
        save_figure(plot_performance_profile(auc, f"{part} pools ({len(pools)}): {names}"),
                    args.out / f"performance_profile_{part}")
        written.append(part)
    if not written:
        print("no runs of the screened pools found", file=sys.stderr)
        return 1
    return 0

