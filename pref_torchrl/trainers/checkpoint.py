"""Atomic checkpoints: a run's whole state in one file, written to a temp file then renamed.

Loading never runs code from the file: ``torch.load(weights_only=True)`` unpickles only
tensors, containers and plain values. The two richer objects a run's state holds are stored
as those: a NumPy array (NumPy's RNG state) as a tensor plus its dtype, a ``TensorDict``
(the segment store) as its dict of tensors plus its batch size; :func:`load_checkpoint` builds
them back. Anything else in a payload is refused when it is saved, not when it is loaded.
"""
from __future__ import annotations

import os
import re
from collections import OrderedDict
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase

from ..run_settings import settings_diff

__all__ = ["save_checkpoint", "load_checkpoint", "CHECKPOINT_VERSION"]

#: 2: numpy arrays and TensorDicts stored as tensors, loaded with ``weights_only=True``;
#: 3: the collector's counters without the ground-truth auto-label counts (now the run's
#: ``ground_truth`` entry) and the frame counter of ``StepIds`` (``step_ids``)
CHECKPOINT_VERSION = 3

_ND, _TD = "__pref_torchrl_ndarray__", "__pref_torchrl_tensordict__"
_PLAIN = (int, float, str, bool, type(None), torch.Tensor, torch.Size, torch.dtype, torch.device)


def _encode(obj: Any, where: str = "payload") -> Any:
    if isinstance(obj, TensorDictBase):
        return {_TD: _encode(obj.to_dict(), where), "batch_size": list(obj.batch_size)}
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind not in "biuf":  # bool, int, uint, float: exact through int64 / float64
            raise TypeError(f"checkpoint {where}: a numpy array of dtype {obj.dtype} cannot be checkpointed")
        return {_ND: torch.from_numpy(np.ascontiguousarray(obj).astype(np.float64 if obj.dtype.kind == "f"
                                                                        else np.int64)),
                "dtype": obj.dtype.str}
    if isinstance(obj, np.generic):  # numpy scalars: plain Python values
        return obj.item()
    if isinstance(obj, _PLAIN):  # before tuples: torch.Size is a tuple that must stay a torch.Size
        return obj
    if isinstance(obj, dict):
        out = {k: _encode(v, f"{where}[{k!r}]") for k, v in obj.items()}
        return _ordered_like(obj, out, lambda v: _encode(v, where))
    if isinstance(obj, (list, tuple)):
        items = [_encode(v, f"{where}[{i}]") for i, v in enumerate(obj)]
        return items if isinstance(obj, list) else tuple(items)
    raise TypeError(f"checkpoint {where}: a {type(obj).__module__}.{type(obj).__name__} cannot be checkpointed "
                    "(only tensors, numpy arrays, TensorDicts, containers and plain values load safely)")


def _ordered_like(obj: dict, out: dict, convert) -> dict:
    """``out`` as an OrderedDict when ``obj`` is one, with its attributes: a state dict's
    ``_metadata`` (TensorDict's holds batch size and names, which a replay buffer's storage needs)."""
    if not isinstance(obj, OrderedDict):
        return out
    new = OrderedDict(out)
    for name, value in vars(obj).items():
        setattr(new, name, convert(value))
    return new


def _decode(obj: Any) -> Any:
    if isinstance(obj, dict):
        if _TD in obj:
            return TensorDict(_decode(obj[_TD]), batch_size=obj["batch_size"])
        if _ND in obj:
            return obj[_ND].numpy().astype(np.dtype(obj["dtype"]))
        out = {k: _decode(v) for k, v in obj.items()}
        return _ordered_like(obj, out, _decode)
    if type(obj) is list:
        return [_decode(v) for v in obj]
    if type(obj) is tuple:  # not torch.Size, a tuple that stays what it is
        return tuple(_decode(v) for v in obj)
    return obj


def save_checkpoint(path: str | Path, payload: dict[str, Any]) -> None:
    """Writes ``payload`` to ``path`` atomically (a crash leaves the previous checkpoint intact).

    Raises:
        TypeError: the payload holds an object that could not be loaded back without running
            code from the file (the offending entry is named).

    Examples:
        >>> import tempfile, pathlib
        >>> from pref_torchrl.trainers.checkpoint import save_checkpoint, load_checkpoint
        >>> p = pathlib.Path(tempfile.mkdtemp()) / "ckpt.pt"
        >>> save_checkpoint(p, {"config": {"seed": 1}, "x": 3})
        >>> load_checkpoint(p, expected_config={"seed": 1})["x"]
        3
    """
    path = Path(path)
    data = _encode({"version": CHECKPOINT_VERSION, **payload})  # before anything is written
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        torch.save(data, f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)  # atomic on POSIX


def _load_error_reason(err: Exception) -> str:
    """The part of ``torch.load``'s error that says what is wrong with the file.

    A refused unpickle comes with a paragraph of advice (load it unsafely, allow-list the global) that must not
    be repeated to whoever holds a crafted file: the reason is the callable it pickles ("GLOBAL posix.system"),
    or what the unpickler found after "WeightsUnpickler error:" (random bytes: "Unsupported operand 204").
    """
    text = str(err).strip()
    glob = re.search(r"GLOBAL (\S+)", text)
    if glob:
        return f"it pickles {glob.group(1).rstrip('.')}"
    if "WeightsUnpickler error:" in text:
        found = re.split(r"Please use|Check the documentation", text.split("WeightsUnpickler error:", 1)[1])[0]
        return " ".join(found.split()).rstrip(".") or type(err).__name__
    lines = [line for line in text.splitlines() if line.strip() and not line.startswith("Check the documentation")]
    return lines[-1].strip() if lines else type(err).__name__


def load_checkpoint(path: str | Path, expected_config: dict | None = None) -> dict[str, Any]:
    """Loads a checkpoint, refusing one of another version or from a different run configuration.

    The file is read with ``torch.load(weights_only=True)``: a file that holds anything but
    tensors, containers and plain values (a crafted pickle, or a checkpoint of version 1) is
    refused before any of its content runs.

    Raises:
        ValueError: wrong version, not a checkpoint, or a config that differs from
            ``expected_config`` (the differing keys are named).
    """
    path = Path(path)
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:
        first = _load_error_reason(err)
        raise ValueError(f"{path} is not a readable pref_torchrl checkpoint (it is cut short, not a checkpoint, or "
                         "holds objects other than tensors and plain values, which are not loaded because loading "
                         f"them could run code): {first}") from None
    if not isinstance(ckpt, dict) or ckpt.get("version") != CHECKPOINT_VERSION:
        raise ValueError(f"{path}: checkpoint version {ckpt.get('version') if isinstance(ckpt, dict) else None} "
                         f"is not the supported version {CHECKPOINT_VERSION}")
    ckpt = _decode(ckpt)
    if expected_config is not None:
        # settings that cannot change the results (the labeler's port, the logger...) may change on a
        # resume; a checkpoint of an earlier version may still hold them
        diff = settings_diff(ckpt.get("config") or {}, expected_config)
        if diff:
            raise ValueError(f"{path} was written by a run with other settings ({'; '.join(diff)}; checkpoint -> "
                             "this run); resume with the same settings or start a new run directory")
    return ckpt
