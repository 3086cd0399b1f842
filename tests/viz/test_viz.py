"""Report figures: each draws what its data says, and saves as vector PDF + PNG."""
from __future__ import annotations

import numpy as np
import pytest

from pref_torchrl import viz
from pref_torchrl.graph import PreferenceGraph
from pref_torchrl.reward import RewardEnsemble

from conftest import make_segments


def _runs():
    runs = []
    for seed in range(3):
        runs.append({"method": "hybrid", "seed": seed, "final_rho": 0.8 + 0.05 * seed, "human": 10, "auto": 20,
                     "transitive": 5, "auto_precision": 0.99,
                     "curve": [{"queries": 10, "rho": 0.5}, {"queries": 20, "rho": 0.8 + 0.05 * seed}]})
        runs.append({"method": "pebble_uniform", "seed": seed, "final_rho": 0.7, "human": 10, "auto": 0,
                     "transitive": 0, "auto_precision": float("nan"),
                     "curve": [{"queries": 10, "rho": 0.4}, {"queries": 20, "rho": 0.7}]})
    return runs


def test_learning_curves_plot_the_seed_mean_and_the_threshold():
    fig = viz.plot_learning_curves(_runs(), threshold=0.9, order=["hybrid", "pebble_uniform"])
    ax = fig.axes[0]
    lines = {line.get_label(): line for line in ax.lines}
    np.testing.assert_allclose(lines["hybrid (n=3)"].get_ydata(), [0.5, 0.85])
    np.testing.assert_allclose(lines["pebble_uniform (n=3)"].get_ydata(), [0.4, 0.7])
    assert any(np.allclose(line.get_ydata(), 0.9) for line in ax.lines)  # the threshold line


def test_augmentation_breakdown_stacks_labels_per_human_label():
    fig = viz.plot_augmentation_breakdown(_runs(), order=["pebble_uniform", "hybrid"])
    heights = [(p.get_x(), p.get_y(), p.get_height()) for p in fig.axes[0].patches]
    hybrid = sorted((y, h) for x, y, h in heights if x > 0.5)  # second bar position
    np.testing.assert_allclose(hybrid, [(0.0, 1.0), (1.0, 2.0), (3.0, 0.5)])  # human 1, auto 2, transitive 0.5
    assert any("prec 0.990" in t.get_text() for t in fig.axes[0].texts)


def test_ablation_bars_show_mean_and_iqm():
    fig = viz.plot_ablation_bars(_runs(), order=["hybrid", "pebble_uniform"])
    heights = sorted(round(p.get_height(), 6) for p in fig.axes[0].patches)
    assert heights == pytest.approx(sorted([0.85, 0.85, 0.7, 0.7]))


def test_model_figures_and_save_figure(tmp_path):
    segs = make_segments(8, horizon=5, obs_dim=4, act_dim=2)
    g = PreferenceGraph()
    g.add_segments(segs)
    g.add_edge(0, 1)
    g.add_edge(1, 2)
    g.add_edge(3, 4, source="auto")
    ens = RewardEnsemble(4, 2, num_members=3, num_actions=2, seed=0)
    fig = viz.plot_decision_boundary(ens, g, resolution=10)
    assert len(fig.axes[0].collections[-1].get_offsets()) == 2  # the two human pairs' losers
    fig = viz.plot_preference_graph(g, {i: float(i) for i in range(8)})
    assert "transitive (1)" in [t.get_text() for t in fig.axes[0].get_legend().get_texts()]  # 0 > 2 via 1
    u = np.linspace(0, 0.25, 30)
    fig = viz.plot_calibration(u, 2 * u + 0.1)
    assert "r = 1.000" in fig.axes[0].get_legend().get_texts()[0].get_text()
    paths = viz.save_figure(viz.plot_architecture(), tmp_path / "fig1")
    assert [p.suffix for p in paths] == [".pdf", ".png"]
    assert paths[0].read_bytes()[:4] == b"%PDF" and paths[1].read_bytes()[:4] == b"\x89PNG"
