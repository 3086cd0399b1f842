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
