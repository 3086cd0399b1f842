"""The reward-learning benchmark as part of the package: ``pref-torchrl-benchmark`` or
``python -m pref_torchrl.benchmark`` (Hydra config ``conf/reward_benchmark.yaml``).

:func:`run_job` runs one job in the current directory; :func:`get_pool` makes or loads the
cached segment pool a config names; :func:`main` is the Hydra entry point.
"""
from __future__ import annotations

from .job import get_pool, main, run_job

__all__ = ["get_pool", "main", "run_job"]
