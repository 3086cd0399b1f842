"""``pref-torchrl-report`` from a checkout: the code is :mod:`pref_torchrl.benchmark.report`.

    python launch/report.py results/feedback       # the scale's tables (from its runs) and figures
"""
from __future__ import annotations

import sys

from pref_torchrl.benchmark.report import main

if __name__ == "__main__":
    sys.exit(main())
