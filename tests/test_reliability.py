"""Issue 14: answers are never lost, runs cannot clobber each other, bad input fails early and clearly.

Each test here failed on the code before the fix it covers (the case number of the issue is in
the test's docstring).
"""
from __future__ import annotations

import errno
import json
import logging
import os

import pytest
import torch

from pref_torchrl.teachers import LoggedTeacher, PreferenceLog, ScriptedTeacher

from conftest import make_segments


def _rec(q, label=1.0, skipped=False):
    return {"q": q, "seg_0": 10 * q, "seg_1": 10 * q + 1, "label": None if skipped else label, "skipped": skipped}


def test_an_answer_after_a_crash_cut_line_reads_back(tmp_path):
    """Case 1: the answer appended after a cut last line is kept, and so is every later one."""
    log = PreferenceLog(tmp_path / "preferences.jsonl")
    log.append([_rec(1), _rec(2)])
    with open(log.path, "a") as f:  # the crash: half of record 3 reached the disk
        f.write(json.dumps(_rec(3))[:17])
    assert [r["q"] for r in log.read()] == [1, 2]  # the cut line is dropped on read
    log.append([_rec(3)])  # asked again after the restart, acknowledged as saved
    log.append([_rec(4, 0.0)])
    assert [r["q"] for r in log.read()] == [1, 2, 3, 4]
    aside = list(tmp_path.glob("preferences.fragment-*.txt"))
    assert len(aside) == 1 and aside[0].read_text() == json.dumps(_rec(3))[:17]  # set aside, not deleted


def test_a_whole_record_whose_newline_was_cut_is_kept(tmp_path):
    """Case 1: a complete record without its newline stays a record of its own."""
    log = PreferenceLog(tmp_path / "preferences.jsonl")
    log.path.write_text(json.dumps(_rec(1)) + "\n" + json.dumps(_rec(2)))
    log.append([_rec(3)])
    assert [r["q"] for r in log.read()] == [1, 2, 3]
    assert not list(tmp_path.glob("*.fragment-*"))


def test_a_disk_full_error_leaves_no_half_written_answer(tmp_path, monkeypatch):
    """Case 1: a write that fails (ENOSPC at fsync) is taken back; the next answer reads back."""
    log = PreferenceLog(tmp_path / "preferences.jsonl")
    log.append([_rec(1)])
    real_fsync, calls = os.fsync, []

    def full_disk(fd):
        calls.append(fd)
        if len(calls) == 1:
            raise OSError(errno.ENOSPC, "No space left on device")
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", full_disk)
    with pytest.raises(OSError, match="No space left"):
        log.append([_rec(2)])
    monkeypatch.setattr(os, "fsync", real_fsync)
    assert log.path.read_text() == json.dumps(_rec(1)) + "\n"
    log.append([_rec(2)])
    assert [r["q"] for r in log.read()] == [1, 2]


def test_a_log_damaged_by_the_old_append_gives_its_records_back(tmp_path, caplog):
    """Case 1: a fragment glued to the next record (what the old append wrote) no longer blocks the log."""
    path = tmp_path / "preferences.jsonl"
    path.write_text(json.dumps(_rec(1)) + "\n" + json.dumps(_rec(2))[:20] + json.dumps(_rec(2)) + "\n"
                    + json.dumps(_rec(3)) + "\n")
    with caplog.at_level(logging.WARNING):
        assert [r["q"] for r in PreferenceLog(path).read()] == [1, 2, 3]
    assert "cut fragment" in caplog.text


def test_resume_after_a_cut_line_replays_every_acknowledged_answer(tmp_path):
    """Case 1 end to end: crash-cut line, more answers, a second restart: the teacher replays all of them."""
    path = tmp_path / "preferences.jsonl"
    s0, s1 = make_segments(4, 5, seed=0), make_segments(4, 5, seed=1)
    first = LoggedTeacher(ScriptedTeacher("oracle"), path)
    first(s0[:2], s1[:2])
    with open(path, "a") as f:
        f.write('{"q": 3, "seg_0": ')
    second = LoggedTeacher(ScriptedTeacher("oracle"), path, resume=True)
    second(s0, s1)  # replays 2, asks 2 more
    third = LoggedTeacher(ScriptedTeacher("oracle"), path, resume=True)
    assert third.pending == 4
    out = third(s0, s1)
    assert third.num_replayed == 4 and out["label"].tolist() == second.teacher(s0, s1)["label"].tolist()


@pytest.mark.parametrize("field, value, message", [
    ("skipped", "false", "'skipped'='false' is not allowed: must be true or false"),
    ("skipped", 0, "'skipped'=0 is not allowed: must be true or false"),
    ("label", 7, "'label'=7 is not allowed: must be 0, 0.5 or 1"),
    ("label", "1", "'label'='1' is not allowed"),
    ("q", 0, "'q'=0 is not allowed: must be an integer >= 1"),
    ("seg_0", 1.5, "'seg_0'=1.5 is not allowed: must be an integer segment id"),
])
def test_a_log_record_of_the_wrong_type_is_refused_naming_the_line(tmp_path, field, value, message):
    """Case 5 / 12: `"skipped": "false"` no longer counts as a skip, a label of 7 no longer passes."""
    path = tmp_path / "preferences.jsonl"
    bad = {**_rec(2), field: value}
    path.write_text(json.dumps(_rec(1)) + "\n" + json.dumps(bad) + "\n")
    with pytest.raises(ValueError, match=rf"preferences.jsonl, line 2: {message}".replace("(", r"\(").replace(")", r"\)")):
        PreferenceLog(path).read()


# ---------------------------------------------------------------- case 3: one run per directory

# run_lock.py imports only the standard library: loaded by path, the holder starts in a blink
HOLD = """
import importlib.util, sys, time
spec = importlib.util.spec_from_file_location("run_lock", sys.argv[2])
run_lock = importlib.util.module_from_spec(spec)
spec.loader.exec_module(run_lock)
with run_lock.RunDirLock(sys.argv[1]):
    print("locked", flush=True)
    time.sleep(60)
"""


def _holder(run_dir):
    import subprocess
    import sys

    import pref_torchrl.trainers.run_lock as run_lock

    proc = subprocess.Popen([sys.executable, "-c", HOLD, str(run_dir), run_lock.__file__], stdout=subprocess.PIPE,
                            text=True)
    assert proc.stdout.readline().strip() == "locked"
    return proc


def test_a_second_run_in_a_busy_run_dir_stops_naming_the_holder(tmp_path, caplog):
    """Case 3: the second run stops before building anything; a killed holder's lock is taken over."""
    import signal

    from pref_torchrl.trainers.pbrl import train
    from pref_torchrl.trainers.run_lock import RunDirLocked

    from test_pbrl import _cfg

    proc = _holder(tmp_path)
    try:
        with pytest.raises(RunDirLocked, match=rf"run directory {tmp_path} is in use by another run \(pid {proc.pid} "):
            train(_cfg(tmp_path, seed=1))
        assert not (tmp_path / "preferences.jsonl").exists() and not (tmp_path / "checkpoint.pt").exists()
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    from pref_torchrl.trainers.run_lock import RunDirLock

    with caplog.at_level(logging.WARNING), RunDirLock(tmp_path) as lock:  # stale: the kernel dropped the flock
        assert json.loads(lock.path.read_text())["pid"] == os.getpid()
    assert f"taking over a lock left by pid {proc.pid}" in caplog.text


def test_the_lock_is_released_when_a_run_ends_or_fails(tmp_path):
    """Case 3: a run that ends (or raises) frees its directory for the next run, with no stale warning."""
    from pref_torchrl.trainers.run_lock import RunDirLock

    with pytest.raises(KeyError):
        with RunDirLock(tmp_path):
            raise KeyError("boom")
    with RunDirLock(tmp_path):
        pass
    assert (tmp_path / "run.lock").read_text() == ""


# ---------------------------------------------------------------- cases 5 and 12: bad settings, early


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
    from pref_torchrl.trainers.config import parse_config

    with pytest.raises(ValueError, match=message):
        parse_config(over)


def test_a_logger_whose_package_is_missing_is_refused_at_start_up(monkeypatch):
    """Case 12: logger=tensorboard without tensorboard fails in parse_config, naming the extra."""
    import importlib.util

    from pref_torchrl.trainers.config import parse_config

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "tensorboard" else real(name, *a))
    with pytest.raises(ValueError, match=r"logger='tensorboard' is not allowed here: it needs the tensorboard package"
                                         r".*pip install 'pref_torchrl\[tensorboard\]'"):
        parse_config({"logger": "tensorboard"})


def test_cuda_on_a_machine_without_it_is_refused_before_the_env_is_built(tmp_path, monkeypatch):
    """Case 12: device=cuda:0 without CUDA names the setting (not torch's raw error), before anything is built."""
    from pref_torchrl.trainers import pbrl

    from test_pbrl import _cfg

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    monkeypatch.setattr(pbrl, "make_parallel_env", lambda *a, **k: pytest.fail("the env was built"))
    with pytest.raises(ValueError, match="device='cuda:0' is not allowed: this machine has no CUDA device"):
        pbrl.train(_cfg(tmp_path, device="cuda:0"))


def test_a_replay_log_with_a_bad_label_fails_at_start_up(tmp_path):
    """Case 12: a label of 7 in a replay log is refused by parse_config, naming the file and line."""
    from pref_torchrl.trainers.config import parse_config

    path = tmp_path / "preferences.jsonl"
    path.write_text(json.dumps(_rec(1)) + "\n" + json.dumps({**_rec(2), "label": 7}) + "\n")
    with pytest.raises(ValueError, match="preferences.jsonl, line 2: 'label'=7 is not allowed"):
        parse_config({"teacher": {"preset": "replay", "path": str(path)}})


@pytest.mark.parametrize("key", ["skip_done", "save_model"])
def test_benchmark_booleans_must_be_booleans(key):
    from pref_torchrl.trainers.config import check_benchmark_config

    with pytest.raises(ValueError, match=f"{key}='maybe' is not allowed: must be true or false"):
        check_benchmark_config({key: "maybe"})


# ---------------------------------------------------------------- case 14: resume in an empty directory


def test_resume_in_an_empty_directory_says_so(tmp_path, monkeypatch, caplog):
    """Case 14: resume=true with nothing to resume from logs a warning naming the directory."""
    from pref_torchrl.trainers import pbrl

    from test_pbrl import _cfg

    class Built(Exception):
        pass

    def stop(*a, **k):
        raise Built

    monkeypatch.setattr(pbrl, "make_parallel_env", stop)
    with caplog.at_level(logging.WARNING), pytest.raises(Built):
        pbrl.train(_cfg(tmp_path / "typo", resume=True))
    assert "resume=true but" in caplog.text and "holds no checkpoint.pt and no preference log" in caplog.text


# ---------------------------------------------------------------- case 6: loading a checkpoint runs no code


class _Payload:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def test_a_crafted_checkpoint_runs_no_code(tmp_path):
    """Case 6: a checkpoint.pt whose pickle calls os.system is refused, and the command never runs."""
    from pref_torchrl.trainers.checkpoint import load_checkpoint

    marker = tmp_path / "pwned"
    path = tmp_path / "checkpoint.pt"
    torch.save({"version": 2, "config": {}, "evil": _Payload(marker)}, path)
    with pytest.raises(ValueError, match="is not a readable pref_torchrl checkpoint .*could run code"):
        load_checkpoint(path, expected_config={"seed": 0})
    assert not marker.exists()


def test_checkpoints_keep_numpy_arrays_and_tensordicts_exactly(tmp_path):
    """Case 6: what a run's state holds (NumPy's RNG state, the segment store) loads back as it was."""
    import numpy as np
    from tensordict import TensorDict

    from pref_torchrl.trainers.checkpoint import load_checkpoint, save_checkpoint

    rng = np.random.RandomState(3).get_state()
    td = TensorDict({"observation": torch.randn(4, 2, 3), ("next", "reward"): torch.randn(4, 2, 1)}, [4, 2])
    save_checkpoint(tmp_path / "c.pt", {"config": {"a": (1, 2)}, "rng": rng, "store": {"data": td}, "n": np.int64(5)})
    back = load_checkpoint(tmp_path / "c.pt", expected_config={"a": (1, 2)})
    assert back["rng"][0] == rng[0] and back["rng"][1].dtype == np.uint32 and (back["rng"][1] == rng[1]).all()
    assert back["rng"][2:] == rng[2:] and back["n"] == 5
    np.random.set_state(back["rng"])  # a valid RNG state
    assert back["store"]["data"].batch_size == td.batch_size and (back["store"]["data"] == td).all()
    with pytest.raises(TypeError, match=r"checkpoint payload\['bad'\]: a builtins.set cannot be checkpointed"):
        save_checkpoint(tmp_path / "d.pt", {"bad": {1, 2}})
    assert not (tmp_path / "d.pt").exists()


# ---------------------------------------------------------------- case 13: the entropy reward on an env


def test_state_entropy_on_an_env_is_finite_from_the_first_step_and_updates_its_statistics():
    """Case 13: no division by the std of one sample; on an env (eval mode) the statistics do update."""
    from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
    from torchrl.envs import GymEnv, TransformedEnv

    from pref_torchrl.transforms import StateEntropyReward

    torch.manual_seed(0)
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(500))
    base = GymEnv("Pendulum-v1")
    base.set_seed(0)
    rb.extend(base.rollout(100))
    t = StateEntropyReward(k=2, reference="storage", reference_buffer=rb)
    env = TransformedEnv(base, t)
    assert not t.training  # what TransformedEnv does to its transforms
    roll = env.rollout(30)
    r = roll["next", "intrinsic_reward"].squeeze(-1)
    raw = StateEntropyReward(k=2, reference="storage", reference_buffer=rb, normalize=False)
    assert int(t.count) == 30  # the docstring's promise: statistics update on an env
    assert torch.isfinite(r).all() and r.abs().max() < 50  # it was 5e5 on the first step
    # the first min_count steps pass unscaled: the same as the raw reward's scale
    assert r[:9].abs().max() < 10 and raw.min_count == 10
    with pytest.raises(ValueError, match="min_count must be an integer >= 2, got 1"):
        StateEntropyReward(min_count=1)


def test_two_benchmarks_in_one_job_directory_do_not_mix(tmp_path, monkeypatch):
    """Case 3 for the benchmark: a job directory held by a live run refuses a second benchmark job."""
    import signal
    from pathlib import Path

    from hydra import compose, initialize_config_dir

    from pref_torchrl.benchmark import main
    from pref_torchrl.trainers.run_lock import RunDirLocked

    with initialize_config_dir(config_dir=str(Path(__file__).resolve().parents[1] / "conf"), version_base=None):
        cfg = compose("reward_benchmark", overrides=["pool=navigation", "budget=4"])
    proc = _holder(tmp_path)
    monkeypatch.chdir(tmp_path)  # Hydra's job directory
    try:
        with pytest.raises(RunDirLocked, match=rf"is in use by another run \(pid {proc.pid} "):
            main(cfg)  # Hydra's main runs a composed config in this process
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert not (tmp_path / "preferences.jsonl").exists()
