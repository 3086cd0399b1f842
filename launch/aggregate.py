"""``pref-torchrl-aggregate`` from a checkout: the code is :mod:`pref_torchrl.benchmark.aggregate`.

    python launch/aggregate.py results/feedback/runs --out results/feedback/feedback_cartpole --pool cartpole ...
"""
from __future__ import annotations

import sys

from pref_torchrl.benchmark.aggregate import *  # noqa: F403 (scripts that load this file use load_runs, summarize)
from pref_torchrl.benchmark.aggregate import main

if __name__ == "__main__":
    sys.exit(main())
