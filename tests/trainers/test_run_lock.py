"""RunDirLock: two runs never share a run directory; a killed holder's lock is taken over."""
from __future__ import annotations

import json
import logging
import os

import pytest

from conftest import lock_holder


def test_a_second_run_in_a_busy_run_dir_stops_naming_thelock_holder(tmp_path, caplog):
    """Case 3: the second run stops before building anything; a killed holder's lock is taken over."""
    import signal

    from pref_torchrl.trainers.pbrl import train
    from pref_torchrl.trainers.run_lock import RunDirLocked

    from conftest import train_cfg

    proc = lock_holder(tmp_path)
    try:
        with pytest.raises(RunDirLocked, match=rf"run directory {tmp_path} is in use by another run \(pid {proc.pid} "):
            train(train_cfg(tmp_path, seed=1))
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
