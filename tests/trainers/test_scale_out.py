"""Scale out: parallel envs in the trainer, Hydra launchers (joblib, submitit's local executor),
aggregation of sweeps from several machines, the Slurm configs, the MetaWorld budget presets."""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

from pref_torchrl.collectors import STEP_ID_KEY, BufferSegmentSampler
from pref_torchrl.config import parse_config
from pref_torchrl.envs import make_parallel_env
from pref_torchrl.trainers.pbrl import train

from conftest import AGGREGATE, BENCHMARK, train_cfg

ROOT = Path(__file__).resolve().parents[2]
CONF = str(ROOT / "conf")


def test_parallel_env_batches_keep_each_episode_contiguous_in_the_buffer():
    env = make_parallel_env({"name": "cartpole", "horizon": 30}, 3, seed=0)
    assert env.batch_size == torch.Size([3]) and env.action_spec_unbatched.shape == torch.Size([2])
    collector = Collector(env, None, frames_per_batch=90, total_frames=180, reset_at_each_iter=True)
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(1000))
    frames = 0
    for batch in collector:
        assert batch.batch_size == torch.Size([3, 30])
        flat = batch.reshape(-1)  # as the trainer does
        flat.set(STEP_ID_KEY, torch.arange(frames, frames + flat.numel()))
        frames += flat.numel()
        rb.extend(flat)
    collector.shutdown()
    traj = rb[:][("collector", "traj_ids")]
    assert traj.unique().numel() == 6 and (traj.diff() != 0).sum() == 5  # six runs of 30, one per episode
    segs = BufferSegmentSampler(rb.storage, segment_length=10, num_segments=40).sample()
    seg_traj = segs[("collector", "traj_ids")]
    assert (seg_traj == seg_traj[:, :1]).all()  # no segment straddles two envs
    steps = segs["step_count"].squeeze(-1)
    assert (steps.diff(dim=1) == 1).all()  # consecutive steps of one episode


@pytest.mark.slow  # long: run with -m slow (docs/testing.md)
def test_trainer_with_two_envs_runs_and_counts_frames(tmp_path):
    summary = train(train_cfg(tmp_path, num_envs=2, frames_per_batch=None))
    # batches of 2 x 100 frames: a query session (3 queries) after each batch past the 200-frame
    # warm-up, at frames 400, 600 and 800 (one env: 100-frame batches, 4 sessions, 12 queries)
    assert summary["frames"] == 800 and summary["queries"] == 9
    hist = (tmp_path / "history.csv").read_text().splitlines()
    assert len(hist) >= 3 and -1.0 <= summary["final_rho"] <= 1.0


@pytest.mark.parametrize("over,message", [
    ({"num_envs": 0}, "num_envs=0 is not allowed: must be >= 1"),
    ({"num_envs": 2, "frames_per_batch": 100, "env": {"name": "cartpole", "horizon": 100, "continuous": False}},
     "frames_per_batch=100 is not allowed: must be a multiple of num_envs x episode length = 2 x 100"),
])
def test_bad_env_counts_name_the_key(over, message):
    with pytest.raises(ValueError) as err:
        parse_config(over)
    assert message in str(err.value)
    assert parse_config({"num_envs": 2}).frames_per_batch == 400  # default: one episode per env


def test_fingerprint_holds_num_envs():
    """A checkpoint of a 1-env run does not resume as a 2-env run (the batches differ)."""
    assert parse_config({}).fingerprint()["num_envs"] == 1
    assert parse_config({"num_envs": 2}).fingerprint()["num_envs"] == 2


def _sweep(sweep_dir: Path, *overrides: str) -> subprocess.CompletedProcess:
    cmd = [BENCHMARK, "-m", "pool=navigation", "budget=10",
           "update_every=5", "update_at=null", "eval_size=20", f"hydra.sweep.dir={sweep_dir}", *overrides]
    return subprocess.run(cmd, capture_output=True, text=True, env={**os.environ, "OMP_NUM_THREADS": "1"},
                          timeout=600)


def _statuses(sweep_dir: Path) -> list[str]:
    return sorted(json.loads(line)["status"] for line in (sweep_dir / "jobs.jsonl").read_text().splitlines())


@pytest.mark.slow  # long: run with -m slow (docs/testing.md)
def test_sweeps_through_submitit_local_and_joblib_then_aggregate_across_machines(tmp_path):
    """Machine A runs seeds 0 and 1 through submitit's local executor, machine B seed 2 and a
    failing job through the joblib launcher; one aggregation reads both sweep directories."""
    a, b = tmp_path / "machine_a", tmp_path / "machine_b"
    out = _sweep(a, "hydra/launcher=submitit_local", "num_candidates=10", "seed=0,1")
    assert out.returncode == 0, out.stderr[-3000:]
    assert _statuses(a) == ["COMPLETED", "COMPLETED"]
    assert list((a / ".submitit").iterdir())  # submitit's own job folders: it ran them, not Hydra's basic launcher
    out = _sweep(b, "hydra/launcher=local", "hydra.launcher.n_jobs=2", "num_candidates=10,500", "seed=2")
    # the count depends on the pool's episode split, so the test matches the message's shape only
    assert out.returncode != 0
    assert re.search(r"num_candidates=500 exceeds the \d+ training segments", out.stderr), out.stderr[-3000:]
    assert _statuses(b) == ["COMPLETED", "FAILED"]  # the other job still ran
    # a job cut off mid-run on machine B: its curve exists, its summary does not
    done_b = next(b.rglob("summary.json")).parent
    cut = done_b.parent / "seed3"
    cut.mkdir()
    (cut / "curve.csv").write_text((done_b / "curve.csv").read_text())
    # and machine B also ran seed 1 again: the same run twice must count once
    dup = done_b.parent / "seed1"
    dup.mkdir()
    src = next(a.rglob("seed1/summary.json")).parent
    for name in ("summary.json", "curve.csv"):
        (dup / name).write_text((src / name).read_text())

    tables = tmp_path / "tables"
    agg = subprocess.run([AGGREGATE, str(a), str(b), "--out", str(tables),
                          "--pool", "navigation", "--teacher", "oracle"], capture_output=True, text=True)
    assert agg.returncode == 0, agg.stderr[-2000:]
    runs = (tables / "runs.csv").read_text().splitlines()
    assert len(runs) == 1 + 3  # header + seeds 0, 1, 2 (seed 1 once)
    table = (tables / "results.md").read_text()
    assert "3 runs" in table
    assert "| hybrid[budget=10,eval_size=20,num_candidates=10,update_at=null,update_every=5] | 3 |" in table
    skipped = (tables / "skipped.txt").read_text()
    assert re.search(r"failed \(ValueError: pool navigation: num_candidates=500 exceeds the \d+ training segments",
                     skipped)
    assert "seed3: incomplete (curve.csv without summary.json)" in skipped
    assert "duplicate of" in skipped and "seed1" in skipped
    assert "warning: skipped" in agg.stderr


def test_slurm_launcher_configs_carry_the_cluster_settings():
    with initialize_config_dir(config_dir=CONF, version_base=None):
        cpu = compose("reward_benchmark", overrides=["hydra/launcher=slurm", "hydra.launcher.partition=cpu",
                                                     "hydra.launcher.timeout_min=30"], return_hydra_config=True)
        gpu = compose("config", overrides=["hydra/launcher=slurm_gpu", "hydra.launcher.mem_gb=32"],
                      return_hydra_config=True)
        local = compose("config", overrides=["hydra/launcher=local"], return_hydra_config=True)
    assert cpu.hydra.launcher._target_.endswith("SlurmLauncher")
    assert (cpu.hydra.launcher.partition, cpu.hydra.launcher.timeout_min, cpu.hydra.launcher.gpus_per_node) == ("cpu",
                                                                                                                30, 0)
    assert (gpu.hydra.launcher.gpus_per_node, gpu.hydra.launcher.mem_gb, gpu.hydra.launcher.timeout_min) == (1, 32,
                                                                                                             1440)
    assert local.hydra.launcher._target_.endswith("JoblibLauncher") and local.hydra.launcher.n_jobs == 2


@pytest.mark.slow  # long: run with -m slow (docs/testing.md)
def test_gpu_check_script_runs_on_the_cpu_and_reports_its_figures(tmp_path):
    out = tmp_path / "check.json"
    cmd = [sys.executable, str(ROOT / "launch" / "gpu_check.py"), "--device", "cpu", "--frames", "200",
           "--episode-steps", "100", "--random-steps", "100", "--warmup-steps", "0", "--query-every", "100",
           "--queries", "2", "--updates", "2", "--ensemble-steps", "2",
           "--out", str(out)]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert run.returncode == 0, run.stderr[-3000:]
    report = json.loads(out.read_text())
    assert report["device"] == "cpu" and report["short_run_frames"] == 200 and report["short_run_queries"] >= 2
    for key in ("sac_updates_per_s", "collect_frames_per_s", "ensemble_steps_per_s", "relabel_s", "estimate_hours"):
        assert report[key] > 0, key
    assert report["estimate_sessions"] == 100  # door_open_10k: 10,000 queries in sessions of 100
    assert "estimate for door_open_10k" in run.stdout


@pytest.mark.parametrize("preset,task,budget", [
    ("door_open_2k", "door-open-v3", 2000), ("door_open_4k", "door-open-v3", 4000),
    ("door_open_10k", "door-open-v3", 10000), ("drawer_open_5k", "drawer-open-v3", 5000),
    ("drawer_open_10k", "drawer-open-v3", 10000), ("drawer_open_20k", "drawer-open-v3", 20000),
    ("button_press_10k", "button-press-v3", 10000), ("button_press_20k", "button-press-v3", 20000),
])
def test_metaworld_budget_presets(preset, task, budget):
    with initialize_config_dir(config_dir=CONF, version_base=None):
        cfg = parse_config(compose("config", overrides=[f"preset={preset}", "method=seqrank_root"]))
    assert (cfg.env["task"], cfg.feedback["budget"], cfg.total_frames) == (task, budget, 1_000_000)
    assert cfg.feedback["segment_length"] == 50 and cfg.feedback["queries_per_session"] == 100
    assert cfg.method["name"] == "seqrank_root" and cfg.agent["hidden"] == (256, 256, 256)


@pytest.mark.slow  # long: run with -m slow (docs/testing.md)
def test_run_all_sends_each_experiment_through_a_launcher(tmp_path):
    run_all = [sys.executable, str(ROOT / "launch" / "run_all.py"), "--scale", "quick", "--dry-run", "--out",
               str(tmp_path)]
    out = subprocess.run([*run_all, "--only", "h3_cartpole", "online_cartpole", "--launcher", "slurm",
                          "--launcher-override", "hydra.launcher.partition=gpu"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    cmds = [line for line in out.stdout.splitlines() if line.startswith(("python ", "pref-torchrl-benchmark "))]
    sweeps = [c for c in cmds if " -m " in c]
    assert len(sweeps) == 2  # one multirun per experiment, every seed in it: the launcher spreads the jobs
    assert all("hydra/launcher=slurm hydra.launcher.partition=gpu" in c for c in sweeps)
    assert "seed=" + ",".join(map(str, range(20))) in sweeps[0]
    assert "hydra.launcher" not in cmds[-1]  # the single model run uses no launcher
    local = subprocess.run([*run_all, "--only", "h1_cartpole", "--launcher", "local", "--jobs", "4"],
                           capture_output=True, text=True, timeout=120)
    assert "hydra/launcher=local hydra.launcher.n_jobs=4" in local.stdout
    bad = subprocess.run([*run_all, "--launcher", "slurm", "--launcher-override", "partition=gpu"],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode != 0 and "hydra.launcher.KEY=VALUE" in bad.stderr
    unknown = subprocess.run([*run_all, "--launcher", "pbs"], capture_output=True, text=True, timeout=120)
    assert unknown.returncode != 0
    assert "--launcher 'pbs' is not a launcher config; allowed: ['joblib', 'local'" in unknown.stderr
    assert not list(tmp_path.iterdir())
