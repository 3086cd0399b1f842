"""Methods composed from parts; they live in :mod:`pref_torchrl.config.methods` now.

The names stay importable from here (``from pref_torchrl.trainers.methods import build_method``).
"""
from __future__ import annotations

from ..config.methods import (  # noqa: F401  (re-exported)
    DEFAULT_METHOD,
    METHODS,
    Method,
    build_method,
    carries_parts,
    instantiate_part,
    locate,
    make_method,
    method_config,
    method_config_dir,
    targets,
)

__all__ = ["Method", "build_method", "make_method", "method_config", "method_config_dir", "METHODS"]
