"""``python -m pref_torchrl.benchmark.pendulum`` from a checkout: a Pendulum swing-up pool in the pool format.

    python launch/make_pendulum_pool.py --out pools/pendulum
"""
from __future__ import annotations

import sys

from pref_torchrl.benchmark.pendulum import main

if __name__ == "__main__":
    sys.exit(main())
