"""``pref-torchrl-tables`` from a checkout: the code is :mod:`pref_torchrl.benchmark.tables`.

    python launch/feedback_tables.py results/feedback      # the tables of docs/feedback_efficiency.md
"""
from __future__ import annotations

import sys

from pref_torchrl.benchmark.tables import main

if __name__ == "__main__":
    sys.exit(main())
