"""Reward learning: the deep ensemble, the Bradley-Terry loss and its trainer."""
from __future__ import annotations

from .build import make_reward_model
from .dynamics_aware import DynamicsAwareRewardEnsemble, SelfFutureConsistency
from .ensemble import RewardEnsemble
from .loss import bradley_terry_loss, check_preferences, preference_accuracy
from .trainer import EnsembleTrainer, RewardModelDiverged, TrainResult
from .unlabelled import ConfidentPairLabels, TemporalCrop, UnlabelledSegments

__all__ = ["RewardEnsemble", "EnsembleTrainer", "TrainResult", "RewardModelDiverged", "bradley_terry_loss",
           "preference_accuracy", "check_preferences", "ConfidentPairLabels", "TemporalCrop", "UnlabelledSegments",
           "DynamicsAwareRewardEnsemble", "SelfFutureConsistency", "make_reward_model"]
