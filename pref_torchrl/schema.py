"""The config schema; it lives in :mod:`pref_torchrl.config.schema` (the configs' one home).

Importing it from here keeps working: ``from pref_torchrl.schema import TrainConfig``.
"""
from __future__ import annotations

from .config.schema import (  # noqa: F401  (re-exported)
    DEFAULTS,
    GRAPH_DEFAULTS,
    MAX_CANDIDATES,
    NOT_RESULT_SETTINGS,
    RELABEL_MODES,
    AgentConfig,
    BenchmarkConfig,
    BenchmarkNode,
    EntropyConfig,
    EvalConfig,
    FeedbackConfig,
    GraphConfig,
    RewardModelConfig,
    TrainConfig,
    TrainNode,
    defaults_of,
    register_configs,
    result_settings,
    schema_node,
    settings_diff,
)

__all__ = ["AgentConfig", "RewardModelConfig", "FeedbackConfig", "EntropyConfig", "EvalConfig", "GraphConfig",
           "TrainConfig", "BenchmarkConfig", "MAX_CANDIDATES", "RELABEL_MODES", "defaults_of", "schema_node",
           "register_configs"]
