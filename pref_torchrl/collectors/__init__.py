"""Preference collection: candidate segments from a buffer, query rounds, counters."""
from __future__ import annotations

from .preference_collector import CALIBRATIONS, CollectorCounters, PreferenceCollector
from .segments import STEP_ID_KEY, BufferSegmentSampler

__all__ = ["PreferenceCollector", "CollectorCounters", "CALIBRATIONS", "BufferSegmentSampler", "STEP_ID_KEY"]
