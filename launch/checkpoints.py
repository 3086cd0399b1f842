"""``python -m pref_torchrl.benchmark.checkpoints`` from a checkout: the thesis's checkpoint 1-4 figures.

    .venv/bin/python launch/checkpoints.py
"""
from __future__ import annotations

import sys

from pref_torchrl.benchmark.checkpoints import main

if __name__ == "__main__":
    sys.exit(main())
