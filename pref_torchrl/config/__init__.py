"""The configs' one home: where ``conf/`` is, the settings schema, the checks, building a method.

Layering: this package sits below the entry points and the training loops (``cli``,
``benchmark``, ``trainers`` import it) and imports nothing above it; what it describes
(acquisition rules, the graph, teachers, envs) it imports lazily, inside the checks, so
``import pref_torchrl.config`` stays light (no torch) for the CLI's ``--help`` and tab completion.

- :mod:`~pref_torchrl.config.paths`: :data:`CONF_DIR`, paths typed on the command line.
- :mod:`~pref_torchrl.config.validate`: the small checks that name the setting and what is allowed.
- :mod:`~pref_torchrl.config.schema`: a dataclass per settings group (Hydra's ConfigStore nodes),
  :func:`parse_config`, :func:`check_benchmark_config` (which settings change results, and what
  differs between two runs' settings: :mod:`pref_torchrl.run_settings`, below this package).
- :mod:`~pref_torchrl.config.methods`: methods composed from ``_target_`` parts (:func:`check_method`,
  :func:`build_method`, :func:`make_method`).
- :mod:`~pref_torchrl.config.teachers`: :func:`check_teacher`, :func:`make_teacher` (a teacher from its group).

A config is code: every ``_target_`` is an import path. Only classes with their part's methods
are built (checked before anything is called), but importing a module runs it and a class's
constructor runs when its part is built: configs, like the code they name, are trusted input.
"""
from __future__ import annotations

from .methods import (
    DEFAULT_METHOD,
    METHODS,
    MODEL_PARTS,
    Method,
    build_method,
    build_model_parts,
    check_method,
    make_method,
    method_config,
    method_config_dir,
)
from .paths import CONF_DIR, conf_file, resolve_launch_paths
from .schema import (
    DEFAULTS,
    GRAPH_DEFAULTS,
    MAX_CANDIDATES,
    RELABEL_MODES,
    AgentConfig,
    BenchmarkConfig,
    EntropyConfig,
    EvalConfig,
    FeedbackConfig,
    GraphConfig,
    RewardModelConfig,
    TrainConfig,
    check_benchmark_config,
    check_graph,
    check_reward_model,
    defaults_of,
    make_graph,
    parse_config,
)
from .teachers import HUMAN_TEACHERS, check_teacher, make_teacher

__all__ = [
    "CONF_DIR", "conf_file", "resolve_launch_paths",
    "AgentConfig", "BenchmarkConfig", "EntropyConfig", "EvalConfig", "FeedbackConfig", "GraphConfig",
    "RewardModelConfig", "TrainConfig", "DEFAULTS", "GRAPH_DEFAULTS", "MAX_CANDIDATES",
    "RELABEL_MODES", "check_benchmark_config", "check_graph", "check_reward_model", "defaults_of",
    "make_graph", "parse_config",
    "DEFAULT_METHOD", "METHODS", "MODEL_PARTS", "Method", "build_method", "build_model_parts", "check_method",
    "make_method",
    "method_config",
    "method_config_dir", "HUMAN_TEACHERS", "check_teacher", "make_teacher",
]
