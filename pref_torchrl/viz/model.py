"""Figures of one trained model: CartPole decision boundary, calibration scatter, preference graph."""
from __future__ import annotations

import math

import numpy as np
import torch

from .curves import _pyplot

__all__ = ["plot_calibration", "plot_decision_boundary", "plot_preference_graph"]

# the fixed-horizon CartPole pays 1 while |theta| < 12 degrees (and |x| < 2.4)
_THETA_LIMIT = 12 * 2 * math.pi / 360


def plot_decision_boundary(ensemble, graph=None, theta_range: float = 0.35, theta_dot_range: float = 2.5,
                           resolution: int = 80, title: str = ""):
    """CartPole: pole angle vs angular velocity (cart at rest at x = 0), coloured by the
    ensemble's per-step reward std (its uncertainty), with the mean reward's contours and
    the true reward boundary |theta| = 12 deg dashed. With ``graph``, the human-queried
    segments are marked at their mean (theta, theta_dot): winners as up-triangles, losers as
    down-triangles, each pair joined by a line.

    Args:
        ensemble: a :class:`~pref_torchrl.reward.RewardEnsemble` over CartPole
            (observation dim 4, one-hot action dim 2, or a 1-D continuous action).
        graph: a :class:`~pref_torchrl.graph.PreferenceGraph` whose store holds the segments.
    """
    from ..graph import EdgeSource

    plt = _pyplot()
    th = torch.linspace(-theta_range, theta_range, resolution)
    thd = torch.linspace(-theta_dot_range, theta_dot_range, resolution)
    T, TD = torch.meshgrid(th, thd, indexing="xy")
    obs = torch.stack([torch.zeros_like(T), torch.zeros_like(T), T, TD], -1).reshape(-1, 4)
    actions = (torch.eye(2) if ensemble.action_dim == 2 else torch.tensor([[-1.0], [1.0]]))
    with torch.no_grad():  # average over the actions: the reward is a function of the state
        r = torch.stack([ensemble.member_rewards_from_features(
            ensemble.features(obs, a.expand(obs.shape[0], -1))) for a in actions]).mean(0)
    mean, std = r.mean(0).reshape(T.shape).numpy(), r.std(0).reshape(T.shape).numpy()
    fig, ax = plt.subplots(figsize=(5.4, 4.0))
    mesh = ax.pcolormesh(T.numpy(), TD.numpy(), std, shading="auto", cmap="viridis")
    fig.colorbar(mesh, ax=ax, label="ensemble std of r(s, a)")
    cs = ax.contour(T.numpy(), TD.numpy(), mean, levels=6, colors="white", linewidths=0.7)
    ax.clabel(cs, fontsize=6, fmt="%.2f")
    for x in (-_THETA_LIMIT, _THETA_LIMIT):
        ax.axvline(x, color="red", ls="--", lw=1)
    if graph is not None:
        human = [(w, lo) for w, lo, s, _ in graph.direct_edges() if s == EdgeSource.HUMAN]
        if human:
            data = graph.store.get(torch.tensor([i for pair in human for i in pair])).get("observation")
            pts = data[..., 2:4].mean(1).numpy().reshape(len(human), 2, 2)
            for (w, lo) in pts:
                ax.plot([w[0], lo[0]], [w[1], lo[1]], color="white", lw=0.4, alpha=0.6)
            ax.scatter(pts[:, 0, 0], pts[:, 0, 1], marker="^", s=14, c="#ff7f0e", label="queried: preferred")
            ax.scatter(pts[:, 1, 0], pts[:, 1, 1], marker="v", s=14, c="#d62728", label="queried: rejected")
            ax.legend(fontsize=7, loc="upper right")
    ax.set(xlabel="pole angle theta (rad)", ylabel="angular velocity (rad/s)", title=title,
           xlim=(-theta_range, theta_range), ylim=(-theta_dot_range, theta_dot_range))
    fig.tight_layout()
    return fig


def plot_calibration(uncertainty, error, title: str = "", xlabel: str = "P(win)(1 - P(win))",
                     ylabel: str = "|mean P_k - y| (held-out pair)"):
    """Scatter of uncertainty vs error with the least-squares line and Pearson r."""
    from scipy import stats

    plt = _pyplot()
    u = np.asarray(uncertainty, dtype=float).ravel()
    e = np.asarray(error, dtype=float).ravel()
    fit = stats.linregress(u, e)
    fig, ax = plt.subplots(figsize=(4.6, 3.6))
    ax.scatter(u, e, s=6, alpha=0.5)
    xs = np.linspace(u.min(), u.max(), 50)
    ax.plot(xs, fit.intercept + fit.slope * xs, color="#c44e52", label=f"fit, r = {fit.rvalue:.3f}")
    ax.set(xlabel=xlabel, ylabel=ylabel, title=title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_preference_graph(graph, true_return: dict[int, float] | None = None, max_nodes: int = 150,
                          title: str = ""):
    """The graph's labelled edges (winner -> loser) coloured by source: human, auto and the
    transitive ones the closure added. Nodes are placed by their true return on x (when
    ``true_return`` is given, else by PageRank) and spread on y; at most ``max_nodes`` nodes
    (those with the most direct edges) are drawn."""
    import networkx as nx

    from ..graph import EdgeSource

    plt = _pyplot()
    g = graph.to_networkx()
    keep = sorted(g.nodes, key=lambda n: -g.degree(n))[:max_nodes]
    keep_set = set(keep)
    rank = graph.pagerank()
    xs = {n: (true_return[n] if true_return else rank[n]) for n in keep}
    rng = np.random.default_rng(0)
    pos = {n: (xs[n], rng.uniform()) for n in keep}
    fig, ax = plt.subplots(figsize=(7.0, 4.2))
    direct_edges = graph.direct_edges()
    direct = {(w, lo) for w, lo, _, _ in direct_edges}
    trans = [(w, lo) for w, lo in graph.closure_edges() if (w, lo) not in direct and w in keep_set and lo in keep_set]
    colours = {"transitive": "#55a868", EdgeSource.AUTO: "#dd8452", EdgeSource.HUMAN: "#4c72b0"}
    nx.draw_networkx_edges(nx.DiGraph(trans), pos, ax=ax, edge_color=colours["transitive"], alpha=0.15,
                           arrows=False, width=0.5)
    for source in (EdgeSource.AUTO, EdgeSource.HUMAN):
        edges = [(w, lo) for w, lo, s, _ in direct_edges if s == source and w in keep_set and lo in keep_set]
        nx.draw_networkx_edges(nx.DiGraph(edges), pos, ax=ax, edge_color=colours[source], width=0.9,
                               arrowsize=5, alpha=0.8)
    nx.draw_networkx_nodes(g.subgraph(keep), pos, ax=ax, node_size=8, node_color="black")
    from matplotlib.lines import Line2D

    ax.legend([Line2D([], [], color=c) for c in colours.values()],
              [f"transitive ({len(trans)})", "auto (UCB/LCB)", "human"], fontsize=7, loc="upper left")
    ax.set(xlabel="true segment return" if true_return else "PageRank", yticks=[], title=title)
    ax.tick_params(left=False, bottom=True, labelbottom=True)
    fig.tight_layout()
    return fig
