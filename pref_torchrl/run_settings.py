"""Comparing run settings: which settings change a run's results, and what differs between two runs.

A run records its settings (summary.json, checkpoints, the preference log's settings file) and is
compared by them: a resume, a replayed preference log, ``skip_done`` and the results tables refuse
to mix runs whose settings differ, and name each differing key with both values. This module is
their one home (standard library only, at the bottom of the package's imports: the configs, the
teachers' preference log, the trainers and the benchmark tables all read it; it takes plain dicts):

- nested settings as dotted keys, and what differs between two of them: :func:`flatten`,
  :func:`dotted_parent`, :func:`differences`;
- the settings added after runs were recorded, and the value those runs ran with
  (:data:`ADDED_SETTINGS`, :func:`with_added_settings`): a setting added later is missing from every
  earlier record, though those runs did run with one value of it; filled in, an earlier run compares
  equal to a new one at that value and different at any other;
- which settings change a run's results: all but :data:`NOT_RESULT_SETTINGS` (where and how
  verbosely a run writes, how the labeler is reached). :func:`result_settings` drops those (a
  train config's ``fingerprint``); :func:`settings_diff` names the result settings that differ;
- the settings a results table compares its runs by (:func:`comparison_settings`), with the segment
  pool a run records (:func:`pool_record`).
"""
from __future__ import annotations

import copy
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = ["ADDED_SETTINGS", "NOT_RESULT_SETTINGS", "comparison_settings", "differences", "dotted_parent", "flatten",
           "hist_text", "pool_name", "pool_record", "result_settings", "settings_diff", "with_added_settings"]

# ------------------------------------------------------------------------------------ dotted keys and diffs

_UNSET = "(unset)"


def flatten(config: Mapping, prefix: str = "") -> dict[str, Any]:
    """``{"teacher": {"preset": "oracle"}}`` as ``{"teacher.preset": "oracle"}`` (lists stay values).

    Examples:
        >>> from pref_torchrl.run_settings import flatten
        >>> flatten({"seed": 0, "teacher": {"preset": "oracle", "ties": "equal"}})
        {'seed': 0, 'teacher.preset': 'oracle', 'teacher.ties': 'equal'}
    """
    out: dict[str, Any] = {}
    for key, value in config.items():
        if isinstance(value, Mapping) and value:
            out.update(flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def dotted_parent(tree: dict, key: str) -> tuple[dict | None, str]:
    """``(the dict holding key's last part, that part)`` of a dotted ``key`` in nested dicts;
    ``(None, part)`` when a group on the way is missing.

    Examples:
        >>> from pref_torchrl.run_settings import dotted_parent
        >>> dotted_parent({"teacher": {"port": 1}}, "teacher.port")
        ({'port': 1}, 'port')
    """
    *parents, leaf = key.split(".")
    node = tree
    for name in parents:
        node = node.get(name) if isinstance(node, dict) else None
    return (node if isinstance(node, dict) else None), leaf


def differences(old: Mapping | None, new: Mapping | None) -> list[str]:
    """The dotted keys whose values differ, one ``"key: old -> new"`` each, sorted.

    Examples:
        >>> from pref_torchrl.run_settings import differences
        >>> differences({"seed": 0, "teacher": {"preset": "oracle"}},
        ...             {"seed": 0, "teacher": {"preset": "mistake", "eps_mistake": 1.0}})
        ['teacher.eps_mistake: (unset) -> 1.0', "teacher.preset: 'oracle' -> 'mistake'"]
    """
    a, b = flatten(old or {}), flatten(new or {})
    return [f"{k}: {_show(a, k)} -> {_show(b, k)}" for k in sorted(set(a) | set(b))
            if a.get(k, _UNSET) != b.get(k, _UNSET)]


def _show(flat: dict, key: str) -> str:
    return _UNSET if key not in flat else repr(flat[key])


# ------------------------------------------------------------------------------------ settings added later

#: dotted key -> the value every run that does not record it ran with
ADDED_SETTINGS = {
    "reward_model.weight_decay": 0.0,  # EnsembleTrainer's Adam had weight_decay=0 before
    "eval.episodes": 1,  # one rollout decided an evaluation before
    "eval.heldout_episodes": 12,  # the held-out set came from 12 episodes before it was a setting
    "feedback.recent_episodes": None,  # QPA's option: candidates came from the whole buffer before
    "agent.recent_share": 0.0,  # QPA's option: uniform SAC batches before
    "agent.compile": False,  # the SAC loss ran eagerly before
    "agent.critics": "batched",  # the critics were one batched (vmap) product per layer before: TorchRL's bits
}


def with_added_settings(config: Mapping | None) -> dict:
    """A copy of ``config`` with each :data:`ADDED_SETTINGS` key it lacks, in a group it has.

    Examples:
        >>> from pref_torchrl.run_settings import with_added_settings
        >>> with_added_settings({"reward_model": {"lr": 0.001}})
        {'reward_model': {'lr': 0.001, 'weight_decay': 0.0}}
        >>> with_added_settings({"budget": 10})   # no reward_model group: nothing to fill
        {'budget': 10}
    """
    out = copy.deepcopy(dict(config or {}))
    for key, value in ADDED_SETTINGS.items():
        node, leaf = dotted_parent(out, key)
        if node is not None:
            node.setdefault(leaf, value)
    _heldout_as_made(out)
    return out


def _heldout_as_made(config: dict) -> None:
    """Writes ``eval.heldout_segments`` as the size of the held-out set it gives, where the episodes cap it.

    The held-out set is cut from ``eval.heldout_episodes`` episodes of up to the episode length, in windows
    of ``feedback.segment_length`` steps, and a subset is drawn only when they give more than
    ``eval.heldout_segments``: every count at or above ``episodes x (episode length // segment length)``,
    and ``None`` (all of them, the default), gives the same set. Runs recorded with the earlier default
    (200, where 12 CartPole episodes give 48) then compare equal to runs of today's.
    """
    ev, env, feedback = (config.get(k) for k in ("eval", "env", "feedback"))
    if not (isinstance(ev, dict) and isinstance(env, dict) and isinstance(feedback, dict)):
        return
    asked, episodes, length = ev.get("heldout_segments"), ev.get("heldout_episodes"), feedback.get("segment_length")

    def count(v) -> bool:
        return isinstance(v, int) and not isinstance(v, bool) and v >= 1

    if not (count(episodes) and count(length) and (asked is None or count(asked))):
        return  # a bad value is the schema's to refuse
    # TrainConfig.episode_length's rule (this module may not import the configs)
    horizon = env.get("horizon") or env.get("max_episode_steps") or 500
    if isinstance(horizon, int) and horizon >= length:
        cap = episodes * (horizon // length)
        ev["heldout_segments"] = cap if asked is None else min(asked, cap)


# ------------------------------------------------------------------------------------ what changes results

#: settings that cannot change what a run learns or is answered, as dotted keys: where and how
#: verbosely it writes, the device, the metric logger, a benchmark's skip/save switches and pool
#: cache, and how the labeler is reached and drawn. A resume, a replayed preference log,
#: ``skip_done`` and the results tables ignore them; every other setting must match.
NOT_RESULT_SETTINGS = (
    "run_dir", "resume", "progress", "stop_after_checkpoint", "device", "logger",
    "skip_done", "save_model", "pool.cache_dir",
    "teacher.host", "teacher.port", "teacher.timeout", "teacher.render_stride", "teacher.render_width",
    # how the SAC losses are computed: the plain path and TorchRL's module give the same bits on CPU
    # (tests/trainers/test_plain_sac.py; whole runs too), so runs of either compare and resume as one
    "agent.update",
)


def result_settings(config: Mapping | None) -> dict:
    """A copy of ``config`` (a train or benchmark config as a plain dict) without :data:`NOT_RESULT_SETTINGS`,
    and with the :data:`ADDED_SETTINGS` a config from before them does not record (in a group it has).
    A train config's ``fingerprint`` (what a resume must match) is this of the config.

    Examples:
        >>> from pref_torchrl.run_settings import result_settings
        >>> result_settings({"seed": 1, "logger": "csv", "teacher": {"preset": "human", "port": 8765}})
        {'seed': 1, 'teacher': {'preset': 'human'}}
        >>> result_settings({"reward_model": {"lr": 0.001}})
        {'reward_model': {'lr': 0.001, 'weight_decay': 0.0}}
    """
    out = with_added_settings(config)
    for key in NOT_RESULT_SETTINGS:
        node, leaf = dotted_parent(out, key)
        if node is not None:
            node.pop(leaf, None)
    return out


def settings_diff(old: Mapping | None, new: Mapping | None) -> list[str]:
    """The result settings that differ between two configs, one ``"key: old -> new"`` each, sorted
    (:data:`NOT_RESULT_SETTINGS` are left out).

    Examples:
        >>> from pref_torchrl.run_settings import settings_diff
        >>> settings_diff({"seed": 0, "teacher": {"preset": "oracle", "port": 1}},
        ...               {"seed": 0, "teacher": {"preset": "mistake", "eps_mistake": 1.0, "port": 2}})
        ['teacher.eps_mistake: (unset) -> 1.0', "teacher.preset: 'oracle' -> 'mistake'"]
    """
    return differences(result_settings(old), result_settings(new))


# ------------------------------------------------------------------------------------ a results table's runs


def _is_number(v) -> bool:
    """A JSON number of a summary (``True`` is not one); the tables read summaries through this one check."""
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def pool_record(run: dict) -> str | None:
    """The segment pool a run's summary records, as compared between runs; ``None`` when it records none.

    The source (``summary.pool``) by its name: a made pool's cache directory is named by every
    setting that changes the pool, and the directory it sits in (``pool.cache_dir``) differs
    between machines without changing the pool; a pool read from ``pool.path`` by its
    directory's name. Then the histogram of the pool's true returns (``pool_returns_hist``), which
    tells apart two pools under one name (a pool copied under another's name, two directories
    named alike).

    Examples:
        >>> from pref_torchrl.run_settings import pool_record
        >>> pool_record({"pool": "/root/.cache/pools/cartpole-e64-p3", "pool_returns_hist": [3.0, 0.0, 5.0]})
        'cartpole-e64-p3 (true-return histogram 3 0 5)'
        >>> pool_record({"env": "cartpole"}) is None   # an online run: its env stands for the pool
        True
    """
    source, hist = run.get("pool"), run.get("pool_returns_hist")
    if source is None and hist is None:
        return None
    if isinstance(hist, list) and all(_is_number(c) for c in hist):
        return f"{pool_name(source)} (true-return histogram {hist_text(hist)})"
    return pool_name(source)


def pool_name(source) -> str:
    """A pool's source as runs are compared by it: a path by its directory's name (the cache may sit elsewhere)."""
    return Path(source).name if isinstance(source, str) else json.dumps(source, sort_keys=True, default=str)


def hist_text(counts: list) -> str:
    """A true-return histogram as the tables write it (``3 0 5``)."""
    return " ".join(f"{c:g}" if _is_number(c) else str(c) for c in counts)


def comparison_settings(run: dict) -> dict:
    """The settings of ``run`` that must agree for it to share a table with others, as dotted keys:
    its result settings (:func:`result_settings`) but its method and seed, and
    ``pool``, the pool it records (:func:`pool_record`), where it records one.

    A run whose summary records no ``config`` (an earlier version's) is described by its teacher
    preset alone: it shares a table only with runs that record no more.

    Examples:
        >>> from pref_torchrl.run_settings import comparison_settings
        >>> comparison_settings({"config": {"seed": 3, "budget": 10, "method": {"name": "hybrid"},
        ...                                 "teacher": {"preset": "oracle"}, "skip_done": True}})
        {'budget': 10, 'teacher.preset': 'oracle'}
    """
    pool = pool_record(run)
    config = run.get("config")
    if not isinstance(config, dict) or not config:
        out = {"teacher.preset": run.get("teacher")}
    else:
        out = flatten({k: v for k, v in result_settings(config).items() if k not in ("method", "seed")})
    return out if pool is None else {**out, "pool": pool}
