"""Bad input gets a clear error naming the setting, before any expensive work.

Every case here is listed, with its message, in docs/reliability.md.
"""
from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from hydra.errors import ConfigCompositionException, MissingConfigException

from pref_torchrl.config import check_benchmark_config, parse_config

CONF = str(Path(__file__).resolve().parents[1] / "conf")


@pytest.mark.parametrize("config_name,override,message", [
    ("config", "method=rlhf", "Could not find 'method/rlhf'"),
    ("config", "env=pong", "Could not find 'env/pong'"),
    ("config", "teacher=expert", "Could not find 'teacher/expert'"),
    ("config", "graph=fuzzy", "Could not find 'graph/fuzzy'"),
    ("reward_benchmark", "pool=atari", "Could not find 'pool/atari'"),
    ("reward_benchmark", "method=rlhf", "Could not find 'method/rlhf'"),
])
def test_unknown_group_option_lists_the_allowed_ones(config_name, override, message):
    with initialize_config_dir(config_dir=CONF, version_base=None):
        with pytest.raises(MissingConfigException) as err:
            compose(config_name, overrides=[override])
    text = str(err.value)
    assert message in text and "Available options" in text
    assert "hybrid" in text if override.startswith("method") else True


def test_unknown_key_is_refused_by_hydra():
    with initialize_config_dir(config_dir=CONF, version_base=None):
        with pytest.raises(ConfigCompositionException, match="bugdet"):
            compose("config", overrides=["feedback.bugdet=10"])


@pytest.mark.parametrize("over,message", [
    ({"method": {"num_members": 1}}, "method.num_members=1 is not allowed: must be >= 2 (K, the ensemble size)"),
    ({"method": {"beta": -1}}, "method.beta=-1 is not allowed: must be > 0"),
    ({"method": {"beta": "wide"}}, "method.beta='wide' is not allowed: must be a number"),
    ({"method": {"epsilon": 1.5}}, "method.epsilon=1.5 is not allowed: must be in [0, 1]"),
    ({"feedback": {"budget": 0}}, "feedback.budget=0 is not allowed: must be >= 1"),
    ({"feedback": {"budget": 2.5}}, "feedback.budget=2.5 is not allowed: must be an integer"),
    ({"feedback": {"segment_length": 0}}, "feedback.segment_length=0 is not allowed: must be >= 1"),
    ({"feedback": {"segment_length": 250}},
     "feedback.segment_length=250 is not allowed: must be in [1, episode length 200]"),
    ({"teacher": {"preset": "mistake", "eps_mistake": 1.2}},
     "teacher.eps_mistake=1.2 is not allowed: must be in [0, 1]"),
    ({"teacher": {"preset": "oracle", "eps_equal": -0.1}}, "teacher.eps_equal=-0.1 is not allowed: must be in [0, 1]"),
    ({"teacher": {"preset": "oracle", "temperature": 2}}, "teacher=['temperature'] is not allowed"),
    ({"teacher": {"preset": "myopic", "gamma": 1.5}}, "teacher.gamma=1.5 is not allowed: must be in (0, 1]"),
    ({"graph": {"transitive_weight": 0.0}}, "graph.transitive_weight=0.0 is not allowed: must be in (0, 1]"),
    ({"graph": {"max_depth": 0}}, "graph.max_depth=0 is not allowed: must be >= 1"),
    ({"graph": {"propagation": "trueskill"}},
     "graph.propagation='trueskill' is not allowed: one of ['closure', 'ratings']"),
    ({"graph": {"reask_contradictions": "yes"}},
     "graph.reask_contradictions='yes' is not allowed: must be true or false"),
    ({"graph": {"equal_closure": 1}}, "graph.equal_closure=1 is not allowed: must be true or false"),
    ({"teacher": {"preset": "oracle", "ties": "left"}},
     "teacher.ties='left' is not allowed: one of ['first', 'equal', 'random']"),
    ({"reward_model": {"lr": 0}}, "reward_model.lr=0 is not allowed: must be > 0"),
    ({"reward_model": {"num_cells": [64, 0]}}, "reward_model.num_cells=[64, 0] is not allowed: must be a list of "
                                               "hidden-layer widths >= 1"),
    ({"reward_model": {"max_steps": 0}}, "reward_model.max_steps=0 is not allowed: must be >= 1"),
    ({"entropy": {"k": 0}}, "entropy.k=0 is not allowed: must be >= 1"),
    ({"seed": "zero"}, "seed='zero' is not allowed: must be an integer"),
    ({"device": "tpu"}, "device='tpu' is not allowed: 'auto', 'cpu' or 'cuda[:N]'"),
    ({"env": {"name": "metaworld", "task": "fly-v3"}}, "fly-v3"),
    ({"env": {"name": "cartpole", "horizon": 0}}, "env cfg key 'horizon' must be an int >= 1, got 0"),
    ({"feedback": {"bugdet": 10}}, "unknown setting(s) ['feedback.bugdet']; allowed: ['feedback.budget', "),
    ({"totl_frames": 10}, "unknown setting(s) ['totl_frames']; allowed: ['agent', 'buffer_size', "),
    ({"relabel": "sample"}, "relabel='sample' is not allowed: one of ['eager', 'lazy'] ('sample', labelling each "
                            "batch as it is sampled, is called 'lazy' now)"),
    ({"agent": {"hidden": [64, 0]}}, "agent.hidden=[64, 0] is not allowed: must be a non-empty list of hidden-layer "
                                     "widths >= 1"),
    ({"agent": {"gamma": 1.0}}, "agent.gamma=1.0 is not allowed: must be in (0, 1)"),
    # trust probe round two: infinity passed the checks written "> 0" and failed mid-run; no number may be NaN or inf
    ({"agent": {"lr": float("inf")}}, "agent.lr=inf is not allowed: must be a finite number"),
    ({"agent": {"target_entropy_weight": float("-inf")}},
     "agent.target_entropy_weight=-inf is not allowed: must be a finite number"),
    ({"reward_model": {"weight_decay": float("inf")}},
     "reward_model.weight_decay=inf is not allowed: must be a finite number"),
    ({"method": {"beta": float("inf")}}, "method.beta=inf is not allowed: must be a finite number"),
    ({"graph": {"rating_prior": float("inf")}}, "graph.rating_prior=inf is not allowed: must be a finite number"),
    ({"teacher": {"preset": "human", "timeout": float("inf")}},
     "teacher.timeout=inf is not allowed: must be a finite number"),
])
def test_training_config_errors_name_the_key(over, message):
    with pytest.raises(ValueError) as err:
        parse_config(over)
    assert message in str(err.value)


@pytest.mark.parametrize("over,message", [
    ({"budget": 0}, "budget=0 is not allowed: must be >= 1"),
    ({"num_candidates": 1}, "num_candidates=1 is not allowed: must be >= 2 (M)"),
    ({"update_every": 0}, "update_every=0 is not allowed: must be >= 1"),
    ({"update_at": [0, 5]}, "update_at=[0, 5] is not allowed: a list of query counts >= 1"),
    # trust probe case 11: it was silently ignored while update_at is a list (the default)
    ({"update_every": 5}, "update_every=5 is not allowed: it has no effect while update_at is a list ([2, 4, 6, "),
    ({"reward_model": {"num_cells": 64}}, "reward_model.num_cells=64 is not allowed"),
    ({"method": {"name": "rlhf"}}, "method.name='rlhf' is not allowed: one of ['hybrid'"),
    ({"method": {"num_members": 1}}, "method.num_members=1 is not allowed"),
    ({"teacher": {"preset": "mistake", "eps_mistake": -0.5}},
     "teacher.eps_mistake=-0.5 is not allowed: must be in [0, 1]"),
    ({"graph": {"transitive_weight": 1.5}}, "graph.transitive_weight=1.5 is not allowed"),
    ({"calibration": "platt"}, "calibration='platt' is not allowed: one of ['none', 'temperature', 'adaptive_beta']"),
    ({"pool": {"name": "atari"}},
     "pool.name='atari' is not allowed: one of ['cartpole', 'metaworld', 'navigation', 'path', 'pendulum']"),
    ({"pool": {"name": "cartpole", "bugdet": 3}},
     "unknown setting(s) ['pool.bugdet']; allowed: ['pool.behaviour', 'pool.cache_dir', "),
    ({"pool": {"name": "cartpole", "horizon": 200, "segment_length": 300}},
     "pool.segment_length=300 is not allowed: must be in [1, pool.horizon=200]"),
    ({"pool": {"name": "path", "path": "/no/such/pool"}},
     "pool.path='/no/such/pool' is not allowed: no such directory"),
    ({"pool": {"name": "metaworld", "task": "fly-v3", "horizon": 150, "segment_length": 50}}, "fly-v3"),
    ({"bugdet": 10}, "unknown setting(s) ['bugdet']; allowed: ['budget', "),
    ({"reward_model": {"layers": 3}},
     "unknown setting(s) ['reward_model.layers']; allowed: ['reward_model.batch_size', "),
    # trust probe round two: these failed only once the pool was being made ("Unknown format code 'g'"), or mid-run
    ({"pool": {"name": "cartpole", "behaviour": "graded", "max_level": "abc"}},
     "pool.max_level='abc' is not allowed: must be a number"),
    *[({"pool": {"name": "cartpole", "behaviour": "graded", "max_level": level}},
       f"pool.max_level={level} is not allowed: must be in (0, 1] (the most degraded level of the graded ladder; "
       "1: the whole ladder)") for level in (-1, 0, 5)],
    *[({"pool": {"name": "cartpole", "max_per_bin": cap}},
       f"pool.max_per_bin={cap} is not allowed: must be >= 1 (segments per tenth of the return range), or null to "
       "keep them all") for cap in (0, -3)],
    ({"pool": {"name": "metaworld", "task": "door-open-v3", "horizon": 150, "random_episodes": -1}},
     "pool.random_episodes=-1 is not allowed: must be >= 0"),
    ({"pool": {"name": "pendulum"}}, "pool.behaviour='noise_ladder' is not allowed: pool.name=pendulum is made with "
                                     "pool.behaviour=graded"),
    ({"reward_model": {"weight_decay": float("inf")}},
     "reward_model.weight_decay=inf is not allowed: must be a finite number"),
    ({"reward_model": {"lr": float("nan")}}, "reward_model.lr=nan is not allowed: must be a finite number"),
    ({"method": {"name": "hybrid_balanced", "label_weights": {"transitive": float("inf")}}},
     "method.label_weights.transitive=inf is not allowed: must be a finite number"),
    ({"graph": {"transitive_weight": float("nan")}},
     "graph.transitive_weight=nan is not allowed: must be a finite number"),
    ({"update_at": [2, float("inf")]}, "update_at[1]=inf is not allowed: must be a finite number"),
    # trust probe round two, case 6: a pool setting the pool does not read was recorded as if it had made the pool
    ({"pool": {"name": "navigation", "min_return_quantile": 0.5, "behaviour": "graded", "max_level": 0.5}},
     "pool.behaviour='graded', pool.max_level=0.5 are not allowed: pool.name='navigation' does not read them "
     "(pool.behaviour: read by pool.name cartpole, metaworld, pendulum; pool.max_level: read by pool.name cartpole, "
     "metaworld, pendulum with pool.behaviour=graded); remove them, or use a pool that reads them (the run would "
     "record a setting that changed nothing)"),
    ({"pool": {"name": "path", "path": CONF, "episodes": 32, "horizon": 150}},
     "pool.episodes=32, pool.horizon=150 are not allowed: pool.name='path' does not read them"),
    ({"pool": {"name": "cartpole", "task": "door-open-v3"}},
     "pool.task='door-open-v3' is not allowed: pool.name='cartpole' with pool.behaviour='noise_ladder' does not "
     "read it (pool.task: read by pool.name metaworld); remove it"),
    ({"pool": {"name": "cartpole", "max_level": 0.5}},
     "pool.max_level=0.5 is not allowed: pool.name='cartpole' with pool.behaviour='noise_ladder' does not read it "
     "(pool.max_level: read by pool.name cartpole, metaworld, pendulum with pool.behaviour=graded)"),
    ({"pool": {"name": "metaworld", "task": "door-open-v3", "behaviour": "graded", "random_episodes": 4}},
     "pool.random_episodes=4 is not allowed: pool.name='metaworld' with pool.behaviour='graded' does not read it "
     "(pool.random_episodes: read by pool.name metaworld with pool.behaviour=noise_ladder)"),
    ({"pool": {"name": "navigation", "path": "/data/pool"}},
     "pool.path='/data/pool' is not allowed: pool.name='navigation' does not read it (pool.path: read by pool.name "
     "path)"),
])
def test_benchmark_config_errors_name_the_key(over, message):
    with pytest.raises(ValueError) as err:
        check_benchmark_config(over)
    assert message in str(err.value)


def test_the_shipped_configs_pass_the_checks():
    with initialize_config_dir(config_dir=CONF, version_base=None):
        for graph in ("hard", "soft", "depth2", "ratings", "reask"):
            assert parse_config(compose("config", overrides=[f"graph={graph}"])).graph["transitive_weight"] > 0
            check_benchmark_config(compose("reward_benchmark", overrides=[f"graph={graph}"]))
        for pool in sorted(p.stem for p in (Path(CONF) / "pool").glob("*.yaml")):
            where = [f"pool.path={CONF}"] if pool == "path" else []  # (a directory; it is not read here)
            check_benchmark_config(compose("reward_benchmark", overrides=[f"pool={pool}", *where]))


@pytest.mark.parametrize("overrides,message", [
    (["pool=graded_cartpole", "pool.max_level=abc"], "pool.max_level='abc' is not allowed: must be a number"),
    (["pool=cartpole", "pool.max_per_bin=0"], "pool.max_per_bin=0 is not allowed: must be >= 1"),
    (["pool=navigation", "pool.min_return_quantile=0.5", "pool.behaviour=graded", "pool.max_level=0.5"],
     "pool.behaviour='graded', pool.max_level=0.5 are not allowed: pool.name='navigation' does not read them"),
    (["pool=door_open", "pool.behaviour=graded"],
     "pool.random_episodes=4 is not allowed: pool.name='metaworld' with pool.behaviour='graded' does not read it"),
    (["reward_model.weight_decay=inf"], "reward_model.weight_decay=inf is not allowed: must be a finite number"),
    (["method=hybrid_balanced", "+method.label_weights.transitive=inf"],
     "method.label_weights.transitive=inf is not allowed: must be a finite number"),
])
def test_the_benchmark_refuses_bad_pool_and_number_overrides_at_start_up(tmp_path, monkeypatch, overrides, message):
    """As typed on the command line, the benchmark job refuses them before any pool is made (trust probe round two)."""
    from pref_torchrl.evaluation import job

    with initialize_config_dir(config_dir=CONF, version_base=None):
        cfg = compose("reward_benchmark", overrides=[*overrides, f"pool.cache_dir={tmp_path / 'pools'}"])
    monkeypatch.setattr(job, "get_pool", lambda c: pytest.fail("the pool was made"))
    monkeypatch.chdir(tmp_path)  # Hydra's job directory
    with pytest.raises(ValueError) as err:
        job.main(cfg)
    assert str(err.value).startswith(message)
    assert not (tmp_path / "pools").exists() and not (tmp_path / "preferences.jsonl").exists()


# ------------------------------------------------------------------ pools the benchmark cannot use
def _pool(num_segments, constant_reward=False):
    from pref_torchrl.pools import make_navigation_pool

    pool = make_navigation_pool(num_segments=max(2, num_segments), horizon=5)[:num_segments]
    if constant_reward:
        pool["next", "reward"].fill_(0.5)
    return pool


@pytest.mark.parametrize("num_segments,eval_size,num_candidates,message", [
    (1, 100, 50, "pool p holds 1 segment; the benchmark needs at least 200 = max(2 x eval_size, eval_size + "
                 "num_candidates) for eval_size=100 and num_candidates=50 (the held-out set takes at most half of "
                 "the pool, the candidates are drawn from the rest): use a larger pool or a smaller eval_size"),
    (30, 20, 5, "pool p holds 30 segments; the benchmark needs at least 40 = max(2 x eval_size"),
    (60, 20, 50, "num_candidates=50 exceeds the 40 training segments"),
])
def test_benchmark_pool_too_small_says_so(num_segments, eval_size, num_candidates, message):
    from pref_torchrl.pools import check_benchmark_pool

    with pytest.raises(ValueError) as err:
        check_benchmark_pool(_pool(num_segments), eval_size=eval_size, num_candidates=num_candidates, name="p")
    assert message in str(err.value)


def test_benchmark_refuses_a_pool_whose_true_returns_are_constant():
    """rho against a constant is undefined: the run used to end rc 0 with final_rho NaN and no word."""
    from pref_torchrl.pools import check_benchmark_pool

    with pytest.raises(ValueError, match=r"pool p: the true returns of the 20 held-out segments are all 2.5, so "
                                         r"the rank correlation rho with them is undefined; use a pool whose true "
                                         r"reward varies between segments"):
        check_benchmark_pool(_pool(60, constant_reward=True), eval_size=20, num_candidates=10, name="p")
    train, ev = check_benchmark_pool(_pool(60), eval_size=20, num_candidates=10, name="p")
    assert len(train) == 40 and len(ev) == 20


def test_run_reward_learning_checks_the_pool_before_asking_anything():
    from pref_torchrl.trainers.reward_only import run_reward_learning

    class NoTeacher:
        def __call__(self, *args, **kwargs):
            raise AssertionError("asked a teacher before the pool was checked")

    with pytest.raises(ValueError, match="^the pool holds 1 segment; the benchmark needs at least 200"):
        run_reward_learning(_pool(1), None, None, None, NoTeacher(), eval_size=100, num_candidates=50)
    with pytest.raises(ValueError, match="^the pool: the true returns of the 20 held-out segments are all 2.5"):
        run_reward_learning(_pool(60, constant_reward=True), None, None, None, NoTeacher(), eval_size=20,
                            num_candidates=10)


@pytest.mark.parametrize("num_segments,constant,message", [
    (1, False, "holds 1 segment; the benchmark needs at least 200"),
    (60, True, "true returns of the 20 held-out segments are all 2.5"),
])
def test_the_benchmark_checks_its_pool_at_start_up(tmp_path, monkeypatch, num_segments, constant, message):
    """The benchmark job itself (in this process: Hydra's main takes a composed config) refuses the pool."""
    from pref_torchrl.evaluation import main
    from pref_torchrl.pools import save_pool

    save_pool(_pool(num_segments, constant), tmp_path / "pool", env="navigation")
    size = [] if num_segments == 1 else ["eval_size=20", "num_candidates=10"]
    with initialize_config_dir(config_dir=CONF, version_base=None):
        cfg = compose("reward_benchmark", overrides=["pool=path", f"pool.path={tmp_path / 'pool'}", *size])
    (tmp_path / "run").mkdir()
    monkeypatch.chdir(tmp_path / "run")  # Hydra's job directory
    with pytest.raises(ValueError, match=f"pool {tmp_path / 'pool'}.*{message}"):
        main(cfg)
    assert not (tmp_path / "run" / "curve.csv").exists() and not (tmp_path / "run" / "preferences.jsonl").exists()


def _rec(q, label=1.0, skipped=False):
    return {"q": q, "seg_0": 10 * q, "seg_1": 10 * q + 1, "label": None if skipped else label, "skipped": skipped}


@pytest.mark.parametrize("over, message", [
    ({"resume": "no"}, "resume='no' is not allowed: must be true or false"),
    ({"resume": 2}, "resume=2 is not allowed: must be true or false"),
    ({"progress": "maybe"}, "progress='maybe' is not allowed: must be true or false"),
    ({"stop_after_checkpoint": "x"}, "stop_after_checkpoint='x' is not allowed: must be an integer"),
    ({"stop_after_checkpoint": 0}, "stop_after_checkpoint=0 is not allowed: must be >= 1"),
    ({"feedback": {"num_candidates": 100000}},
     r"feedback.num_candidates=100000 is not allowed: must be <= min\(buffer_size, total_frames, 5000\) = 5000"),
    ({"total_frames": 4000, "feedback": {"num_candidates": 4001}},
     r"feedback.num_candidates=4001 is not allowed: must be <= min\(buffer_size, total_frames, 5000\) = 4000"),
    ({"buffer_size": 10}, "buffer_size=10 is not allowed: must be >= frames_per_batch = 200"),
    ({"total_frames": 500}, r"total_frames=500 is not allowed: must be > random_steps \+ warmup_steps = 3000"),
    ({"device": "cuda:banana"}, "device='cuda:banana' is not allowed: 'auto', 'cpu' or 'cuda\\[:N\\]'"),
])
def test_bad_run_settings_are_refused_at_start_up(over, message):
    from pref_torchrl.config import parse_config

    with pytest.raises(ValueError, match=message):
        parse_config(over)


def test_a_logger_whose_package_is_missing_is_refused_at_start_up(monkeypatch):
    """Case 12: logger=tensorboard without tensorboard fails in parse_config, naming the extra."""
    import importlib.util

    from pref_torchrl.config import parse_config

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "tensorboard" else real(name, *a))
    with pytest.raises(ValueError, match=r"logger='tensorboard' is not allowed here: it needs the tensorboard package"
                                         r".*pip install 'pref_torchrl\[tensorboard\]'"):
        parse_config({"logger": "tensorboard"})


def test_cuda_on_a_machine_without_it_is_refused_before_the_env_is_built(tmp_path, monkeypatch):
    """Case 12: device=cuda:0 without CUDA names the setting (not torch's raw error), before anything is built."""
    from pref_torchrl.trainers import pbrl

    from conftest import train_cfg

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    monkeypatch.setattr(pbrl, "make_parallel_env", lambda *a, **k: pytest.fail("the env was built"))
    with pytest.raises(ValueError, match="device='cuda:0' is not allowed: this machine has no CUDA device"):
        pbrl.train(train_cfg(tmp_path, device="cuda:0"))


def test_a_replay_log_with_a_bad_label_fails_at_start_up(tmp_path):
    """Case 12: a label of 7 in a replay log is refused by parse_config, naming the file and line."""
    from pref_torchrl.config import parse_config

    path = tmp_path / "preferences.jsonl"
    path.write_text(json.dumps(_rec(1)) + "\n" + json.dumps({**_rec(2), "label": 7}) + "\n")
    with pytest.raises(ValueError, match="preferences.jsonl, line 2: 'label'=7 is not allowed"):
        parse_config({"teacher": {"preset": "replay", "path": str(path)}})


@pytest.mark.parametrize("key", ["skip_done", "save_model"])
def test_benchmark_booleans_must_be_booleans(key):
    from pref_torchrl.config import check_benchmark_config

    with pytest.raises(ValueError, match=f"{key}='maybe' is not allowed: must be true or false"):
        check_benchmark_config({key: "maybe"})
