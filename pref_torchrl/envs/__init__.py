"""Environments and segment pools."""
from __future__ import annotations

from .cartpole import FixedHorizonCartPole
from .make import env_dims, make_env, make_parallel_env
from .metaworld import MetaWorldWrapper, make_metaworld_env
from .pools import stratified_split, true_returns
from .toy import make_navigation_pool, make_pair_dataset

__all__ = [
    "FixedHorizonCartPole",
    "MetaWorldWrapper",
    "env_dims",
    "make_env",
    "make_parallel_env",
    "make_metaworld_env",
    "make_navigation_pool",
    "make_pair_dataset",
    "stratified_split",
    "true_returns",
]
