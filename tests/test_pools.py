"""Segment pools: CartPole pool spread, the on-disk format, loading checks."""
from __future__ import annotations

import json

import pytest
import torch

from pref_torchrl.envs import make_navigation_pool
from pref_torchrl.envs.pools import check_pool, load_pool, make_cartpole_pool, save_pool, true_returns


def test_cartpole_pool_spans_fallen_to_balanced_with_windows_inside_episodes():
    pool = make_cartpole_pool(episodes=6, horizon=100, segment_length=20, stride=10, seed=0)
    assert pool.batch_size == (6 * 9, 20)
    r = true_returns(pool)
    assert r.min() == 0 and r.max() == 20  # from fallen to balanced for the whole segment
    assert ((r > 0) & (r < 20)).any()  # windows that contain the fall
    ids = pool["segment_id"][:, 0]
    assert ids.unique().numel() == ids.numel()
    obs = pool["observation"]
    torch.testing.assert_close(obs[1, :10], obs[0, 10:])  # overlapping windows of one episode


def test_save_and_load_roundtrip(tmp_path):
    pool = make_navigation_pool(num_segments=12, horizon=5)
    save_pool(pool, tmp_path / "p", env="navigation", note="test")
    info = json.loads((tmp_path / "p" / "pool.json").read_text())
    assert info["format"] == "pref_torchrl.segment_pool" and info["version"] == 1 and info["note"] == "test"
    loaded = load_pool(tmp_path / "p", env="navigation", observation_dim=2)
    assert torch.equal(loaded["observation"], pool["observation"])
    assert torch.equal(loaded["next", "reward"], pool["next", "reward"])


def test_loading_the_wrong_pool_says_why(tmp_path):
    pool = make_navigation_pool(num_segments=12, horizon=5)
    save_pool(pool, tmp_path / "p", env="navigation")
    with pytest.raises(ValueError, match="made for env 'navigation', not 'cartpole'"):
        load_pool(tmp_path / "p", env="cartpole")
    with pytest.raises(ValueError, match="expects 4"):
        load_pool(tmp_path / "p", observation_dim=4)
    with pytest.raises(ValueError, match="no pool.json"):
        load_pool(tmp_path)
    info = json.loads((tmp_path / "p" / "pool.json").read_text())
    (tmp_path / "p" / "pool.json").write_text(json.dumps({**info, "version": 99}))
    with pytest.raises(ValueError, match="version 99"):
        load_pool(tmp_path / "p")
    with pytest.raises(ValueError, match="lacks"):
        check_pool(pool.exclude(("next", "reward")))
    bad = pool.clone()
    bad["segment_id"][3] = 0
    with pytest.raises(ValueError, match="unique"):
        check_pool(bad)
    bad = pool.clone()
    bad["observation"][0, 0, 0] = float("nan")
    with pytest.raises(ValueError, match="NaN"):
        check_pool(bad)
