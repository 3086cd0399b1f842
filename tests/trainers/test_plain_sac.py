"""agent.update=plain: SAC's losses in plain tensor operations are TorchRL's on the trainer's networks.

With ``agent.critics=batched`` the tolerance is zero: on the networks make_agent / make_qvalue build,
PlainSACLoss performs the same operations on the same tensors in the same order as TorchRL's DiscreteSACLoss /
SACLoss (the critics' two matrix products as one batched product, which on these CPU kernels gives the same
bits), so the losses, their gradients and a run of updates are asserted equal, not close. With
``agent.critics=separate`` (the default: each critic its own fused ``addmm``) the bias enters the product's
accumulation, so the bits differ: the losses and gradients are asserted within ``SEPARATE_TOLERANCE``.
"""
from __future__ import annotations

import functools

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Bounded, OneHot
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import MLP, ValueOperator

from pref_torchrl.config import AgentConfig
from pref_torchrl.run_settings import settings_diff
from pref_torchrl.trainers.agent import make_agent, make_loss, make_optimizers, make_qvalue
from pref_torchrl.trainers.pbrl import _compiler, _sac_update, sample_sac_batch, train
from pref_torchrl.trainers.plain_sac import PlainActor, PlainSACLoss, foreach_soft_update

from conftest import train_cfg

#: how close agent.critics=separate's losses and gradients are to TorchRL's (relative to each tensor's largest
#: entry; measured: at most 3.8e-7 on these cases, 2 x 32 and 2 x 256 critics alike: float32's last bits)
SEPARATE_TOLERANCE = 1e-5

#: (name, dims, action spec): CartPole's discrete SAC, Pendulum's box [-2, 2], and a MetaWorld-like [-1, 1]^4
CASES = [
    ("discrete", {"observation_dim": 4, "discrete": True, "num_actions": 2, "action_dim": 2}, OneHot(2)),
    ("box_2", {"observation_dim": 3, "discrete": False, "action_dim": 1}, Bounded(-2.0, 2.0, shape=(1,))),
    ("box_1", {"observation_dim": 39, "discrete": False, "action_dim": 4}, Bounded(-1.0, 1.0, shape=(4,))),
]


def _setup(dims, spec, seed=0, log_alpha=-0.7, hidden=(32, 32)):
    cfg = AgentConfig(hidden=hidden)
    torch.manual_seed(seed)
    loss, target = make_loss(cfg, make_agent(cfg, spec, dims), make_qvalue(cfg, dims), dims, reward_key="reward")
    with torch.no_grad():
        loss.log_alpha.fill_(log_alpha)  # a temperature away from 1, so the alpha terms count
    return cfg, loss, target


def _batch(dims, spec, n=64, seed=1):
    g = torch.Generator().manual_seed(seed)
    obs, nxt = torch.randn(n, dims["observation_dim"], generator=g), torch.randn(n, dims["observation_dim"],
                                                                                 generator=g)
    if dims["discrete"]:
        action = torch.eye(dims["num_actions"])[torch.randint(dims["num_actions"], (n,), generator=g)]
    else:
        low, high = spec.space.low, spec.space.high
        action = low + (high - low) * torch.rand(n, dims["action_dim"], generator=g)
    terminated = torch.rand(n, 1, generator=g) < 0.2  # some bootstraps cut
    return TensorDict({"observation": obs, "action": action,
                       "next": {"observation": nxt, "reward": torch.randn(n, 1, generator=g), "done": terminated,
                                "terminated": terminated}}, [n])


@pytest.mark.parametrize("hidden", [(32, 32), (256, 256)], ids=["2x32", "2x256"])
@pytest.mark.parametrize("name, dims, spec", CASES, ids=[c[0] for c in CASES])
def test_the_plain_losses_and_gradients_are_torchrls(name, dims, spec, hidden):
    """2 x 256 too (the default agent's and drawer-close's): one batched product per critic layer gave the same
    losses there but gradients off by up to 5e-7, and the default CartPole run ended at rho 0.884, not 0.919 (with
    batched critics)."""
    _, loss, _ = _setup(dims, spec, hidden=hidden)
    batch = _batch(dims, spec, n=256)
    params = [p for p in loss.parameters() if p.requires_grad]
    results = []
    for forward in (loss, PlainSACLoss(loss, critics="batched")):
        torch.manual_seed(5)  # the continuous actor samples: the same noise for both
        out = forward(batch.clone())
        grads = torch.autograd.grad(out["loss_actor"] + out["loss_qvalue"] + out["loss_alpha"], params)
        results.append(({k: out[k].detach() for k in ("loss_actor", "loss_qvalue", "loss_alpha", "alpha")}, grads))
    (theirs, their_grads), (ours, our_grads) = results
    assert theirs["loss_alpha"].abs() > 0 and theirs["alpha"] == pytest.approx(torch.tensor(-0.7).exp().item())
    for key in theirs:
        assert torch.equal(ours[key], theirs[key]), (key, ours[key], theirs[key])
    assert len(our_grads) == len(their_grads) == len(params)
    for mine, ref in zip(our_grads, their_grads, strict=True):
        assert torch.equal(mine, ref) and ref.abs().sum() > 0


@pytest.mark.parametrize("hidden", [(32, 32), (256, 256)], ids=["2x32", "2x256"])
@pytest.mark.parametrize("name, dims, spec", CASES, ids=[c[0] for c in CASES])
def test_separate_critics_give_torchrls_losses_and_gradients_within_the_tolerance(name, dims, spec, hidden):
    _, loss, _ = _setup(dims, spec, hidden=hidden)
    batch = _batch(dims, spec, n=256)
    params = [p for p in loss.parameters() if p.requires_grad]
    results = []
    for forward in (loss, PlainSACLoss(loss, critics="separate")):
        torch.manual_seed(5)
        out = forward(batch.clone())
        grads = torch.autograd.grad(out["loss_actor"] + out["loss_qvalue"] + out["loss_alpha"], params)
        results.append(([out[k].detach() for k in ("loss_actor", "loss_qvalue", "loss_alpha", "alpha")], grads))
    (theirs, their_grads), (ours, our_grads) = results
    for mine, ref in zip([*ours, *our_grads], [*theirs, *their_grads], strict=True):
        scale = ref.abs().max().clamp_min(1e-12)
        assert (mine - ref).abs().max() <= SEPARATE_TOLERANCE * scale and ref.abs().sum() > 0
    # not the same bits (else it would not be a setting of the results)
    assert not all(torch.equal(a, b) for a, b in zip(our_grads, their_grads, strict=True))


@pytest.mark.parametrize("name, dims, spec", CASES, ids=[c[0] for c in CASES])
def test_a_run_of_updates_is_the_same_with_either_update(name, dims, spec):
    """40 updates (loss, backward, the grouped Adam, the soft target update) from the same start: the same
    losses at every step and the same parameters at the end, plain or TorchRL, foreach Adam or not."""
    runs = []
    for update, foreach in (("torchrl", False), ("plain", True)):
        cfg, loss, target = _setup(dims, spec)
        optimizer = make_optimizers(cfg, loss)
        for group in optimizer.param_groups:
            group["foreach"] = foreach
        step, history = _compiler(False, update)(loss), []
        torch.manual_seed(11)
        for i in range(40):
            history.append(_sac_update(step, optimizer, target, _batch(dims, spec, seed=100 + i)))
        runs.append((history, [p.detach().clone() for p in loss.parameters()]))
    (h_ref, p_ref), (h_plain, p_plain) = runs
    assert h_plain == h_ref
    assert all(torch.equal(a, b) for a, b in zip(p_plain, p_ref, strict=True))


@pytest.mark.parametrize("name, dims, spec", CASES, ids=[c[0] for c in CASES])
@pytest.mark.parametrize("kind", [ExplorationType.RANDOM, ExplorationType.DETERMINISTIC])
def test_the_plain_actor_writes_what_the_actor_writes(name, dims, spec, kind):
    """The collector's (RANDOM) and the evaluation's (DETERMINISTIC) calls: the same entries, the same bits,
    the same draws (the generator's state after the call is the same too)."""
    _, loss, _ = _setup(dims, spec)
    actor = loss.actor_network
    td = _batch(dims, spec).select("observation")
    outs = []
    for policy in (actor, PlainActor(actor)):
        torch.manual_seed(3)
        with set_exploration_type(kind), torch.no_grad():
            out = policy(td.clone())
        outs.append((out, torch.rand(1)))
    (theirs, after_theirs), (ours, after_ours) = outs
    assert set(ours.keys(True, True)) == set(theirs.keys(True, True)) and len(list(ours.keys())) > 1
    for key in theirs.keys(True, True):
        assert torch.equal(ours[key], theirs[key]) and ours[key].dtype == theirs[key].dtype, key
    assert torch.equal(after_ours, after_theirs)


def test_the_foreach_soft_update_is_softupdates_step():
    dims, spec = CASES[1][1], CASES[1][2]
    results = []
    for step in (lambda t: t.step(), foreach_soft_update):
        _, loss, target = _setup(dims, spec)
        start = [v.clone() for v in loss.target_qvalue_network_params.values(True, True)]
        with torch.no_grad():  # move the critics away from their targets
            for p in loss.qvalue_network_params.values(True, True):
                p.add_(torch.randn_like(p))
        for _ in range(3):
            step(target)
        moved = [v.clone() for v in loss.target_qvalue_network_params.values(True, True)]
        assert not any(torch.equal(a, b) for a, b in zip(start, moved, strict=True))
        results.append(moved)
    assert all(torch.equal(a, b) for a, b in zip(*results, strict=True))


def test_a_network_the_plain_update_does_not_compute_is_refused_by_name():
    dims = CASES[1][1]
    cfg = AgentConfig(hidden=(8,))
    actor = make_agent(cfg, CASES[1][2], dims)
    tanh_critic = ValueOperator(MLP(in_features=4, out_features=1, num_cells=[8], activation_class=torch.nn.Tanh),
                                in_keys=["observation", "action"])
    loss, _ = make_loss(cfg, actor, tanh_critic, dims)
    with pytest.raises(ValueError, match=r"agent.update='plain' cannot compute this SAC loss: a critic layer Tanh "
                                         r".*Use agent.update=torchrl"):
        PlainSACLoss(loss)


def test_the_setting_is_checked_and_is_not_a_setting_of_the_results():
    assert AgentConfig().update == "plain"
    with pytest.raises(ValueError, match=r"agent.update='fast' is not allowed: one of \['plain', 'torchrl'\]"):
        AgentConfig(update="fast")
    # the same bits either way: a run made with TorchRL's module (every run before the setting) compares and
    # resumes with a plain one of batched critics
    old, new = {"agent": {"lr": 3e-4}}, {"agent": {"lr": 3e-4, "update": "plain", "critics": "batched"}}
    assert settings_diff(old, new) == []
    assert settings_diff(new, {"agent": {"lr": 3e-4, "update": "torchrl", "critics": "batched"}}) == []


def test_the_critics_setting_is_checked_and_is_a_setting_of_the_results():
    assert AgentConfig().critics == "separate"
    with pytest.raises(ValueError, match=r"agent.critics='vmap' is not allowed: one of \['separate', 'batched'\]"):
        AgentConfig(critics="vmap")
    with pytest.raises(ValueError, match=r"agent.critics='separate' is not allowed: agent.update=torchrl computes "
                                         r"the critics batched .*set agent.critics=batched"):
        AgentConfig(update="torchrl")
    assert AgentConfig(update="torchrl", critics="batched").critics == "batched"
    with pytest.raises(ValueError, match=r"critics='vmap' is not allowed"):
        PlainSACLoss(_setup(CASES[0][1], CASES[0][2])[1], critics="vmap")
    # a run recorded before the setting ran batched critics: it compares equal to batched, not to separate
    old = {"agent": {"lr": 3e-4}}
    assert settings_diff(old, {"agent": {"lr": 3e-4, "critics": "batched"}}) == []
    assert settings_diff(old, {"agent": {"lr": 3e-4, "critics": "separate"}}) == [
        "agent.critics: 'batched' -> 'separate'"]


def test_the_sac_batch_is_the_replay_buffers_sample():
    """The trainer's batch (its rows gathered by hand) is ``rb.sample``'s: the same draw, rows, entries and
    transforms, and the generator left in the same state."""
    from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
    from torchrl.envs import Transform

    class Doubled(Transform):  # a buffer transform (the trainer's are the preference and entropy rewards)
        def _call(self, td):
            return td.set("doubled", td.get(("next", "reward")) * 2)

        forward = _call

    dims, spec = CASES[1][1], CASES[1][2]
    for transform in (None, Doubled()):
        rb = TensorDictReplayBuffer(storage=LazyTensorStorage(500), batch_size=32, transform=transform)
        rb.extend(_batch(dims, spec, n=300))
        outs = []
        for sample in (rb.sample, functools.partial(sample_sac_batch, rb, 32)):
            torch.manual_seed(4)
            outs.append((sample(), torch.rand(1)))
        (theirs, after_theirs), (ours, after_ours) = outs
        assert set(ours.keys(True, True)) == set(theirs.keys(True, True)) and ours.batch_size == theirs.batch_size
        assert ("doubled" in ours.keys()) == (transform is not None)
        for key in theirs.keys(True, True):
            assert torch.equal(ours[key], theirs[key]) and ours[key].dtype == theirs[key].dtype, key
        assert torch.equal(after_ours, after_theirs)


@pytest.mark.parametrize("env", [None, pytest.param({"name": "pendulum", "horizon": 50}, marks=pytest.mark.slow)],
                         ids=["cartpole", "pendulum"])
def test_a_whole_run_is_the_same_with_either_update(env, tmp_path):
    """Updates, collection and evaluation (PlainActor) together: the same run."""
    keys = ("final_rho", "final_true_return", "queries", "human", "auto", "frames")
    summaries = []
    for update in ("torchrl", "plain"):
        # a cheap method: the agent is what differs (the 40-update test above checks the updates one by one)
        cfg = train_cfg(tmp_path / update, agent={"update": update, "critics": "batched"}, total_frames=600,
                        method={"name": "pebble_disagreement", "num_members": 2}, feedback={"budget": 6})
        cfg["env"] = env or cfg["env"]
        summaries.append({k: train(cfg)[k] for k in keys})
    assert summaries[0] == summaries[1]


def test_grouped_adam_is_adams_step_to_the_bit_and_their_state_dicts_are_one():
    """make_optimizers' GroupedAdam (the three groups in one functional call) against torch's Adam over the
    same three groups (torchrl's group_optimizers, what it was before): 30 SAC updates, the same parameters
    and Adam state; either's state dict loads into the other."""
    from torchrl.objectives import group_optimizers

    from pref_torchrl.trainers.agent import GroupedAdam

    dims, spec = CASES[1][1], CASES[1][2]
    runs = []
    for grouped in (False, True):
        cfg, loss, target = _setup(dims, spec)
        optimizer = make_optimizers(cfg, loss)
        assert isinstance(optimizer, GroupedAdam) and len(optimizer.param_groups) == 3
        if not grouped:
            optimizer = group_optimizers(*(torch.optim.Adam(g["params"], lr=cfg.lr, foreach=True)
                                           for g in optimizer.param_groups))
            assert type(optimizer) is torch.optim.Adam
        step = _compiler(False, "plain", "separate")(loss)
        torch.manual_seed(11)
        for i in range(30):
            _sac_update(step, optimizer, target, _batch(dims, spec, seed=200 + i))
        runs.append(([p.detach().clone() for p in loss.parameters()], optimizer.state_dict()))
    (p_adam, s_adam), (p_grouped, s_grouped) = runs
    assert all(torch.equal(a, b) for a, b in zip(p_adam, p_grouped, strict=True))
    for key, state in s_adam["state"].items():
        assert all(torch.equal(state[k], s_grouped["state"][key][k]) for k in state)
    cfg, loss, _ = _setup(dims, spec)
    fresh = make_optimizers(cfg, loss)
    fresh.load_state_dict(s_adam)  # Adam's checkpoint into GroupedAdam
    assert torch.equal(fresh.state_dict()["state"][0]["exp_avg"], s_adam["state"][0]["exp_avg"])
