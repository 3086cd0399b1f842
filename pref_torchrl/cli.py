"""Hydra entry point: ``python -m pref_torchrl`` (or ``pref-torchrl``) trains one PbRL job.

    python -m pref_torchrl                                   # hybrid on CartPole
    python -m pref_torchrl env=door_open feedback.budget=2000
    python -m pref_torchrl -m method=hybrid,pebble_uniform seed=0,1,2   # a multirun sweep
"""
from __future__ import annotations

import json
import logging
from pathlib import Path

import hydra
from omegaconf import DictConfig

from . import schema  # noqa: F401  (registers train_schema and benchmark_schema in Hydra's ConfigStore; no torch)

_HERE = Path(__file__).resolve().parent
# A wheel installs the configs as pref_torchrl/conf (pyproject.toml maps the repository's conf/ there);
# a checkout and an editable install keep them at the top of the repository, beside this package.
CONF_DIR = str(_HERE / "conf" if (_HERE / "conf" / "config.yaml").is_file() else _HERE.parent / "conf")


@hydra.main(version_base=None, config_path=CONF_DIR, config_name="config")
def main(cfg: DictConfig) -> float:
    from .trainers.pbrl import train

    summary = train(cfg)
    logging.getLogger("pref_torchrl").info("summary %s", json.dumps(summary, default=float))
    print(json.dumps(summary, indent=2, default=float))  # the CLI's own output
    return float(summary["final_rho"])


if __name__ == "__main__":
    main()
