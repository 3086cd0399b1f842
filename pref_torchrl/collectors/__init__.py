"""Preference collection: candidate segments from a buffer, query rounds, the query-and-update step."""
from __future__ import annotations

from .preference_collector import CALIBRATIONS, CollectorCounters, PreferenceCollector
from .segments import STEP_ID_KEY, BufferSegmentSampler, StepIds
from .session import SessionResult, query_and_update

__all__ = ["PreferenceCollector", "CollectorCounters", "CALIBRATIONS", "BufferSegmentSampler", "STEP_ID_KEY",
           "StepIds", "SessionResult", "query_and_update"]
