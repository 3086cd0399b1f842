"""Atomic checkpoints: a run's whole state in one file, written to a temp file then renamed."""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import torch

__all__ = ["save_checkpoint", "load_checkpoint", "CHECKPOINT_VERSION"]

CHECKPOINT_VERSION = 1


def save_checkpoint(path: str | Path, payload: dict[str, Any]) -> None:
    """Writes ``payload`` to ``path`` atomically (a crash leaves the previous checkpoint intact).

    Examples:
        >>> import tempfile, pathlib
        >>> from pref_torchrl.trainers.checkpoint import save_checkpoint, load_checkpoint
        >>> p = pathlib.Path(tempfile.mkdtemp()) / "ckpt.pt"
        >>> save_checkpoint(p, {"config": {"seed": 1}, "x": 3})
        >>> load_checkpoint(p, expected_config={"seed": 1})["x"]
        3
    """
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        torch.save({"version": CHECKPOINT_VERSION, **payload}, f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)  # atomic on POSIX


def load_checkpoint(path: str | Path, expected_config: dict | None = None) -> dict[str, Any]:
    """Loads a checkpoint, refusing one of another version or from a different run configuration.

    Raises:
        ValueError: wrong version, not a checkpoint, or a config that differs from
            ``expected_config`` (the differing keys are named).
    """
    path = Path(path)
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as err:
        raise ValueError(f"{path} is not a readable pref_torchrl checkpoint: {err}") from None
    if not isinstance(ckpt, dict) or ckpt.get("version") != CHECKPOINT_VERSION:
        raise ValueError(f"{path}: checkpoint version {ckpt.get('version') if isinstance(ckpt, dict) else None} "
                         f"is not the supported version {CHECKPOINT_VERSION}")
    if expected_config is not None and ckpt.get("config") != expected_config:
        saved = ckpt.get("config") or {}
        diff = sorted(k for k in set(saved) | set(expected_config) if saved.get(k) != expected_config.get(k))
        raise ValueError(f"{path} was written by a run with other settings ({diff}); "
                         "resume with the same config or start a new run directory")
    return ckpt
