"""pref_torchrl: feedback-efficient preference-based reward learning as TorchRL components.

Subpackages (import what you need; nothing heavy is imported here):

- ``pref_torchrl.reward``: RewardEnsemble, Bradley-Terry loss, EnsembleTrainer
- ``pref_torchrl.graph``: PreferenceGraph (incremental transitive closure), SegmentStore, defenders
- ``pref_torchrl.acquisition``: UCB/LCB and threshold filters, Active Dethroning, baseline selectors
- ``pref_torchrl.teachers``: ScriptedTeacher (B-Pref presets, thesis oracle)
- ``pref_torchrl.metrics``: rho, augmentation ratio, auto-label precision, ECE
- ``pref_torchrl.trainers``: named methods and the reward-only loop on a segment pool
- ``pref_torchrl.envs``: the environments (fixed-horizon CartPole, Pendulum-v1, MetaWorld)
- ``pref_torchrl.pools``: segment pools (the on-disk format, made pools, 2-D navigation, synthetic pairs)
  and their held-out splits
"""
from __future__ import annotations

__version__ = "0.1.0"
