"""TorchRL transforms: the learned preference reward and PEBBLE's state-entropy bonus.

- :class:`PreferenceReward`: ensemble mean/std of ``r(s_t, a_t)`` -> ``("next", "pref_reward")``
  and ``("next", "pref_reward_std")``. On a replay buffer it labels each sample with the
  current ensemble (``mode="lazy"``) or stores labels at extend time and refreshes the whole
  storage with :meth:`PreferenceReward.relabel` after each ensemble update (``mode="eager"``,
  PEBBLE's relabeling); on an env it labels every step.
- :class:`StateEntropyReward`: kNN particle state-entropy intrinsic reward
  ``log(eps + ||s - s^(k)||)`` -> ``("next", "intrinsic_reward")`` (PEBBLE's warm-up),
  normalised by its running std; the k-th neighbour is searched in the batch or in a random
  sample of a buffer's storage.

Both keep the env's ``("next", "reward")`` untouched (the ground truth).

- :class:`FiniteCheck`: an env transform that raises, naming the frame and the entry, when
  the env returns a NaN or inf observation or reward (``make_env`` appends it).

Using the transforms in your own TorchRL SAC loop
-------------------------------------------------

Nothing else in your loop changes: give the replay buffer the transform and point SAC at the
new reward key. After each reward-model update call ``set_ensemble`` (or train the same
ensemble in place); samples are labelled with the current ensemble. (Tested in
``tests/transforms/test_transforms_in_sac.py``.)::

    import torch
    from tensordict.nn import NormalParamExtractor, TensorDictModule
    from torch import nn
    from torchrl.collectors import Collector
    from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
    from torchrl.envs import GymEnv, InitTracker, TransformedEnv
    from torchrl.modules import MLP, ProbabilisticActor, TanhNormal, ValueOperator
    from torchrl.objectives import SACLoss, SoftUpdate

    from pref_torchrl.reward import RewardEnsemble
    from pref_torchrl.transforms import PreferenceReward

    env = TransformedEnv(GymEnv("Pendulum-v1"), InitTracker())
    actor = ProbabilisticActor(
        TensorDictModule(nn.Sequential(MLP(in_features=3, out_features=2, num_cells=[64, 64]),
                                       NormalParamExtractor()),
                         in_keys=["observation"], out_keys=["loc", "scale"]),
        in_keys=["loc", "scale"], spec=env.action_spec, distribution_class=TanhNormal,
        distribution_kwargs={"low": env.action_spec.space.low, "high": env.action_spec.space.high},
    )
    qvalue = ValueOperator(MLP(in_features=4, out_features=1, num_cells=[64, 64]),
                           in_keys=["observation", "action"])

    ens = RewardEnsemble(observation_dim=3, action_dim=1, num_members=3)  # trained on preferences
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(100_000), batch_size=256,
                                transform=PreferenceReward(ens))

    loss = SACLoss(actor, qvalue, num_qvalue_nets=2)
    loss.set_keys(reward="pref_reward")          # train on ("next", "pref_reward")
    loss.make_value_estimator(gamma=0.99)
    target = SoftUpdate(loss, eps=0.995)
    optim = torch.optim.Adam(loss.parameters(), lr=3e-4)

    collector = Collector(env, actor, frames_per_batch=200, total_frames=20_000,
                          init_random_frames=1_000)
    for data in collector:
        rb.extend(data.reshape(-1))             # stored as collected: no labels in storage
        # ... query preferences, update `ens` (or rb.transform[0].set_ensemble(new_ens)) ...
        for _ in range(200):
            batch = rb.sample()                  # labelled with the current ensemble
            out = loss(batch)
            total = out["loss_actor"] + out["loss_qvalue"] + out["loss_alpha"]
            optim.zero_grad()
            total.backward()
            optim.step()
            target.step()
        collector.update_policy_weights_()
    collector.shutdown()

For PEBBLE's eager relabeling use ``PreferenceReward(ens, mode="eager")`` and call
``rb.transform[0].relabel(rb)`` after each ensemble update. For the warm-up phase, train on
``StateEntropyReward(k=5, update_stats=True)`` (``loss.set_keys(reward="intrinsic_reward")``);
``Compose(PreferenceReward(ens), StateEntropyReward(...))`` writes both. The trainer
(``pref_torchrl/trainers/pbrl.py``) builds its buffer this way: ``transform=PreferenceReward(ens,
mode=relabel)`` with the config's ``relabel=eager|lazy``, and ``StateEntropyReward`` appended for
the warm-up and removed at the critic reset.
"""
from __future__ import annotations

from .finite_check import FiniteCheck
from .preference_reward import PreferenceReward
from .state_entropy import StateEntropyReward

__all__ = ["PreferenceReward", "StateEntropyReward", "FiniteCheck"]
