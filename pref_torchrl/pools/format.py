"""Segment pools on disk: the pool format (``pool.json`` + a TensorDict memory map), written atomically by
:func:`save_pool` and read, every file checked, by :func:`load_pool`."""
from __future__ import annotations

from collections.abc import Mapping

import torch
from tensordict import TensorDictBase

from ..graph.segment_store import segment_ids_of

__all__ = [
    "POOL_FORMAT",
    "POOL_REQUIRED_KEYS",
    "POOL_VERSION",
    "check_pool",
    "check_pool_settings",
    "load_pool",
    "save_pool",
]

POOL_FORMAT = "pref_torchrl.segment_pool"
POOL_VERSION = 1
POOL_REQUIRED_KEYS = ("observation", "action", ("next", "reward"), "segment_id")


def check_pool(pool: TensorDictBase, *, env: str | None = None, meta: dict | None = None,
               observation_dim: int | None = None) -> None:
    """Raises ``ValueError`` naming what is wrong with a segment pool (empty, keys, shapes, ids, NaN, env)."""
    if pool.batch_dims != 2:
        raise ValueError(f"a segment pool has batch shape [N, H]; got {tuple(pool.batch_size)}")
    if pool.batch_size[0] == 0:
        raise ValueError(f"the segment pool is empty (batch shape {tuple(pool.batch_size)}); a pool needs at "
                         "least 1 segment")
    keys = set(pool.keys(include_nested=True))
    missing = [k for k in POOL_REQUIRED_KEYS if k not in keys]
    if missing:
        raise ValueError(f"segment pool lacks {missing}; a pool needs {list(POOL_REQUIRED_KEYS)}")
    ids = segment_ids_of(pool)  # whole numbers, constant along each segment: the graph's own reading
    if ids.unique().numel() != ids.numel():
        raise ValueError("'segment_id' must be unique across segments")
    for key in ("observation", "action", ("next", "reward")):
        value = pool.get(key)
        if torch.is_floating_point(value) and not torch.isfinite(value).all():
            raise ValueError(f"segment pool entry {key!r} holds NaN or inf")
    if observation_dim is not None and pool.get("observation").shape[-1] != observation_dim:
        raise ValueError(f"pool observations have dim {pool.get('observation').shape[-1]}, "
                         f"the env/ensemble expects {observation_dim}")
    if env is not None and meta is not None and meta.get("env") != env:
        raise ValueError(f"pool was made for env {meta.get('env')!r}, not {env!r}")


def save_pool(pool: TensorDictBase, path, *, env: str, settings: Mapping | None = None, **meta) -> None:
    """Saves a pool as a TensorDict memory-mapped directory plus ``pool.json`` (format, version, env).

    ``settings``: what the pool was made with (the benchmark's pool settings), recorded as
    ``pool.json``'s ``settings`` and checked by :func:`load_pool` (``settings=``) before the pool
    is used again. ``meta``: more entries of ``pool.json`` (a description of its controller...).

    The format: ``path/`` is ``TensorDict.memmap`` output (one ``.memmap`` file per entry and
    tensordict's ``meta.json``) with batch ``[N, H]`` and at least ``observation``, ``action``,
    ``("next", "reward")`` (the true per-step reward, ``[N, H, 1]``) and ``segment_id``
    (``[N, H]``, constant per segment); ``path/pool.json`` holds
    ``{"format": "pref_torchrl.segment_pool", "version": 1, "env": ..., "num_segments": N,
    "segment_length": H, ...}``. Any data written this way can be benchmarked (given enough
    segments: see :func:`~pref_torchrl.pools.splits.check_benchmark_pool`). An empty pool,
    or one whose ``segment_id`` is not whole numbers, is refused (:func:`check_pool`).

    Examples:
        >>> import tempfile
        >>> from pref_torchrl.pools import load_pool, make_navigation_pool, save_pool
        >>> d = tempfile.mkdtemp()
        >>> save_pool(make_navigation_pool(num_segments=6, horizon=4), d, env="navigation")
        >>> load_pool(d, env="navigation").batch_size
        torch.Size([6, 4])
    """
    import json
    import os
    import shutil
    import tempfile
    from pathlib import Path

    check_pool(pool)
    path = Path(path)
    if (path / "pool.json").exists():
        raise FileExistsError(f"{path} already holds a segment pool; remove it or pick another path")
    path.parent.mkdir(parents=True, exist_ok=True)
    # written next to its target and renamed into place, so a reader (or a second sweep job
    # making the same pool) never sees half a pool
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))
    pool.to_tensordict().memmap(tmp / "data")
    info = {"format": POOL_FORMAT, "version": POOL_VERSION, "env": env, "num_segments": pool.batch_size[0],
            "segment_length": pool.batch_size[1], **meta}
    if settings is not None:
        info["settings"] = dict(settings)
    (tmp / "pool.json").write_text(json.dumps(info, indent=2, default=str))
    if path.exists() and not any(path.iterdir()):
        path.rmdir()
    try:
        os.rename(tmp, path)
    except OSError:  # another writer got there first: theirs is a complete pool too
        shutil.rmtree(tmp, ignore_errors=True)
        if not (path / "pool.json").exists():
            raise


def _read_json_object(path, what: str) -> dict:
    """The JSON object in ``path``; a ``ValueError`` naming the file if it is missing, cut or not an object."""
    import json

    try:
        text = path.read_bytes().decode("utf-8")
        value = json.loads(text)
    except FileNotFoundError:
        raise ValueError(f"{path} is missing; {what}") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as err:  # cut short, zeroed, or another file
        raise ValueError(f"{path} is not valid JSON ({err}); {what}") from None
    if not isinstance(value, dict):
        raise ValueError(f"{path} holds a JSON {type(value).__name__}, not an object; {what}")
    return value


def _check_memmap_files(prefix) -> None:
    """Checks every ``.memmap`` file below ``prefix`` against the shape and dtype in its ``meta.json``.

    ``TensorDict.load_memmap`` maps whatever is on disk: a file cut short reads as zeros past
    its end, and a missing one silently drops the entry.
    """
    import math

    meta_path = prefix / "meta.json"
    meta = _read_json_object(meta_path, "it is tensordict's description of the pool data (write pools with save_pool)")
    for key, entry in meta.items():
        if not isinstance(entry, dict):
            continue  # the TensorDict's own batch shape, device and type
        if "type" in entry:  # a nested TensorDict: a folder with its own meta.json
            _check_memmap_files(prefix / key)
            continue
        shape, dtype_name = entry.get("shape"), entry.get("dtype")
        dtype = getattr(torch, str(dtype_name).removeprefix("torch."), None)
        if (not isinstance(shape, list) or not all(isinstance(d, int) and d >= 0 for d in shape)
                or not isinstance(dtype, torch.dtype) or entry.get("is_nested")):
            raise ValueError(f"{meta_path}: entry {key!r} has shape {shape!r} and dtype {dtype_name!r}; a pool "
                             "entry is a dense tensor with a list of sizes and a torch dtype")
        f = prefix / f"{key}.memmap"
        need = math.prod(shape) * dtype.itemsize
        where = f"its entry in {meta_path} (shape {shape}, {dtype_name}) needs {need} bytes"
        if not f.exists():
            if need:  # tensordict writes no file for an entry with no elements
                raise ValueError(f"{f} is missing; {where}")
            continue
        size = f.stat().st_size
        if size != need:
            raise ValueError(f"{f} holds {size} bytes; {where} (the file is damaged or was cut short)")


def check_pool_settings(info: Mapping, path, settings: Mapping, legacy: Mapping | None = None) -> None:
    """Checks that the pool at ``path`` (its ``pool.json`` read as ``info``) was made with ``settings``.

    A pool saved with ``settings`` (:func:`save_pool`) records them: each of ``settings`` must equal
    its record. A ``pool.json`` without them (written before pools recorded their settings) is
    checked on what it does record: each key of ``legacy`` it holds must equal its top-level entry
    (without ``legacy``, such a pool is refused).

    Raises:
        ValueError: one line naming each setting that differs (recorded, then asked for), the pool's
            directory, and that deleting it has the pool made again.

    Examples:
        >>> from pref_torchrl.pools import check_pool_settings
        >>> check_pool_settings({"settings": {"episodes": 32}}, "pools/p", {"episodes": 64})
        Traceback (most recent call last):
        ...
        ValueError: pools/p was made with other settings (pool.episodes: 32 there, 64 asked for; ...
    """
    recorded = info.get("settings")
    if isinstance(recorded, Mapping):
        wanted = settings
    elif legacy is not None:  # what it records (an entry added to pool.json later was not yet a setting)
        recorded, wanted = info, {k: v for k, v in legacy.items() if k in info}
    else:
        raise ValueError(f"{path}/pool.json records no settings (a pool of an earlier version, or one not saved "
                         f"with save_pool(settings=...)), so it cannot be checked against this run's; delete the "
                         f"directory {path} to have the pool made again")
    missing = object()
    differ = [f"pool.{k}: {'(unset)' if recorded.get(k, missing) is missing else repr(recorded[k])} there, "
              f"{v!r} asked for" for k, v in wanted.items() if recorded.get(k, missing) != v]
    if differ:
        raise ValueError(f"{path} was made with other settings ({'; '.join(differ)}; recorded in its pool.json): "
                         f"a pool copied or left under this name; delete the directory {path} to have the pool "
                         "made again, or set pool.cache_dir to another directory")


def load_pool(path, *, env: str | None = None, observation_dim: int | None = None,
              settings: Mapping | None = None, legacy: Mapping | None = None) -> TensorDictBase:
    """Loads a pool written by :func:`save_pool`, checking format, version, env, settings and contents.

    Every file is checked before it is read: ``pool.json`` must be a JSON object of this format
    and version whose ``num_segments`` (>= 1) and ``segment_length`` match the data, and every
    data file must have the size its ``meta.json`` shape and dtype give. Each ``ValueError``
    names the file. With ``settings`` (and ``legacy``), the pool must have been made with them
    (:func:`check_pool_settings`), checked before its data is read.
    """
    from pathlib import Path

    from tensordict import TensorDict

    path = Path(path)
    info_path = path / "pool.json"
    if not info_path.exists():
        raise ValueError(f"{path} is not a segment pool: no pool.json (write pools with save_pool)")
    info = _read_json_object(info_path, f"a segment pool's pool.json is a JSON object with format {POOL_FORMAT!r} "
                                        "(write pools with save_pool)")
    if info.get("format") != POOL_FORMAT or info.get("version") != POOL_VERSION:
        raise ValueError(f"{path}: pool format {info.get('format')!r} version {info.get('version')!r}; "
                         f"this library reads {POOL_FORMAT!r} version {POOL_VERSION}")
    for key in ("num_segments", "segment_length"):
        value = info.get(key)
        if not isinstance(value, int) or isinstance(value, bool) or value < 1:
            empty = " (a pool with no segments cannot be benchmarked or labelled)" if value == 0 else ""
            raise ValueError(f"{info_path}: {key}={value!r} is not allowed: must be an integer >= 1{empty}")
    if settings is not None:
        check_pool_settings(info, path, settings, legacy)
    _check_memmap_files(path / "data")
    pool = TensorDict.load_memmap(path / "data").to_tensordict()
    if tuple(pool.batch_size[:2]) != (info["num_segments"], info["segment_length"]) or pool.batch_dims != 2:
        raise ValueError(f"{info_path} says num_segments={info['num_segments']}, segment_length="
                         f"{info['segment_length']}, but its data holds {pool.batch_size[0]} segments of length "
                         f"{pool.batch_size[1] if pool.batch_dims > 1 else None} (batch shape "
                         f"{tuple(pool.batch_size)} in {path / 'data'})")
    check_pool(pool, env=env, meta=info, observation_dim=observation_dim)
    return pool
