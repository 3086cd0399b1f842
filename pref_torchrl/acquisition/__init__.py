"""Acquisition: pseudo-label rules, challenger selectors, and the query-round logic."""
from __future__ import annotations

from .calibration import AdaptiveBeta, TemperatureScaling
from .challengers import ActiveDethroning, ProximityChallenger, RandomChallenger, segment_features
from .confidence import (CHALLENGER_WINS, DEFENDER_WINS, UNCERTAIN, ThresholdFilter, UCBLCBFilter,
                         delta_stats, win_probability)
from .selection import DefenderChallengerAcquisition, PairAcquisition, Selection

__all__ = [
    "UCBLCBFilter", "ThresholdFilter", "win_probability", "delta_stats", "DEFENDER_WINS", "CHALLENGER_WINS", "UNCERTAIN",
    "ActiveDethroning", "RandomChallenger", "ProximityChallenger", "segment_features",
    "DefenderChallengerAcquisition", "PairAcquisition", "Selection",
    "TemperatureScaling", "AdaptiveBeta",
]
