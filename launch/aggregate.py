"""Aggregates reward-benchmark runs into results tables, a paired t-test and a figure.

    python launch/aggregate.py multirun/reward_benchmark/<date> [more dirs...] --out results/h1 \
        --reference hybrid --threshold 0.9

Reads every ``*/summary.json`` + ``*/curve.csv`` below the given directories (runs from
several machines can be mixed), skips incomplete runs with a listed warning, and writes
``results.csv``, ``results.md`` and ``rho_vs_queries.png`` into ``--out``.

Queries-to-threshold of a run that never reaches it is censored at ``budget + update_every``
(counted as not reached in the table); the paired t-test pairs runs by seed.
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
from scipy import stats


def load_runs(dirs: list[Path]) -> tuple[list[dict], list[str]]:
    runs, skipped = [], []
    for d in dirs:
        for summary_path in sorted(d.rglob("summary.json")):
            curve_path = summary_path.parent / "curve.csv"
            try:
                summary = json.loads(summary_path.read_text())
                with open(curve_path) as f:
                    curve = [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]
                if not curve:
                    raise ValueError("empty curve")
            except Exception as err:  # a broken run must not hide the others
                skipped.append(f"{summary_path.parent}: {err}")
                continue
            runs.append({**summary, "curve": curve, "dir": str(summary_path.parent)})
    return runs, skipped


def queries_to(curve: list[dict], threshold: float) -> float:
    for row in curve:
        if row["rho"] > threshold:
            return row["queries"]
    return math.inf


def _mean_ratio(runs, key: str) -> float:
    """Mean over runs of labels from ``key`` per human label (H2's breakdown of R_aug)."""
    vals = [r[key] / r["human"] for r in runs if r.get("human") and key in r]
    return float(np.mean(vals)) if vals else float("nan")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("dirs", nargs="+", type=Path)
    p.add_argument("--out", type=Path, default=Path("results"))
    p.add_argument("--reference", default="hybrid")
    p.add_argument("--threshold", type=float, default=0.9)
    args = p.parse_args(argv)
    runs, skipped = load_runs(args.dirs)
    for s in skipped:
        print(f"warning: skipped {s}", file=sys.stderr)
    if not runs:
        print("no complete runs found", file=sys.stderr)
        return 1
    by_method: dict[str, dict[int, dict]] = defaultdict(dict)
    for r in runs:
        by_method[r["method"]][int(r["seed"])] = r
    budget = max(r["curve"][-1]["queries"] for r in runs)
    step = min(r["curve"][0]["queries"] for r in runs)
    censor = budget + step
    thr = args.threshold

    def q_of(r):
        q = queries_to(r["curve"], thr)
        return censor if math.isinf(q) else q

    rows = []
    ref = by_method.get(args.reference, {})
    for method, seeds in sorted(by_method.items()):
        final = np.array([s["final_rho"] for s in seeds.values()])
        qs = np.array([q_of(s) for s in seeds.values()])
        reached = int(sum(math.isfinite(queries_to(s["curve"], thr)) for s in seeds.values()))
        raug = np.array([s["r_aug"] for s in seeds.values()])
        prec = [s["auto_precision"] for s in seeds.values() if s["auto_precision"] == s["auto_precision"]]
        row = {"method": method, "seeds": len(seeds), "final_rho_mean": final.mean(), "final_rho_sd": final.std(ddof=1) if len(final) > 1 else 0.0,
               f"reached_{thr}": reached, f"queries_to_{thr}_mean (censored at {censor:g})": qs.mean(),
               "r_aug_mean": raug.mean(),
               "auto_per_human_mean": _mean_ratio(seeds.values(), "auto"),
               "transitive_per_human_mean": _mean_ratio(seeds.values(), "transitive"),
               "auto_precision_mean": float(np.mean(prec)) if prec else float("nan")}
        common = sorted(set(seeds) & set(ref))
        if method != args.reference and len(common) >= 2:
            a = np.array([ref[s]["final_rho"] for s in common])
            b = np.array([seeds[s]["final_rho"] for s in common])
            row[f"t_test_final_rho_vs_{args.reference} (p)"] = stats.ttest_rel(a, b).pvalue
            qa = np.array([q_of(ref[s]) for s in common])
            qb = np.array([q_of(seeds[s]) for s in common])
            row[f"t_test_queries_vs_{args.reference} (p)"] = (stats.ttest_rel(qa, qb).pvalue
                                                               if np.any(qa != qb) else 1.0)
        rows.append(row)
    args.out.mkdir(parents=True, exist_ok=True)
    keys = list(dict.fromkeys(k for row in rows for k in row))
    with open(args.out / "results.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)

    def fmt(v):
        return f"{v:.3g}" if isinstance(v, float) else str(v)

    md = ["| " + " | ".join(keys) + " |", "|" + " --- |" * len(keys)]
    md += ["| " + " | ".join(fmt(row.get(k, "")) for k in keys) + " |" for row in rows]
    (args.out / "results.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    for method, seeds in sorted(by_method.items()):
        grid = sorted({row["queries"] for s in seeds.values() for row in s["curve"]})
        curves = np.array([[next((r["rho"] for r in s["curve"] if r["queries"] == q), np.nan) for q in grid]
                           for s in seeds.values()])
        mean, sd = np.nanmean(curves, 0), np.nanstd(curves, 0)
        ax.plot(grid, mean, marker="o", label=f"{method} (n={len(seeds)})")
        ax.fill_between(grid, mean - sd, mean + sd, alpha=0.15)
    ax.axhline(thr, color="gray", ls="--", lw=0.8)
    ax.set(xlabel="teacher queries", ylabel="Spearman rho (held-out)", title="reward learning")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out / "rho_vs_queries.png", dpi=110)
    if skipped:
        (args.out / "skipped.txt").write_text("\n".join(skipped) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
