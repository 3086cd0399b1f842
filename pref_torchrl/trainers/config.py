"""The trainer's and the benchmark's settings checks; they live in :mod:`pref_torchrl.config` now.

The names stay importable from here (``from pref_torchrl.trainers.config import parse_config``).
"""
from __future__ import annotations

from ..config.methods import check_method
from ..config.schema import (
    DEFAULTS,
    GRAPH_DEFAULTS,
    MAX_CANDIDATES,
    BenchmarkConfig,
    TrainConfig,
    check_benchmark_config,
    check_graph,
    check_reward_model,
    make_graph,
    parse_config,
)
from ..config.teachers import check_teacher

__all__ = ["TrainConfig", "BenchmarkConfig", "parse_config", "DEFAULTS", "GRAPH_DEFAULTS", "MAX_CANDIDATES",
           "check_method", "check_teacher", "check_graph", "check_reward_model", "check_benchmark_config",
           "make_graph"]
