"""``python -m pref_torchrl.benchmark``: one reward-learning benchmark job (or a ``-m`` sweep)."""
from __future__ import annotations

from .job import main

if __name__ == "__main__":
    main()
