"""Evaluating reward learning on your own methods and pools: the reward benchmark's job and the tables of its runs.

(Named apart from the speed benchmarks under ``benchmarks/``.) Each module is one job with one console script:

* :mod:`~pref_torchrl.evaluation.job` (``pref-torchrl-benchmark``, Hydra config ``conf/reward_benchmark.yaml``):
  one reward-learning job on a segment pool (:func:`pref_torchrl.pools.get_pool` makes or loads it);
  :func:`run_job` runs it in the current directory, :func:`main` is the Hydra entry point;
* :mod:`~pref_torchrl.evaluation.aggregate` (``pref-torchrl-aggregate``): runs -> one results table
  (CSV, Markdown) and its learning-curve figure;
* :mod:`~pref_torchrl.evaluation.screen` (``pref-torchrl-screen``): which pools tell methods apart;
* :mod:`~pref_torchrl.evaluation.suite` (``pref-torchrl-suite``): the table across pools (IQM, profiles);
* :mod:`~pref_torchrl.evaluation.online` (``pref-torchrl-online``): SAC runs of ``python -m pref_torchrl``
  between their bounds (raw returns, normalized scores, paired tests);
* :mod:`~pref_torchrl.evaluation.records`: a results directory's runs as one file, and back.

Our own experiments (the scales, ``run_all``, the report and its figures) are scripts under ``launch/``.
"""
from __future__ import annotations

import importlib

__all__ = ["main", "run_job"]


def __getattr__(name: str):
    # lazy (PEP 562): the table commands (aggregate, tables, report, online) need numpy, scipy and matplotlib
    # only, and importing .job here would make each of them load torch and torchrl first (about 10 s here)
    if name in __all__:
        return getattr(importlib.import_module(".job", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
