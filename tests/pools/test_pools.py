"""Segment pools: CartPole pool spread, the on-disk format, loading checks."""
from __future__ import annotations

import json
import re

import pytest
import torch

from pref_torchrl.pools import check_pool, load_pool, make_cartpole_pool, make_navigation_pool, save_pool, true_returns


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


def test_balance_pool_caps_every_return_bin_and_keeps_the_extremes():
    pool = make_cartpole_pool(episodes=8, horizon=100, segment_length=20, stride=5, seed=0)
    r = true_returns(pool)
    assert (r == 20).sum() > 12 and (r == 0).sum() > 12  # rollouts pile up at the extremes
    from pref_torchrl.pools import balance_pool

    small = balance_pool(pool, num_bins=10, max_per_bin=6, seed=1)
    rb = true_returns(small)
    assert (rb == 20).sum() == 6 and (rb == 0).sum() == 6
    assert rb.min() == 0 and rb.max() == 20
    assert small["segment_id"][:, 0].unique().numel() == small.batch_size[0]
    assert balance_pool(pool, max_per_bin=None) is pool
    with pytest.raises(ValueError, match="max_per_bin"):
        balance_pool(pool, max_per_bin=0)


def test_metaworld_pool_expert_beats_random_actions():
    from pref_torchrl.pools import make_metaworld_pool, metaworld_expert_controller

    pool = make_metaworld_pool("door-open", episodes=2, horizon=100, segment_length=50, stride=50,
                               random_episodes=1, seed=0)
    assert pool.batch_size == (6, 50) and pool["observation"].shape[-1] == 39 and pool["action"].shape[-1] == 4
    r = true_returns(pool)
    assert torch.isfinite(r).all()
    # segments 0-1: the noise-free expert (its second half holds the door opening), 4-5: random actions
    assert r[1] > 2 * r[5] and r[:2].sum() > r[4:].sum()
    with pytest.raises(ValueError, match="unknown MetaWorld task"):
        metaworld_expert_controller("door-shut", 0.0, torch.Generator())


def test_save_pool_is_atomic_and_never_overwrites(tmp_path):
    pool = make_navigation_pool(num_segments=6, horizon=3)
    save_pool(pool, tmp_path / "p", env="navigation")
    with pytest.raises(FileExistsError, match="already holds a segment pool"):
        save_pool(pool, tmp_path / "p", env="navigation")
    assert [p.name for p in tmp_path.iterdir()] == ["p"]  # no temporary directory left behind


def test_every_return_level_the_eval_set_ranks_keeps_candidates():
    """Thin strata give at most half their segments to the held-out set (rounded down)."""
    from pref_torchrl.pools import stratified_split
    from pref_torchrl.pools.splits import _return_bins

    counts = [40, 3, 2, 11, 12, 1, 0, 10, 5, 40]
    returns = torch.cat([torch.full((c,), b + 0.5) for b, c in enumerate(counts)])
    train, ev = stratified_split(returns, eval_size=60, num_bins=10, seed=0)
    assert len(ev) == 60 and len(train) == returns.numel() - 60
    bins_train = torch.bincount(_return_bins(returns[train], 10), minlength=10)
    bins_eval = torch.bincount(_return_bins(returns[ev], 10), minlength=10)
    for b, c in enumerate(counts):
        assert bins_eval[b] <= c // 2 and (bins_eval[b] == 0 or bins_train[b] >= bins_eval[b])
    assert bins_eval[3].item() == 5 and bins_eval[0].item() == 20  # 6 per bin where it can; the rest topped up
    with pytest.raises(ValueError, match="needs more than max_share"):
        stratified_split(returns, eval_size=90, num_bins=10)


def test_metaworld_pool_does_not_depend_on_the_global_rng():
    """Random episodes draw from the pool's own seed: the same pool whatever ran before it."""
    from pref_torchrl.pools import make_metaworld_pool

    pools = []
    for global_seed in (0, 1):
        torch.manual_seed(global_seed)
        pools.append(make_metaworld_pool("door-open", episodes=1, horizon=20, segment_length=10, stride=10,
                                         random_episodes=1, seed=0))
    assert torch.equal(pools[0]["action"], pools[1]["action"])
    assert torch.equal(pools[0]["observation"], pools[1]["observation"])


# ------------------------------------------------------------------ damaged or odd pools
def _saved(tmp_path, num_segments=6, horizon=4):
    pool = make_navigation_pool(num_segments=num_segments, horizon=horizon)
    save_pool(pool, tmp_path / "p", env="navigation")
    return pool, tmp_path / "p"


@pytest.mark.parametrize("name", ["observation.memmap", "next/reward.memmap"])
def test_a_truncated_data_file_is_refused_naming_it_and_its_sizes(tmp_path, name):
    """A file cut short used to load as zeros (and the benchmark ran on them)."""
    _, path = _saved(tmp_path)
    f = path / "data" / name
    full = f.stat().st_size
    with open(f, "r+b") as fh:
        fh.truncate(full // 2)
    with pytest.raises(ValueError, match=rf"{re.escape(str(f))} holds {full // 2} bytes; its entry in "
                                         rf".*meta.json \(shape \[6, 4, \d\], torch.float32\) needs {full}"):
        load_pool(path)


def test_a_missing_or_grown_data_file_is_refused(tmp_path):
    _, path = _saved(tmp_path)
    f = path / "data" / "action.memmap"
    with open(f, "ab") as fh:
        fh.write(b"\0" * 8)
    with pytest.raises(ValueError, match=r"action.memmap holds 200 bytes; .* needs 192"):
        load_pool(path)
    f.unlink()
    with pytest.raises(ValueError, match=r"action.memmap is missing; its entry in .*meta.json"):
        load_pool(path)


@pytest.mark.parametrize("key,value,message", [
    ("num_segments", 7, r"pool.json says num_segments=7, segment_length=4, but its data holds 6 segments of length 4"),
    ("segment_length", 5,
     r"pool.json says num_segments=6, segment_length=5, but its data holds 6 segments of length 4"),
    ("num_segments", "6", r"pool.json: num_segments='6' is not allowed: must be an integer >= 1"),
    ("num_segments", 0, r"pool.json: num_segments=0 is not allowed: must be an integer >= 1 \(a pool with no "
                        r"segments cannot be benchmarked or labelled\)"),
])
def test_pool_json_counts_must_match_the_data(tmp_path, key, value, message):
    _, path = _saved(tmp_path)
    info = json.loads((path / "pool.json").read_text())
    (path / "pool.json").write_text(json.dumps({**info, key: value}))
    with pytest.raises(ValueError, match=re.escape(str(path)) + ".*" + message):
        load_pool(path)


@pytest.mark.parametrize("damage,message", [
    (lambda p: (p / "pool.json").write_text("[1, 2]"), r"pool.json holds a JSON list, not an object"),
    (lambda p: (p / "pool.json").write_text((p / "pool.json").read_text()[:40]), r"pool.json is not valid JSON"),
    (lambda p: (p / "pool.json").write_bytes(b"\0" * 64), r"pool.json is not valid JSON"),
    (lambda p: (p / "data" / "meta.json").write_bytes(b"\0" * 362), r"data/meta.json is not valid JSON"),
    (lambda p: (p / "data" / "next" / "meta.json").write_text('{"reward": '), r"data/next/meta.json is not valid JSON"),
    (lambda p: (p / "data" / "meta.json").write_text("3"), r"data/meta.json holds a JSON int, not an object"),
    (lambda p: (p / "data" / "meta.json").unlink(), r"data/meta.json is missing"),
])
def test_an_unreadable_pool_json_or_meta_json_is_named(tmp_path, damage, message):
    _, path = _saved(tmp_path)
    damage(path)
    with pytest.raises(ValueError, match=re.escape(str(path)) + "/" + message):
        load_pool(path)


def test_an_empty_pool_is_refused_on_save_and_on_load(tmp_path):
    pool = make_navigation_pool(num_segments=6, horizon=4)
    with pytest.raises(ValueError, match=r"the segment pool is empty \(batch shape \(0, 4\)\); a pool needs at "
                                         r"least 1 segment"):
        save_pool(pool[:0], tmp_path / "empty", env="navigation")
    assert not (tmp_path / "empty").exists()
    # an empty pool written before save_pool refused them
    (tmp_path / "old").mkdir()
    pool[:0].to_tensordict().memmap(tmp_path / "old" / "data")
    (tmp_path / "old" / "pool.json").write_text(json.dumps({"format": "pref_torchrl.segment_pool", "version": 1,
                                                            "env": "navigation", "num_segments": 0,
                                                            "segment_length": 4}))
    with pytest.raises(ValueError, match=r"old/pool.json: num_segments=0 is not allowed"):
        load_pool(tmp_path / "old")


def test_float_segment_ids_are_refused_naming_the_value():
    """Ids 1.0 and 1.5 used to pass check_pool and become the same segment 1 in the graph."""
    from pref_torchrl.graph import SegmentStore

    pool = make_navigation_pool(num_segments=4, horizon=3)
    ids = torch.tensor([0.0, 1.0, 1.5, 3.0]).unsqueeze(1).expand(4, 3).clone()
    bad = pool.clone().set("segment_id", ids)
    with pytest.raises(ValueError, match=r"'segment_id' must hold integers; got 1.5 \(torch.float32\)"):
        check_pool(bad)
    with pytest.raises(ValueError, match=r"'segment_id' must hold integers; got 1.5 \(torch.float32\)"):
        SegmentStore().add(bad)
    nan_ids = pool.clone().set("segment_id", ids.clone().fill_(float("nan")))
    with pytest.raises(ValueError, match=r"'segment_id' must hold integers; got nan"):
        check_pool(nan_ids)
    # integral floats still read as the ids they spell
    whole = pool.clone().set("segment_id", pool["segment_id"].float())
    check_pool(whole)
    assert SegmentStore().add(whole).tolist() == [0, 1, 2, 3]


def test_a_pool_saved_with_its_settings_is_loaded_only_under_them(tmp_path):
    """Trust probe round two, case 7: pool.json records what the pool was made with; a load that asks for other
    settings is refused, naming each setting, the directory and the remedy."""
    from pref_torchrl.pools import check_pool_settings

    pool = make_navigation_pool(num_segments=12, horizon=5)
    save_pool(pool, tmp_path / "p", env="navigation", settings={"episodes": 32, "max_level": 0.5})
    assert json.loads((tmp_path / "p" / "pool.json").read_text())["settings"] == {"episodes": 32, "max_level": 0.5}
    assert load_pool(tmp_path / "p", settings={"episodes": 32, "max_level": 0.5}).batch_size == (12, 5)
    with pytest.raises(ValueError) as err:
        load_pool(tmp_path / "p", settings={"episodes": 64, "max_level": 0.5, "kinds": ["lag"]})
    assert str(err.value) == (
        f"{tmp_path / 'p'} was made with other settings (pool.episodes: 32 there, 64 asked for; pool.kinds: (unset) "
        f"there, ['lag'] asked for; recorded in its pool.json): a pool copied or left under this name; delete the "
        f"directory {tmp_path / 'p'} to have the pool made again, or set pool.cache_dir to another directory")
    # a pool.json of an earlier version records no settings: checked on what it records, or refused
    save_pool(pool, tmp_path / "old", env="navigation", episodes=32)
    check_pool_settings({"episodes": 32}, tmp_path / "old", {"episodes": 32, "kinds": None},
                        legacy={"episodes": 32, "min_return_quantile": 0.0})  # (not recorded then: not checked)
    with pytest.raises(ValueError, match=r"pool.episodes: 32 there, 64 asked for"):
        load_pool(tmp_path / "old", settings={"episodes": 64}, legacy={"episodes": 64})
    with pytest.raises(ValueError, match=re.escape(f"{tmp_path / 'old'}/pool.json records no settings (a pool of an "
                                                   "earlier version")):
        load_pool(tmp_path / "old", settings={"episodes": 32})
