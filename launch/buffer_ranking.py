"""How an online run's final learned reward ranks what its agent actually did.

    python launch/buffer_ranking.py results/online/runs_online_drawer_close \
        --out results/online/drawer_close/buffer_ranking.md

The held-out rho of a run (``history.csv``) ranks a fixed set of segments cut before training. This
asks the replay buffer instead: every transition the agent collected, with ``("next", "reward")``
(the env's reward) beside ``("next", "pref_reward")`` (the learned reward, relabelled after the last
reward update). The buffer is cut into windows of ``segment_length`` consecutive steps of one
trajectory (a trajectory's remainder shorter than that is dropped), and for each run:

* ``rho``: Spearman's rho between the windows' true and learned returns, over all of them;
* ``rho_failures``: the same among the windows with no success step (where the env reports
  ``success``), or else among the lower half of the true returns: the order a reward must get
  right for SAC to climb from failing behaviour towards the task, and the order a star of
  "champion > X" labels leaves unconstrained (results/feedback/README.md, "the hybrid's
  collapse");
* ``auc_success``: the probability that a step with success gets a higher learned reward than
  one without (Mann-Whitney), where the env reports success.

It reads ``checkpoint.pt`` of each run, which the sweeps keep locally but git does not track
(``.gitignore``: 80 MB each on drawer-close); rerunning a sweep regenerates them. A checkpoint is
read by :func:`~pref_torchrl.trainers.checkpoint.load_checkpoint`, which unpickles tensors and
plain values only: a copied run directory cannot run code here. A run that cannot be read (a
checkpoint cut short or of another kind, a summary cut short, no trajectory as long as
``segment_length``) is listed under the table with its reason and the other runs are tabled.

Examples:
    >>> import torch
    >>> from buffer_ranking import window_returns, ranking
    >>> true = torch.arange(8.0)                                    # one trajectory of 8 steps
    >>> w = window_returns({"next.reward": true, "next.pref_reward": -true,
    ...                     "collector.traj_ids": torch.zeros(8, dtype=torch.long)}, segment_length=2)
    >>> w["true"].tolist(), w["learned"].tolist()
    ([1.0, 5.0, 9.0, 13.0], [-1.0, -5.0, -9.0, -13.0])
    >>> round(ranking(w)["rho"], 2)
    -1.0
"""
from __future__ import annotations

import argparse
import json
import logging
import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import torch

from pref_torchrl.trainers.checkpoint import load_checkpoint

logger = logging.getLogger(__name__)

__all__ = ["window_returns", "ranking", "run_ranking", "ranking_table", "main"]

#: the buffer entries read, by their names in a checkpoint's flattened storage (``"next.reward"``)
TRUE_KEY, LEARNED_KEY, SUCCESS_KEY, TRAJ_KEY, ORDER_KEY = (
    "next.reward", "next.pref_reward", "next.success", "collector.traj_ids", "step_id")


def _flat(values: torch.Tensor, n: int) -> np.ndarray:
    return values[:n].reshape(n, -1)[:, 0].double().numpy()


def window_returns(storage: Mapping[str, torch.Tensor], segment_length: int = 50,
                   length: int | None = None) -> dict[str, np.ndarray]:
    """Cuts a buffer's storage into windows of one trajectory and sums them.

    Args:
        storage (Mapping[str, torch.Tensor]): flattened entries (``"next.reward"``, ...), as a
            replay buffer's ``state_dict()["_storage"]["_storage"]`` holds them; ``"next.success"``
            and ``"step_id"`` (the order steps were collected in) are optional.
        segment_length (int): steps per window.
        length (int | None): the filled part of the storage (its ``_len``); all of it if ``None``.

    Returns:
        ``true`` and ``learned`` window returns; ``success``: whether a window holds a success
        step (``None`` where the storage has no success entry); ``step_true`` / ``step_learned`` /
        ``step_success``: the per-step values of the windows' steps.
    """
    if segment_length < 1:
        raise ValueError(f"segment_length={segment_length!r}: must be >= 1")
    for key in (TRUE_KEY, LEARNED_KEY, TRAJ_KEY):
        if key not in storage:
            raise KeyError(f"the buffer has no {key!r} entry (it holds {sorted(storage)})")
    n = int(storage[TRUE_KEY].shape[0] if length is None else length)
    true, learned = _flat(storage[TRUE_KEY], n), _flat(storage[LEARNED_KEY], n)
    traj = storage[TRAJ_KEY][:n].reshape(n, -1)[:, 0].numpy()
    success = _flat(storage[SUCCESS_KEY], n) > 0 if SUCCESS_KEY in storage else None
    # steps in collection order (a wrapped-around circular storage is not), grouped by trajectory
    order = _flat(storage[ORDER_KEY], n) if ORDER_KEY in storage else np.arange(n)
    idx = np.lexsort((order, traj))
    windows: list[np.ndarray] = []
    for t in np.unique(traj):
        steps = idx[traj[idx] == t]
        for k in range(len(steps) // segment_length):
            windows.append(steps[k * segment_length:(k + 1) * segment_length])
    if not windows:
        longest = int(np.unique(traj, return_counts=True)[1].max()) if n else 0
        raise ValueError(f"segment_length={segment_length}: no trajectory in the buffer has {segment_length} steps "
                         f"(the longest of its {n} steps has {longest})")
    w = np.stack(windows)
    return {"true": true[w].sum(1), "learned": learned[w].sum(1),
            "success": None if success is None else success[w].any(1),
            "step_true": true[w].ravel(), "step_learned": learned[w].ravel(),
            "step_success": None if success is None else success[w].ravel()}


def ranking(windows: Mapping[str, np.ndarray | None]) -> dict[str, float]:
    """Spearman's rho over all windows and among the failing ones, and the success AUC (see the module)."""
    from scipy.stats import mannwhitneyu, spearmanr

    def rho(mask=None):
        t, p = windows["true"], windows["learned"]
        if mask is not None:
            t, p = t[mask], p[mask]
        if len(t) < 3 or np.ptp(t) == 0 or np.ptp(p) == 0:
            return math.nan  # a constant side has no order
        return float(spearmanr(t, p).statistic)

    success = windows.get("success")
    if success is not None:
        failing = ~success
    else:  # the lower half by rank (ties at the median broken by collection order)
        failing = np.zeros(len(windows["true"]), dtype=bool)
        failing[np.argsort(windows["true"], kind="stable")[: len(failing) // 2]] = True
    out = {"windows": float(len(windows["true"])), "failures": float(failing.sum()), "rho": rho(),
           "rho_failures": rho(failing), "auc_success": math.nan}
    step_success = windows.get("step_success")
    if step_success is not None and step_success.any() and (~step_success).any():
        p = windows["step_learned"]
        u = mannwhitneyu(p[step_success], p[~step_success]).statistic
        out["auc_success"] = float(u / (step_success.sum() * (~step_success).sum()))
    return out


def run_ranking(run_dir: str | Path, segment_length: int = 50) -> dict[str, float]:
    """:func:`ranking` of the replay buffer in ``run_dir/checkpoint.pt``.

    Raises:
        FileNotFoundError: there is no ``checkpoint.pt``.
        ValueError: the checkpoint is unreadable (cut short, not a checkpoint, or holding objects
            other than tensors and plain values, which are not loaded since loading them could
            run code), holds no replay buffer, or has no trajectory of ``segment_length`` steps;
            the message names the file.
    """
    path = Path(run_dir) / "checkpoint.pt"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no checkpoint (git does not track them: rerun the sweep to make it)")
    ckpt = load_checkpoint(path)  # weights_only: a crafted pickle is refused before any of it runs
    buffer = ckpt.get("replay_buffer")
    storage = buffer.get("_storage") if isinstance(buffer, Mapping) else None
    if not (isinstance(storage, Mapping) and isinstance(storage.get("_storage"), Mapping) and "_len" in storage):
        raise ValueError(f"{path} holds no replay buffer (a replay_buffer entry with its _storage and _len; the "
                         f"checkpoint's entries: {', '.join(map(str, ckpt))}): it is not an online run's checkpoint")
    try:
        windows = window_returns(storage["_storage"], segment_length, length=int(storage["_len"]))
    except KeyError as err:  # str() of a KeyError quotes its message
        raise ValueError(f"{path}: {err.args[0]}") from None
    except ValueError as err:
        raise ValueError(f"{path}: {err}") from None
    except (TypeError, IndexError, RuntimeError, AttributeError) as err:  # entries of the wrong kind or shape
        raise ValueError(f"{path}: its replay buffer is not the trainer's ({type(err).__name__}: {err})") from None
    return ranking(windows)


def _runs(runs_dir: Path) -> tuple[list[tuple[str, int, Path]], list[str]]:
    """(method, seed, run dir) of each run with a summary and a checkpoint, by method then seed, and a
    line naming each run left out and why."""
    found, left_out = [], []
    for summary in sorted(runs_dir.glob("*/seed*/summary.json")):
        if not (summary.parent / "checkpoint.pt").is_file():
            left_out.append(f"{summary.parent}: no checkpoint.pt")
            continue
        try:
            s = json.loads(summary.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
            left_out.append(f"{summary}: unreadable ({err})")
            continue
        try:
            found.append((str(s["method"]), int(s["seed"]), summary.parent))
        except (KeyError, TypeError, ValueError):
            got = {k: s.get(k) for k in ("method", "seed")} if isinstance(s, dict) else type(s).__name__
            left_out.append(f"{summary}: needs a method and an integer seed (it holds {got})")
    return sorted(found, key=lambda r: (r[0], r[1])), left_out


def _fmt(x: float) -> str:
    return "n/a" if not math.isfinite(x) else f"{x:.2f}"


def ranking_table(runs_dirs: list[str | Path], segment_length: int = 50) -> str:
    """One markdown row per (runs directory, method): each seed's rho, rho among failures, success AUC.

    A method's row is named by its runs directory too when several are given (a probe's hybrid is
    not the main table's). A run that cannot be read is left out, logged, and listed under the
    table with its reason (``- left out: <file>: <reason>``); the other runs are tabled.

    Raises:
        FileNotFoundError: no run has both ``summary.json`` and ``checkpoint.pt`` (a fresh clone).
        ValueError: runs were found but none could be tabled (each is named with its reason).
    """
    dirs = [Path(d) for d in runs_dirs]
    header = [f"Final learned reward against the true one over each run's replay buffer ({segment_length}-step "
              "windows of one trajectory; rho among failures: windows with no success step, or the lower half "
              "of the true returns where the env reports no success):", "",
              "| method | seeds | rho, all windows (per seed) | mean | rho among failures (per seed) | mean | "
              "success AUC (per seed) | mean |", "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    lines = list(header)
    left_out: list[str] = []
    for d in dirs:
        rows: dict[str, list] = {}
        runs, skipped = _runs(d)
        left_out += skipped
        for method, seed, run in runs:
            try:
                result = run_ranking(run, segment_length)
            except (FileNotFoundError, ValueError) as err:  # one bad run never hides the others
                left_out.append(str(err))
                continue
            rows.setdefault(method, []).append((seed, result))
        for method, seeds in rows.items():
            name = f"{method} ({d.name})" if len(dirs) > 1 else method
            cells = [name, ", ".join(str(s) for s, _ in seeds)]
            for key in ("rho", "rho_failures", "auc_success"):
                vals = [r[key] for _, r in seeds]
                finite = [v for v in vals if math.isfinite(v)]
                cells += [" / ".join(_fmt(v) for v in vals), _fmt(float(np.mean(finite))) if finite else "n/a"]
            lines.append("| " + " | ".join(cells) + " |")
    where = ", ".join(map(str, dirs))
    left_out.sort()  # by run directory (each line starts with its file)
    if len(lines) == len(header):
        if all(line.endswith(": no checkpoint.pt") for line in left_out):
            # checkpoints are untracked: a fresh clone has the summaries but none of them
            raise FileNotFoundError(f"no run under {where} has both summary.json and checkpoint.pt (git does not "
                                    "track checkpoints: rerun the sweep to make them)")
        raise ValueError(f"no run under {where} could be tabled: {'; '.join(left_out)}")
    for line in left_out:
        logger.warning("left out: %s", line)
    if left_out:
        lines += [""] + [f"- left out: {line}" for line in left_out]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="python launch/buffer_ranking.py",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("runs", nargs="+", help="runs directories (<runs>/<method>/seed<k>/checkpoint.pt)")
    p.add_argument("--segment-length", type=int, default=50, help="steps per window (default 50)")
    p.add_argument("--out", default=None, help="write the table here as well as to stdout")
    args = p.parse_args(argv)
    if args.segment_length < 1:
        p.error(f"--segment-length must be >= 1, got {args.segment_length}")
    for d in args.runs:
        if not Path(d).is_dir():
            p.error(f"runs directory {d!r} does not exist")
    try:
        table = ranking_table(args.runs, args.segment_length)
    except (FileNotFoundError, ValueError) as err:  # a clean clone (checkpoints untracked), or no readable run
        p.error(str(err))
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(table)
    print(table, end="")  # the CLI's own output


if __name__ == "__main__":
    main()
