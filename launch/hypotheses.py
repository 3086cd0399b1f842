"""The thesis's three hypotheses on the benchmark suite's lead pools, from its ablations' runs.

    python launch/hypotheses.py results/suite          # writes results/suite/hypotheses/

H1 (query efficiency): the hybrid against PEBBLE uniform and pure SeqRank (root defender, random
challenger), as the thesis states it: the suite's table (IQM AUC, queries to 0.9, paired differences)
with both as baselines. H2 (augmentation): labels per answer, R_aug = (human + auto + transitive) /
human, with each source's share of the training labels and how many of each are wrong (by the true
reward). H3 (robustness): the share of runs that converge, rho > 0.85 within the budget, for Active
Dethroning (``no_ucb_lcb``: dethroning without pseudo-labels), a random challenger (``seqrank_root``)
and proximity, with Wilson 95% intervals and Fisher's exact test against dethroning. The runs are the
lead screen's: 5 seeds on 4 suite pools (``LEAD_POOLS``), paired by seed.
"""
from __future__ import annotations

import argparse
import math
import statistics
import sys
from pathlib import Path

from pref_torchrl.evaluation import records, suite
from pref_torchrl.evaluation.aggregate import load_runs
from scales import LEAD_POOLS, LEAD_SEEDS

H1 = ["hybrid", "pebble_uniform", "seqrank_root"]
H2 = ["seqrank_root", "no_ucb_lcb", "no_transitivity", "no_dethroning", "hybrid"]
# dethroning without pseudo-labels against a random challenger and proximity (all three without them), and
# the hybrid (dethroning with pseudo-labels) against the same with a random challenger (no_dethroning)
H3 = ["no_ucb_lcb", "seqrank_root", "proximity", "hybrid", "no_dethroning"]
CONVERGED = 0.85


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score interval of a proportion k / n.

    Examples:
        >>> [round(x, 3) for x in wilson(5, 20)]
        [0.112, 0.469]
    """
    if n == 0:
        return float("nan"), float("nan")
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


def _runs(results: Path, methods: list[str]) -> tuple[dict[str, list[dict]], list[str]]:
    """The methods that ran, each with its runs on the lead pools every one of them ran, and those pools."""
    runs, _ = load_runs([results / "runs"])
    out = {m: [] for m in methods}
    for r in runs:
        if r["method"] in out and r.get("pool_label") in LEAD_POOLS and int(r["seed"]) < LEAD_SEEDS \
                and r.get("teacher") == "oracle":
            out[r["method"]].append(r)
    out = {m: v for m, v in out.items() if v}
    pools = sorted(set.intersection(*({r["pool_label"] for r in v} for v in out.values()))) if out else []
    return {m: [r for r in v if r["pool_label"] in pools] for m, v in out.items()}, pools


def h2_table(by: dict[str, list[dict]]) -> str:
    lines = ["| method | runs | R_aug (median) | human share | auto share | transitive share | wrong auto | "
             "wrong transitive |", "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for m, runs in by.items():
        if not runs:
            continue
        h, a, t = (sum(r.get(k) or 0 for r in runs) for k in ("human", "auto", "transitive"))
        total = max(h + a + t, 1)
        wa, wt = sum(r.get("wrong_auto") or 0 for r in runs), sum(r.get("wrong_transitive") or 0 for r in runs)
        lines.append(f"| {m} | {len(runs)} | {statistics.median(r['r_aug'] for r in runs):.2f} | {h / total:.3f} | "
                     f"{a / total:.3f} | {t / total:.3f} | {wa}/{a} ({wa / max(a, 1):.3f}) | "
                     f"{wt}/{t} ({wt / max(t, 1):.3f}) |")
    return "\n".join(lines)


def h3_table(by: dict[str, list[dict]]) -> str:
    from scipy.stats import fisher_exact

    def converged(r):
        return any(c["rho"] > CONVERGED for c in r["curve"])

    def p_vs(reference, m, k, n):
        ref = by.get(reference) or []
        if m == reference or not ref:
            return ""
        k_ref = sum(map(converged, ref))
        return f"{fisher_exact([[k_ref, len(ref) - k_ref], [k, n - k]]).pvalue:.3f}"

    # dethroning against the other challengers: without pseudo-labels (no_ucb_lcb against seqrank_root and
    # proximity), and with them (the hybrid against no_dethroning, its random-challenger twin)
    lines = [f"| method | runs | converged (rho > {CONVERGED} within the budget) | share [95% Wilson] | "
             "Fisher's exact p vs no_ucb_lcb | vs hybrid |", "| --- | --- | --- | --- | --- | --- |"]
    for m, runs in by.items():
        if not runs:
            continue
        k, n = sum(map(converged, runs)), len(runs)
        lo, hi = wilson(k, n)
        lines.append(f"| {m} | {n} | {k}/{n} | {k / n:.2f} [{lo:.2f}, {hi:.2f}] | {p_vs('no_ucb_lcb', m, k, n)} | "
                     f"{p_vs('hybrid', m, k, n)} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("results", type=Path, help="the suite's results directory (results/suite)")
    args = p.parse_args(argv)
    records.unpack_runs(args.results)
    out = args.results / "hypotheses"
    out.mkdir(exist_ok=True)
    screens = sorted(str(f) for f in args.results.glob("screen*.json"))
    # H1's table pairs seeds: the pools where each of its methods has every seed tabled (a run whose final rho is
    # undefined, the model scoring every held-out segment alike, is not; it is named in the table's warnings)
    h1_runs, _ = _runs(args.results, H1)
    complete = [pool for pool in LEAD_POOLS
                if all(sorted(int(r["seed"]) for r in h1_runs.get(m, []) if r["pool_label"] == pool)
                       == list(range(LEAD_SEEDS)) for m in H1)]
    failed = suite.main([*(str(args.results / "runs" / pool) for pool in complete), "--screen", *screens,
                         "--methods", ",".join(H1),
                         "--baselines", "pebble_uniform,seqrank_root", "--seeds", str(LEAD_SEEDS),
                         "--out", str(out / "h1"), "--title", "H1: the hybrid against PEBBLE uniform and SeqRank"])
    (by2, pools2), (by3, pools3) = _runs(args.results, H2), _runs(args.results, H3)
    text = (f"#### H2: labels per answer and where they come from (pools {', '.join(pools2)}, seeds "
            f"0-{LEAD_SEEDS - 1}; shares of all runs' training labels; methods without runs left out)\n\n"
            f"{h2_table(by2)}\n\n"
            f"#### H3: runs that converge (pools {', '.join(pools3)}, seeds 0-{LEAD_SEEDS - 1})\n\n"
            f"{h3_table(by3)}\n")
    (out / "h2_h3.md").write_text(text)
    print(text)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
