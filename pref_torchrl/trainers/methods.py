"""Methods composed from parts: what acquisition, defender and label set each PbRL method uses.

A method is a config (``conf/method/<name>.yaml``) whose parts name their classes by
``_target_`` and read the method's hyperparameters by interpolation::

    name: hybrid
    beta: 3.0
    ...
    acquisition:
      _target_: pref_torchrl.acquisition.DefenderChallengerAcquisition
      confidence_filter: {_target_: pref_torchrl.acquisition.UCBLCBFilter, beta: ${...beta}}
      ...
    defender: {_target_: pref_torchrl.graph.RootPairwise, reset_every: ${..reset_every}}

:func:`build_method` turns such a config into a :class:`Method` (``hydra.utils.instantiate``;
the run's seed goes to every part whose constructor takes a ``seed``), so the reward-only
loop, the SAC trainer and the benchmark build the same method from the same file, and a
user's own rule plugs in by its import path. :func:`make_method` builds a packaged method by
name, with hyperparameter overrides.
"""
from __future__ import annotations

import copy
import inspect
import pkgutil
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..acquisition import Acquisition
from ..graph import DefenderStrategy

__all__ = ["Method", "build_method", "make_method", "method_config", "method_config_dir", "METHODS"]


@dataclass
class Method:
    """A method's parts.

    Attributes:
        name: the method's name.
        acquisition: an :class:`~pref_torchrl.acquisition.Acquisition` (``select(context) -> Selection``).
        defender: the defender strategy (``None`` for methods without one).
        include_transitive: train on the closure's transitive labels too.
    """

    name: str
    acquisition: Acquisition
    defender: DefenderStrategy | None
    include_transitive: bool

    @property
    def uses_defender(self) -> bool:
        return self.defender is not None


#: the packaged methods, one ``conf/method/<name>.yaml`` each (tests/trainers/test_presets.py checks they agree)
METHODS = (
    "hybrid", "hybrid_paired", "seqrank_root", "seqrank_sequential", "proximity", "threshold",
    "no_transitivity", "no_ucb_lcb", "no_dethroning",
    "pebble_uniform", "pebble_disagreement", "pebble_entropy",
    "ranked_insertion", "lire_insertion", "closure_gain",
)

#: the method a config that names none gets; a method of your own gets its hyperparameters where it leaves them out
DEFAULT_METHOD = "hybrid"


def method_config_dir() -> Path:
    """``conf/method`` of this installation (the repository's in a checkout, ``pref_torchrl/conf`` in a wheel)."""
    from ..cli import CONF_DIR

    return Path(CONF_DIR) / "method"


def _plain(cfg: Any) -> dict:
    from omegaconf import DictConfig, OmegaConf

    if isinstance(cfg, DictConfig):
        return OmegaConf.to_container(cfg, resolve=False)
    return copy.deepcopy(dict(cfg))


def _packaged(name: str) -> dict:
    from omegaconf import OmegaConf

    return OmegaConf.to_container(OmegaConf.load(method_config_dir() / f"{name}.yaml"), resolve=False)


def carries_parts(m: dict) -> bool:
    """Whether a method config brings its own parts (an ``acquisition`` with a ``_target_``)."""
    return isinstance(m.get("acquisition"), dict) and "_target_" in m["acquisition"]


def method_config(m: Any | None = None, *, default_name: str = DEFAULT_METHOD, where: str = "method.") -> dict:
    """The full method config (hyperparameters and parts, interpolations resolved) from ``m``.

    A config that names only a packaged method (``name`` plus hyperparameter overrides, or
    nested overrides of its parts) is filled from that method's packaged YAML; one that
    brings its own parts (``acquisition._target_``) is used as given, with the default
    method's hyperparameters (``num_members``, ``beta``, ...) where it leaves them out and no
    defender unless it names one.

    Args:
        m: a dict or ``DictConfig`` (``None``: the default method).
        default_name: the name when ``m`` gives none.
        where: the key prefix the errors name.

    Raises:
        ValueError: an unknown method name (listing the allowed ones) or an unknown key.

    Examples:
        >>> from pref_torchrl.trainers.methods import method_config
        >>> c = method_config({"name": "seqrank_root", "beta": 2.0})
        >>> c["epsilon"], c["acquisition"]["_target_"], c["defender"]["_target_"]
        (0.0, 'pref_torchrl.acquisition.DefenderChallengerAcquisition', 'pref_torchrl.graph.RootPairwise')
        >>> method_config({"name": "hybrid", "beta": 2.0})["acquisition"]["confidence_filter"]["beta"]
        2.0
    """
    from omegaconf import OmegaConf

    given = {} if m is None else _plain(m)
    given.setdefault("name", default_name)
    if carries_parts(given):
        base = {k: v for k, v in _packaged(DEFAULT_METHOD).items() if k not in ("acquisition", "defender")}
        base["defender"] = None  # (the name, first, is the given one)
    else:
        name = given["name"]
        if name not in METHODS:
            raise ValueError(f"{where}name={name!r} is not allowed: one of {list(METHODS)} (or a method of your own "
                             f"that names its parts: {where}acquisition._target_=mypkg.MyRule)")
        base = _packaged(name)
        unknown = sorted(set(given) - set(base))
        if unknown:
            raise ValueError(f"unknown setting(s) {[f'{where}{k}' for k in unknown]}; "
                             f"allowed: {sorted(f'{where}{k}' for k in base)}")
    try:
        merged = OmegaConf.merge(OmegaConf.create(base), OmegaConf.create(given))
        return OmegaConf.to_container(merged, resolve=True)
    except Exception as err:  # an interpolation to a key that is not there, a value that is no config
        raise ValueError(f"{where.rstrip('.')}: cannot compose the method config: {err}") from None


def locate(path: str) -> Any:
    """The object at a dotted import path (``pkg.module.Class``), as ``_target_`` names it.

    Raises:
        ImportError: the path does not import (the cause is named).
    """
    if not isinstance(path, str):
        raise ImportError(f"not an import path: {path!r}")
    try:
        return pkgutil.resolve_name(path)
    except (ImportError, AttributeError, ValueError) as err:
        raise ImportError(f"cannot import {path!r}: {err}") from None


def targets(node: Any, where: str) -> list[tuple[str, dict]]:
    """Every ``(key, node)`` of a config tree that names a ``_target_``, outermost first."""
    out = []
    if isinstance(node, dict):
        if "_target_" in node:
            out.append((where, node))
        for key, value in node.items():
            out += targets(value, f"{where}.{key}")
    elif isinstance(node, list):
        for i, value in enumerate(node):
            out += targets(value, f"{where}[{i}]")
    return out


def _with_seed(part: dict, seed: int, where: str) -> dict:
    """``part`` with ``seed`` added to every ``_target_`` node whose constructor takes one and is not given one."""
    part = copy.deepcopy(part)
    for _, node in targets(part, where):
        if "seed" in node:
            continue
        try:
            params = inspect.signature(locate(node["_target_"])).parameters
        except (TypeError, ValueError):  # a builtin without a signature
            continue
        if "seed" in params:
            node["seed"] = seed
    return part


def instantiate_part(part: dict | None, seed: int, where: str) -> Any:
    """Builds one part (``hydra.utils.instantiate``), the seed injected; errors name the failing key."""
    if part is None:
        return None
    from hydra.utils import instantiate

    try:
        return instantiate(_with_seed(part, seed, where), _convert_="all")
    except Exception as err:
        cause = err.__cause__ or err
        inner = re.search(r"full_key: (\S+)", str(err))  # Hydra names the nested part that failed
        key, node = where, part
        if inner:
            key = f"{where}.{inner.group(1)}"
            for name in inner.group(1).split("."):
                node = node.get(name, {}) if isinstance(node, dict) else {}
        raise ValueError(f"{key}: could not build {node.get('_target_', part.get('_target_'))!r}: "
                         f"{type(cause).__name__}: {cause}") from err


def build_method(method_cfg: Any, seed: int = 0, *, where: str = "method.") -> Method:
    """Builds a :class:`Method` from its config (see :func:`method_config`).

    Args:
        method_cfg: a method config, e.g. ``cfg.method`` of a Hydra config, or a dict naming a
            packaged method and overrides (``{"name": "hybrid", "beta": 2.0}``).
        seed: the run's seed, given to every part whose constructor takes ``seed``.
        where: the key prefix the errors name.

    Raises:
        ValueError: an unknown name or key, a ``_target_`` that does not import, or a part
            that cannot be built (the key and the cause are named).

    Examples:
        >>> from pref_torchrl.trainers.methods import build_method
        >>> m = build_method({"name": "hybrid", "beta": 2.0}, seed=1)
        >>> m.acquisition.confidence_filter.beta, type(m.defender).__name__, m.include_transitive
        (2.0, 'RootPairwise', True)
        >>> m = build_method({"name": "mine", "include_transitive": False,
        ...                   "acquisition": {"_target_": "pref_torchrl.acquisition.PairAcquisition", "mode": "entropy"}})
        >>> m.name, m.acquisition.mode, m.defender
        ('mine', 'entropy', None)
    """
    from .config import check_method

    c = check_method(method_config(method_cfg, where=where), where)
    acquisition = instantiate_part(c["acquisition"], seed, f"{where}acquisition")
    defender = instantiate_part(c.get("defender"), seed, f"{where}defender")
    return Method(str(c["name"]), acquisition, defender, bool(c["include_transitive"]))


def make_method(name: str, *, seed: int = 0, **overrides: Any) -> Method:
    """Builds a packaged method by name (see :data:`METHODS`), from its ``conf/method/<name>.yaml``.

    Args:
        name: one of :data:`METHODS`.
        seed: seed of the acquisition and the defender resets.
        **overrides: method settings over the YAML's: ``beta`` (UCB/LCB width), ``epsilon``
            (random-bypass probability), ``reset_every`` (periodic defender reset, 0 disables),
            ``gamma`` (the ``threshold`` margin), ``queries_per_round`` / ``oversample``
            (PEBBLE's batch and oversampling), or a part's own (``defender={"reset_top_k": 5}``).

    Examples:
        >>> from pref_torchrl.trainers.methods import make_method
        >>> m = make_method("hybrid")
        >>> type(m.acquisition.confidence_filter).__name__, type(m.acquisition.selector).__name__
        ('UCBLCBFilter', 'ActiveDethroning')
        >>> make_method("pebble_uniform").include_transitive
        False
        >>> make_method("pebble_entropy", queries_per_round=3, seed=2).acquisition.num_queries
        3
    """
    if name not in METHODS:
        raise ValueError(f"unknown method {name!r}; allowed: {list(METHODS)}")
    return build_method({**overrides, "name": name}, seed)
