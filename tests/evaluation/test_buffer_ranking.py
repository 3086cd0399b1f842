"""The replay-buffer ranking of a run's final learned reward (buffer_ranking)."""
from __future__ import annotations

import ast
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

import buffer_ranking
from buffer_ranking import ranking, ranking_table, run_ranking, window_returns
from pref_torchrl.trainers.checkpoint import save_checkpoint
from pref_torchrl.trainers.pbrl import train

from conftest import train_cfg

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """A tiny online run (checkpoint.pt as the trainer writes it, summary.json with method and seed)."""
    run = tmp_path_factory.mktemp("tiny") / "seed0"
    summary = train(train_cfg(run))
    (run / "summary.json").write_text(json.dumps({**summary, "method": "hybrid", "seed": 0}))
    return run, summary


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
    with pytest.raises(ValueError, match=r"^segment_length=5: no trajectory in the buffer has 5 steps "
                                         r"\(the longest of its 4 steps has 4\)$"):
        window_returns(s, segment_length=5)
    with pytest.raises(KeyError, match="next.pref_reward"):
        window_returns({k: v for k, v in s.items() if k != "next.pref_reward"})


def test_a_tiny_runs_checkpoint_is_read_and_tabled(tiny_run, tmp_path, capsys):
    runs = tmp_path / "runs"
    run = runs / "hybrid" / "seed0"
    shutil.copytree(tiny_run[0], run)
    summary = tiny_run[1]
    r = run_ranking(run, segment_length=20)
    # the trainer's checkpoint, replay buffer included, holds tensors and plain values only
    ckpt = torch.load(run / "checkpoint.pt", map_location="cpu", weights_only=True)
    stored = ckpt["replay_buffer"]["_storage"]
    # one env, fixed-horizon episodes of 100 steps written in order: windows are the storage's 20-step blocks
    n, data = stored["_len"], stored["_storage"]
    assert n == summary["frames"] and torch.all(data["collector.traj_ids"][:n].view(-1, 100).diff(dim=1) == 0)
    w = window_returns(data, 20, length=n)
    assert np.allclose(w["true"], data["next.reward"][:n].view(-1, 20).sum(1).numpy())
    assert np.allclose(w["learned"], data["next.pref_reward"][:n].view(-1, 20).sum(1).numpy(), atol=1e-4)
    assert r["windows"] == n // 20 and r["failures"] == n // 40  # the lower half (no success entry)
    assert -1.0 <= r["rho"] <= 1.0 and np.isnan(r["auc_success"])
    buffer_ranking.main([str(runs), "--segment-length", "20", "--out", str(tmp_path / "t.md")])
    out = capsys.readouterr().out
    assert "| hybrid | 0 |" in out and (tmp_path / "t.md").read_text() == out and "left out" not in out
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


class _WritesAMarker:
    """Pickles as a call of ``Path.touch``: what a crafted checkpoint's replay buffer could run instead."""

    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (self.marker,))


def test_a_crafted_checkpoint_runs_no_code_and_is_named(tmp_path, capsys):
    # beside a copied summary.json, as a run directory shared by someone else would be
    run = tmp_path / "runs" / "hybrid" / "seed0"
    run.mkdir(parents=True)
    (run / "summary.json").write_text(json.dumps({"method": "hybrid", "seed": 0}))
    marker = tmp_path / "ran"
    torch.save({"version": 3, "config": {}, "replay_buffer": _WritesAMarker(marker)}, run / "checkpoint.pt")
    with pytest.raises(ValueError, match=rf"^{run}/checkpoint.pt is not a readable pref_torchrl checkpoint "
                                         r"\(.*which are not loaded because loading them could run code\)"):
        run_ranking(run, segment_length=20)
    assert not marker.exists()
    with pytest.raises(SystemExit) as exit_:
        buffer_ranking.main([str(tmp_path / "runs"), "--segment-length", "20"])
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and not marker.exists()
    assert f"python launch/buffer_ranking.py: error: no run under {tmp_path / 'runs'} could be " \
           f"tabled: {run}/checkpoint.pt is not a readable pref_torchrl checkpoint" in err and "Traceback" not in err


def _torch_loads(path: Path):
    """(line, weights_only given) of each ``torch.load(...)`` call in a Python file."""
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "load" \
                and isinstance(node.func.value, ast.Name) and node.func.value.id == "torch":
            kw = {k.arg: k.value for k in node.keywords}
            given = kw.get("weights_only")
            yield node.lineno, given.value if isinstance(given, ast.Constant) else given


def test_no_code_path_loads_a_checkpoint_that_may_run_code():
    """Every torch.load in the package, the launch scripts, the benchmarks and the tests says weights_only=True
    (the default of older torch versions is to unpickle anything), and none of their files says it is False
    (this file names the string it looks for, so it is not scanned for it)."""
    files = [f for d in ("pref_torchrl", "launch", "benchmarks", "tests") for f in sorted((ROOT / d).rglob("*"))
             if f.is_file() and f.suffix in (".py", ".sh", ".md", ".yaml", ".txt") and f != Path(__file__).resolve()]
    assert len([f for f in files if f.suffix == ".py"]) > 50  # the scan sees the source
    unsafe = [f"{f.relative_to(ROOT)}:{i}" for f in files for i, line in enumerate(f.read_text().splitlines(), 1)
              if "weights_only=false" in line.replace(" ", "").lower()]
    assert unsafe == []
    loads = [(f"{f.relative_to(ROOT)}:{line}", given) for f in files if f.suffix == ".py"
             for line, given in _torch_loads(f)]
    assert loads and all(given is True for _, given in loads), loads


def _corrupt(run: Path, how: str) -> None:
    ckpt, summary = run / "checkpoint.pt", run / "summary.json"
    if how == "truncated":
        ckpt.write_bytes(ckpt.read_bytes()[: ckpt.stat().st_size // 2])
    elif how == "empty":
        ckpt.write_bytes(b"")
    elif how == "random":
        ckpt.write_bytes(np.random.default_rng(0).bytes(4096))
    elif how == "no_buffer":  # a checkpoint of another kind (a model run's model.pt, say)
        save_checkpoint(ckpt, {"config": {}, "ensemble": {"w": torch.zeros(2)}})
    elif how == "cut_summary":
        summary.write_text('{"method": "hybrid", "seed": 5, "fra')
    elif how == "no_seed":
        summary.write_text('{"method": "hybrid", "frames": 800}')


def test_a_bad_run_is_listed_with_its_reason_and_the_others_are_tabled(tiny_run, tmp_path, capsys):
    runs = tmp_path / "runs"
    kinds = ["good", "truncated", "empty", "random", "no_buffer", "cut_summary", "no_seed"]
    for seed, how in enumerate(kinds):
        run = runs / "hybrid" / f"seed{seed}"
        shutil.copytree(tiny_run[0], run)
        (run / "summary.json").write_text(json.dumps({**tiny_run[1], "method": "hybrid", "seed": seed}))
        _corrupt(run, how)
    buffer_ranking.main([str(runs), "--segment-length", "20"])
    out = capsys.readouterr().out
    good = ranking(window_returns(*(lambda s: (s["_storage"], 20, s["_len"]))(
        torch.load(tiny_run[0] / "checkpoint.pt", weights_only=True)["replay_buffer"]["_storage"])))
    assert f"| hybrid | 0 | {good['rho']:.2f} | {good['rho']:.2f} |" in out  # the good seed alone
    left = [line for line in out.splitlines() if line.startswith("- left out: ")]
    ckpt = runs / "hybrid" / "seed{}" / "checkpoint.pt"
    unreadable = "is not a readable pref_torchrl checkpoint (it is cut short, not a checkpoint, or holds objects"
    assert len(left) == 6
    assert left[0].startswith(f"- left out: {str(ckpt).format(1)} {unreadable}")
    assert left[0].endswith("PytorchStreamReader failed reading zip archive: failed finding central directory. "
                            "This is an internal miniz error. If you are seeing this error, there is a high "
                            "likelihood that your checkpoint file is corrupted. This can happen if the checkpoint "
                            "was not saved properly, was transferred incorrectly, or the file was modified after "
                            "saving.")
    assert left[1] == f"- left out: {str(ckpt).format(2)} {unreadable} other than tensors and plain values, which " \
                      "are not loaded because loading them could run code): EOFError"
    assert left[2].startswith(f"- left out: {str(ckpt).format(3)} {unreadable}")
    assert left[3] == f"- left out: {str(ckpt).format(4)} holds no replay buffer (a replay_buffer entry with its " \
                      "_storage and _len; the checkpoint's entries: version, config, ensemble): it is not an online " \
                      "run's checkpoint"
    assert left[4] == f"- left out: {runs / 'hybrid' / 'seed5' / 'summary.json'}: unreadable (Unterminated string " \
                      "starting at: line 1 column 33 (char 32))"
    assert left[5] == f"- left out: {runs / 'hybrid' / 'seed6' / 'summary.json'}: needs a method and an integer " \
                      "seed (it holds {'method': 'hybrid', 'seed': None})"
    # windows longer than any episode (100 steps): each run says so, and with none tabled the CLI refuses
    with pytest.raises(SystemExit) as exit_:
        buffer_ranking.main([str(runs), "--segment-length", "101"])
    err = capsys.readouterr().err
    n = tiny_run[1]["frames"]
    assert exit_.value.code == 2 and "Traceback" not in err and err.startswith("usage: ")
    message = err.strip().splitlines()[-1]  # one line, after the usage
    assert message.startswith(f"python launch/buffer_ranking.py: error: no run under {runs} could")
    assert f"could be tabled: {str(ckpt).format(0)}: segment_length=101: no trajectory in the buffer has 101 " \
           f"steps (the longest of its {n} steps has 100); {str(ckpt).format(1)} {unreadable}" in message
