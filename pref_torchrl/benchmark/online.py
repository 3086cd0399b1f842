"""The online table of docs/feedback_efficiency.md: SAC runs from preferences, one row per method.

    python -m pref_torchrl.benchmark.online results/feedback/runs_online_cartpole
    python -m pref_torchrl.benchmark.online results/feedback/runs_online_cartpole \
        --out results/feedback/online_cartpole/online.md

Reads the runs of a ``python -m pref_torchrl -m ... 'hydra.sweep.subdir=${method.name}/seed${seed}'``
multirun (``<runs>/<method>/seed<k>/summary.json`` and ``history.csv``). Columns: the final true
return of each seed and their mean; the mean over seeds of the last three evaluations (one
evaluation of a policy that is still learning swings widely); the final reward rho; the teacher's
strict and "equal" answers; pseudo- plus transitive labels; the wall time of a run; and the paired
t-test p (by seed) of the final true return and of the last-three mean against ``--reference``
(``n/a`` where fewer than two seeds pair up: a t-test needs two).
``pref-torchrl-aggregate`` tables the reward side of the same runs (rho against queries).

Runs that differ in a setting other than their method and seed (another teacher, budget or
schedule; :func:`~pref_torchrl.benchmark.aggregate.comparison_settings`) never replace each other
or share a row: each group of settings gets rows of its own, named by the settings that tell the
groups apart (``hybrid (teacher.preset='mistake')``), and is compared with the reference's row of
the same group.

Examples:
    >>> import json, tempfile
    >>> from pathlib import Path
    >>> from pref_torchrl.benchmark.online import online_table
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
import logging
import math
from pathlib import Path

import numpy as np
from scipy import stats

from .aggregate import differing_settings, group_by_settings, load_runs

__all__ = ["load_online_runs", "main", "online_table"]

LAST = 3  # evaluations averaged in the "last 3" column

logger = logging.getLogger(__name__)


def load_online_runs(runs: Path) -> dict[str, dict[int, dict]]:
    """``{row: {seed: run + {"last_mean": ..., "group": ...}}}`` for every complete run under ``runs``.

    A row is a method, or, when the runs differ in settings other than method and seed, a method
    and the settings of its group (``"hybrid (teacher.preset='mistake')"``; ``group`` holds the
    part in brackets). The runs are read by :func:`~pref_torchrl.benchmark.aggregate.load_runs`
    (summary plus ``history.csv``; a broken or failed run is logged and left out, as in the
    results table).
    """
    found, skipped = load_runs([Path(runs)])
    for line in skipped:
        logger.warning("run left out: %s", line)
    groups = group_by_settings(found)
    keys = differing_settings(groups)
    out: dict[str, dict[int, dict]] = {}
    for settings, members in groups:
        group = ", ".join(f"{k}={settings.get(k, '(unset)')!r}" for k in keys)
        for run in members:
            evals = [r["true_return"] for r in run["curve"] if not math.isnan(r.get("true_return", math.nan))]
            if not evals:
                raise ValueError(f"{run['dir']} holds no evaluation (column true_return of history.csv)")
            out.setdefault(_row_name(run["method"], group), {})[int(run["seed"])] = {**run, "group": group,
                                                        "last_mean": float(np.mean(evals[-LAST:]))}
    if not out:
        raise FileNotFoundError(f"no complete run (summary.json and history.csv) under {runs}")
    return out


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
    found = load_online_runs(runs)
    method_of = {row: next(iter(seeds.values()))["method"] for row, seeds in found.items()}
    group_of = {row: next(iter(seeds.values()))["group"] for row, seeds in found.items()}
    methods = methods or sorted(set(method_of.values()))
    missing = [m for m in [*methods, reference] if m not in method_of.values()]
    if missing:
        raise ValueError(f"no runs under {runs} for method(s) {missing}; found {sorted(set(method_of.values()))}")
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
    return "\n".join(lines)


def _seeds(rows: dict[int, dict]) -> str:
    seeds = sorted(rows)
    return f"{seeds[0]}-{seeds[-1]}" if seeds == list(range(seeds[0], seeds[-1] + 1)) else ", ".join(map(str, seeds))


def main(argv: list[str] | None = None) -> int:
    """Prints the online table, or writes it to ``--out``."""
    p = argparse.ArgumentParser(prog="python -m pref_torchrl.benchmark.online", description=__doc__.splitlines()[0])
    p.add_argument("runs", type=Path, help="the multirun's sweep directory (<runs>/<method>/seed<k>/)")
    p.add_argument("--methods", default=None, help="comma-separated rows, in order (default: every method found)")
    p.add_argument("--reference", default="pebble_uniform", help="the method of the paired tests")
    p.add_argument("--out", type=Path, default=None, help="write the table here instead of printing it")
    args = p.parse_args(argv)
    try:
        text = online_table(args.runs, args.methods.split(",") if args.methods else None, args.reference)
    except (FileNotFoundError, ValueError) as e:
        p.error(str(e))
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + "\n")
    else:
        print(text)  # the CLI's own output
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
