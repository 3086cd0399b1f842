"""Ground-truth evaluation of a preference graph's labels: auto-label precision, wrong labels.

Evaluation, not collection: it reads the segments' true reward, which a real teacher does
not have, so it lives here and not in :class:`~pref_torchrl.collectors.PreferenceCollector`.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey

from .labels import label_errors

if TYPE_CHECKING:  # pragma: no cover
    from ..graph import PreferenceGraph

__all__ = ["GroundTruthEvaluator"]


def _true_returns(segments: TensorDictBase, reward_key: NestedKey) -> torch.Tensor:
    from ..pools.splits import true_returns

    return true_returns(segments, reward_key)


class GroundTruthEvaluator:
    """Judges the labels of a preference graph by the segments' true reward.

    Two metrics, both for evaluation only (the learner never sees them):

    - **auto-label precision**: every pseudo-label a collector makes is compared with the
      true order of its two segments when it is made (:meth:`observe`); ``auto_precision``
      is ``correct / checked``. The pseudo-labels are observed as they are made rather than
      read back from the graph: a pseudo-label that the graph rejects (a contradiction) or
      already holds (a duplicate) is still counted, and a pair's orientation (which matters
      when the true returns tie) is the one the acquisition chose. :meth:`watch` registers
      :meth:`observe` as the collector's auto-label hook.
    - **label errors**: wrong labels of a training batch by source, and how far the closure
      spread them (:meth:`label_errors`, :func:`pref_torchrl.metrics.label_errors`).

    Args:
        graph (PreferenceGraph): the graph whose segment store holds the labelled segments
            (``collector.graph``).
        reward_key (NestedKey): the segments' true per-step reward. Defaults to
            ``("next", "reward")``.

    Examples:
        >>> from pref_torchrl.collectors import PreferenceCollector
        >>> from pref_torchrl.pools import make_navigation_pool
        >>> from pref_torchrl.metrics.ground_truth import GroundTruthEvaluator
        >>> from pref_torchrl.reward import RewardEnsemble
        >>> from pref_torchrl.teachers import ScriptedTeacher
        >>> from pref_torchrl.config import make_method
        >>> pool = make_navigation_pool(num_segments=30, horizon=5)
        >>> ens = RewardEnsemble(2, 2, num_members=3, num_cells=[16], seed=0)
        >>> collector = PreferenceCollector(make_method("hybrid"), ens, ScriptedTeacher("oracle"))
        >>> truth = GroundTruthEvaluator(collector.graph)
        >>> handle = truth.watch(collector)  # counts every pseudo-label the collector makes
        >>> _ = collector.round(pool[:10], max_queries=1)
        >>> truth.checked, truth.label_errors(collector.preferences())["wrong_human"]
        (0, 0)
    """

    def __init__(self, graph: PreferenceGraph, *, reward_key: NestedKey = ("next", "reward")) -> None:
        self.graph = graph
        self.reward_key = reward_key
        self.checked = 0  # pseudo-labels compared with the ground truth
        self.correct = 0

    @property
    def auto_precision(self) -> float:
        """Share of the observed pseudo-labels that agree with the true reward (NaN before any)."""
        return self.correct / self.checked if self.checked else float("nan")

    def watch(self, collector):
        """Registers :meth:`observe` as ``collector``'s auto-label hook; returns the hook's handle
        (``handle.remove()`` stops watching)."""
        return collector.register_auto_label_hook(lambda _collector, labels: self.observe(labels))

    def observe(self, labels: TensorDictBase) -> None:
        """Checks pseudo-labels ``[A]`` (``seg_0``, ``seg_1``, ``label`` = P(seg_1 wins)) whose
        segments are in the graph's store."""
        if labels.batch_size[0] == 0:
            return
        r0 = _true_returns(self.graph.store.get(labels["seg_0"]), self.reward_key)
        r1 = _true_returns(self.graph.store.get(labels["seg_1"]), self.reward_key)
        truth = (r1 > r0).float()
        for lab, true in zip(labels["label"].tolist(), truth.tolist(), strict=True):
            self.checked += 1
            self.correct += int(lab == true)

    def label_errors(self, preferences: TensorDictBase) -> dict:
        """Wrong labels in a training batch ``[B]`` (``collector.preferences()``) by source.

        See :func:`pref_torchrl.metrics.label_errors` (``spread``: wrong transitive labels
        per wrong direct label).
        """
        from ..graph import SOURCE_CODES

        if preferences.batch_size[0] == 0:
            return label_errors([], [], [], [], [])
        ids = torch.cat([preferences["seg_0"], preferences["seg_1"]]).unique()
        returns = _true_returns(self.graph.store.get(ids), self.reward_key)
        r0 = returns[torch.searchsorted(ids, preferences["seg_0"])]
        r1 = returns[torch.searchsorted(ids, preferences["seg_1"])]
        codes = {src.value: code for src, code in SOURCE_CODES.items()}
        return label_errors(preferences["label"], preferences["source"], preferences["weight"], r0, r1, codes)

    def metrics(self) -> dict:
        """``auto_precision`` and ``n_auto_checked``."""
        return {"auto_precision": self.auto_precision, "n_auto_checked": self.checked}

    def state_dict(self) -> dict:
        return {"checked": self.checked, "correct": self.correct}

    def load_state_dict(self, state: dict) -> None:
        self.checked, self.correct = int(state["checked"]), int(state["correct"])
