"""The Hydra entry point composes conf/ and runs; the default run reaches checkpoint 5 (slow)."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from conftest import BENCHMARK

TINY_OVERRIDES = [
    "progress=false", "device=cpu", "total_frames=400", "frames_per_batch=100", "random_steps=100",
    "warmup_steps=100", "env.horizon=100", "method.num_members=3", "agent.hidden=[32,32]", "agent.batch_size=32",
    "agent.utd_ratio=0.1", "reward_model.max_steps=20", "feedback.budget=4", "feedback.query_every=100",
    "feedback.queries_per_session=2", "feedback.segment_length=20", "feedback.num_candidates=8",
    "entropy.reference_size=200", "eval.every=200", "eval.heldout_segments=10", "eval.episodes=1",
    "eval.heldout_episodes=6",
]


def _run(args, cwd):
    return subprocess.run([sys.executable, "-m", "pref_torchrl", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=600)


def test_cli_runs_a_tiny_job_and_writes_its_outputs(tmp_path):
    # progress=true (the default) with stderr piped, as under a scheduler: no progress bar in the log
    overrides = [o for o in TINY_OVERRIDES if o != "progress=false"]
    out = _run([*overrides, f"hydra.run.dir={tmp_path}/run", "method=seqrank_root", "teacher=mistake"], tmp_path)
    assert out.returncode == 0, out.stderr[-3000:]
    assert "frames:" not in out.stderr and "\r" not in out.stderr, out.stderr[-3000:]
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["method"] == "seqrank_root" and summary["teacher"] == "mistake" and summary["queries"] == 4
    assert (tmp_path / "run" / ".hydra" / "config.yaml").exists()
    # the summary it prints is strict JSON, as summary.json (trust probe case 11, reliability.md: it printed NaN)
    printed = json.loads(out.stdout[out.stdout.index("\n{\n") + 1:], parse_constant=_not_json)
    assert printed["success"] is None and printed == {k: v for k, v in summary.items() if k != "config"}


def _not_json(name: str):
    raise AssertionError(f"the CLI printed {name}, which is not JSON")


def test_cli_help_names_the_app_and_its_main_groups(tmp_path):
    out = _run(["--help"], tmp_path)
    assert out.returncode == 0, out.stderr[-3000:]
    head = out.stdout.splitlines()[:2]
    assert head[0].startswith("pref-torchrl: train a SAC agent on a reward learned from preference queries"), head
    assert all(f"{group}=<" in head[1] for group in ("method", "teacher", "env", "preset")), head
    # Hydra's group listing follows, read from conf/
    assert any(line.startswith("method: ") and "pebble_uniform" in line for line in out.stdout.splitlines())
    assert not list(tmp_path.iterdir())  # no job ran


def test_benchmark_help_lists_only_the_groups_it_takes(tmp_path):
    """Trust probe round two (docs/reliability.md): Hydra listed every group of conf/, the training job's env,
    agent and preset too, which the benchmark refuses; and the online bounds, which ask no query."""
    out = subprocess.run([BENCHMARK, "--help"], capture_output=True, text=True,
                         cwd=tmp_path, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    lines = out.stdout.splitlines()
    assert lines[0].startswith("pref-torchrl-benchmark: one reward-learning benchmark job"), lines[:2]
    listing = lines[lines.index("== Configuration groups ==") + 2:lines.index("== Config ==")]
    groups = {line.split(": ")[0]: line.split(": ")[1].split(", ") for line in listing if line}
    assert sorted(groups) == ["graph", "method", "pool", "teacher"]
    assert "pebble_uniform" in groups["method"] and not {"true_reward", "no_feedback"} & set(groups["method"])
    assert "graded_cartpole" in groups["pool"] and "oracle" in groups["teacher"]
    assert "budget: 100" in lines  # the config follows, as Hydra's help gives it
    assert not list(tmp_path.iterdir())  # no job ran


@pytest.mark.slow  # long: run with -m slow (docs/testing.md)
def test_cli_metaworld_by_config_group(tmp_path):
    out = _run([*[o for o in TINY_OVERRIDES if not o.startswith(("env.", "total_frames", "frames_per_batch"))],
                "env=door_open", "env.max_episode_steps=100", "total_frames=300", f"hydra.run.dir={tmp_path}/mw"],
               tmp_path)
    assert out.returncode == 0, out.stderr[-3000:]
    summary = json.loads((tmp_path / "mw" / "summary.json").read_text())
    assert summary["env"] == "metaworld" and 0.0 <= summary["success"] <= 1.0


@pytest.mark.slow  # long: run with -m slow (docs/testing.md)
def test_cli_multirun_gives_each_job_its_own_directory(tmp_path):
    out = _run(["-m", *TINY_OVERRIDES, f"hydra.sweep.dir={tmp_path}/sweep", "seed=0,1"], tmp_path)
    assert out.returncode == 0, out.stderr[-3000:]
    summaries = sorted((tmp_path / "sweep").glob("*/summary.json"))
    assert [json.loads(p.read_text())["seed"] for p in summaries] == [0, 1]


def test_cli_rejects_bad_settings_with_the_key_named(tmp_path):
    out = _run([*TINY_OVERRIDES, f"hydra.run.dir={tmp_path}/bad", "method.beta=-1"], tmp_path)
    assert out.returncode != 0 and "method.beta=-1 is not allowed: must be > 0" in out.stderr
    out = _run([*TINY_OVERRIDES, f"hydra.run.dir={tmp_path}/bad2", "method=magic"], tmp_path)
    assert out.returncode != 0 and "magic" in out.stderr


def test_cli_refuses_a_yaml_word_for_a_boolean_with_our_message(tmp_path, monkeypatch):
    """Hydra passes `resume=no` on as the string 'no' (the schema's nodes are typed Any): refused, not read as
    false. The entry point's own function is called with the config Hydra composes from the same overrides."""
    from hydra import compose, initialize_config_dir

    from pref_torchrl.cli import CONF_DIR, main

    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        cfg = compose("config", [*TINY_OVERRIDES, f"run_dir={tmp_path}", "resume=no"])
    assert cfg.resume == "no"
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ValueError, match="resume='no' is not allowed: must be true or false"):
        main(cfg)
    assert not list(tmp_path.iterdir())  # refused before anything was written


def test_cli_cfg_job_prints_every_setting_with_its_schema_default(tmp_path):
    import yaml

    from pref_torchrl.config.schema import TrainConfig, defaults_of

    out = _run(["--cfg", "job"], tmp_path)
    assert out.returncode == 0, out.stderr[-3000:]
    job, defaults = yaml.safe_load(out.stdout), defaults_of(TrainConfig)
    assert set(job) == set(defaults)
    assert {k: v for k, v in job.items() if k not in ("env", "method", "teacher")} == \
        {k: v for k, v in defaults.items() if k not in ("env", "method", "teacher")}
    assert job["env"]["name"] == "cartpole" and job["method"]["name"] == "hybrid"
    assert job["teacher"]["preset"] == "oracle"
    assert not list(tmp_path.iterdir())  # no job ran


@pytest.mark.slow
def test_checkpoint5_default_cartpole_run_reaches_rho_above_0_9_within_100_queries(tmp_path):
    """Thesis checkpoint 5: the hybrid on CartPole, 100 queries, reward rho > 0.9 (the default run, ~8 min)."""
    out = _run(["progress=false", f"hydra.run.dir={tmp_path}/default"], tmp_path)
    assert out.returncode == 0, out.stderr[-3000:]
    summary = json.loads((tmp_path / "default" / "summary.json").read_text())
    assert summary["queries"] == 100
    assert summary["final_rho"] > 0.9, summary


def test_relative_paths_on_the_command_line_are_read_from_where_it_ran(tmp_path, monkeypatch):
    """Hydra chdirs into the job dir: teacher.path / pool.path typed relative to the shell's directory
    are made absolute against it (hydra.runtime.cwd) before the job checks them."""
    from hydra import compose, initialize_config_dir
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import open_dict

    from pref_torchrl.cli import CONF_DIR, resolve_launch_paths

    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        cfg = compose("reward_benchmark", ["pool=path", "pool.path=pools/mine", "teacher=replay",
                                           "teacher.path=run/preferences.jsonl"], return_hydra_config=True)
    resolve_launch_paths(cfg, "pool.path")  # outside a Hydra job: left alone
    assert cfg.pool.path == "pools/mine"
    with open_dict(cfg):
        cfg.hydra.runtime.cwd = str(tmp_path)
    HydraConfig.instance().set_config(cfg)
    try:
        monkeypatch.chdir(tmp_path.parent)  # the job's directory is elsewhere
        resolve_launch_paths(cfg, "pool.path", "teacher.path", "teacher.nothing", "nothing.at_all")
    finally:
        HydraConfig.instance().cfg = None
    assert cfg.pool.path == str(tmp_path / "pools" / "mine")
    assert cfg.teacher.path == str(tmp_path / "run" / "preferences.jsonl")
