"""Crashes lose nothing: SIGKILL mid-run, resume, and the run ends as if it had never stopped.

Also: the preference log's replay on its own, a diverging ensemble that leaves the last good
checkpoint intact, and checkpoints of the wrong version, settings or file.
"""
from __future__ import annotations

import json
import logging
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from pref_torchrl.config import parse_config
from pref_torchrl.reward import RewardModelDiverged
from pref_torchrl.teachers import LoggedTeacher, PreferenceLog, ScriptedTeacher
from pref_torchrl.trainers.checkpoint import load_checkpoint, save_checkpoint
from pref_torchrl.trainers.pbrl import train

from conftest import AGGREGATE, BENCHMARK, make_segments, train_cfg

ROOT = Path(__file__).resolve().parents[2]

# The training job, with a teacher that thinks for `delay` seconds before each answer: that
# opens a window between two answers in which the test kills the process.
JOB = """
import json, sys, time
from pref_torchrl.teachers import scripted
ask = scripted.ScriptedTeacher.__call__
def slow(self, seg_0, seg_1):
    time.sleep(float(sys.argv[2]))
    return ask(self, seg_0, seg_1)
scripted.ScriptedTeacher.__call__ = slow
from pref_torchrl.trainers.pbrl import train
train(json.loads(sys.argv[1]))
"""


def _job(cfg: dict, delay: float = 0.0) -> subprocess.Popen:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
    return subprocess.Popen([sys.executable, "-c", JOB, json.dumps(cfg), str(delay)], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def _answers(run_dir: Path) -> list[tuple]:
    return [(r["q"], r["seg_0"], r["seg_1"], r["label"], r["skipped"])
            for r in PreferenceLog(run_dir / "preferences.jsonl").read()]


def _lines(path: Path) -> int:
    return len(path.read_text().splitlines()) if path.exists() else 0


def _graph(run_dir: Path) -> tuple:
    g = load_checkpoint(run_dir / "checkpoint.pt")["collector"]["graph"]
    return g["segment_of"], g["direct"], g["equal"], g["contradictions"]


def test_sigkill_mid_run_then_resume_matches_an_uninterrupted_run(tmp_path):
    settings = {"teacher": {"preset": "mistake", "eps_mistake": 0.2}, "checkpoint_every_queries": 3}
    ref_dir, run_dir = tmp_path / "uninterrupted", tmp_path / "killed"
    ref = _job(train_cfg(ref_dir, **settings))

    killed = _job(train_cfg(run_dir, **settings), delay=0.4)
    log = run_dir / "preferences.jsonl"
    deadline = time.time() + 240
    while _lines(log) < 7 and killed.poll() is None and time.time() < deadline:
        time.sleep(0.005)
    assert killed.poll() is None, f"the job ended before it could be killed: {killed.stderr.read()[-2000:]}"
    os.kill(killed.pid, signal.SIGKILL)  # while the teacher thinks about query 8
    killed.wait()
    assert killed.returncode == -signal.SIGKILL
    assert not (run_dir / "summary.json").exists()
    at_kill = _answers(run_dir)
    ckpt_queries = load_checkpoint(run_dir / "checkpoint.pt")["collector"]["counters"]["queries"]
    assert ckpt_queries == 6 and len(at_kill) == 7  # one answer exists only in the log

    assert ref.wait(timeout=300) == 0, ref.stderr.read()[-2000:]
    resumed = _job(train_cfg(run_dir, resume=True, **settings))
    assert resumed.wait(timeout=300) == 0, resumed.stderr.read()[-2000:]

    full = json.loads((ref_dir / "summary.json").read_text())
    after = json.loads((run_dir / "summary.json").read_text())
    assert after["replayed"] == len(at_kill) - ckpt_queries == 1 and full["replayed"] == 0
    # nothing answered before the kill is lost, nothing is asked twice, and the answers match
    final = _answers(run_dir)
    assert final[: len(at_kill)] == at_kill
    assert final == _answers(ref_dir) and len(final) == full["queries"] == 12
    assert _graph(run_dir) == _graph(ref_dir)  # same segments, same edges with the same sources
    for key in ("queries", "human", "auto", "transitive", "equal", "contradictions", "skipped", "frames"):
        assert after[key] == full[key], key
    assert after["final_rho"] == pytest.approx(full["final_rho"], abs=1e-5)
    assert after["final_true_return"] == pytest.approx(full["final_true_return"], abs=1e-4)


def _pairs(ids_0, ids_1):
    seg_0 = make_segments(len(ids_0), horizon=3, seed=1, first_id=0)[: len(ids_0)]
    seg_1 = make_segments(len(ids_1), horizon=3, seed=2, first_id=0)[: len(ids_1)]
    seg_0.set("segment_id", torch.tensor(ids_0)[:, None].expand(-1, 3).clone())
    seg_1.set("segment_id", torch.tensor(ids_1)[:, None].expand(-1, 3).clone())
    return seg_0, seg_1


def test_log_replays_after_a_crash_and_sets_aside_what_no_longer_matches(tmp_path):
    path = tmp_path / "preferences.jsonl"
    first = LoggedTeacher(ScriptedTeacher("stoc", seed=0), path)
    answers = [first(*_pairs([i], [i + 10]))["label"].item() for i in range(5)]
    assert len(PreferenceLog(path).read()) == 5
    # the process dies; a new one starts from a checkpoint taken after 2 answers
    checkpoint_after_two = LoggedTeacher(ScriptedTeacher("stoc", seed=0), tmp_path / "scratch.jsonl")
    for i in range(2):
        checkpoint_after_two(*_pairs([i], [i + 10]))
    again = LoggedTeacher(ScriptedTeacher("stoc", seed=0), path, resume=True)
    again.load_state_dict(checkpoint_after_two.state_dict())
    assert again.pending == 3
    assert again(*_pairs([2], [12]))["label"].item() == answers[2]  # replayed, not asked
    assert again.num_replayed == 1 and again.replay_mismatches == 0  # the stoc teacher's stream stayed in step
    assert again(*_pairs([7], [8]))["skipped"].numel() == 1  # another query: the replay ends
    assert again.pending == 0
    kept = PreferenceLog(path).read()
    stale = PreferenceLog(tmp_path / "preferences.stale-0.jsonl").read()
    assert [r["q"] for r in kept] == [1, 2, 3, 4] and (kept[3]["seg_0"], kept[3]["seg_1"]) == (7, 8)
    assert [(r["q"], r["seg_0"]) for r in stale] == [(4, 3), (5, 4)]  # set aside, not deleted


def test_a_log_cut_mid_line_loses_only_that_line(tmp_path):
    path = tmp_path / "preferences.jsonl"
    PreferenceLog(path).append([{"q": 1, "seg_0": 1, "seg_1": 2, "label": 0.0, "skipped": False}])
    with open(path, "a") as f:
        f.write('{"q": 2, "seg_0": 3, "se')  # the write a SIGKILL interrupted
    assert [r["q"] for r in PreferenceLog(path).read()] == [1]
    path.write_text('{"q": 1}\nnot json\n{"q": 2}\n')
    with pytest.raises(ValueError, match="line 1: record lacks"):
        PreferenceLog(path).read()


def test_a_new_run_in_an_old_directory_keeps_the_old_log(tmp_path):
    path = tmp_path / "preferences.jsonl"
    PreferenceLog(path).append([{"q": 1, "seg_0": 1, "seg_1": 2, "label": 0.0, "skipped": False}])
    LoggedTeacher(ScriptedTeacher("oracle"), path)  # resume=False: a fresh run
    assert PreferenceLog(path).read() == []
    assert len(PreferenceLog(tmp_path / "preferences.stale-0.jsonl").read()) == 1


def test_diverging_ensemble_stops_the_run_and_leaves_the_last_checkpoint_intact(tmp_path, monkeypatch):
    import pref_torchrl.reward.trainer as reward_trainer

    calls = {"n": 0}
    loss = reward_trainer.bradley_terry_loss

    def diverge_in_the_third_update(*args, **kwargs):
        calls["n"] += 1
        value = loss(*args, **kwargs)
        return value * float("nan") if calls["n"] > 2 * 30 else value  # max_steps=30 per update

    monkeypatch.setattr(reward_trainer, "bradley_terry_loss", diverge_in_the_third_update)
    with pytest.raises(RewardModelDiverged, match="diverged .* restored to its state before the update"):
        train(train_cfg(tmp_path, reward_model={"max_steps": 30, "batch_size": 32, "target_accuracy": None}))
    ckpt = load_checkpoint(tmp_path / "checkpoint.pt")
    assert ckpt["collector"]["counters"]["queries"] == 6  # written after the second update, still readable
    assert all(torch.isfinite(v).all() for v in ckpt["ensemble"].values())
    assert len(PreferenceLog(tmp_path / "preferences.jsonl").read()) == 9  # the third session's answers kept


def test_non_finite_observation_is_caught_where_it_enters(tmp_path, monkeypatch):
    from torchrl.envs.transforms import Transform

    import pref_torchrl.envs.make as envs_make

    class NaNAtFrame(Transform):
        def __init__(self, frame):
            super().__init__(in_keys=["observation"], out_keys=["observation"])
            self.frame, self.steps = frame, 0

        def _step(self, tensordict, next_tensordict):
            self.steps += 1
            if self.steps == self.frame:
                next_tensordict.set("observation", next_tensordict.get("observation") * float("nan"))
            return next_tensordict

    make_env = envs_make.make_env

    def env_with_nan(cfg, seed, device):
        env = make_env(cfg, seed=seed, device=device)
        if seed == 0:  # the training env: NaN enters below FiniteCheck, as from a broken simulator
            env.insert_transform(0, NaNAtFrame(250))
        return env

    monkeypatch.setattr(envs_make, "make_env", env_with_nan)  # what make_parallel_env builds the training env with
    with pytest.raises(ValueError, match=r"FiniteCheck: the env returned NaN or inf in 'observation' at env frame "
                                         r"250 \(step 50 of the episode\)"):
        train(train_cfg(tmp_path))
    # and data that bypasses the env (a user's own batch) is caught before the buffer
    from pref_torchrl.graph import check_finite

    batch = make_segments(4, horizon=3)
    batch.set("step_id", torch.arange(12).reshape(4, 3))
    batch.get(("next", "reward"))[2, 1] = float("inf")
    with pytest.raises(ValueError, match=r"entry \('next', 'reward'\) holds NaN or inf \(first at step_id=7\)"):
        check_finite(batch, "batch", keys=[("next", "reward")], index_key="step_id")


def test_preference_reward_refuses_to_write_nan_rewards():
    from pref_torchrl.reward import RewardEnsemble
    from pref_torchrl.transforms import PreferenceReward

    ens = RewardEnsemble(3, 2, num_members=2, num_cells=[8], seed=0)
    with torch.no_grad():
        next(iter(ens.member_parameters())).fill_(float("inf"))
    with pytest.raises(FloatingPointError, match="parameters have diverged"):
        PreferenceReward(ens).reward_stats(torch.randn(4, 3), torch.randn(4, 2))
    ok = RewardEnsemble(3, 2, num_members=2, num_cells=[8], seed=0)
    obs = torch.randn(4, 3)
    obs[2, 1] = float("nan")
    with pytest.raises(ValueError, match=r"input 'observation' holds NaN or inf \(row 2\)"):
        PreferenceReward(ok).reward_stats(obs, torch.randn(4, 2))


def test_wrong_checkpoints_get_a_clear_error(tmp_path):
    path = tmp_path / "checkpoint.pt"
    save_checkpoint(path, {"config": {"env": {"name": "cartpole"}, "seed": 0}})
    with pytest.raises(ValueError, match=r"other settings \(env.name: 'cartpole' -> 'metaworld'; checkpoint -> "):
        load_checkpoint(path, expected_config={"env": {"name": "metaworld"}, "seed": 0})
    torch.save({"version": 99, "config": {}}, path)
    with pytest.raises(ValueError, match="checkpoint version 99 is not the supported version 3"):
        load_checkpoint(path)
    # version 2 kept the auto-label precision counts in the collector's counters (now "ground_truth")
    torch.save({"version": 2, "config": {}, "collector": {"counters": {"auto_checked": 3}}}, path)
    with pytest.raises(ValueError, match="checkpoint version 2 is not the supported version 3"):
        load_checkpoint(path)
    path.write_bytes(b"\x80\x04 truncated by a crash")
    with pytest.raises(ValueError, match="is not a readable pref_torchrl checkpoint"):
        load_checkpoint(path)
    # a run resumed with another env: refused before anything is built from the checkpoint
    train(train_cfg(tmp_path / "run", stop_after_checkpoint=1))
    # (shorter episodes give a smaller held-out set: 6 episodes of 2 windows of 20 steps, not the 20 segments asked)
    with pytest.raises(ValueError, match=r"other settings \(env.horizon: 100 -> 50; eval.heldout_segments: 20 -> 12; "
                                         r"checkpoint -> this run\)"):
        train(train_cfg(tmp_path / "run", resume=True, env={"name": "cartpole", "horizon": 50, "continuous": False}))
    # settings that cannot change the results may change on a resume (trust probe case 9): the logger, progress
    done = train(train_cfg(tmp_path / "run", resume=True, logger="", progress=True))
    assert done["queries"] == 12 and done["replayed"] == 0


def test_a_refused_resume_leaves_the_preference_log_as_it_was(tmp_path):
    """A resume with a changed result setting is refused before the teacher's log is opened: the answers
    logged after the checkpoint stay in preferences.jsonl, its settings file keeps the run's settings, nothing
    is moved to a stale file, and the right resume then replays them instead of asking the teacher again."""
    run = tmp_path / "run"
    train(train_cfg(run, stop_after_checkpoint=1))
    first = (run / "checkpoint.pt").read_bytes()
    train(train_cfg(run, resume=True, stop_after_checkpoint=2))
    # a crash after more answers than the last checkpoint holds: the first checkpoint is back in place
    (run / "checkpoint.pt").write_bytes(first)
    at_checkpoint = load_checkpoint(run / "checkpoint.pt")["state"]["sessions"]
    logged, settings = _answers(run), (run / "preferences.settings.json").read_text()
    assert len(logged) == 6 and at_checkpoint == 1  # 3 answers a session: 3 of them after the checkpoint
    with pytest.raises(ValueError, match=r"other settings \(teacher.eps_mistake: \(unset\) -> 0.3"):
        train(train_cfg(run, resume=True, teacher={"preset": "mistake", "eps_mistake": 0.3}))
    assert _answers(run) == logged and (run / "preferences.settings.json").read_text() == settings
    assert not list(run.glob("preferences.stale-*"))
    done = train(train_cfg(run, resume=True))
    assert done["replayed"] == 3 and done["queries"] == 12 and done["set_aside_logs"] == []
    assert _answers(run)[:6] == logged


def test_resume_ignores_the_labelers_address_and_names_each_changed_setting(tmp_path):
    """Trust probe case 9: teacher.port=18812 resume=true after a run on 18811 (what the busy-port message
    suggests) resumes; a setting that changes results is named with its old and new value."""
    import socket

    with socket.socket() as s:  # a port free now (the settings check binds it)
        s.bind(("127.0.0.1", 0))
        free = s.getsockname()[1]
    on = {p: parse_config({"teacher": {"preset": "human", "port": p, "timeout": t}, "logger": lg}).fingerprint()
          for p, t, lg in ((0, None, "csv"), (free, 30, ""))}
    assert on[0] == on[free] and "port" not in on[0]["teacher"] and "logger" not in on[0]
    path = tmp_path / "checkpoint.pt"
    saved = parse_config({"teacher": {"preset": "human", "port": 0}, "logger": "csv"}).fingerprint()
    save_checkpoint(path, {"config": {**saved, "logger": "csv", "teacher": {**saved["teacher"], "port": 18811}}})
    assert load_checkpoint(path, expected_config=on[free])["version"] == 3  # an earlier version kept port and logger
    other = parse_config({"teacher": {"preset": "human", "port": 0}, "feedback": {"budget": 50},
                          "method": {"name": "hybrid", "beta": 2.0}}).fingerprint()
    with pytest.raises(ValueError) as err:
        load_checkpoint(path, expected_config=other)
    message = str(err.value)
    assert "feedback.budget: 100 -> 50" in message and "method.beta: 3.0 -> 2.0" in message
    assert "port" not in message and "logger" not in message


@pytest.mark.slow  # long: run with -m slow (docs/testing.md)
def test_multirun_with_a_failing_job_finishes_the_others_and_reports_it(tmp_path):
    sweep = tmp_path / "sweep"
    cmd = [BENCHMARK, "-m", "pool=navigation", "budget=10",
           "update_every=5", "update_at=null", "eval_size=20", "num_candidates=10,500,12", f"hydra.sweep.dir={sweep}"]
    out = subprocess.run(cmd, capture_output=True, text=True, env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert out.returncode != 0  # the sweep reports its failure ...
    # the count: the episode split's
    assert re.search(r"num_candidates=500 exceeds the \d+ training segments", out.stderr)
    jobs = [json.loads(line) for line in (sweep / "jobs.jsonl").read_text().splitlines()]
    assert [j["status"] for j in jobs] == ["COMPLETED", "FAILED", "COMPLETED"]  # ... after running every job
    assert "num_candidates=500" in jobs[1]["overrides"] and "ValueError" in jobs[1]["error"]
    done = sorted(p.parent.parent.name for p in sweep.rglob("summary.json"))
    assert len(done) == 2 and all("num_candidates=500" not in d for d in done)
    status = json.loads((Path(jobs[1]["dir"]) / "job_status.json").read_text())
    assert status["status"] == "FAILED" and re.search(r"exceeds the \d+ training segments", status["traceback"])
    agg = subprocess.run([AGGREGATE, str(sweep), "--out",
                          str(tmp_path / "tables")], capture_output=True, text=True)
    assert agg.returncode == 0, agg.stderr[-2000:]
    skipped = (tmp_path / "tables" / "skipped.txt").read_text()
    assert re.search(r"failed \(ValueError: pool navigation: num_candidates=500 exceeds the \d+ training segments",
                     skipped)


def test_resume_in_an_empty_directory_says_so(tmp_path, monkeypatch, caplog):
    """Case 14: resume=true with nothing to resume from logs a warning naming the directory."""
    from pref_torchrl.trainers import pbrl

    from conftest import train_cfg

    class Built(Exception):
        pass

    def stop(*a, **k):
        raise Built

    monkeypatch.setattr(pbrl, "make_parallel_env", stop)
    with caplog.at_level(logging.WARNING), pytest.raises(Built):
        pbrl.train(train_cfg(tmp_path / "typo", resume=True))
    assert "resume=true but" in caplog.text and "holds no checkpoint.pt and no preference log" in caplog.text
