"""Acquisition: pseudo-label rules, challenger selectors, and the query-round logic.

Three families: defender/challenger (SeqRank, the hybrid), free pairs (PEBBLE), and
graph-wide rules that read the whole closure (ranked insertion, closure-gain pairs). All
follow one :class:`Acquisition` protocol: ``select(context: QueryContext) -> Selection``.
"""
from __future__ import annotations

from .base import Acquisition, ChallengerSelector, ConfidenceFilter, QueryContext, Selection
from .calibration import AdaptiveBeta, TemperatureScaling
from .challengers import ActiveDethroning, ProximityChallenger, RandomChallenger, segment_features
from .confidence import (
    CHALLENGER_WINS,
    DEFENDER_WINS,
    UNCERTAIN,
    ThresholdFilter,
    UCBLCBFilter,
    delta_stats,
    win_probability,
)
from .graph_wide import ClosureGainPairs, RankedInsertion, pairwise_win_probability, position_entropy
from .informed import InformedPairs
from .selection import DefenderChallengerAcquisition, PairAcquisition
from .spread import SpreadPseudoLabels

__all__ = [
    "Acquisition", "QueryContext", "ChallengerSelector", "ConfidenceFilter",
    "UCBLCBFilter", "ThresholdFilter", "win_probability", "delta_stats",
    "DEFENDER_WINS", "CHALLENGER_WINS", "UNCERTAIN",
    "ActiveDethroning", "RandomChallenger", "ProximityChallenger", "segment_features",
    "DefenderChallengerAcquisition", "PairAcquisition", "Selection",
    "RankedInsertion", "ClosureGainPairs", "pairwise_win_probability", "position_entropy",
    "TemperatureScaling", "AdaptiveBeta", "InformedPairs", "SpreadPseudoLabels",
]
