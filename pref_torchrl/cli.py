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


def resolve_launch_paths(cfg: DictConfig, *keys: str) -> None:
    """Makes the file paths at ``keys`` (e.g. ``"teacher.path"``) absolute, against the directory
    the command was started in.

    Hydra changes into the job's directory before the job runs (``hydra.job.chdir=true``), so a
    relative path typed on the command line (``teacher.path=outputs/.../preferences.jsonl``,
    ``pool.path=my_pool``) would otherwise be looked for inside the new job directory. Outside
    a Hydra job, and for keys that are absent, missing (``???``) or null, nothing changes.
    """
    from hydra.core.hydra_config import HydraConfig
    from hydra.utils import to_absolute_path
    from omegaconf import OmegaConf

    if not HydraConfig.initialized():
        return
    for key in keys:
        parent, _, leaf = key.rpartition(".")
        node = OmegaConf.select(cfg, parent) if parent else cfg
        if not isinstance(node, DictConfig) or leaf not in node or OmegaConf.is_missing(node, leaf):
            continue
        if isinstance(node[leaf], str) and node[leaf]:
            node[leaf] = to_absolute_path(node[leaf])


@hydra.main(version_base=None, config_path=CONF_DIR, config_name="config")
def main(cfg: DictConfig) -> float:
    from .trainers.pbrl import train

    resolve_launch_paths(cfg, "teacher.path")  # teacher=replay: the log named from where the command ran
    summary = train(cfg)
    logging.getLogger("pref_torchrl").info("summary %s", json.dumps(summary, default=float))
    print(json.dumps(summary, indent=2, default=float))  # the CLI's own output
    return float(summary["final_rho"])


if __name__ == "__main__":
    main()
