"""REED's dynamics-aware ensemble: its consistency objective by hand, its pretraining, and the trainer that runs it."""
from __future__ import annotations

import copy

import pytest
import torch
from tensordict import TensorDict

from pref_torchrl.reward import (
    DynamicsAwareRewardEnsemble,
    EnsembleTrainer,
    RewardEnsemble,
    RewardModelDiverged,
    SelfFutureConsistency,
    make_reward_model,
)
from pref_torchrl.reward.dynamics_aware import transitions_of


def _rollouts(n: int, h: int, seed: int = 0) -> TensorDict:
    """Segments of s' = s + a: dynamics a consistency objective can learn."""
    g = torch.Generator().manual_seed(seed)
    action = torch.randn(n, h, 2, generator=g) * 0.3
    obs = torch.cumsum(torch.cat([torch.randn(n, 1, 2, generator=g), action[:, :-1]], 1), 1)
    return TensorDict({"observation": obs, "action": action, "segment_id": torch.arange(n)[:, None].expand(n, h),
                       ("next", "reward"): -obs.norm(dim=-1, keepdim=True)}, [n, h])


def test_the_consistency_loss_is_simsiams_negative_cosine_per_member():
    ens = DynamicsAwareRewardEnsemble(2, 2, num_members=3, num_cells=[16], projection=8, comparison_hidden=12, seed=0)
    x = ens.features(torch.randn(5, 2), torch.randn(5, 2))
    nxt = torch.randn(5, 2)
    loss = ens.consistency_loss(x, nxt)
    member = ens._member_network()
    for k in range(3):
        with ens.members.params_td[k]["module"].to_module(member):  # the TensorDictModule holds it as "module"
            prediction = member.predictor(member.projector(member.next_state_predictor(member._embed(x))))
            target = member.projector(member.state_encoder(nxt))
        want = -torch.nn.functional.cosine_similarity(prediction, target, dim=-1).mean()
        assert loss[k].item() == pytest.approx(want.item(), abs=1e-5)
    # each member its own initialisation: they disagree, so disagreement still means something
    returns = ens.segment_returns(_rollouts(4, 6))
    assert returns.std(0).min() > 0


def test_pretraining_lowers_the_consistency_loss_and_leaves_the_target_without_gradient():
    segments = _rollouts(40, 12)
    rep = SelfFutureConsistency(epochs_per_update=20, batch_size=64, lr=1e-3, optimizer="adam", seed=0)
    ens = rep.make_ensemble(observation_dim=2, action_dim=2, num_members=2, num_cells=[32], seed=0)
    first = rep.update(ens, segments)
    again = rep.update(ens, segments)
    assert first["steps"] == again["steps"] == 20 * (40 * 11 // 64)
    assert again["loss_last"] < first["loss_first"] - 0.2
    assert rep.total_steps == 2 * first["steps"]
    # another store of the same size (an online buffer at capacity) is featurised afresh, not read from the cache
    other = _rollouts(40, 12, seed=1)
    rep.update(ens, other)
    assert rep._cache[0] is other and torch.equal(rep._cache[2], transitions_of(ens, other)[1])
    # the target (the next state's projection) is detached: a loss on it alone moves no parameter
    x = ens.features(torch.randn(3, 2), torch.randn(3, 2))
    out = ens.members(TensorDict({"_reward_input": torch.cat([x, torch.randn(3, 2)], -1).expand(2, 3, 6)}, [2, 3]))
    params = list(ens.member_parameters())
    grads = torch.autograd.grad(out.get("_reward_member")[..., 128:].sum(), params, allow_unused=True)
    assert all(g is None or not g.any() for g in grads)


def test_transitions_are_the_distinct_steps_inside_segments():
    one = _rollouts(1, 10)
    windows = torch.cat([one[:, :6], one[:, 2:8], one[:, 4:10]], 0)  # three overlapping windows of one episode
    ens = DynamicsAwareRewardEnsemble(2, 2, num_members=2, num_cells=[8], seed=0)
    features, nxt = transitions_of(ens, windows)
    assert features.shape == (9, 4) and nxt.shape == (9, 2)  # steps 0..8 and their successors, once each


def test_the_trainer_pretrains_before_each_update_and_resumes_its_state():
    segments = _rollouts(30, 8)
    true = segments.get(("next", "reward")).sum((-1, -2))
    i, j = torch.triu_indices(30, 30, 1)
    prefs = TensorDict({"seg_0": i, "seg_1": j, "label": (true[j] > true[i]).float()}, [i.numel()])
    args = {"observation_dim": 2, "action_dim": 2, "num_members": 2, "num_cells": [16]}
    rep = SelfFutureConsistency(epochs_per_update=2, max_steps_per_update=7, batch_size=32, seed=0)  # 2 x 6 > 7
    ens, trainer = make_reward_model(args, {"max_steps": 5}, seed=0, representation=rep)
    assert isinstance(ens, DynamicsAwareRewardEnsemble) and trainer.wants_unlabelled
    trainer.add_unlabelled(segments)
    result = trainer.train(prefs, segments)
    assert result.pretrain_steps == 7 and result.steps == 5
    state = trainer.state_dict()
    twin_rep = SelfFutureConsistency(max_steps_per_update=7, batch_size=32, seed=0)
    _, twin = make_reward_model(args, {"max_steps": 5}, seed=0, representation=twin_rep)
    twin.load_state_dict(state)
    assert twin_rep.total_steps == 7
    # a plain ensemble is refused: the pretraining needs the REED networks
    with pytest.raises(TypeError, match="DynamicsAwareRewardEnsemble"):
        SelfFutureConsistency().update(RewardEnsemble(2, 2, num_members=2, num_cells=[8]), segments)
    with pytest.raises(ValueError, match="optimizer='rmsprop'"):
        SelfFutureConsistency(optimizer="rmsprop")
    plain = EnsembleTrainer(RewardEnsemble(2, 2, num_members=2, num_cells=[8]))
    assert not plain.wants_unlabelled


def test_a_diverged_update_restores_the_pretraining_state_too(monkeypatch):
    """An update whose loss turns NaN after REED's pretraining leaves everything as before it: the
    members' weights, the trainer's optimizer, and the pretraining's optimizer, generator and step count,
    so the retried update runs as the first try would have."""
    import pref_torchrl.reward.trainer as reward_trainer

    segments = _rollouts(30, 8)
    true = segments.get(("next", "reward")).sum((-1, -2))
    i, j = torch.triu_indices(30, 30, 1)
    prefs = TensorDict({"seg_0": i, "seg_1": j, "label": (true[j] > true[i]).float()}, [i.numel()])
    args = {"observation_dim": 2, "action_dim": 2, "num_members": 2, "num_cells": [16]}

    def fresh():
        rep = SelfFutureConsistency(max_steps_per_update=4, batch_size=32, optimizer="adam", seed=0)  # has moments
        _, trainer = make_reward_model(args, {"max_steps": 3}, seed=0, representation=rep)
        trainer.add_unlabelled(segments)
        trainer.train(prefs, segments)  # one good update: the pretraining optimizer has moments now
        return trainer, rep

    trainer, rep = fresh()
    before = copy.deepcopy(rep.state_dict()), copy.deepcopy(trainer.ensemble.state_dict())
    loss = reward_trainer.bradley_terry_loss
    monkeypatch.setattr(reward_trainer, "bradley_terry_loss", lambda *a, **k: loss(*a, **k) * float("nan"))
    with pytest.raises(RewardModelDiverged):
        trainer.train(prefs, segments)
    after = rep.state_dict()
    assert after["total_steps"] == before[0]["total_steps"] == 4
    assert torch.equal(after["generator"], before[0]["generator"])
    states = after["optimizer"]["state"], before[0]["optimizer"]["state"]
    assert states[0].keys() == states[1].keys() and states[0]
    for a, b in zip(states[0].values(), states[1].values(), strict=True):
        assert torch.equal(a["exp_avg"], b["exp_avg"]) and a["step"] == b["step"]
    assert all(torch.equal(v, before[1][k]) for k, v in trainer.ensemble.state_dict().items())
    # the retry matches an update of a trainer that never diverged
    monkeypatch.setattr(reward_trainer, "bradley_terry_loss", loss)
    retried = trainer.train(prefs, segments)
    twin, _ = fresh()
    clean = twin.train(prefs, segments)
    assert retried.loss == clean.loss
    # (the members' stacked parameters: the state dict also holds EnsembleModule's unused template module)
    assert all(torch.equal(a, b) for a, b in zip(trainer.ensemble.member_parameters(),
                                                  twin.ensemble.member_parameters(), strict=True))
