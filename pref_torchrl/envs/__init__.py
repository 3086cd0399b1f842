"""Environments: the fixed-horizon CartPole, Pendulum-v1 and MetaWorld, made from a config (segment pools:
:mod:`pref_torchrl.pools`)."""
from __future__ import annotations

from .cartpole import FixedHorizonCartPole
from .make import env_dims, make_env, make_parallel_env
from .metaworld import MetaWorldWrapper, make_metaworld_env

__all__ = [
    "FixedHorizonCartPole",
    "MetaWorldWrapper",
    "env_dims",
    "make_env",
    "make_parallel_env",
    "make_metaworld_env",
]
