"""The benchmark job (pref_torchrl.benchmark.job): jobs sharing a directory keep their own runs."""
from __future__ import annotations

import pytest

from conftest import lock_holder


def test_two_benchmarks_in_one_job_directory_do_not_mix(tmp_path, monkeypatch):
    """Case 3 for the benchmark: a job directory held by a live run refuses a second benchmark job."""
    import signal
    from pathlib import Path

    from hydra import compose, initialize_config_dir

    from pref_torchrl.benchmark import main
    from pref_torchrl.trainers.run_lock import RunDirLocked

    with initialize_config_dir(config_dir=str(Path(__file__).resolve().parents[2] / "conf"), version_base=None):
        cfg = compose("reward_benchmark", overrides=["pool=navigation", "budget=4"])
    proc = lock_holder(tmp_path)
    monkeypatch.chdir(tmp_path)  # Hydra's job directory
    try:
        with pytest.raises(RunDirLocked, match=rf"is in use by another run \(pid {proc.pid} "):
            main(cfg)  # Hydra's main runs a composed config in this process
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert not (tmp_path / "preferences.jsonl").exists()


def _job(tmp_path, *overrides):
    """One benchmark job (navigation pool, budget 10) run in ``tmp_path`` as Hydra would run it; its summary."""
    import json
    from pathlib import Path

    from hydra import compose, initialize_config_dir

    from pref_torchrl.benchmark import main

    with initialize_config_dir(config_dir=str(Path(__file__).resolve().parents[2] / "conf"), version_base=None):
        cfg = compose("reward_benchmark", overrides=["pool=navigation", "budget=10", "method=hybrid", "seed=0",
                                                      "method.num_members=3", "reward_model.max_steps=20",
                                                      *overrides])
    main(cfg)
    return json.loads((tmp_path / "summary.json").read_text())


def test_a_rerun_under_other_settings_never_replays_the_old_answers(tmp_path, monkeypatch, caplog):
    """Issue 20, case 1: a log made under other settings is set aside (never deleted), not replayed."""
    import json
    import logging

    from pref_torchrl.teachers import PreferenceLog

    monkeypatch.chdir(tmp_path)  # Hydra's job directory
    oracle = _job(tmp_path)
    assert oracle["teacher"] == "oracle" and oracle["replayed"] == 0 and oracle["wrong_human"] == 0
    log = PreferenceLog(tmp_path / "preferences.jsonl")
    oracle_answers = [r["label"] for r in log.read()]

    # the same directory, another teacher (every answer wrong), skip_done=false
    with caplog.at_level(logging.WARNING):
        wrong = _job(tmp_path, "teacher=mistake", "+teacher.eps_mistake=1", "skip_done=false")
    assert wrong["teacher"] == "mistake" and wrong["replayed"] == 0
    assert wrong["wrong_human"] == 10 and wrong["final_rho"] < 0 < oracle["final_rho"]
    assert log.read_settings()["teacher"]["preset"] == "mistake"  # recorded beside the log
    assert wrong["set_aside_logs"] == ["preferences.stale-0.jsonl"]
    stale = PreferenceLog(tmp_path / "preferences.stale-0.jsonl")
    assert [r["label"] for r in stale.read()] == oracle_answers  # kept, not deleted
    assert stale.read_settings()["teacher"]["preset"] == "oracle"  # with the settings it was given under
    assert "teacher.eps_mistake: (unset) -> 1;" in caplog.text
    assert "teacher.preset: 'oracle' -> 'mistake'" in caplog.text

    # a killed job (no summary.json) rerun with other settings: the same
    (tmp_path / "summary.json").unlink()
    again = _job(tmp_path)
    assert again["teacher"] == "oracle" and again["replayed"] == 0 and again["wrong_human"] == 0
    assert again["final_rho"] == pytest.approx(oracle["final_rho"], abs=1e-6)
    assert again["set_aside_logs"] == ["preferences.stale-1.jsonl"]

    # ... and with the same settings, its answers are replayed (the run is seeded), none differs, also
    # when the log was written before a setting was added (reward_model.weight_decay: it ran with 0)
    settings = log.read_settings()
    del settings["reward_model"]["weight_decay"]
    log.write_settings(settings)
    (tmp_path / "summary.json").unlink()
    resumed = _job(tmp_path)
    assert resumed["replayed"] == 10 and resumed["replay_mismatches"] == 0 and resumed["set_aside_logs"] == []

    # a log whose last answer is not what the teacher gives (an earlier one would change the next queries):
    # the mismatch is counted in the summary and named in the log
    records = log.read()
    assert records[-1]["label"] != 0.5
    records[-1]["label"] = 1.0 - records[-1]["label"]
    (tmp_path / "preferences.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
    (tmp_path / "summary.json").unlink()
    caplog.clear()
    with caplog.at_level(logging.WARNING):
        tampered = _job(tmp_path)
    assert tampered["replayed"] == 10 and tampered["replay_mismatches"] == 1
    assert caplog.text.count("is not what the teacher answers now") == 1 and "query 10 (segments" in caplog.text
