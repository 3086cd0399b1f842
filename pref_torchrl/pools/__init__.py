"""Segment pools: fixed sets of segments ``[N, H]`` with their true per-step reward, all in one place.

Each module one job:

* :mod:`~pref_torchrl.pools.format`: the on-disk pool format (:func:`save_pool`, :func:`load_pool`, :func:`check_pool`,
  :func:`check_pool_settings`);
* :mod:`~pref_torchrl.pools.splits`: true returns and the held-out set (:func:`stratified_split`,
  :func:`episode_split`, :func:`shared_steps`, :func:`split_pool`, :func:`check_benchmark_pool`);
* :mod:`~pref_torchrl.pools.filters`: which segments to keep (:func:`keep_upper_returns`, :func:`balance_pool`);
* :mod:`~pref_torchrl.pools.rollout`: episodes of an env cut into windows (:func:`rollout_segments`);
* :mod:`~pref_torchrl.pools.controllers`: the behaviour episodes are rolled out with;
* :mod:`~pref_torchrl.pools.make`: CartPole, MetaWorld and Pendulum pools of a noise ladder;
* :mod:`~pref_torchrl.pools.graded`: pools of graded skill (the benchmark suite's);
* :mod:`~pref_torchrl.pools.toy`: the 2-D navigation pool and a synthetic preference set;
* :mod:`~pref_torchrl.pools.cache`: the benchmark's pools, made once and cached on disk (:func:`get_pool`).

Importing this package loads neither torchrl nor metaworld: the envs are made inside the functions that
roll them out, and :mod:`~pref_torchrl.pools.cache` (which names the MetaWorld task through
``pref_torchrl.envs``) is imported when one of its names is first asked for.

Examples:
    >>> from pref_torchrl.pools import make_navigation_pool, true_returns
    >>> true_returns(make_navigation_pool(num_segments=4, horizon=3)).shape
    torch.Size([4])
"""
from __future__ import annotations

import importlib

from .controllers import (
    cartpole_controller,
    metaworld_expert_controller,
    random_controller,
    scripted_expert,
    swing_up_controller,
)
from .filters import balance_pool, keep_upper_returns
from .format import POOL_FORMAT, POOL_REQUIRED_KEYS, POOL_VERSION, check_pool, check_pool_settings, load_pool, save_pool
from .graded import ALL_KINDS, KINDS, check_kinds, graded_controller, graded_ladder, make_graded_pool
from .make import make_cartpole_pool, make_metaworld_pool, make_pendulum_pool
from .rollout import rollout_segments
from .splits import (
    EVAL_SPLITS,
    HeldOutSplit,
    check_benchmark_pool,
    episode_split,
    pool_episodes,
    shared_steps,
    split_pool,
    stratified_split,
    true_returns,
)
from .toy import make_navigation_pool, make_pair_dataset

#: the names of :mod:`~pref_torchrl.pools.cache`, imported on first use
_CACHE = ("get_pool", "pool_settings")

__all__ = [
    "ALL_KINDS",
    "EVAL_SPLITS",
    "HeldOutSplit",
    "KINDS",
    "POOL_FORMAT",
    "POOL_REQUIRED_KEYS",
    "POOL_VERSION",
    "balance_pool",
    "cartpole_controller",
    "check_benchmark_pool",
    "check_kinds",
    "check_pool",
    "check_pool_settings",
    "episode_split",
    "get_pool",
    "graded_controller",
    "graded_ladder",
    "keep_upper_returns",
    "load_pool",
    "make_cartpole_pool",
    "make_graded_pool",
    "make_metaworld_pool",
    "make_navigation_pool",
    "make_pair_dataset",
    "make_pendulum_pool",
    "metaworld_expert_controller",
    "pool_episodes",
    "pool_settings",
    "random_controller",
    "rollout_segments",
    "save_pool",
    "scripted_expert",
    "shared_steps",
    "split_pool",
    "stratified_split",
    "swing_up_controller",
    "true_returns",
]


def __getattr__(name: str):
    # lazy (PEP 562): the cache imports pref_torchrl.envs (torchrl, gymnasium: seconds to import)
    if name in _CACHE:
        return getattr(importlib.import_module(".cache", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
