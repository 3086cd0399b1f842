"""RewardEnsemble: one vectorized pass, independent members, thesis statistics, bad input."""
from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import EnsembleModule

from pref_torchrl.reward import RewardEnsemble

from conftest import make_segments


def _member_forward(ens: RewardEnsemble, k: int, x: torch.Tensor) -> torch.Tensor:
    """Reference: run member k alone with plain torch ops on its slice of the stacked params."""
    p = ens.members.params_td["module"]
    layers = sorted(p.keys(), key=int)
    for n, idx in enumerate(layers):
        x = x @ p[idx]["weight"][k].T + p[idx]["bias"][k]
        x = torch.nn.functional.leaky_relu(x) if n < len(layers) - 1 else torch.tanh(x)
    return x.squeeze(-1)


def test_architecture_and_vectorized_members():
    ens = RewardEnsemble(3, 2, seed=0)
    assert isinstance(ens.members, EnsembleModule)
    shapes = [tuple(v.shape) for v in ens.members.params_td.values(True, True)]
    assert shapes == [(5, 256, 5), (5, 256), (5, 256, 256), (5, 256), (5, 256, 256), (5, 256), (5, 1, 256), (5, 1)]
    segs = make_segments(4, horizon=6)
    x = ens.features(segs["observation"], segs["action"])
    with torch.no_grad():
        out = ens.member_rewards(segs)
        ref = torch.stack([_member_forward(ens, k, x) for k in range(5)])
    assert out.shape == (5, 4, 6)
    torch.testing.assert_close(out, ref, rtol=1e-5, atol=1e-5)
    assert out.abs().max() <= 1.0  # tanh-bounded


def test_members_are_initialised_independently_and_seeded():
    a, b = RewardEnsemble(3, 2, seed=1), RewardEnsemble(3, 2, seed=1)
    w = a.members.params_td["module", "0", "weight"]
    assert not torch.allclose(w[0], w[1])  # members differ from each other
    torch.testing.assert_close(w, b.members.params_td["module", "0", "weight"])  # same seed, same init
    c = RewardEnsemble(3, 2, seed=2)
    assert not torch.allclose(w, c.members.params_td["module", "0", "weight"])


def test_segment_stats_follow_thesis_eq_3_8_3_9():
    ens = RewardEnsemble(3, 2, num_members=4, num_cells=[16], seed=0)
    segs = make_segments(7, horizon=5)
    with torch.no_grad():
        per_step = ens.member_rewards(segs)  # [K, B, H]
        mu, s = ens.segment_stats(segs)
        returns = ens.segment_returns(segs)
    manual = per_step.sum(-1)
    torch.testing.assert_close(returns, manual)
    torch.testing.assert_close(mu, manual.mean(0))
    k = manual.shape[0]
    torch.testing.assert_close(s, torch.sqrt(((manual - manual.mean(0)) ** 2).sum(0) / (k - 1)))


def test_paired_difference():
    ens = RewardEnsemble(3, 2, num_members=3, num_cells=[8], seed=0)
    a, b = make_segments(4, seed=1), make_segments(4, seed=2)
    with torch.no_grad():
        d = ens.paired_difference(a, b)
        torch.testing.assert_close(d, ens.segment_returns(a) - ens.segment_returns(b))
    assert d.shape == (3, 4)
    with pytest.raises(ValueError, match="same batch shape"):
        ens.paired_difference(a, make_segments(3))


def test_forward_writes_mean_and_std_keys():
    ens = RewardEnsemble(3, 2, num_members=3, num_cells=[8], seed=0,
                         in_keys=[("agent", "obs"), "action"], out_keys=[("next", "r_mean"), ("next", "r_std")])
    td = TensorDict({("agent", "obs"): torch.randn(6, 3), "action": torch.randn(6, 2)}, [6])
    with torch.no_grad():
        ens(td)
        members = ens.member_rewards(td)
    torch.testing.assert_close(td["next", "r_mean"], members.mean(0).unsqueeze(-1))
    torch.testing.assert_close(td["next", "r_std"], members.std(0).unsqueeze(-1))


def test_discrete_actions_are_one_hot_encoded():
    ens = RewardEnsemble(4, 0, num_actions=3, num_members=2, num_cells=[8], seed=0)
    obs = torch.randn(5, 4)
    idx = torch.tensor([0, 2, 1, 1, 0])
    one_hot = torch.nn.functional.one_hot(idx, 3)
    x_idx = ens.features(obs, idx)
    torch.testing.assert_close(x_idx, ens.features(obs, idx.unsqueeze(-1)))
    torch.testing.assert_close(x_idx, ens.features(obs, one_hot.float()))
    torch.testing.assert_close(x_idx[:, 4:], one_hot.float())
    with pytest.raises(ValueError, match="out of range"):
        ens.features(obs, torch.tensor([0, 3, 1, 1, 0]))


def test_bad_input_errors_name_the_argument():
    with pytest.raises(ValueError, match="num_members"):
        RewardEnsemble(3, 2, num_members=1)
    with pytest.raises(ValueError, match="num_actions"):
        RewardEnsemble(3, 0, num_actions=1)
    ens = RewardEnsemble(3, 2, num_members=2, num_cells=[8])
    with pytest.raises(ValueError, match="observation_dim=3"):
        ens.segment_returns(make_segments(2, obs_dim=4))
    with pytest.raises(ValueError, match="action_dim=2"):
        ens.segment_returns(make_segments(2, act_dim=3))
    bad = make_segments(3)
    bad["action"][2, 1, 0] = float("inf")
    with pytest.raises(ValueError, match="'action'.*NaN or inf"):
        ens.segment_stats(bad)
