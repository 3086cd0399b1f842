"""The online scale's parts: the bounds, Pendulum, the evaluation over episodes, QPA's two options."""
from __future__ import annotations

from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

from pref_torchrl.collectors import BufferSegmentSampler
from pref_torchrl.config import BenchmarkConfig, TrainConfig, parse_config
from pref_torchrl.envs import make_env
from pref_torchrl.pools import true_returns
from pref_torchrl.reward import RewardEnsemble
from pref_torchrl.trainers import pbrl
from pref_torchrl.trainers.heldout import make_heldout_segments
from pref_torchrl.trainers.pbrl import evaluate_policy, recent_indices, sample_sac_batch, train

CONF = str(Path(__file__).parents[2] / "conf")


def _tiny(tmp_path, **over):
    cfg = {"run_dir": str(tmp_path), "progress": False, "logger": "", "device": "cpu",
           "env": {"name": "cartpole", "horizon": 20}, "total_frames": 200, "random_steps": 40, "warmup_steps": 40,
           "buffer_size": 1000, "agent": {"hidden": [8], "batch_size": 16, "utd_ratio": 0.25},
           "reward_model": {"max_steps": 3, "batch_size": 16, "num_cells": [8]},
           "feedback": {"budget": 4, "query_every": 40, "queries_per_session": 2, "segment_length": 5,
                        "num_candidates": 6},
           "entropy": {"reference_size": 100}, "eval": {"every": 100, "heldout_segments": 10, "episodes": 2},
           "method": {"name": "pebble_uniform", "num_members": 2}}
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(cfg.get(key), dict):
            cfg[key] = {**cfg[key], **value}
        else:
            cfg[key] = value
    return cfg


def _record_reward_keys(monkeypatch) -> list[str]:
    keys: list[str] = []
    make_loss = pbrl.make_loss

    def spy(*args, reward_key, **kwargs):
        keys.append(reward_key)
        return make_loss(*args, reward_key=reward_key, **kwargs)

    monkeypatch.setattr(pbrl, "make_loss", spy)
    return keys


def test_true_reward_trains_sac_on_the_env_reward_and_asks_nothing(tmp_path, monkeypatch):
    keys = _record_reward_keys(monkeypatch)
    summary = train(_tiny(tmp_path, method={"name": "true_reward", "num_members": 2}))
    assert keys == ["intrinsic_reward", "reward"]  # the warm-up's entropy, then ("next", "reward")
    assert summary["method"] == "true_reward" and summary["queries"] == 0 and summary["human"] == 0
    assert not (tmp_path / "preferences.jsonl").exists() or not (tmp_path / "preferences.jsonl").read_text().strip()
    history = (tmp_path / "history.csv").read_text().splitlines()
    assert "true_return_std" in history[0] and len(history) == 3  # evaluations at 100 and 200 frames


def test_the_held_out_set_comes_from_eval_heldout_episodes_and_says_when_it_is_short(tmp_path, monkeypatch, caplog):
    sizes = []
    make = pbrl.make_heldout_segments

    def spy(*args, **kwargs):
        segments = make(*args, **kwargs)
        sizes.append((kwargs["episodes"], segments.batch_size[0]))
        return segments

    monkeypatch.setattr(pbrl, "make_heldout_segments", spy)
    with caplog.at_level("INFO", logger="pref_torchrl.trainers.pbrl"):
        train(_tiny(tmp_path / "two", method={"name": "true_reward", "num_members": 2},
                    eval={"heldout_episodes": 2}))
    # two episodes of at most 20 steps cut into 5-step segments: at most 8 of the 10 asked for, and the log says so
    assert sizes[0][0] == 2 and sizes[0][1] <= 8
    assert f"the held-out set holds {sizes[0][1]} segments (eval.heldout_segments=10)" in caplog.text
    caplog.clear()
    with caplog.at_level("INFO", logger="pref_torchrl.trainers.pbrl"):
        train(_tiny(tmp_path / "twelve", method={"name": "true_reward", "num_members": 2}))
    assert sizes[1] == (12, 10)  # the default 12 episodes give more than 10: a spread subset of 10
    assert "the held-out set holds" not in caplog.text  # captured as above: the first run's line was


def test_no_feedback_trains_on_the_frozen_untrained_ensemble(tmp_path, monkeypatch):
    keys = _record_reward_keys(monkeypatch)
    updates = []
    monkeypatch.setattr(pbrl, "_sac_update", lambda *a, **k: updates.append(1) or {})
    summary = train(_tiny(tmp_path, method={"name": "no_feedback", "num_members": 2}))
    assert keys == ["intrinsic_reward", "pref_reward"] and summary["queries"] == 0
    # SAC trains after the warm-up although no ensemble update ever happens: (200 - 40) frames x 0.25
    assert len(updates) == 40
    ensemble = torch.load(tmp_path / "checkpoint.pt", weights_only=True)["ensemble"]
    fresh = RewardEnsemble(4, 2, num_members=2, num_cells=[8], num_actions=2, seed=0).state_dict()
    members = [k for k in fresh if "params_td" in k]  # the members' weights (the rest: vmap's unused template)
    assert len(members) == 4 and all(torch.equal(ensemble[k], fresh[k]) for k in members)


def test_a_pbrl_method_still_waits_for_its_first_reward_update(tmp_path, monkeypatch):
    updates = []
    monkeypatch.setattr(pbrl, "_sac_update", lambda *a, **k: updates.append(1) or {})
    summary = train(_tiny(tmp_path))
    assert summary["queries"] == 4
    # the first session comes at frame 100 (> random + warm-up), SAC on pref_reward from then on
    assert len(updates) == (80 - 40) // 4 + (200 - 80) // 4


def test_the_reward_benchmark_refuses_the_bounds():
    for name in ("true_reward", "no_feedback"):
        with pytest.raises(ValueError, match=rf"method.name='{name}' is not allowed: a method that learns a reward"):
            BenchmarkConfig.from_dict({"method": {"name": name}})


def test_pendulum_is_an_env_of_the_trainer_with_spread_held_out_segments():
    env = make_env({"name": "pendulum", "horizon": 30}, seed=0)
    td = env.rollout(50)
    assert td.batch_size == (30,) and td["action"].shape == (30, 1) and bool(td["next", "truncated"][-1])
    assert float(env.action_spec.space.high) == 2.0
    segs = make_heldout_segments(make_env({"name": "pendulum"}, seed=0), "pendulum", num_segments=40,
                                 segment_length=50, episodes=6, seed=0)
    returns = true_returns(segs)
    # the noise-free swing-up balances near the top (a 50-step segment scores near 0); random torques
    # leave it hanging (about -9 per step at the bottom)
    assert returns.max() > -5 and returns.min() < -300
    config = parse_config(_compose("preset=pendulum_online", "method=pebble_disagreement"))
    assert config.env == {"name": "pendulum", "horizon": 200} and config.eval["episodes"] == 5


def _compose(*overrides):
    with initialize_config_dir(config_dir=CONF, version_base=None):
        return compose(config_name="config", overrides=list(overrides))


def test_an_evaluation_is_the_mean_over_its_seeded_episodes():
    env = make_env({"name": "cartpole", "horizon": 200}, seed=0)
    left = TensorDictModule(lambda obs: torch.nn.functional.one_hot(torch.zeros(obs.shape[:-1], dtype=torch.long), 2),
                            in_keys=["observation"], out_keys=["action"])
    returns, successes = evaluate_policy(env, left, episodes=4, max_steps=200, seed=7)
    env.set_seed(7)
    by_hand = [env.rollout(200, left, break_when_any_done=True)["next", "reward"].sum().item() for _ in range(4)]
    assert returns == by_hand and successes == []
    assert len(set(returns)) > 1  # four start states, not one evaluated four times
    assert evaluate_policy(env, left, episodes=4, max_steps=200, seed=7)[0] == returns  # reproducible


def _buffer(frames: int, capacity: int, episode: int, batch_size: int = 8) -> TensorDictReplayBuffer:
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(capacity), batch_size=batch_size)
    ids = torch.arange(frames)
    rb.extend(TensorDict({"observation": ids.float().unsqueeze(-1), "step_id": ids,
                          ("collector", "traj_ids"): ids // episode}, [frames]))
    return rb


def test_policy_aligned_candidates_come_from_the_last_episodes_only():
    rb = _buffer(frames=150, capacity=100, episode=10)  # the ring has overwritten frames 0-49
    torch.manual_seed(0)
    recent = BufferSegmentSampler(rb.storage, segment_length=5, num_segments=200, recent_frames=30).sample()
    ids = recent["step_id"]
    assert ids.min() >= 120 and ids.max() <= 149 and ids.min() < 125  # the last 3 episodes, all of them drawn
    assert bool((ids[:, 1:] - ids[:, :-1] == 1).all())  # each segment inside one episode, in order
    assert bool((recent["segment_id"][:, 0] // 10 == (ids[:, -1]) // 10).all())
    whole = BufferSegmentSampler(rb.storage, segment_length=5, num_segments=200).sample()["step_id"]
    assert whole.min() < 70  # without the option: anywhere in the buffer
    with pytest.raises(ValueError, match="recent_frames must be >= segment_length=5"):
        BufferSegmentSampler(rb.storage, segment_length=5, recent_frames=4)


def test_hybrid_experience_replay_draws_its_share_from_the_recent_frames():
    rb = _buffer(frames=130, capacity=100, episode=10, batch_size=64)
    recent = recent_indices(frames=130, window=20, capacity=100)
    assert recent.tolist() == list(range(10, 30))  # frames 110-129 sit at positions 10-29
    torch.manual_seed(0)
    batch = sample_sac_batch(rb, 64, recent_share=0.25, recent=recent)
    steps = batch["step_id"]
    assert batch.batch_size == (64,) and bool((steps[-16:] >= 110).all())
    assert (steps[:48] < 110).sum() > 30  # the rest uniform over the 100 stored frames
    assert sample_sac_batch(rb, 64).batch_size == (64,)  # no share: the buffer's own sampler


def test_qpa_settings_compose_and_are_checked():
    c = parse_config(_compose("preset=[cartpole_online,qpa]", "method=pebble_disagreement"))
    assert (c.feedback["recent_episodes"], c.agent.recent_share, c.total_frames) == (10, 0.5, 15000)
    with pytest.raises(ValueError, match=r"agent.recent_share=0.5 is not allowed: needs feedback.recent_episodes"):
        TrainConfig.from_dict({"agent": {"recent_share": 0.5}})
    with pytest.raises(ValueError, match=r"agent.recent_share=1 is not allowed: must be in \[0, 1\)"):
        TrainConfig.from_dict({"agent": {"recent_share": 1}, "feedback": {"recent_episodes": 10}})
    with pytest.raises(ValueError, match=r"feedback.recent_episodes=0 is not allowed: must be >= 1"):
        TrainConfig.from_dict({"feedback": {"recent_episodes": 0}})
    with pytest.raises(ValueError, match=r"eval.episodes=0 is not allowed"):
        TrainConfig.from_dict({"eval": {"episodes": 0}})
    with pytest.raises(ValueError, match=r"eval.heldout_episodes=0 is not allowed: must be >= 1"):
        TrainConfig.from_dict({"eval": {"heldout_episodes": 0}})
    with pytest.raises(ValueError, match=r"teacher.preset='human' is not allowed: the web labeler draws cartpole"):
        TrainConfig.from_dict({"env": {"name": "pendulum"}, "teacher": {"preset": "human"}})


@pytest.mark.parametrize("method", ["pebble_uniform", "hybrid"])  # pairs, and the graph's challengers
def test_policy_aligned_queries_run_in_the_trainer(tmp_path, monkeypatch, method):
    drawn = []  # (the lowest step id of a session's candidates, frames written before it)
    sample = BufferSegmentSampler.sample
    monkeypatch.setattr(BufferSegmentSampler, "sample",
                        lambda self: drawn.append((int((segs := sample(self))["step_id"].min()), len(self.storage)))
                        or segs)
    summary = train(_tiny(tmp_path, feedback={"recent_episodes": 2}, agent={"recent_share": 0.5},
                          method={"name": method, "num_members": 2}))
    assert summary["queries"] == 4 and len(drawn) >= 2
    assert all(low >= written - 40 for low, written in drawn)  # the last 2 episodes of 20 steps


@pytest.mark.slow
def test_a_compiled_sac_loss_trains_like_the_eager_one(tmp_path):
    """agent.compile: the same losses as the eager module to float precision (discrete and continuous SAC),
    and a run trains with it."""
    from pref_torchrl.config import AgentConfig
    from pref_torchrl.envs import env_dims
    from pref_torchrl.trainers.agent import make_agent, make_loss, make_qvalue
    from pref_torchrl.trainers.throughput import _random_transitions

    for env_cfg in ({"name": "cartpole", "horizon": 20}, {"name": "pendulum", "horizon": 20}):
        env = make_env(env_cfg)
        dims = env_dims(env)
        cfg = AgentConfig(hidden=(8,))
        torch.manual_seed(0)
        loss, _ = make_loss(cfg, make_agent(cfg, env.action_spec, dims), make_qvalue(cfg, dims), dims,
                            reward_key="reward")
        batch = _random_transitions(32, dims["observation_dim"], env.action_spec)
        torch.manual_seed(1)
        eager = loss(batch.clone())
        for update in ("torchrl", "plain"):  # TorchRL's module, and the PlainSACLoss agent.update=plain computes
            torch.manual_seed(1)
            # continuous SAC samples actions: inductor's own RNG would draw other ones, so compare with eager's
            with torch._inductor.config.patch(fallback_random=True):
                compiled = pbrl._compiler(True, update)(loss)(batch.clone())
            for key in ("loss_actor", "loss_qvalue", "loss_alpha"):
                assert torch.allclose(eager[key], compiled[key], rtol=1e-4, atol=1e-5), (env_cfg["name"], update, key)
    summary = train(_tiny(tmp_path, agent={"compile": True}))
    assert summary["queries"] == 4 and summary["config"]["agent"]["compile"] is True
