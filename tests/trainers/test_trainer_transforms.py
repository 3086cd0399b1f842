"""The trainer's rewards are its replay buffer's transforms, and its SAC step is one grouped Adam.

- ``relabel=eager``: every stored transition carries the current ensemble's label, including the
  ones collected after the feedback budget is spent (they were trained on a zero placeholder
  before the transform labelled at extend time).
- ``relabel=lazy``: nothing is stored; samples are labelled as they are drawn.
- ``StateEntropyReward`` is on the buffer during the warm-up only, its statistics in the buffer's
  state (so a checkpoint carries them).
- ``make_optimizers`` (torchrl's ``group_optimizers``) steps exactly as the three Adams it joins.
"""
from __future__ import annotations

import torch
from tensordict import TensorDict

from pref_torchrl.config import parse_config
from pref_torchrl.envs import env_dims, make_env
from pref_torchrl.reward import RewardEnsemble
from pref_torchrl.trainers.agent import AgentConfig, make_agent, make_loss, make_optimizers, make_qvalue
from pref_torchrl.trainers.checkpoint import load_checkpoint
from pref_torchrl.trainers.pbrl import _sac_update, train
from pref_torchrl.transforms import PreferenceReward

from conftest import train_cfg


def _stored(run_dir) -> tuple[dict, TensorDict]:
    ckpt = load_checkpoint(run_dir / "checkpoint.pt")
    storage = ckpt["replay_buffer"]["_storage"]
    flat = dict(storage["_storage"])  # "next.pref_reward": [buffer_size, ...]
    size = next(iter(flat.values())).shape[0]
    data = TensorDict(flat, batch_size=[size]).unflatten_keys(".")[: storage["_len"]]
    return ckpt, data


def _ensemble_of(ckpt, run_dir) -> RewardEnsemble:
    c = parse_config(train_cfg(run_dir))
    dims = env_dims(make_env(c.env, seed=0))
    ens = RewardEnsemble(dims["observation_dim"], dims["action_dim"], num_members=c.method["num_members"],
                         num_cells=c.reward_model["num_cells"], num_actions=dims["num_actions"], seed=0)
    ens.load_state_dict(ckpt["ensemble"])
    return ens


def test_eager_labels_every_stored_transition_with_the_final_ensemble(tmp_path):
    # budget 12, 3 queries a session from frame 300: the last session is at frame 600 of 800
    summary = train(train_cfg(tmp_path, relabel="eager"))
    assert summary["frames"] == 800 and summary["queries"] == 12
    ckpt, data = _stored(tmp_path)
    assert ckpt["state"]["critic_reset"] and data.batch_size == (800,)
    mean, std = PreferenceReward(_ensemble_of(ckpt, tmp_path)).reward_stats(data["observation"], data["action"])
    stored = data["next", "pref_reward"]
    torch.testing.assert_close(stored, mean)
    torch.testing.assert_close(data["next", "pref_reward_std"], std)
    assert (stored[600:] != 0).all()  # frames after the last session: labelled at extend, no placeholder


def test_lazy_stores_no_labels(tmp_path):
    summary = train(train_cfg(tmp_path, relabel="lazy"))
    assert summary["frames"] == 800 and summary["queries"] == 12
    _, data = _stored(tmp_path)
    keys = set(data.keys(True, True))
    assert ("next", "pref_reward") not in keys and ("next", "pref_reward_std") not in keys
    assert ("next", "intrinsic_reward") not in keys  # the warm-up reward is never stored either


def test_entropy_reward_is_on_the_buffer_during_the_warmup_only(tmp_path, monkeypatch):
    from pref_torchrl.trainers import pbrl

    seen = []

    def spy(loss, optimizer, target, batch):
        seen.append((("next", "intrinsic_reward") in batch.keys(True), ("next", "pref_reward") in batch.keys(True),
                     loss.tensor_keys.reward))
        return _sac_update(loss, optimizer, target, batch)

    monkeypatch.setattr(pbrl, "_sac_update", spy)
    train(train_cfg(tmp_path, total_frames=400))
    # random 100 frames, then the warm-up batch (frames 101-200): 10 updates of 64 samples on the entropy reward
    assert seen[:10] == [(True, True, "intrinsic_reward")] * 10
    assert len(seen) > 10 and set(seen[10:]) == {(False, True, "pref_reward")}  # popped at the critic reset
    ckpt = load_checkpoint(tmp_path / "checkpoint.pt")
    assert ckpt["state"]["critic_reset"]
    assert not any("running_stats" in k for k in ckpt["replay_buffer"]["_transforms"])


def test_grouped_optimizer_steps_as_the_three_adams_it_joins():
    cfg = AgentConfig(hidden=(16, 16), batch_size=32)
    dims = {"observation_dim": 3, "discrete": False, "num_actions": None, "action_dim": 1}
    from torchrl.data import Bounded

    spec = Bounded(-1.0, 1.0, shape=(1,))

    def build():
        torch.manual_seed(0)
        loss, target = make_loss(cfg, make_agent(cfg, spec, dims), make_qvalue(cfg, dims), dims, reward_key="reward")
        return loss, target

    g = torch.Generator().manual_seed(1)
    batches = [TensorDict({"observation": torch.randn(32, 3, generator=g), "action": torch.rand(32, 1,
                                                                                                generator=g) * 2 - 1,
                           "next": {"observation": torch.randn(32, 3, generator=g), "reward": torch.randn(32, 1,
                                                                                                          generator=g),
                                    "done": torch.zeros(32, 1, dtype=torch.bool),
                                    "terminated": torch.zeros(32, 1, dtype=torch.bool)}}, [32]) for _ in range(3)]

    loss, target = build()
    grouped = make_optimizers(cfg, loss)
    assert len(grouped.param_groups) == 3
    torch.manual_seed(2)
    for batch in batches:
        _sac_update(loss, grouped, target, batch)

    ref_loss, ref_target = build()
    separate = [torch.optim.Adam(list(ref_loss.actor_network_params.flatten_keys().values()), lr=cfg.lr),
                torch.optim.Adam(list(ref_loss.qvalue_network_params.flatten_keys().values()), lr=cfg.lr),
                torch.optim.Adam([ref_loss.log_alpha], lr=cfg.lr)]
    torch.manual_seed(2)
    for batch in batches:
        out = ref_loss(batch)
        total = out["loss_actor"] + out["loss_qvalue"] + out["loss_alpha"]
        for opt in separate:
            opt.zero_grad(set_to_none=True)
        total.backward()
        for opt in separate:
            opt.step()
        ref_target.step()
    for (name, got), (_, want) in zip(loss.state_dict().items(), ref_loss.state_dict().items(), strict=True):
        assert torch.equal(got, want), name
