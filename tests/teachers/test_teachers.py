"""ScriptedTeacher: B-Pref's presets reproduce their label statistics; seeded; bad input."""
from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

from pref_torchrl.teachers import TEACHER_PRESETS, ScriptedTeacher


def _segments(rewards: torch.Tensor) -> TensorDict:
    return TensorDict({("next", "reward"): rewards.unsqueeze(-1)}, batch_size=rewards.shape)


def _pairs(n=4000, horizon=10, seed=0):
    g = torch.Generator().manual_seed(seed)
    return torch.rand(n, horizon, generator=g), torch.rand(n, horizon, generator=g)


def test_presets_are_bprefs_six_plus_thesis_oracle():
    assert set(TEACHER_PRESETS) == {"oracle", "stoc", "mistake", "skip", "equal", "myopic", "thesis"}
    assert TEACHER_PRESETS["stoc"].beta == 1.0 and TEACHER_PRESETS["mistake"].eps_mistake == 0.1
    assert TEACHER_PRESETS["myopic"].gamma == 0.9 and TEACHER_PRESETS["thesis"].noise_std == 0.1


def test_oracle_is_rational():
    r0, r1 = _pairs()
    out = ScriptedTeacher("oracle")(_segments(r0), _segments(r1))
    assert torch.equal(out["label"], (r1.sum(-1) > r0.sum(-1)).float())
    assert not out["skipped"].any()


def test_mistake_flips_ten_percent():
    r0, r1 = _pairs()
    truth = (r1.sum(-1) > r0.sum(-1)).float()
    out = ScriptedTeacher("mistake", seed=1)(_segments(r0), _segments(r1))
    flip_rate = (out["label"] != truth).float().mean().item()
    assert 0.085 < flip_rate < 0.115
    heavy = ScriptedTeacher("oracle", eps_mistake=0.3, seed=1)(_segments(r0), _segments(r1))
    assert 0.28 < (heavy["label"] != truth).float().mean().item() < 0.32


def test_stoc_follows_bradley_terry():
    r0, r1 = _pairs(n=20000)
    out = ScriptedTeacher("stoc", seed=2)(_segments(r0), _segments(r1))
    gap = r1.sum(-1) - r0.sum(-1)
    p = torch.sigmoid(gap)
    bins = torch.bucketize(p, torch.linspace(0, 1, 6))
    for b in bins.unique():
        m = bins == b
        if m.sum() > 500:
            assert abs(out["label"][m].mean() - p[m].mean()) < 0.03


def test_skip_and_equal_thresholds_scale_with_return():
    r0 = torch.tensor([[0.0, 0.0], [0.5, 0.5], [2.0, 2.0], [1.0, 1.0]])
    r1 = torch.tensor([[0.0, 0.1], [0.5, 0.6], [0.0, 0.0], [3.0, 3.0]])
    skip = ScriptedTeacher("skip")
    skip.set_return_scale(mean_episode_return=30.0, segment_length=2, episode_length=50)  # scale 1.2
    out = skip(_segments(r0), _segments(r1))  # skip when max return <= 0.1 * 1.2
    assert out["skipped"].tolist() == [True, False, False, False]
    assert torch.isnan(out["label"][0]) and out["label"][1:].tolist() == [1.0, 0.0, 1.0]
    equal = ScriptedTeacher("equal")
    equal.set_return_scale(30.0, 2, 50)  # equal when |gap| < 0.12
    assert equal(_segments(r0), _segments(r1))["label"].tolist() == [0.5, 0.5, 0.0, 1.0]


def test_myopic_weighs_recent_steps():
    r0 = torch.tensor([[1.0] + [0.0] * 9])  # reward early
    r1 = torch.tensor([[0.0] * 9 + [0.95]])  # slightly less, but late
    assert ScriptedTeacher("oracle")(_segments(r0), _segments(r1))["label"].item() == 0.0
    assert ScriptedTeacher("myopic")(_segments(r0), _segments(r1))["label"].item() == 1.0  # 0.9**9 * 1 < 0.95


def test_thesis_oracle_noise_flips_only_near_ties():
    r0, r1 = _pairs(n=5000)
    gap = (r1.sum(-1) - r0.sum(-1)).abs()
    truth = (r1.sum(-1) > r0.sum(-1)).float()
    wrong = ScriptedTeacher("thesis", seed=3)(_segments(r0), _segments(r1))["label"] != truth
    assert wrong.any() and (gap[wrong] < 0.6).all()  # noise std 0.1 per return
    assert wrong.float().mean() < 0.1


def test_seeded_reproducibility():
    r0, r1 = _pairs(n=500)
    a = ScriptedTeacher("stoc", seed=7)(_segments(r0), _segments(r1))["label"]
    b = ScriptedTeacher("stoc", seed=7)(_segments(r0), _segments(r1))["label"]
    c = ScriptedTeacher("stoc", seed=8)(_segments(r0), _segments(r1))["label"]
    assert torch.equal(a, b) and not torch.equal(a, c)


def test_teacher_bad_input():
    with pytest.raises(ValueError, match="allowed"):
        ScriptedTeacher("expert")
    with pytest.raises(ValueError, match="eps_mistake"):
        ScriptedTeacher("oracle", eps_mistake=1.5)
    with pytest.raises(ValueError, match="gamma"):
        ScriptedTeacher("oracle", gamma=0.0)
    with pytest.raises(ValueError, match="unknown teacher settings"):
        ScriptedTeacher("oracle", temperature=2.0)
    t = ScriptedTeacher()
    with pytest.raises(KeyError, match="reward"):
        t(TensorDict({"obs": torch.zeros(2, 3)}, [2, 3]), TensorDict({"obs": torch.zeros(2, 3)}, [2, 3]))
    with pytest.raises(ValueError, match="shape"):
        t.label_rewards(torch.zeros(2, 3), torch.zeros(2, 4))
    with pytest.raises(ValueError, match="NaN"):
        t.label_rewards(torch.full((1, 3), float("nan")), torch.zeros(1, 3))
    with pytest.raises(ValueError, match="segment_length"):
        t.set_return_scale(10.0, segment_length=60, episode_length=50)


def test_tie_rules_for_exactly_equal_returns():
    r0 = torch.tensor([[1.0, 0.0], [1.0, 1.0], [0.0, 0.0]])
    r1 = torch.tensor([[0.0, 1.0], [1.0, 0.0], [0.0, 1.0]])  # a tie, seg_0 better, seg_1 better
    first = ScriptedTeacher("oracle")(_segments(r0), _segments(r1))["label"].tolist()
    equal = ScriptedTeacher("oracle", ties="equal")(_segments(r0), _segments(r1))["label"].tolist()
    assert first == [0.0, 0.0, 1.0]  # B-Pref's rational teacher: a tie goes to seg_0
    assert equal == [0.5, 0.0, 1.0]
    ties = torch.ones(2000, 3)
    coin = ScriptedTeacher("oracle", ties="random", seed=0)(_segments(ties), _segments(ties))["label"]
    assert set(coin.tolist()) == {0.0, 1.0} and abs(coin.mean().item() - 0.5) < 0.05
    # a mistake never turns an "equal" answer into a preference (as B-Pref's equal margin)
    flips = ScriptedTeacher("mistake", ties="equal", eps_mistake=1.0)(_segments(r0), _segments(r1))["label"].tolist()
    assert flips == [0.5, 1.0, 0.0]
    with pytest.raises(ValueError, match="teacher ties must be one of"):
        ScriptedTeacher("oracle", ties="maybe")
