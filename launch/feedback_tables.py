"""The feedback-efficiency tables of results/feedback/README.md, from the sweeps.

    python launch/feedback_tables.py results/feedback            # every feedback_* and ties_* table
    python launch/feedback_tables.py results/feedback --only feedback_cartpole
    python launch/feedback_tables.py ...     # the same; launch/feedback_tables.py from a checkout

Each table is a column subset of ``<dir>/<experiment>/results.csv`` (written by
``pref-torchrl-aggregate``; the full table with confidence intervals and label counts is the
``results.md`` beside it). Columns, where B is the budget the runs were given (the ``budget``
column of results.csv; one budget per table, as aggregate refuses runs of several): seeds;
runs reaching rho 0.9 within B/2 and within B queries; median queries to 0.9 (a run that never
gets there counts at the censoring value, the budget plus the first evaluation's query count:
102 for B = 100); mean held-out rho at 25 and 50 queries and at the end (B); labels per human
answer (R_aug) and the share of those labels that agree with the true returns; the paired
t-test p of final rho and
of queries-to-0.9 against PEBBLE uniform, and the median ratio of queries-to-0.9 to PEBBLE
uniform's over paired seeds (<= 0.5: at most half of its queries). ``python launch/report.py``
writes the same tables into ``<dir>/tables.md``.

Examples:
    >>> import csv, tempfile
    >>> from pathlib import Path
    >>> from feedback_tables import table
    >>> path = Path(tempfile.mkdtemp()) / "results.csv"
    >>> with open(path, "w", newline="") as f:
    ...     w = csv.DictWriter(f, fieldnames=["method", "seeds", "reached_0.9", "final_rho_mean"])
    ...     _ = w.writeheader()
    ...     _ = w.writerow({"method": "hybrid", "seeds": 10, "reached_0.9": "9/10", "final_rho_mean": 0.9512})
    >>> print(table(path).splitlines()[0])   # no budget column: a table of an earlier version, budget 100
    | method | seeds | 0.9 by 50 | 0.9 by 100 | median q to 0.9 | rho@25 | rho@50 | rho@100 | ... |
    >>> print(table(path).splitlines()[2])
    | hybrid | 10 |  | 9/10 |  |  |  | 0.951 |  |  |  |  |  |
"""
from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

__all__ = ["COLUMNS", "experiments", "main", "table", "tables_markdown"]

COLUMNS = [  # (header, results.csv key, format); {t}: the threshold the table was aggregated at, {b}: the budget
    ("method", "method", "{}"),
    ("seeds", "seeds", "{}"),
    ("{t} by {h}", "reached_{t}_by_{h}", "{}"),
    ("{t} by {b}", "reached_{t}", "{}"),
    ("median q to {t}", "queries_to_{t}_median", "{:g}"),
    ("rho@25", "rho_at_25", "{:.3f}"),
    ("rho@50", "rho_at_50", "{:.3f}"),
    ("rho@{b}", "final_rho_mean", "{:.3f}"),
    ("R_aug", "r_aug_mean", "{:.1f}"),
    ("label prec.", "label_precision", "{:.3f}"),
    ("p rho vs uniform", "p_final_rho_vs_pebble_uniform", "{:.2g}"),
    ("p q vs uniform", "p_queries_vs_pebble_uniform", "{:.2g}"),
    ("q ratio vs uniform", "queries_ratio_vs_pebble_uniform", "{:.2f}"),
]


def _cell(row: dict, key: str, fmt: str) -> str:
    value = row.get(key, "")
    if value in ("", None):
        return ""
    try:
        number = float(value)
    except ValueError:
        return str(value)
    if math.isnan(number):
        return ""
    return fmt.format(int(number) if fmt == "{}" else number)


def table(results_csv: Path) -> str:
    """One experiment's compact markdown table (at the threshold its results.csv was aggregated at)."""
    with open(results_csv) as f:
        rows = list(csv.DictReader(f))
    first = rows[0] if rows else {}
    t = next((k[len("reached_"):] for k in first if k.startswith("reached_") and "_by_" not in k), "0.9")
    # the budget: its own column; a table of an earlier version has none and was made at budget 100
    budgets = {int(float(r["budget"])) for r in rows if r.get("budget")}
    if len(budgets) > 1:
        raise ValueError(f"{results_csv} mixes budgets {sorted(budgets)}: a table compares runs of one budget")
    b = budgets.pop() if budgets else 100
    # "reached_0.9_by_<half>": the name carries the budget's half as aggregate wrote it (50, or 50.0)
    half = next((k.rsplit("_by_", 1)[1] for k in first if k.startswith(f"reached_{t}_by_")), str(b // 2))
    cols = [(h.format(t=t, b=b, h=f"{float(half):g}"), k.format(t=t, b=b, h=half), fmt) for h, k, fmt in COLUMNS]
    lines = ["| " + " | ".join(h for h, _, _ in cols) + " |", "|" + " --- |" * len(cols)]
    for row in rows:
        lines.append("| " + " | ".join(_cell(row, k, fmt) for _, k, fmt in cols) + " |")
    return "\n".join(lines)


def experiments(base: Path) -> list[str]:
    """Every ``feedback_*`` and ``ties_*`` table under ``base``, sorted by name.

    Tables aggregated at another threshold sit beside them as ``<experiment>_at_<threshold>``.
    """
    return sorted(d.name for d in base.iterdir()
                  if (d / "results.csv").exists() and d.name.startswith(("feedback_", "ties_")))


def tables_markdown(base: Path, names: list[str]) -> str:
    """The compact tables of ``names`` under ``base``, each under a ``#### <name>`` heading."""
    return "".join(f"#### {name}\n\n{table(base / name / 'results.csv')}\n\n" for name in names)


def main(argv: list[str] | None = None) -> int:
    """``python launch/feedback_tables.py``: prints the tables; an experiment without ``results.csv`` is an error."""
    p = argparse.ArgumentParser(prog="python launch/feedback_tables.py", description=__doc__.splitlines()[0])
    p.add_argument("base", type=Path, help="the feedback scale's output directory (results/feedback)")
    p.add_argument("--only", nargs="*", default=None, help="experiments to print (default: every one found)")
    args = p.parse_args(argv)
    if not args.base.is_dir():
        p.error(f"{args.base}: no such directory (the feedback scale's output, e.g. results/feedback)")
    names = args.only or experiments(args.base)
    missing = [n for n in names if not (args.base / n / "results.csv").exists()]
    if missing:
        p.error(f"no results.csv under {args.base} for {missing}; run launch/run_all.py --scale feedback first")
    for name in names:
        print(f"#### {name}\n\n{table(args.base / name / 'results.csv')}\n")  # the CLI's own output
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
