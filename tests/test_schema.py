"""One config schema: each default written once (in pref_torchrl.config.schema), Hydra composing it from the
ConfigStore."""
from __future__ import annotations

import pickle
import subprocess
import sys
from dataclasses import fields
from pathlib import Path

import pytest
import yaml
from hydra import compose, initialize_config_dir
from hydra.core.config_store import ConfigStore
from hydra.errors import ConfigCompositionException
from omegaconf import OmegaConf

from pref_torchrl.config import check_benchmark_config, parse_config, schema
from pref_torchrl.config.schema import (
    AgentConfig,
    BenchmarkConfig,
    GraphConfig,
    RewardModelConfig,
    TrainConfig,
    defaults_of,
)

CONF = Path(__file__).resolve().parents[1] / "conf"


def _compose(name, *overrides):
    with initialize_config_dir(config_dir=str(CONF), version_base=None):
        return compose(name, overrides=list(overrides))


def _open_groups(cls):
    return {f.name for f in fields(cls) if f.metadata.get("open")}


# ------------------------------------------------------------------ each default is written once


@pytest.mark.parametrize("name", ["config.yaml", "reward_benchmark.yaml", "agent/sac.yaml", "graph/hard.yaml"])
def test_the_base_yaml_files_hold_no_setting(name):
    """The values are the dataclasses'; these files keep the defaults list, the hydra section and comments."""
    data = yaml.safe_load((CONF / name).read_text()) or {}
    assert set(data) <= {"defaults", "hydra"}, \
        f"conf/{name} repeats settings of pref_torchrl.config.schema: {set(data)}"


def test_the_graph_options_hold_only_what_differs_from_the_schema():
    defaults = defaults_of(GraphConfig)
    for path in sorted((CONF / "graph").glob("*.yaml")):
        data = yaml.safe_load(path.read_text()) or {}
        assert set(data) <= set(defaults), path
        repeated = {k for k, v in data.items() if defaults[k] == v}
        assert not repeated, f"{path.name} repeats the default of {sorted(repeated)}"


@pytest.mark.parametrize("name,cls", [("config", TrainConfig), ("reward_benchmark", BenchmarkConfig)])
def test_the_composed_config_is_the_dataclass_defaults(name, cls):
    composed = OmegaConf.to_container(_compose(name), resolve=True)
    defaults = defaults_of(cls)
    own = set(defaults) - _open_groups(cls)  # env, method, teacher, pool come from their conf/<group>/ files
    assert {k: composed[k] for k in own} == {k: defaults[k] for k in own}
    assert set(composed) == set(defaults)


def test_a_dict_config_and_the_composed_one_agree():
    """The defaults of parse_config({...}) are Hydra's: the method, env and teacher groups' too."""
    composed = parse_config(_compose("config")).fingerprint()
    given = parse_config({}).fingerprint()
    assert composed == given
    bench = check_benchmark_config(_compose("reward_benchmark", "pool=navigation"))
    plain = check_benchmark_config({})
    assert {k: v for k, v in bench.items() if k != "pool"} == {k: v for k, v in plain.items() if k != "pool"}


@pytest.mark.parametrize("preset", ["oracle", "mistake", "thesis", "stoc"])
def test_a_teacher_preset_given_as_a_dict_answers_as_on_the_command_line(preset):
    """conf/teacher/<preset>.yaml's knobs (ties: equal) complete a preset named in a dict."""
    composed = parse_config(_compose("config", f"teacher={preset}")).teacher
    assert parse_config({"teacher": {"preset": preset}}).teacher == composed and composed["ties"] == "equal"
    assert parse_config({"teacher": {"preset": preset, "ties": "first"}}).teacher["ties"] == "first"


def test_both_entry_points_train_the_reward_model_under_one_protocol():
    """The trainer's reward-model defaults are the benchmark's fair protocol (3 x 64, 1e-3, exactly
    100 steps per update, no early stop); the anchors' presets keep PEBBLE's early stop and network."""
    bench, train = BenchmarkConfig.from_dict({}), TrainConfig.from_dict({})
    assert (bench.reward_model.lr, bench.reward_model.max_steps, bench.reward_model.target_accuracy,
            bench.reward_model.num_cells, bench.reward_model.batch_size) == (1e-3, 100, None, [64, 64, 64], 512)
    assert train.reward_model == bench.reward_model == RewardModelConfig()
    for preset in ("pebble_button_press_10k", "metaworld_1m", "thesis_cartpole", "surf_threshold"):
        rm = parse_config(_compose("config", f"preset={preset}")).reward_model
        assert (rm.lr, rm.max_steps, rm.target_accuracy, rm.num_cells) == (3e-4, 300, 0.97, [256, 256, 256]), preset
    assert bench.update_at[:3] == [2, 4, 6] and bench.update_at[-1] == 100
    bench.reward_model.num_cells.append(8)  # a default list is each instance's own
    assert BenchmarkConfig.from_dict({}).reward_model.num_cells == [64, 64, 64]


# ------------------------------------------------------------------ the ConfigStore


@pytest.mark.parametrize("name,schema_name,node,group_node", [
    ("config", "train_schema", schema.TrainNode, ("feedback", "FeedbackNode")),
    ("reward_benchmark", "benchmark_schema", schema.BenchmarkNode, ("reward_model", "BenchmarkRewardModelNode")),
])
def test_both_configs_come_from_the_config_store(name, schema_name, node, group_node):
    stored = ConfigStore.instance().load(f"{schema_name}.yaml")
    assert OmegaConf.get_type(stored.node) is node
    cfg = _compose(name)
    assert OmegaConf.get_type(cfg) is node
    assert OmegaConf.get_type(cfg[group_node[0]]).__name__ == group_node[1]
    assert yaml.safe_load((CONF / f"{name}.yaml").read_text())["defaults"][0] == schema_name
    assert pickle.loads(pickle.dumps(cfg)) == cfg  # as Hydra's submitit launcher sends it


def test_hydra_refuses_a_key_that_is_not_in_the_schema():
    with pytest.raises(ConfigCompositionException) as err:
        _compose("config", "feedback.bugdet=10")
    assert "Could not override 'feedback.bugdet'" in str(err.value)
    assert "Key 'bugdet' not in 'FeedbackNode'" in str(err.value.__cause__)
    with pytest.raises(ConfigCompositionException, match="totl_frames"):
        _compose("config", "totl_frames=10")
    with pytest.raises(ValueError, match=r"^unknown setting\(s\) \['feedback.bugdet'\]; allowed: \['feedback.budget'"):
        parse_config(_compose("config", "+feedback.bugdet=10"))  # appended with +: our check names it


@pytest.mark.parametrize("name,override,message", [
    # OmegaConf would turn these into False / 3 / 1 for a typed field: the nodes are typed Any, so they
    # reach the dataclasses as written and get our message
    ("config", "resume=no", "resume='no' is not allowed: must be true or false"),
    ("config", "progress=maybe", "progress='maybe' is not allowed: must be true or false"),
    ("config", "graph.equal_closure=1", "graph.equal_closure=1 is not allowed: must be true or false"),
    ("config", "seed='3'", "seed='3' is not allowed: must be an integer"),
    ("config", "feedback.budget=2.5", "feedback.budget=2.5 is not allowed: must be an integer"),
    ("config", "agent.batch_size=many", "agent.batch_size='many' is not allowed: must be an integer"),
    ("config", "relabel=sample", "relabel='sample' is not allowed: one of ['eager', 'lazy'] ('sample', labelling "
                                 "each batch as it is sampled, is called 'lazy' now)"),
    ("reward_benchmark", "skip_done=no", "skip_done='no' is not allowed: must be true or false"),
    ("reward_benchmark", "budget='5'", "budget='5' is not allowed: must be an integer"),
    ("reward_benchmark", "reward_model.max_steps=0", "reward_model.max_steps=0 is not allowed: must be >= 1"),
])
def test_hydra_values_reach_our_checks_as_written(name, override, message):
    cfg = _compose(name, override)
    check = parse_config if name == "config" else check_benchmark_config
    with pytest.raises(ValueError) as err:
        check(cfg)
    assert str(err.value) == message or str(err.value).startswith(message)


def test_relabel_is_eager_or_lazy():
    assert parse_config({}).relabel == "eager"
    assert parse_config(_compose("config", "relabel=lazy")).relabel == "lazy"


# ------------------------------------------------------------------ the dataclasses


def test_groups_read_like_dicts_and_the_fingerprint_is_plain():
    c = parse_config(_compose("config", "agent.hidden=[32,32]"))
    assert c.feedback["budget"] == c.feedback.budget == 100 and dict(c.graph) == defaults_of(GraphConfig)
    assert AgentConfig(**c.agent) == c.agent and c.agent.hidden == (32, 32)
    assert {k for k, _ in c.reward_model.items()} == {"lr", "batch_size", "max_steps", "target_accuracy", "num_cells",
                                                    "weight_decay"}
    assert "budget" in c.feedback and "bugdet" not in c.feedback and c.feedback.get("bugdet") is None
    with pytest.raises(KeyError):
        c.feedback["bugdet"]

    def plain(x):
        if isinstance(x, dict):
            return all(isinstance(k, str) and plain(v) for k, v in x.items())
        if isinstance(x, (list, tuple)):
            return all(plain(v) for v in x)
        return x is None or isinstance(x, (bool, int, float, str))

    fp = c.fingerprint()
    assert type(fp["feedback"]) is dict and plain(fp) and "run_dir" not in fp and fp["agent"]["hidden"] == (32, 32)


@pytest.mark.parametrize("cls,kwargs,message", [
    (AgentConfig, {"hidden": []}, "agent.hidden=[] is not allowed: must be a non-empty list of hidden-layer widths"),
    (AgentConfig, {"lr": 0}, "agent.lr=0 is not allowed: must be > 0"),
    (AgentConfig, {"tau": 1.5}, "agent.tau=1.5 is not allowed: must be in (0, 1]"),
    (GraphConfig, {"rating_prior": "wide"}, "graph.rating_prior='wide' is not allowed: must be a number"),
    (RewardModelConfig, {"target_accuracy": 1.5}, "reward_model.target_accuracy=1.5 is not allowed: must be in (0, 1]"),
    (RewardModelConfig, {"weight_decay": -0.1}, "reward_model.weight_decay=-0.1 is not allowed: must be >= 0"),
])
def test_each_group_checks_itself_on_construction(cls, kwargs, message):
    with pytest.raises(ValueError) as err:
        cls(**kwargs)
    assert str(err.value).startswith(message)


def test_importing_the_schema_and_the_cli_is_light():
    """The CLI registers the schema before Hydra composes: --help and tab completion import no torch."""
    code = "import sys, pref_torchrl.cli, pref_torchrl.config.schema; print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"


def test_a_setting_added_later_compares_as_the_value_older_runs_ran_with():
    """reward_model.weight_decay came after the suite's runs: a run that does not record it ran with 0
    (the trainer's Adam had no weight decay), so it shares a table with a new run at 0, not at 0.001."""
    from pref_torchrl.evaluation.aggregate import incomparable
    from pref_torchrl.evaluation.job import make_reward_model
    from pref_torchrl.run_settings import ADDED_SETTINGS, settings_diff

    assert ADDED_SETTINGS == {"reward_model.weight_decay": 0.0, "eval.episodes": 1, "eval.heldout_episodes": 12,
                              "feedback.recent_episodes": None, "agent.recent_share": 0.0, "agent.compile": False,
                              "agent.critics": "batched"}
    old = {"budget": 100, "reward_model": {"lr": 0.001}}
    new = {"budget": 100, "reward_model": {"lr": 0.001, "weight_decay": 0.0}}
    decayed = {"budget": 100, "reward_model": {"lr": 0.001, "weight_decay": 0.001}}
    assert settings_diff(old, new) == []
    assert settings_diff(old, decayed) == ["reward_model.weight_decay: 0.0 -> 0.001"]
    run = lambda method, config: {"method": method, "config": config}  # noqa: E731
    assert incomparable([run("a", old), run("b", new)]) == []
    assert incomparable([run("a", old), run("b", decayed)]) == ["reward_model.weight_decay"]
    assert settings_diff({"budget": 1}, {"budget": 1}) == []  # a config without the group gains nothing
    # and the setting reaches the reward model's optimizer
    import torch
    from omegaconf import OmegaConf
    from tensordict import TensorDict

    cfg = OmegaConf.structured(BenchmarkConfig.from_dict({"reward_model": {"weight_decay": 0.001}}))
    pool = TensorDict({"observation": torch.zeros(2, 3, 4), "action": torch.rand(2, 3, 2)}, [2, 3])
    _, trainer, _ = make_reward_model(cfg, pool, seed=0)
    assert trainer.optimizer.param_groups[0]["weight_decay"] == 0.001


def test_the_default_run_asks_no_more_held_out_segments_than_its_episodes_give():
    """The default run (python -m pref_torchrl) asked eval.heldout_segments=200 of a held-out set whose 12
    episodes give 48, and said so at start-up: one default contradicted another. The default now keeps every
    segment the episodes give (None): 48 here, and 120 for 500-step MetaWorld episodes, as before."""
    import torch

    from pref_torchrl.envs import make_env
    from pref_torchrl.trainers.heldout import make_heldout_segments

    c = parse_config(_compose("config"))
    per_episode = c.episode_length // c.feedback["segment_length"]
    assert (c.eval["heldout_segments"], c.eval["heldout_episodes"], per_episode) == (None, 12, 4)
    env = make_env(c.env, seed=c.seed)
    held = make_heldout_segments(env, c.env["name"], num_segments=c.eval["heldout_segments"],
                                 segment_length=c.feedback["segment_length"], seed=c.seed + 20_000,
                                 max_steps=c.episode_length, episodes=c.eval["heldout_episodes"])
    assert held.batch_size == torch.Size([48, c.feedback["segment_length"]])


def test_a_made_pool_given_as_a_dict_is_recorded_as_it_is_made():
    """A made pool given as a dict was checked and recorded from the navigation default (segment_length 10)
    but made from conf/pool/cartpole.yaml's settings (50): both now start from the latter."""
    from pref_torchrl.config.schema import pool_defaults

    pool = check_benchmark_config({"pool": {"name": "cartpole", "episodes": 8}})["pool"]
    made = pool_defaults()
    assert pool["segment_length"] == made["segment_length"] == 50 and pool["episodes"] == 8
    assert check_benchmark_config({})["pool"]["segment_length"] == 10  # the navigation default, unchanged
