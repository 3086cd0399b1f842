"""Weights of the reward model's training labels by where each came from.

The hybrid trains on three kinds of label: the teacher's answers (``human``), the UCB/LCB
filter's pseudo-labels (``auto``) and the closure's inferences (``transitive``). A few
answers can make thousands of derived labels, and when those concentrate on a few segments
the derived ones decide the loss. SURF (Park et al., ICLR 2022) weighs its pseudo-labels
(``lambda``) against the labelled pairs; :class:`SourceWeights` does that per source, and
can balance the batch so the direct answers hold a fixed share of the total weight whatever
the number of derived labels (the expectation of a batch drawn half from each).
"""
from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey

from .preference_graph import SOURCE_CODES, EdgeSource

__all__ = ["SourceWeights"]


class SourceWeights:
    """Scales each preference's ``weight`` by its ``source`` (TensorDict in, TensorDict out).

    Args:
        human (float): factor of the teacher's answers.
        auto (float): factor of pseudo-labels (SURF's ``lambda``).
        transitive (float): factor of the closure's inferred labels (on top of the graph's own
            ``transitive_weight``).
        human_share (float | None): if set, after the factors the human answers are rescaled
            together so that they hold this share of the batch's total weight (0.5: balanced
            batches of direct and derived labels); a batch with no derived label is left as is.
        source_key (NestedKey): the entry holding the source codes (``SOURCE_CODES``).
        weight_key (NestedKey): the entry of the weights (created with ones when missing).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from pref_torchrl.graph import SourceWeights
        >>> batch = TensorDict({"source": torch.tensor([0, 1, 2, 2]), "weight": torch.ones(4)}, [4])
        >>> SourceWeights(auto=0.5, transitive=0.25)(batch)["weight"].tolist()
        [1.0, 0.5, 0.25, 0.25]
        >>> SourceWeights(human_share=0.5)(batch)["weight"].tolist()   # one answer against three derived
        [3.0, 1.0, 1.0, 1.0]
    """

    def __init__(self, human: float = 1.0, auto: float = 1.0, transitive: float = 1.0,
                 human_share: float | None = None, source_key: NestedKey = "source",
                 weight_key: NestedKey = "weight") -> None:
        for name, value in (("human", human), ("auto", auto), ("transitive", transitive)):
            if not value > 0:
                raise ValueError(f"SourceWeights {name}={value!r}: a factor must be > 0")
        if human_share is not None and not 0.0 < human_share < 1.0:
            raise ValueError(f"SourceWeights human_share={human_share!r}: must be in (0, 1), or None")
        self.factors = {SOURCE_CODES[EdgeSource.HUMAN]: float(human), SOURCE_CODES[EdgeSource.AUTO]: float(auto),
                        SOURCE_CODES[EdgeSource.TRANSITIVE]: float(transitive)}
        self.human_share = None if human_share is None else float(human_share)
        self.source_key, self.weight_key = source_key, weight_key

    def __call__(self, preferences: TensorDictBase) -> TensorDictBase:
        source = preferences.get(self.source_key)
        weight = preferences.get(self.weight_key, None)
        weight = torch.ones(source.shape) if weight is None else weight.float().clone()
        for code, factor in self.factors.items():
            weight[source == code] *= factor
        if self.human_share is not None:
            human = source == SOURCE_CODES[EdgeSource.HUMAN]
            direct, derived = weight[human].sum(), weight[~human].sum()
            if direct > 0 and derived > 0:
                weight[human] *= self.human_share / (1 - self.human_share) * derived / direct
        out = preferences.clone(recurse=False)
        out.set(self.weight_key, weight)
        return out

    def __repr__(self) -> str:
        h, a, t = self.factors.values()
        return f"SourceWeights(human={h}, auto={a}, transitive={t}, human_share={self.human_share})"
