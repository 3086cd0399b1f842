"""The report's figures (thesis figures 1-6 and the preference-graph drawing).

Each ``plot_*`` function takes plain data (run summaries, a trained ensemble, a graph) and
returns a matplotlib ``Figure``; :func:`save_figure` writes it as vector PDF and PNG.
matplotlib is imported inside the functions, so importing this package is cheap.

Examples:
    >>> from pref_torchrl.viz import plot_learning_curves
    >>> runs = [{"method": "hybrid", "seed": s, "curve": [{"queries": 10, "rho": 0.5 + s / 10},
    ...          {"queries": 20, "rho": 0.8}]} for s in range(3)]
    >>> fig = plot_learning_curves(runs, threshold=0.9)
    >>> len(fig.axes[0].lines) >= 2
    True
"""
from __future__ import annotations

from .architecture import plot_architecture
from .curves import (
    plot_ablation_bars,
    plot_augmentation_breakdown,
    plot_learning_curves,
    plot_return_histograms,
    save_figure,
)
from .model import plot_calibration, plot_decision_boundary, plot_preference_graph

__all__ = [
    "plot_ablation_bars",
    "plot_architecture",
    "plot_augmentation_breakdown",
    "plot_calibration",
    "plot_decision_boundary",
    "plot_learning_curves",
    "plot_preference_graph",
    "plot_return_histograms",
    "save_figure",
]
