"""Where the packaged Hydra configs are, and paths typed on the command line.

A wheel installs the configs as ``pref_torchrl/conf`` (pyproject.toml maps the repository's
``conf/`` there); a checkout and an editable install keep them at the top of the repository,
beside the package. :data:`CONF_DIR` is whichever this installation has.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

__all__ = ["CONF_DIR", "conf_file", "resolve_launch_paths"]

_PACKAGE = Path(__file__).resolve().parents[1]

#: the directory of ``config.yaml``, ``reward_benchmark.yaml`` and the config groups
CONF_DIR = str(_PACKAGE / "conf" if (_PACKAGE / "conf" / "config.yaml").is_file() else _PACKAGE.parent / "conf")


def conf_file(group: str, name: str) -> Path:
    """``<CONF_DIR>/<group>/<name>.yaml`` (it may not exist).

    Examples:
        >>> from pref_torchrl.config.paths import conf_file
        >>> conf_file("method", "hybrid").is_file()
        True
    """
    return Path(CONF_DIR) / group / f"{name}.yaml"


def resolve_launch_paths(cfg: Any, *keys: str) -> None:
    """Makes the file paths at ``keys`` (e.g. ``"teacher.path"``) absolute, against the directory
    the command was started in.

    Hydra changes into the job's directory before the job runs (``hydra.job.chdir=true``), so a
    relative path typed on the command line (``teacher.path=outputs/.../preferences.jsonl``,
    ``pool.path=my_pool``) would otherwise be looked for inside the new job directory. Outside
    a Hydra job, and for keys that are absent, missing (``???``) or null, nothing changes.
    """
    from hydra.core.hydra_config import HydraConfig
    from hydra.utils import to_absolute_path
    from omegaconf import DictConfig, OmegaConf

    if not HydraConfig.initialized():
        return
    for key in keys:
        parent, _, leaf = key.rpartition(".")
        node = OmegaConf.select(cfg, parent) if parent else cfg
        if not isinstance(node, DictConfig) or leaf not in node or OmegaConf.is_missing(node, leaf):
            continue
        if isinstance(node[leaf], str) and node[leaf]:
            node[leaf] = to_absolute_path(node[leaf])
