"""Training loops: the reward-only loop on a fixed pool (:func:`run_reward_learning`) and the SAC trainer
(:mod:`pref_torchrl.trainers.pbrl`). Methods and settings are :mod:`pref_torchrl.config`'s."""
from __future__ import annotations

from .reward_only import CALIBRATIONS, RoundLog, run_reward_learning

__all__ = ["CALIBRATIONS", "RoundLog", "run_reward_learning"]
