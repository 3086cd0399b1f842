"""Presets reproduce the anchors' settings (../shared/reference/anchors.md) by config alone."""
from __future__ import annotations

from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

from pref_torchrl.config import HUMAN_TEACHERS, METHODS, build_method, make_method, parse_config
from pref_torchrl.config.methods import BOUNDS
from pref_torchrl.teachers import TEACHER_PRESETS

CONF = str(Path(__file__).parents[2] / "conf")


def _cfg(*overrides):
    with initialize_config_dir(config_dir=CONF, version_base=None):
        return parse_config(compose(config_name="config", overrides=list(overrides)))


def test_pebble_preset_matches_bpref_metaworld():
    c = _cfg("preset=pebble_button_press_10k")
    assert c.env["task"] == "button-press-v3" and c.total_frames == 1_000_000
    assert c.method["name"] == "pebble_disagreement" and c.method["num_members"] == 3 and c.method["oversample"] == 10
    assert c.feedback["budget"] == 10_000 and c.feedback["query_every"] == 5_000
    assert c.feedback["queries_per_session"] == 100 and c.feedback["segment_length"] == 50
    assert c.random_steps == 1_000 and c.warmup_steps == 9_000 and c.entropy["k"] == 5
    assert c.relabel == "eager" and c.reward_model["target_accuracy"] == 0.97
    m = build_method(c.method, c.seed)
    assert not m.include_transitive and m.acquisition.oversample == 10 and m.acquisition.num_queries == 100


def test_presets_compose_with_other_groups_and_overrides():
    c = _cfg("preset=pebble_button_press_10k", "teacher=mistake", "feedback.budget=20000", "seed=4")
    assert c.teacher["preset"] == "mistake" and c.feedback["budget"] == 20_000 and c.seed == 4
    s = _cfg("preset=seqrank_root_door_open_10k")
    assert s.env["task"] == "door-open-v3" and s.method["name"] == "seqrank_root" and s.feedback["budget"] == 10_000
    surf = _cfg("preset=surf_threshold")
    assert surf.method["name"] == "threshold" and surf.method["gamma"] == pytest.approx(2.944)
    t = _cfg("preset=thesis_cartpole")
    assert (t.method["name"], t.method["num_members"], t.method["beta"], t.method["epsilon"],
            t.method["reset_every"], t.feedback["num_candidates"]) == ("hybrid", 5, 3.0, 0.1, 50, 50)


def test_every_method_and_teacher_has_a_config_and_runs_by_name():
    method_files = {p.stem for p in (Path(CONF) / "method").glob("*.yaml")}
    assert method_files == set(METHODS) | set(BOUNDS)
    assert {p.stem for p in (Path(CONF) / "teacher").glob("*.yaml")} == set(TEACHER_PRESETS) | set(HUMAN_TEACHERS)
    assert _cfg("teacher=human").teacher == {"preset": "human", **HUMAN_TEACHERS["human"]}
    for name in METHODS:
        c = _cfg(f"method={name}")
        assert c.method["name"] == name
        m = build_method(c.method, c.seed)  # what the trainer builds from the composed group
        assert m.name == name and type(m.acquisition) is type(make_method(name).acquisition)
    # the fair protocol: every method's reward model has the same K (B-Pref's K=3 is in its presets)
    assert {_cfg(f"method={name}").method["num_members"] for name in METHODS + BOUNDS} == {5}
    # the online bounds compose by name too, and say what their agent learns from
    assert [build_method(_cfg(f"method={name}").method).agent_reward for name in BOUNDS] == ["env", "untrained"]
    assert {make_method(name).agent_reward for name in METHODS} == {"learned"}


def test_unknown_preset_is_refused_by_name():
    with pytest.raises(Exception, match="preset"):
        _cfg("preset=pebble_atari")
