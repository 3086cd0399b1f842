"""Preference graph (SeqRank): segments as nodes, labels as edges, incremental closure."""
from __future__ import annotations

from .defenders import DefenderStrategy, PageRankDefender, RootPairwise, SequentialPairwise, make_defender
from .label_weights import SourceWeights
from .preference_graph import PROPAGATIONS, SOURCE_CODES, AddOutcome, Contradiction, EdgeSource, PreferenceGraph
from .segment_store import SegmentStore, check_finite, segment_ids_of

__all__ = [
    "PreferenceGraph", "EdgeSource", "AddOutcome", "Contradiction", "SOURCE_CODES", "PROPAGATIONS",
    "SegmentStore", "segment_ids_of", "check_finite", "SourceWeights",
    "DefenderStrategy", "RootPairwise", "SequentialPairwise", "PageRankDefender", "make_defender",
]
