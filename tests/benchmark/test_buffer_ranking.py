"""The replay-buffer ranking of a run's final learned reward (pref_torchrl.benchmark.buffer_ranking)."""
from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from pref_torchrl.benchmark import buffer_ranking
from pref_torchrl.benchmark.buffer_ranking import ranking, ranking_table, run_ranking, window_returns
from pref_torchrl.trainers.pbrl import train

from conftest import train_cfg


def _storage(true, learned, traj, order=None, success=None):
    out = {"next.reward": torch.as_tensor(true, dtype=torch.float32)[:, None],
           "next.pref_reward": torch.as_tensor(learned, dtype=torch.float32)[:, None],
           "collector.traj_ids": torch.as_tensor(traj)}
    if order is not None:
        out["step_id"] = torch.as_tensor(order)
    if success is not None:
        out["next.success"] = torch.as_tensor(success)[:, None]
    return out


def test_windows_stay_within_a_trajectory_and_follow_collection_order():
    # two trajectories written interleaved, and out of order in the storage (a wrapped circular buffer)
    order = np.array([5, 0, 6, 1, 7, 2, 8, 3, 9, 4])
    traj = np.array([1, 0, 1, 0, 1, 0, 1, 0, 1, 0])
    true = order.astype(float)  # the step's place in collection order
    w = window_returns(_storage(true, 2 * true, traj, order=order), segment_length=2)
    # trajectory 0 holds steps 0-4: windows (0, 1), (2, 3), its remainder 4 dropped; trajectory 1 steps 5-9
    assert w["true"].tolist() == [1.0, 5.0, 11.0, 15.0]
    assert w["learned"].tolist() == [2.0, 10.0, 22.0, 30.0]
    assert w["success"] is None
    # the filled part only: a storage longer than its _len
    w = window_returns(_storage(np.r_[true, [99.0] * 4], np.r_[true, [99.0] * 4], np.r_[traj, [0] * 4],
                                order=np.r_[order, [10, 11, 12, 13]]), segment_length=2, length=10)
    assert w["true"].tolist() == [1.0, 5.0, 11.0, 15.0]


def test_failures_are_the_windows_without_success_else_the_lower_half():
    true = np.arange(12.0)
    learned = np.r_[-true[:8], true[8:] + 100]  # right between classes, backwards among the failures
    success = np.r_[[False] * 8, [True] * 4]
    r = ranking(window_returns(_storage(true, learned, np.zeros(12, dtype=int), success=success), segment_length=1))
    assert r["windows"] == 12 and r["failures"] == 8
    assert r["rho_failures"] == pytest.approx(-1.0)
    assert r["auc_success"] == pytest.approx(1.0)
    assert -1.0 < r["rho"] < 1.0
    # without a success entry: the lower half of the true returns (6 of 12), and no AUC
    r = ranking(window_returns(_storage(true, learned, np.zeros(12, dtype=int)), segment_length=1))
    assert r["failures"] == 6 and r["rho_failures"] == pytest.approx(-1.0) and np.isnan(r["auc_success"])
    # a constant learned reward has no order
    r = ranking(window_returns(_storage(true, np.zeros(12), np.zeros(12, dtype=int)), segment_length=1))
    assert np.isnan(r["rho"])


def test_bad_input_is_named():
    s = _storage(np.arange(4.0), np.arange(4.0), np.zeros(4, dtype=int))
    with pytest.raises(ValueError, match="segment_length=0"):
        window_returns(s, segment_length=0)
    with pytest.raises(ValueError, match="no trajectory in the buffer has 5 steps"):
        window_returns(s, segment_length=5)
    with pytest.raises(KeyError, match="next.pref_reward"):
        window_returns({k: v for k, v in s.items() if k != "next.pref_reward"})


def test_a_tiny_runs_checkpoint_is_read_and_tabled(tmp_path, capsys):
    runs = tmp_path / "runs"
    run = runs / "hybrid" / "seed0"
    summary = train(train_cfg(run))
    r = run_ranking(run, segment_length=20)
    ckpt = torch.load(run / "checkpoint.pt", map_location="cpu", weights_only=False)
    stored = ckpt["replay_buffer"]["_storage"]
    # one env, fixed-horizon episodes of 100 steps written in order: windows are the storage's 20-step blocks
    n, data = stored["_len"], stored["_storage"]
    assert n == summary["frames"] and torch.all(data["collector.traj_ids"][:n].view(-1, 100).diff(dim=1) == 0)
    w = window_returns(data, 20, length=n)
    assert np.allclose(w["true"], data["next.reward"][:n].view(-1, 20).sum(1).numpy())
    assert np.allclose(w["learned"], data["next.pref_reward"][:n].view(-1, 20).sum(1).numpy(), atol=1e-4)
    assert r["windows"] == n // 20 and r["failures"] == n // 40  # the lower half (no success entry)
    assert -1.0 <= r["rho"] <= 1.0 and np.isnan(r["auc_success"])
    (run / "summary.json").write_text(json.dumps({**summary, "method": "hybrid", "seed": 0}))
    buffer_ranking.main([str(runs), "--segment-length", "20", "--out", str(tmp_path / "t.md")])
    out = capsys.readouterr().out
    assert "| hybrid | 0 |" in out and (tmp_path / "t.md").read_text() == out
    with pytest.raises(FileNotFoundError, match="no checkpoint"):
        run_ranking(tmp_path)
    with pytest.raises(SystemExit):
        buffer_ranking.main([str(tmp_path / "missing")])
    assert "does not exist" in capsys.readouterr().err
    assert ranking_table([runs], 20).count("\n| hybrid") == 1
    (run / "checkpoint.pt").unlink()  # a fresh clone: summaries tracked, checkpoints not
    with pytest.raises(FileNotFoundError, match="no run under .* has both summary.json and checkpoint.pt"):
        ranking_table([runs], 20)
    with pytest.raises(SystemExit):  # the CLI says so as a usage error, not a traceback
        buffer_ranking.main([str(runs)])
    assert "has both summary.json and checkpoint.pt" in capsys.readouterr().err
