"""Our transforms inside a plain TorchRL SAC loop that is not ours.

The loop below is the stock recipe (Pendulum-v1 via ``GymEnv``, ``torchrl.collectors.Collector``,
``TensorDictReplayBuffer(LazyTensorStorage)``, ``SACLoss``, ``SoftUpdate``); the only PbRL parts
are the buffer's ``transform=PreferenceReward(ens)`` and ``loss.set_keys(reward="pref_reward")``.
The same example is in the docstring of ``pref_torchrl.transforms`` ("Using the transforms in
your own TorchRL SAC loop"). docs/transforms.md's own-loop example (the whole PbRL loop: step ids,
buffer segments, the collector and teacher, ``query_and_update``, relabel, SAC) is run here as
the page writes it, with tiny sizes.
"""
from __future__ import annotations

import math
import re
from pathlib import Path

import torch
from tensordict import TensorDict
from tensordict.nn import NormalParamExtractor, TensorDictModule
from torch import nn
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import Compose, GymEnv, InitTracker, TransformedEnv
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.objectives import SACLoss, SoftUpdate

from pref_torchrl.reward import RewardEnsemble
from pref_torchrl.transforms import PreferenceReward, StateEntropyReward


def _labels(ens: RewardEnsemble, batch: TensorDict) -> tuple[torch.Tensor, torch.Tensor]:
    with torch.no_grad():
        r = ens.member_rewards(batch.select("observation", "action"))
    return r.mean(0).unsqueeze(-1), r.std(0).unsqueeze(-1)


def _make_sac(env):
    """Stock SAC modules, as in torchrl's sota-implementations (smaller)."""
    actor_net = nn.Sequential(MLP(in_features=3, out_features=2, num_cells=[32, 32]), NormalParamExtractor())
    actor = ProbabilisticActor(
        TensorDictModule(actor_net, in_keys=["observation"], out_keys=["loc", "scale"]),
        in_keys=["loc", "scale"],
        spec=env.action_spec,
        distribution_class=TanhNormal,
        distribution_kwargs={"low": env.action_spec.space.low, "high": env.action_spec.space.high},
    )
    qvalue = ValueOperator(MLP(in_features=4, out_features=1, num_cells=[32, 32]), in_keys=["observation", "action"])
    return actor, qvalue


def test_preference_reward_in_plain_torchrl_sac_loop():
    torch.manual_seed(0)
    # InitTracker: torchrl 0.14.1's Collector warns (FutureWarning) without it for any module policy.
    env = TransformedEnv(GymEnv("Pendulum-v1"), InitTracker())
    env.set_seed(0)
    actor, qvalue = _make_sac(env)
    ens = ens0 = RewardEnsemble(3, 1, num_members=3, num_cells=[32], seed=0)
    ens_before = {k: v.clone() for k, v in ens.members.params_td.items(True, True)}

    loss = SACLoss(actor, qvalue, num_qvalue_nets=2)
    loss.set_keys(reward="pref_reward")  # SAC reads ("next", "pref_reward")
    loss.make_value_estimator(gamma=0.99)
    target = SoftUpdate(loss, eps=0.995)
    optim = torch.optim.Adam(loss.parameters(), lr=3e-4)

    rb = TensorDictReplayBuffer(
        storage=LazyTensorStorage(1_000),
        batch_size=64,
        transform=Compose(PreferenceReward(ens), StateEntropyReward(k=5)),
    )
    collector = Collector(env, actor, frames_per_batch=50, total_frames=300, init_random_frames=100)
    updates, losses = 0, []
    for i, data in enumerate(collector):
        rb.extend(data.reshape(-1))
        if i == 3:  # a reward-model update: swap in a new ensemble; lazy labels follow it
            ens = RewardEnsemble(3, 1, num_members=3, num_cells=[32], seed=1)
            rb.transform[0].set_ensemble(ens)
        for _ in range(5):
            batch = rb.sample()
            mean, std = _labels(ens, batch)
            torch.testing.assert_close(batch["next", "pref_reward"], mean)
            torch.testing.assert_close(batch["next", "pref_reward_std"], std)
            assert batch["next", "intrinsic_reward"].shape == (64, 1)
            out = loss(batch)
            total = out["loss_actor"] + out["loss_qvalue"] + out["loss_alpha"]
            optim.zero_grad()
            total.backward()
            optim.step()
            target.step()
            losses.append(total.item())
            updates += 1
        collector.update_policy_weights_()
    collector.shutdown()

    assert updates == 30 and len(rb) == 300
    assert all(math.isfinite(v) for v in losses)
    # The env's ground-truth reward is still stored; no label was written into storage.
    stored = rb.storage[:]
    assert ("next", "reward") in stored.keys(True) and ("next", "pref_reward") not in stored.keys(True)
    # SAC never trained the reward model it read from (it is outside the loss's parameters).
    loss_params = {id(p) for p in loss.parameters()}
    assert not any(id(p) in loss_params for p in ens0.parameters())
    for k, v in ens0.members.params_td.items(True, True):
        torch.testing.assert_close(v, ens_before[k])


# --------------------------------------------------------------------------- docs/transforms.md's own loop
LOOP_DOC = Path(__file__).resolve().parents[2] / "docs" / "transforms.md"
_SIZES = "FRAMES, RANDOM, BUDGET, PER_SESSION, UPDATES = 20_000, 1_000, 100, 10, 200"


def _readme_loop() -> str:
    """The python block of docs/transforms.md ("Using the transforms in your own TorchRL loop")."""
    text = LOOP_DOC.read_text()
    assert text.startswith("# Using the transforms in your own TorchRL loop")
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) == 1, "the page holds one python block"
    return blocks[0]


def test_readme_own_loop_runs_the_whole_pbrl_loop_on_a_tiny_budget():
    """docs/transforms.md's example, run as it is written, with only its sizes made tiny."""
    code = _readme_loop()
    assert code.count(_SIZES) == 1, "the page's block's sizes line changed: update _SIZES here"
    assert len(code.splitlines()) <= 70
    code = code.replace(_SIZES, "FRAMES, RANDOM, BUDGET, PER_SESSION, UPDATES = 600, 200, 4, 2, 5")
    torch.manual_seed(0)
    ns: dict = {}
    exec(compile(code, str(LOOP_DOC), "exec"), ns)

    prefs, ens, rb, session = ns["prefs"], ns["ens"], ns["rb"], ns["session"]
    assert prefs.counters.queries == 4 and prefs.ensemble_updates == 2  # two sessions of two queries
    assert session.queries == 2 and session.updated and session.train.steps > 0
    stored = rb.storage[:]
    # StepIds numbered every frame once, across batches
    torch.testing.assert_close(stored["step_id"], torch.arange(600))
    # the stored labels follow the last update (relabel, then extend with the current ensemble)
    mean, std = _labels(ens, stored)
    torch.testing.assert_close(stored["next", "pref_reward"], mean)
    torch.testing.assert_close(stored["next", "pref_reward_std"], std)
    # the graph's segments: ids are their first step's id; the ground truth came along
    labelled = ns["labelled"]
    assert labelled.batch_size[0] == len(prefs.graph) >= 2 and labelled.batch_size[1] == 50
    torch.testing.assert_close(labelled["segment_id"][:, 0], labelled["step_id"][:, 0])
    assert ("next", "reward") in labelled.keys(True)
    edges = prefs.preferences()
    assert set(edges["seg_0"].tolist()) | set(edges["seg_1"].tolist()) <= set(prefs.graph.nodes)
    assert math.isfinite(ns["total"].item())  # SAC trained on the learned reward
