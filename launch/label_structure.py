"""``python -m pref_torchrl.benchmark.label_structure`` from a checkout (the label-structure experiments).

    python launch/label_structure.py coverage --pool DIR [--seeds 3]
"""
from __future__ import annotations

import sys

from pref_torchrl.benchmark.label_structure import main

if __name__ == "__main__":
    sys.exit(main())
