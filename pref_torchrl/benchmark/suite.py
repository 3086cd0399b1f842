"""The benchmark suite's table across pools: IQM of the normalized AUC, probability of improvement, profiles.

    pref-torchrl-suite results/suite/runs --screen results/suite/screen.json --out results/suite/suite
    python -m pref_torchrl.benchmark.suite ...     # the same

Each run's score is its **normalized AUC** (the area under rho-vs-queries over the budget,
divided by the budget: :func:`~pref_torchrl.metrics.normalized_auc`), which keeps separating
methods after they pass rho 0.9. Over all (pool, seed) runs of the pools that passed the screen
(``screen.json``, :mod:`pref_torchrl.benchmark.screen`; the others are tabled apart as "easy"),
each method gets (:mod:`pref_torchrl.metrics.across_tasks`, the rliable protocol):

- the IQM of the normalized AUC with its stratified-bootstrap 95% interval;
- the IQM of the final rho, and of the final rho as a share of the pool's ceiling;
- the median over pools of the median queries to rho 0.9 and 0.95 (a seed that never gets there
  counts as budget + 2);
- the probability of improvement over each baseline (in normalized AUC) with its interval, and the
  difference of the IQMs with its paired (seed by seed) stratified-bootstrap interval;

and ``performance_profile.pdf/.png`` draws the share of runs whose normalized AUC exceeds each
tau, with bands. Only pools run by every method are used, and each method's seeds must match.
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
from .aggregate import _budget, incomparable, load_runs, queries_to
from .aggregate import run_auc as auc_of

__all__ = ["auc_of", "main", "plot_performance_profile", "suite_rows"]


#: how far below its best a run's rho may fall before it counts as unlearning (issue 22)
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
        runs: runs of :func:`~pref_torchrl.benchmark.aggregate.load_runs` (pool in ``pool_label``).
        methods: the methods, in table order. baselines: those the probability of improvement compares with.
        ceilings: each pool's ceiling rho (``screen.json``), for the final rho as a share of it.
    """
    by = defaultdict(lambda: defaultdict(dict))  # method -> pool -> seed -> run
    for r in runs:
        by[r["method"]][r["pool_label"]][int(r["seed"])] = r
    missing = [m for m in methods if m not in by]
    if missing:
        raise ValueError(f"no runs of method(s) {missing}; found {sorted(by)}")
    pools = sorted(set.intersection(*(set(by[m]) for m in methods)))
    if not pools:
        raise ValueError("no pool was run by every method")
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
        if ceilings and all(ceilings.get(p) for p in pools):
            row["share_of_ceiling_iqm"] = _fmt(*iqm_with_ci({p: final[p] / ceilings[p] for p in pools}, seed=seed))
        for t in (0.9, 0.95):
            med = [statistics.median(_queries(by[m][p][s], t, budget) for s in by[m][p]) for p in pools]
            row[f"queries_to_{t:g}_median_over_pools"] = statistics.median(med)
        for b in baselines:
            if b != m:
                row[f"p_improvement_vs_{b}"] = _fmt(*probability_of_improvement(auc[m], auc[b], seed=seed))
                # issue 22's goal: the IQM AUC above the baseline's, the interval of the difference above 0
                row[f"auc_iqm_diff_vs_{b}"] = _fmt(*iqm_difference_with_ci(auc[m], auc[b], seed=seed))
                # issue 22's goal: at most half the queries to 0.9, the paired per-seed ratio
                ratio = [statistics.median(_queries(by[m][p][s], 0.9, budget) / _queries(by[b][p][s], 0.9, budget)
                                           for s in by[m][p]) for p in pools]
                row[f"queries_ratio_to_0.9_vs_{b}_median_over_pools"] = round(statistics.median(ratio), 3)
        # stability: runs whose rho falls by more than 0.05 below its best after reaching it
        falls = [largest_fall_after_best([c["rho"] for c in by[m][p][s]["curve"]]) for p in pools for s in by[m][p]]
        row["falls_after_best_over_0.05"] = f"{sum(f > FALL for f in falls)}/{len(falls)}"
        rows.append(row)
    return rows, auc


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


def _markdown(rows: list[dict], note: str) -> str:
    keys = list(dict.fromkeys(k for row in rows for k in row))
    lines = ["| " + " | ".join(keys) + " |", "|" + " --- |" * len(keys)]
    lines += ["| " + " | ".join(f"{row.get(k, ''):.3g}" if isinstance(row.get(k), float) else str(row.get(k, ''))
                                for k in keys) + " |" for row in rows]
    return (note + "\n\n" if note else "") + "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """``pref-torchrl-suite``: 0 when the table was written, 1 without runs or screen, 2 for unlike runs."""
    p = argparse.ArgumentParser(prog="pref-torchrl-suite", description=__doc__.splitlines()[0])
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
    screen = {}
    for path in args.screen:
        if not path.exists():
            print(f"{path}: no such file (run pref-torchrl-screen first)", file=sys.stderr)
            return 1
        screen.update(json.loads(path.read_text()))
    methods, baselines = args.methods.split(","), args.baselines.split(",")
    runs, skipped = load_runs(args.dirs)
    for s in skipped:
        print(f"warning: skipped {s}", file=sys.stderr)
    runs = [r for r in runs if r.get("teacher") == args.teacher and r["method"] in methods
            and (args.seeds is None or int(r["seed"]) < args.seeds)]
    labels = {row["pool"]: row for row in screen.values()}  # a pool config's label is its name
    args.out.mkdir(parents=True, exist_ok=True)
    written = []
    for part, keep in (("suite", True), ("easy", False)):
        chosen = [r for r in runs if r.get("pool_label") in labels and labels[r["pool_label"]]["passes"] is keep]
        if not chosen:
            continue
        keys = sorted({k for pool in {r["pool_label"] for r in chosen}
                       for k in incomparable([r for r in chosen if r["pool_label"] == pool])})
        if keys:
            print(f"{part}: runs of a pool differ in settings other than method and seed ({', '.join(keys)})",
                  file=sys.stderr)
            return 2
        ceilings = {pool: row.get("ceiling_mean") for pool, row in labels.items()}
        try:
            rows, auc = suite_rows(chosen, [m for m in methods if any(r["method"] == m for r in chosen)],
                                   baselines, ceilings)
        except ValueError as err:
            print(f"{part}: {err}", file=sys.stderr)
            continue
        pools = sorted(next(iter(auc.values())))
        note = (f"#### {args.title}: {part} pools ({', '.join(pools)}), teacher {args.teacher}; IQM over (pool, seed) "
                "runs with 95% stratified-bootstrap intervals")
        text = _markdown(rows, note)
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


if __name__ == "__main__":
    sys.exit(main())
