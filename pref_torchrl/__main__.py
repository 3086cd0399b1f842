"""``python -m pref_torchrl``: the Hydra training entry point (see :mod:`pref_torchrl.cli`)."""
from pref_torchrl.cli import main

if __name__ == "__main__":
    main()
