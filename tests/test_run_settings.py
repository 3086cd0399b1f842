"""Comparing run settings (pref_torchrl.run_settings): which settings change results, the settings added
after runs were recorded, what differs between two configs, and what a results table compares runs by."""
from __future__ import annotations

import subprocess
import sys
from dataclasses import asdict

from pref_torchrl.run_settings import (
    NOT_RESULT_SETTINGS,
    comparison_settings,
    differences,
    result_settings,
    settings_diff,
)


def test_the_module_imports_nothing_of_the_package():
    """It sits at the bottom of the layers: the preference log (teachers) and the configs both read it."""
    code = ("import sys, pref_torchrl.run_settings as r; "
            "print(sorted(m for m in sys.modules if m.startswith('pref_torchrl.') and m != r.__name__))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


def test_settings_that_do_not_change_results_are_left_out_of_the_comparison():
    old = {"seed": 0, "logger": "csv", "run_dir": "a", "teacher": {"preset": "human", "port": 1, "timeout": 5}}
    new = {"seed": 0, "logger": "", "run_dir": "b", "teacher": {"preset": "human", "port": 2}}
    assert settings_diff(old, new) == []
    assert differences(old, new)  # the plain diff sees them
    assert settings_diff(old, {**new, "seed": 1}) == ["seed: 0 -> 1"]
    assert "teacher.port" in NOT_RESULT_SETTINGS and "seed" not in NOT_RESULT_SETTINGS


def test_a_train_configs_fingerprint_is_its_result_settings():
    from pref_torchrl.config import parse_config

    c = parse_config({"teacher": {"preset": "human", "port": 0}, "logger": "csv"})
    assert c.fingerprint() == result_settings(asdict(c))
    assert "logger" not in c.fingerprint() and "port" not in c.fingerprint()["teacher"]


def test_a_tables_runs_compare_by_their_result_settings_and_their_pool():
    run = {"config": {"seed": 3, "budget": 10, "method": {"name": "hybrid"}, "pool": {"cache_dir": "/x"}},
           "pool": "/root/.cache/pools/cartpole-e64-p3", "pool_returns_hist": [3.0, 0.0, 5.0]}
    assert comparison_settings(run) == {"budget": 10, "pool": "cartpole-e64-p3 (true-return histogram 3 0 5)"}
    moved = {**run, "config": {**run["config"], "seed": 4, "pool": {"cache_dir": "/y"}},
             "pool": "/elsewhere/cartpole-e64-p3"}
    assert comparison_settings(moved) == comparison_settings(run)  # another seed and cache, the same pool
    assert comparison_settings({"teacher": "oracle"}) == {"teacher.preset": "oracle"}  # no config recorded


def test_the_online_settings_of_issue_23_compare_old_runs_as_they_ran():
    """An online run recorded before eval.episodes, feedback.recent_episodes and agent.recent_share existed
    evaluated one episode, drew candidates from the whole buffer and sampled uniform SAC batches."""
    old = {"eval": {"every": 1000}, "feedback": {"budget": 100}, "agent": {"lr": 3e-4}}
    assert settings_diff(old, {"eval": {"every": 1000, "episodes": 1}, "feedback": {"budget": 100,
                                "recent_episodes": None}, "agent": {"lr": 3e-4, "recent_share": 0.0}}) == []
    assert settings_diff(old, {"eval": {"every": 1000, "episodes": 5}, "feedback": {"budget": 100,
                                "recent_episodes": 10}, "agent": {"lr": 3e-4, "recent_share": 0.5}}) == [
        "agent.recent_share: 0.0 -> 0.5", "eval.episodes: 1 -> 5", "feedback.recent_episodes: None -> 10"]
    # the held-out set came from 12 episodes before eval.heldout_episodes named it
    assert settings_diff(old, {**old, "eval": {"every": 1000, "episodes": 1, "heldout_episodes": 12}}) == []
    assert settings_diff(old, {**old, "eval": {"every": 1000, "episodes": 1, "heldout_episodes": 6}}) == [
        "eval.heldout_episodes: 12 -> 6"]


def test_heldout_segments_compare_as_the_size_of_the_set_they_give():
    """Runs recorded with the earlier default (200 held-out segments, where 12 episodes of 200 steps give 48)
    compare equal to runs of today's default (None: all 48): the same held-out set; a count below 48 is another."""
    old = {"env": {"name": "cartpole", "horizon": 200}, "feedback": {"segment_length": 50},
           "eval": {"heldout_segments": 200}}  # no heldout_episodes: recorded before it was a setting (12)
    new = {**old, "eval": {"heldout_segments": None, "heldout_episodes": 12}}
    assert result_settings(old)["eval"] == {"heldout_segments": 48, "heldout_episodes": 12, "episodes": 1}
    assert settings_diff(old, new) == []
    assert settings_diff(old, {**old, "eval": {"heldout_segments": 20}}) == ["eval.heldout_segments: 48 -> 20"]
    drawer = {"env": {"name": "metaworld", "max_episode_steps": 150}, "feedback": {"segment_length": 50},
              "eval": {"heldout_segments": 200, "heldout_episodes": 12}}
    assert result_settings(drawer)["eval"]["heldout_segments"] == 36
    reach = {"env": {"name": "metaworld", "max_episode_steps": 500}, "feedback": {"segment_length": 50},
             "eval": {"heldout_segments": 200, "heldout_episodes": 12}}  # 500-step episodes give 120 segments
    assert settings_diff(reach, {**reach, "eval": {"heldout_segments": None, "heldout_episodes": 12}}) == []
    assert result_settings(reach)["eval"]["heldout_segments"] == 120
