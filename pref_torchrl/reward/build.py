"""The reward model a method asks for: the ensemble (plain, or the one its representation makes) and its trainer."""
from __future__ import annotations

from typing import Any

from .ensemble import RewardEnsemble
from .trainer import EnsembleTrainer

__all__ = ["make_reward_model"]


def make_reward_model(ensemble_args: dict, trainer_args: dict, *, seed: int, semi_supervised: Any = None,
                      augmentation: Any = None, representation: Any = None, segment_length: int | None = None,
                      device=None) -> tuple[RewardEnsemble, EnsembleTrainer]:
    """The ensemble and its trainer, with a method's model parts
    (:func:`~pref_torchrl.config.build_model_parts`).

    Args:
        ensemble_args: :class:`RewardEnsemble`'s arguments (``observation_dim``, ``action_dim``,
            ``num_members``, ``num_cells``, ``num_actions``).
        trainer_args: :class:`EnsembleTrainer`'s settings (``lr``, ``batch_size``, ``max_steps``, ...).
        seed: seeds the members' initialisation and the trainer's shuffles.
        semi_supervised / augmentation / representation: the method's parts; a representation makes
            the ensemble (REED's networks) and pretrains it before each update.
        segment_length: the segments' length, when known: an augmentation that cannot crop segments of
            it is refused now, before any update (``TemporalCrop.lengths``).
        device: where the ensemble lives (moved there before its optimizer is made).

    Examples:
        >>> from pref_torchrl.reward import SelfFutureConsistency, make_reward_model
        >>> args = {"observation_dim": 4, "action_dim": 1, "num_members": 3, "num_cells": [16]}
        >>> ens, trainer = make_reward_model(args, {"max_steps": 10}, seed=0, representation=SelfFutureConsistency())
        >>> type(ens).__name__, trainer.wants_unlabelled
        ('DynamicsAwareRewardEnsemble', True)
    """
    if segment_length is not None and hasattr(augmentation, "lengths"):
        augmentation.lengths(int(segment_length))
    if representation is not None:
        ensemble = representation.make_ensemble(**ensemble_args, seed=seed)
    else:
        ensemble = RewardEnsemble(**ensemble_args, seed=seed)
    if device is not None:
        ensemble = ensemble.to(device)
    trainer = EnsembleTrainer(ensemble, seed=seed, semi_supervised=semi_supervised, augmentation=augmentation,
                              representation=representation, **trainer_args)
    return ensemble, trainer
