"""Figure 1: the component graph, drawn from the classes themselves (a rename shows up here)."""
from __future__ import annotations

from .curves import _pyplot

__all__ = ["plot_architecture"]


def plot_architecture():
    """Boxes for the TorchRL components and arrows for what flows between them."""
    from matplotlib.patches import FancyArrowPatch, FancyBboxPatch

    from ..acquisition import ActiveDethroning, DefenderChallengerAcquisition, UCBLCBFilter
    from ..collectors import BufferSegmentSampler, PreferenceCollector
    from ..graph import PreferenceGraph
    from ..reward import EnsembleTrainer, RewardEnsemble
    from ..teachers import ScriptedTeacher
    from ..transforms import PreferenceReward, StateEntropyReward

    plt = _pyplot()
    w, h = 0.24, 0.16
    cols, rows = (0.05, 0.39, 0.73), (0.80, 0.47, 0.12)
    boxes = {  # name: (column, row, label, colour)
        "env": (0, 0, "TorchRL env (CartPole / MetaWorld)\nCollector", "#dddddd"),
        "rb": (0, 1, "ReplayBuffer + transforms:\n" + StateEntropyReward.__name__ + " (warm-up)\n"
               + PreferenceReward.__name__ + " (relabel)", "#c6dbef"),
        "sac": (0, 2, "SAC (torchrl.objectives)\nactor / Q updates", "#dddddd"),
        "sampler": (1, 0, BufferSegmentSampler.__name__ + "\n(M candidate segments)", "#fdd0a2"),
        "acq": (1, 1, DefenderChallengerAcquisition.__name__ + "\n" + UCBLCBFilter.__name__
                + " (pseudo-labels)\n" + ActiveDethroning.__name__ + " (query)", "#fdd0a2"),
        "teacher": (2, 0, ScriptedTeacher.__name__ + "\n(or a human)", "#dddddd"),
        "graph": (2, 1, PreferenceGraph.__name__ + "\n(transitive closure,\ncontradictions)", "#c7e9c0"),
        "ens": (2, 2, RewardEnsemble.__name__ + " (K members)\n" + EnsembleTrainer.__name__, "#c6dbef"),
    }

    def at(name: str, fx: float, fy: float) -> tuple[float, float]:
        """A point on box ``name``: fractions of its width and height from its lower left corner."""
        c, r = boxes[name][:2]
        return cols[c] + fx * w, rows[r] + fy * h

    arrows = [  # (start, end, label, curvature)
        (at("env", 0.3, 0), at("rb", 0.3, 1), "transitions", 0),
        (at("rb", 0.3, 0), at("sac", 0.3, 1), "relabelled batch", 0),
        (at("sac", 0, 0.5), at("env", 0, 0.5), "policy", -0.35),
        (at("rb", 1, 0.8), at("sampler", 0, 0.2), "segments", 0),
        (at("sampler", 0.5, 0), at("acq", 0.5, 1), "candidates", 0),
        (at("acq", 1, 0.8), at("teacher", 0, 0.2), "1 query", 0),
        (at("teacher", 0.5, 0), at("graph", 0.5, 1), "answer", 0),
        (at("acq", 1, 0.4), at("graph", 0, 0.4), "auto labels", 0),
        (at("graph", 0.5, 0), at("ens", 0.5, 1), "closure edges", 0),
        (at("ens", 0, 0.8), at("acq", 0.7, 0), "mu, s per segment", 0),
        (at("ens", 0, 0.3), at("rb", 0.8, 0), "r_hat (relabel)", -0.15),
    ]
    fig, ax = plt.subplots(figsize=(9.0, 5.4))
    ax.add_patch(FancyBboxPatch((cols[1] - 0.02, rows[1] - 0.04), cols[2] - cols[1] + w + 0.04,
                                rows[0] - rows[1] + h + 0.07, boxstyle="round,pad=0.01", fc="none", ec="#888888",
                                ls="--", lw=0.8))
    ax.text(cols[1], rows[0] + h + 0.045, PreferenceCollector.__name__ + ": one query round", fontsize=7.5,
            style="italic", color="#555555")
    for c, r, label, colour in boxes.values():
        ax.add_patch(FancyBboxPatch((cols[c], rows[r]), w, h, boxstyle="round,pad=0.01", fc=colour, ec="black",
                                    lw=0.8))
        ax.text(cols[c] + w / 2, rows[r] + h / 2, label, ha="center", va="center", fontsize=7.5)
    for start, end, label, rad in arrows:
        ax.add_patch(FancyArrowPatch(start, end, arrowstyle="-|>", mutation_scale=9, lw=0.8, color="#444444",
                                     connectionstyle=f"arc3,rad={rad}"))
        mid_x = (start[0] + end[0]) / 2 - (0.04 if rad < -0.3 else 0)
        ax.text(mid_x, (start[1] + end[1]) / 2, label, fontsize=6.5, ha="center", va="center",
                color="#333333", bbox={"fc": "white", "ec": "none", "alpha": 0.85, "pad": 0.5})
    ax.set(xlim=(-0.02, 1.0), ylim=(0.08, 1.04))
    ax.axis("off")
    ax.set_title("pref_torchrl: TorchRL component graph", fontsize=10)
    fig.tight_layout()
    return fig
