"""The reward-learning benchmark from a checkout: the same as ``pref-torchrl-benchmark``.

    python launch/reward_benchmark.py method=hybrid seed=0
    python launch/reward_benchmark.py -m method=hybrid,pebble_uniform,seqrank_root seed=0,1,2,3,4,5,6,7,8,9

The job itself lives in the package (:mod:`pref_torchrl.benchmark`); this script stays so that
``run_all`` and existing commands keep their paths.
"""
from __future__ import annotations

from pref_torchrl.benchmark import main

if __name__ == "__main__":
    main()
