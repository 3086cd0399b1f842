"""Training loops: the reward-only loop on a fixed pool (and, later, the SAC trainer)."""
from __future__ import annotations

from ..config.methods import METHODS, Method, build_method, make_method
from .reward_only import CALIBRATIONS, RoundLog, run_reward_learning

__all__ = ["METHODS", "CALIBRATIONS", "Method", "build_method", "make_method", "RoundLog", "run_reward_learning"]
