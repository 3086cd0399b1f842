"""Figures over many runs: learning curves, augmentation breakdown, ablation bars."""
from __future__ import annotations

import textwrap
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..metrics import bootstrap_ci, iqm, mean_ci

__all__ = [
    "plot_ablation_bars",
    "plot_augmentation_breakdown",
    "plot_learning_curves",
    "plot_return_histograms",
    "save_figure",
]


def _pyplot():
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "pdf", "svg"):
        matplotlib.use("Agg")  # report scripts run headless
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, stem: str | Path) -> list[Path]:
    """Writes ``stem.pdf`` (vector) and ``stem.png`` (150 dpi); returns both paths."""
    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    paths = [stem.with_suffix(".pdf"), stem.with_suffix(".png")]
    fig.savefig(paths[0], metadata={"CreationDate": None})  # no timestamp: a redraw of the same data is the same file
    fig.savefig(paths[1], dpi=150)
    _pyplot().close(fig)
    return paths


def _by_method(runs: Sequence[dict], order: Sequence[str] | None) -> dict[str, list[dict]]:
    groups: dict[str, list[dict]] = defaultdict(list)
    for r in runs:
        groups[r["method"]].append(r)
    if order is None:
        return {m: groups[m] for m in sorted(groups)}
    # "hybrid" in ``order`` also takes the variants of a sweep, "hybrid[method.beta=2]"
    names = [g for m in order for g in sorted(groups) if g.split("[")[0] == m]
    return {m: groups[m] for m in dict.fromkeys(names)}


def plot_learning_curves(runs: Sequence[dict], threshold: float | None = 0.9, order: Sequence[str] | None = None,
                         title: str = "", ax=None, key: str = "rho", ylabel: str = "Spearman rho (held-out)"):
    """Held-out Spearman rho (or another ``curve`` column, ``key``) vs teacher queries: mean
    per method with a 95% t-interval band.

    Args:
        runs: dicts with ``method`` and ``curve`` (rows with ``queries`` and ``rho``), one per seed.
        threshold: draws a dashed line there (``None``: none).
        order: methods to draw, in this order (default: all, sorted).
    """
    plt = _pyplot()
    fig, ax = (ax.figure, ax) if ax is not None else plt.subplots(figsize=(5.2, 3.6))
    for method, group in _by_method(runs, order).items():
        grid = sorted({row["queries"] for r in group for row in r["curve"]})
        table = np.array([[next((row[key] for row in r["curve"] if row["queries"] == q), np.nan) for q in grid]
                          for r in group])
        mean = np.nanmean(table, 0)
        ci = np.array([mean_ci(col[~np.isnan(col)]) if (~np.isnan(col)).any() else (np.nan, np.nan)
                       for col in table.T])
        (line,) = ax.plot(grid, mean, marker="o", ms=3, label=f"{method} (n={len(group)})")
        ax.fill_between(grid, ci[:, 0], ci[:, 1], color=line.get_color(), alpha=0.15, lw=0)
    if threshold is not None:
        ax.axhline(threshold, color="gray", ls="--", lw=0.8)
    ax.set(xlabel="teacher queries", ylabel=ylabel)
    if title:  # long sweep descriptions wrap instead of running off the figure
        ax.set_title(textwrap.fill(title, 60), fontsize=9)
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    return fig


def plot_augmentation_breakdown(runs: Sequence[dict], order: Sequence[str] | None = None, title: str = ""):
    """Stacked bars of labels per human label by source (human = 1, auto, transitive), mean
    over seeds, with each method's mean auto-label precision written on its bar."""
    plt = _pyplot()
    groups = _by_method(runs, order)
    fig, ax = plt.subplots(figsize=(1.2 + 0.9 * len(groups), 3.6))
    x = np.arange(len(groups))
    bottom = np.zeros(len(groups))
    for source, colour in (("human", "#4c72b0"), ("auto", "#dd8452"), ("transitive", "#55a868")):
        per = np.array([np.mean([r[source] / r["human"] for r in g if r.get("human")]) for g in groups.values()])
        ax.bar(x, per, bottom=bottom, color=colour, label=source)
        bottom += per
    for i, g in enumerate(groups.values()):
        prec = [r["auto_precision"] for r in g if r.get("auto") and r["auto_precision"] == r["auto_precision"]]
        if prec:
            ax.text(i, bottom[i], f"prec {np.mean(prec):.3f}", ha="center", va="bottom", fontsize=7)
    ax.set_xticks(x, list(groups), rotation=30, ha="right", fontsize=8)
    ax.set(ylabel="labels per human label (R_aug)", title=title)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def plot_ablation_bars(runs: Sequence[dict], key: str = "final_rho", order: Sequence[str] | None = None,
                       reference: str | None = "hybrid", title: str = ""):
    """Mean of ``key`` per method with a 95% t-interval, and the IQM (bootstrap 95% CI) beside it."""
    plt = _pyplot()
    groups = _by_method(runs, order)
    fig, ax = plt.subplots(figsize=(1.5 + 0.7 * len(groups), 3.6))
    x = np.arange(len(groups))
    for i, g in enumerate(groups.values()):
        vals = np.array([r[key] for r in g], dtype=float)
        lo, hi = mean_ci(vals)
        ilo, ihi = bootstrap_ci(vals, "iqm")
        colour = "#c44e52" if list(groups)[i] == reference else "#4c72b0"
        ax.bar(i - 0.18, vals.mean(), 0.36, color=colour, yerr=[[vals.mean() - lo], [hi - vals.mean()]], capsize=2,
               label="mean, 95% t-CI" if i == 0 else None)
        ax.bar(i + 0.18, iqm(vals), 0.36, color=colour, alpha=0.45,
               yerr=[[iqm(vals) - ilo], [ihi - iqm(vals)]], capsize=2,
               label="IQM, 95% bootstrap CI" if i == 0 else None)
    ax.set_xticks(x, list(groups), rotation=35, ha="right", fontsize=8)
    vals_all = np.array([r[key] for g in groups.values() for r in g], dtype=float)
    top = min(1.0, np.nanmax(vals_all) + 0.05) if key.endswith("rho") else None
    ax.set_ylim(max(0.0, np.nanmin(vals_all) - 0.1), top)
    ax.set(ylabel=key.replace("_", " "), title=title)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def plot_return_histograms(returns, eval_idx, bins: int = 10, title: str = ""):
    """True segment returns of a pool and of its held-out set (picked by
    :func:`~pref_torchrl.pools.splits.stratified_split`), over the same bins."""
    plt = _pyplot()
    r = np.asarray(returns, dtype=float)
    edges = np.linspace(r.min(), r.max(), bins + 1)
    fig, ax = plt.subplots(figsize=(4.8, 3.2))
    ax.hist(r, edges, color="#bbbbbb", label=f"pool ({r.size})")
    ax.hist(r[np.asarray(eval_idx)], edges, color="#4c72b0", label=f"held-out ({len(eval_idx)})")
    ax.set(xlabel="true segment return", ylabel="segments", title=title)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig
