"""The reward-learning benchmark as part of the package: ``pref-torchrl-benchmark`` or
``python -m pref_torchrl.benchmark`` (Hydra config ``conf/reward_benchmark.yaml``).

:func:`run_job` runs one job in the current directory (its pool from
:func:`pref_torchrl.pools.get_pool`, which makes or loads the cached segment pool a config names);
:func:`main` is the Hydra entry point.

From the runs to the report, each module a command (``launch/`` holds thin scripts calling them):

* :mod:`~pref_torchrl.benchmark.aggregate` (``pref-torchrl-aggregate``): runs -> one results table
  (CSV, Markdown) and its learning-curve figure;
* :mod:`~pref_torchrl.benchmark.tables` (``pref-torchrl-tables``): the compact tables of
  docs/feedback_efficiency.md from the results tables;
* :mod:`~pref_torchrl.benchmark.report` (``pref-torchrl-report``): every table of a ``run_all``
  scale, regenerated from its runs, and the report's figures;
* :mod:`~pref_torchrl.benchmark.online`: the online table (SAC runs of ``python -m pref_torchrl``:
  true returns per seed, paired tests) of docs/feedback_efficiency.md;
* :mod:`~pref_torchrl.benchmark.experiments`: the scales' experiments (``launch/run_all.py``);
* :mod:`~pref_torchrl.benchmark.label_structure`, :mod:`~pref_torchrl.benchmark.checkpoints`: the
  label-structure experiments, the thesis's checkpoint figures (``python -m pref_torchrl.benchmark.<module>``);
  ``launch/make_pendulum_pool.py`` makes a pool of our own (Pendulum-v1, :func:`pref_torchrl.pools.make_pendulum_pool`).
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
