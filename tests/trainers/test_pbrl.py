"""The three-phase trainer end to end (tiny budgets), config validation, resume equivalence."""
from __future__ import annotations

import contextlib
import json

import pytest
import torch

from pref_torchrl.config import parse_config
from pref_torchrl.trainers.checkpoint import load_checkpoint
from pref_torchrl.trainers.pbrl import make_run, train

from conftest import train_cfg


def test_cartpole_end_to_end_smoke(tmp_path):
    summary = train(train_cfg(tmp_path))
    assert summary["frames"] == 800 and summary["queries"] == 12
    assert summary["human"] + summary["skipped"] + summary["duplicates"] + summary["contradictions"] >= 1
    for name in ("summary.json", "history.csv", "learning_curve.png", "checkpoint.pt"):
        assert (tmp_path / name).exists(), name
    assert json.loads((tmp_path / "summary.json").read_text())["queries"] == 12
    assert -1.0 <= summary["final_rho"] <= 1.0


def test_resume_reaches_the_same_graph(tmp_path):
    full = train(train_cfg(tmp_path / "full"))
    part = train(train_cfg(tmp_path / "part", stop_after_checkpoint=2))
    assert part["queries"] < full["queries"]
    resumed = train(train_cfg(tmp_path / "part", resume=True))
    ckpt_a = load_checkpoint(tmp_path / "full" / "checkpoint.pt")
    ckpt_b = load_checkpoint(tmp_path / "part" / "checkpoint.pt")
    a, b = ckpt_a["collector"]["graph"], ckpt_b["collector"]["graph"]
    assert a["direct"] == b["direct"] and a["equal"] == b["equal"]
    for key in ("queries", "human", "auto", "transitive", "frames", "auto_precision"):
        assert resumed[key] == full[key], key
    # the step ids went on from the checkpoint (the segment ids agree), and so did the auto-label checks
    assert ckpt_a["step_ids"] == ckpt_b["step_ids"] == {"next_id": full["frames"]}
    assert ckpt_a["ground_truth"] == ckpt_b["ground_truth"] and ckpt_a["ground_truth"]["checked"] > 0
    assert "auto_checked" not in ckpt_a["collector"]["counters"]
    assert resumed["final_rho"] == pytest.approx(full["final_rho"], abs=1e-5)
    assert resumed["final_true_return"] == full["final_true_return"]
    # the wall time counts both sittings: the checkpoint kept the first one's (the summary rounds to 0.1 s, the
    # checkpoint does not: compare at the summary's precision, as rounding keeps the order)
    assert resumed["wall_time_s"] >= round(ckpt_b["state"]["wall_time_s"], 1) > part["wall_time_s"] > 0
    # a sweep's resume=true over the finished run runs nothing and keeps its summary, wall time included (not
    # the reload's few seconds); without its summary, the checkpoint's wall time is the run's
    written = (tmp_path / "part" / "summary.json").read_text()
    train(train_cfg(tmp_path / "part", resume=True))
    assert (tmp_path / "part" / "summary.json").read_text() == written
    (tmp_path / "part" / "summary.json").unlink()
    again = train(train_cfg(tmp_path / "part", resume=True))
    assert again["wall_time_s"] == round(ckpt_b["state"]["wall_time_s"], 1)


def test_resume_refuses_a_checkpoint_of_other_settings(tmp_path):
    train(train_cfg(tmp_path, stop_after_checkpoint=1))
    with pytest.raises(ValueError, match="method"):
        train(train_cfg(tmp_path, resume=True, method={"name": "seqrank_root"}))


@pytest.mark.parametrize("over,key", [
    ({"method": {"num_members": 1}}, "method.num_members"),
    ({"method": {"beta": 0.0}}, "method.beta"),
    ({"method": {"epsilon": 1.5}}, "method.epsilon"),
    ({"method": {"name": "rlhf"}}, "method.name"),
    ({"feedback": {"budget": 0}}, "feedback.budget"),
    ({"feedback": {"segment_length": 500}}, "feedback.segment_length"),
    ({"feedback": {"segment_length": 0}}, "feedback.segment_length"),
    ({"feedback": {"calibration": "platt"}}, "feedback.calibration"),
    ({"teacher": {"preset": "expert"}}, "teacher.preset"),
    ({"teacher": {"preset": "oracle", "eps_mistake": 2.0}}, "eps_mistake"),
    ({"env": {"name": "atari"}}, "env cfg key 'name'"),
    ({"feedback": {"bugdet": 10}}, "feedback.bugdet"),
    ({"totl_frames": 10}, "totl_frames"),
    ({"relabel": "sample"}, "relabel"),  # its name is lazy now
    ({"agent": {"gamma": 1.0}}, "agent.gamma"),
    ({"frames_per_batch": 150}, "frames_per_batch"),
    ({"method": {"reset_every": -1}}, "method.reset_every"),
])
def test_bad_config_is_rejected_before_any_work(over, key, tmp_path):
    with pytest.raises(ValueError, match=key.replace(".", r"\.")):
        parse_config(train_cfg(tmp_path, **over))


def test_metaworld_smoke(tmp_path):
    cfg = train_cfg(tmp_path, env={"name": "metaworld", "task": "door-open-v3", "max_episode_steps": 100},
               total_frames=400, eval={"every": 400, "heldout_segments": 10}, feedback={"budget": 6})
    cfg["env"] = {"name": "metaworld", "task": "door-open-v3", "max_episode_steps": 100}
    summary = train(cfg)
    assert summary["queries"] == 6 and summary["frames"] == 400
    assert 0.0 <= summary["success"] <= 1.0


def test_metaworld_defaults_parse_with_one_episode_per_batch():
    c = parse_config({"env": {"name": "metaworld", "task": "drawer-open"}})
    assert c.env["task"] == "drawer-open-v3" and c.frames_per_batch == 500 == c.episode_length


@pytest.mark.parametrize("name", ["surf", "reed"])
def test_methods_that_learn_from_unlabelled_segments_run_online(name, tmp_path):
    """SURF's pseudo-labels and REED's encoder learn from the replay buffer's segments each session draws."""
    summary = train(train_cfg(tmp_path, method={"name": name}))
    assert summary["queries"] == 12 and -1.0 <= summary["final_rho"] <= 1.0
    ckpt = load_checkpoint(tmp_path / "checkpoint.pt")
    if name == "reed":  # the encoder was pretrained, and its optimizer's state is in the checkpoint
        assert ckpt["reward_trainer"]["representation"]["total_steps"] > 0


@pytest.mark.parametrize("name", ["surf", "reed"])
def test_a_resumed_run_of_a_method_that_learns_from_unlabelled_segments_matches_the_uninterrupted_one(name, tmp_path):
    """The segments SURF and REED learn from are in the checkpoint: a resumed run's next update learns from
    what the uninterrupted run's does, so both end with the same model."""
    full = train(train_cfg(tmp_path / "full", method={"name": name}))
    train(train_cfg(tmp_path / "part", method={"name": name}, stop_after_checkpoint=1))
    held = load_checkpoint(tmp_path / "part" / "checkpoint.pt")["reward_trainer"]["unlabelled"]
    assert held.batch_size[0] > 0
    resumed = train(train_cfg(tmp_path / "part", method={"name": name}, resume=True))
    for key in ("queries", "human", "frames"):
        assert resumed[key] == full[key], key
    assert resumed["final_rho"] == pytest.approx(full["final_rho"], abs=1e-5)


@pytest.mark.parametrize("name", ["surf", "reed"])
def test_the_online_run_builds_its_method_once(name, tmp_path):
    """The reward trainer's model parts are the very objects of the method the collector runs: one build,
    no second copy of SURF's pseudo-labeller or REED's encoder that nothing uses."""
    c = parse_config(train_cfg(tmp_path, method={"name": name}))
    with contextlib.ExitStack() as cleanup:
        run = make_run(c, torch.device("cpu"), cleanup)
        method, trainer = run.prefs.method, run.reward_trainer
        parts = ("semi_supervised", "augmentation") if name == "surf" else ("representation",)
        for part in parts:
            assert getattr(method, part) is not None and getattr(trainer, part) is getattr(method, part)
