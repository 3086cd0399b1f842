"""Hydra entry point: ``python -m pref_torchrl`` (or ``pref-torchrl``) trains one PbRL job.

    python -m pref_torchrl                                   # hybrid on CartPole
    python -m pref_torchrl env=door_open feedback.budget=2000
    python -m pref_torchrl -m method=hybrid,pebble_uniform seed=0,1,2   # a multirun sweep
"""
from __future__ import annotations

import logging

import hydra
from omegaconf import DictConfig

# registers train_schema and benchmark_schema in Hydra's ConfigStore (no torch); CONF_DIR and
# resolve_launch_paths stay importable from here
from .config import CONF_DIR, resolve_launch_paths

__all__ = ["CONF_DIR", "main", "resolve_launch_paths"]


@hydra.main(version_base=None, config_path=CONF_DIR, config_name="config")
def main(cfg: DictConfig) -> float:
    from .metrics import strict_json
    from .trainers.pbrl import train

    resolve_launch_paths(cfg, "teacher.path")  # teacher=replay: the log named from where the command ran
    summary = train(cfg)
    shown = {k: v for k, v in summary.items() if k != "config"}  # the settings are in summary.json and .hydra/
    logging.getLogger("pref_torchrl").info("summary %s", strict_json(shown))
    # the CLI's own output, strict JSON as summary.json is (a metric that is not a number is null, not NaN)
    print(strict_json(shown, indent=2))
    return float(summary["final_rho"])


if __name__ == "__main__":
    main()
