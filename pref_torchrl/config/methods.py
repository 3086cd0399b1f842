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

:func:`check_method` checks such a config and :func:`build_method` turns it into a
:class:`Method` (``hydra.utils.instantiate``; the run's seed goes to every part whose
constructor takes a ``seed``), so the reward-only loop, the SAC trainer and the benchmark build
the same method from the same file, and a user's own rule plugs in by its import path.
:func:`make_method` builds a packaged method by name, with hyperparameter overrides.

A config is code: a ``_target_`` names an import path, and importing a module runs it. Every
``_target_`` must name a **class** with its part's methods (an acquisition's ``select``,
``state_dict``, ``load_state_dict``; a defender's; a confidence filter's ``decide``...), and
this is checked on the class, before anything is called: a function such as
``shutil.copyfile`` is refused unbuilt. A class's constructor still runs when the part is
built, so configs, like the code they name, are trusted input.
"""
from __future__ import annotations

import copy
import inspect
import pkgutil
import re
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from .paths import conf_file
from .validate import check_finite_settings, int_at_least, number, require

if TYPE_CHECKING:  # for the annotations only: building a method imports its parts' modules, not these
    from collections.abc import Callable

    from tensordict import TensorDictBase

    from ..acquisition import Acquisition
    from ..graph import DefenderStrategy

__all__ = ["Method", "build_method", "check_method", "make_method", "method_config", "method_config_dir",
           "AGENT_REWARDS", "BOUNDS", "METHODS", "DEFAULT_METHOD", "PART_METHODS", "locate", "targets",
           "carries_parts", "instantiate_part", "build_model_parts", "check_truth_reader", "MODEL_PARTS"]


@dataclass
class Method:
    """A method's parts.

    Attributes:
        name: the method's name.
        acquisition: an :class:`~pref_torchrl.acquisition.Acquisition` (``select(context) -> Selection``).
        defender: the defender strategy (``None`` for methods without one).
        include_transitive: train on the closure's transitive labels too.
        label_weights: a callable on the training preference batch (TensorDict in, TensorDict
            out) that sets its ``weight``, e.g. :class:`~pref_torchrl.graph.SourceWeights`;
            ``None``: the graph's weights as they are.
        semi_supervised: a reward-training term on unlabelled pairs, e.g. SURF's
            :class:`~pref_torchrl.reward.ConfidentPairLabels` (``None``: labelled pairs only).
        augmentation: a view of each training pair, e.g. :class:`~pref_torchrl.reward.TemporalCrop`.
        representation: a self-supervised pretraining of the reward model that also makes it, e.g.
            REED's :class:`~pref_torchrl.reward.SelfFutureConsistency` (``None``: the plain ensemble).
        agent_reward: what the SAC trainer's agent learns from after the warm-up (one of
            :data:`AGENT_REWARDS`): ``"learned"``, the preference ensemble (every PbRL method);
            ``"env"``, the env's own reward (the ``true_reward`` upper bound); ``"untrained"``, the
            frozen, untrained ensemble (the ``no_feedback`` lower bound). Only ``"learned"`` asks queries.

    Examples:
        >>> from pref_torchrl.config import make_method
        >>> m = make_method("seqrank_root")
        >>> m.name, m.uses_defender, m.include_transitive
        ('seqrank_root', True, True)
    """

    name: str
    acquisition: Acquisition
    defender: DefenderStrategy | None
    include_transitive: bool
    label_weights: Callable[[TensorDictBase], TensorDictBase] | None = None
    agent_reward: str = "learned"
    semi_supervised: Any = None
    augmentation: Any = None
    representation: Any = None

    @property
    def uses_defender(self) -> bool:
        return self.defender is not None


#: the packaged methods, one ``conf/method/<name>.yaml`` each (tests/trainers/test_presets.py checks they agree)
METHODS = (
    "hybrid", "hybrid_paired", "seqrank_root", "seqrank_sequential", "proximity", "threshold",
    "no_transitivity", "no_ucb_lcb", "no_dethroning",
    "pebble_uniform", "pebble_disagreement", "pebble_entropy",
    "ranked_insertion", "lire_insertion", "closure_gain", "disagreement_closure",
    "disagreement_diverse", "insertion_disagreement", "bald_pairs", "epig_pairs", "hybrid_balanced",
    "hybrid_sequential", "surf", "reed", "spread_pseudo_labels", "reed_surf", "spread_surf",
    "reed_spread", "informed_oracle",
)

#: the online bounds, ``conf/method/<name>.yaml`` too: SAC on the env's reward, and on a frozen
#: untrained ensemble; no query is asked, so the reward benchmark (which measures queries) refuses them
BOUNDS = ("true_reward", "no_feedback")

#: a method's ``agent_reward``: what the agent learns from after the warm-up (see :class:`Method`)
AGENT_REWARDS = ("learned", "env", "untrained")

#: the method a config that names none gets; a method of your own gets its hyperparameters where it leaves them out
DEFAULT_METHOD = "hybrid"

#: the methods a part's class must have, by the key the part sits under (any other part: a class)
#: (the protocols of pref_torchrl.acquisition.base and pref_torchrl.graph.DefenderStrategy)
PART_METHODS = {
    "acquisition": ("select", "state_dict", "load_state_dict"),
    "defender": ("select", "set_defender", "observe", "state_dict", "load_state_dict"),
    "confidence_filter": ("decide", "decide_pairs"),
    "selector": ("select",),
    "label_weights": ("__call__",),
    "semi_supervised": ("pseudo_labels", "loss"),
    "augmentation": ("__call__",),
    "representation": ("make_ensemble", "update", "state_dict", "load_state_dict"),
}

#: what a refusal says each part needs (its protocol)
_NEEDS = {
    "acquisition": "an acquisition needs select(context), state_dict() and load_state_dict(state)",
    "defender": "a defender strategy needs select, set_defender, observe, state_dict and load_state_dict",
    "confidence_filter": ("a confidence filter needs decide(defender, challengers) and "
                          "decide_pairs(returns_0, returns_1)"),
    "selector": "a challenger selector needs select(defender_returns, candidate_returns, generator, ...)",
    "label_weights": "label weights are called on the training preference batch (TensorDict in, TensorDict out)",
    "semi_supervised": "a semi-supervised term needs pseudo_labels(clean_0, clean_1) and loss(...)",
    "augmentation": "an augmentation is called with (members, pairs, horizon, generator) and returns two masks",
    "representation": "a representation needs make_ensemble(**args), update(ensemble, segments), state_dict, "
                      "load_state_dict",
}
_PROTOCOL_NAMES = {"acquisition": "pref_torchrl.acquisition.Acquisition",
                   "defender": "subclass pref_torchrl.graph.DefenderStrategy",
                   "confidence_filter": "pref_torchrl.acquisition.ConfidenceFilter",
                   "selector": "pref_torchrl.acquisition.ChallengerSelector",
                   "label_weights": "e.g. pref_torchrl.graph.SourceWeights",
                   "semi_supervised": "e.g. pref_torchrl.reward.ConfidentPairLabels",
                   "augmentation": "e.g. pref_torchrl.reward.TemporalCrop",
                   "representation": "e.g. pref_torchrl.reward.SelfFutureConsistency"}


def method_config_dir():
    """``conf/method`` of this installation (the repository's in a checkout, ``pref_torchrl/conf`` in a wheel)."""
    return conf_file("method", "x").parent


def _plain(cfg: Any) -> dict:
    from omegaconf import DictConfig, OmegaConf

    if isinstance(cfg, DictConfig):
        return OmegaConf.to_container(cfg, resolve=False)
    return copy.deepcopy(dict(cfg))


def _packaged(name: str) -> dict:
    from omegaconf import OmegaConf

    return OmegaConf.to_container(OmegaConf.load(conf_file("method", name)), resolve=False)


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
        >>> from pref_torchrl.config import method_config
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
        if name not in METHODS + BOUNDS:
            raise ValueError(f"{where}name={name!r} is not allowed: one of {list(METHODS + BOUNDS)} (or a method of "
                             f"your own that names its parts: {where}acquisition._target_=mypkg.MyRule)")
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


def check_part_classes(part: Any, where: str) -> None:
    """Checks every ``_target_`` under ``part`` before anything is built: it imports, it is a class,
    and a part under a key of :data:`PART_METHODS` has that part's methods.

    Only the class is inspected (nothing is called), so a target that is a function, a method or
    any other callable (``shutil.copyfile``, ``os.system``) is refused before it could run.

    Raises:
        ValueError: naming the key, the target and what is allowed.

    Examples:
        >>> from pref_torchrl.config.methods import check_part_classes
        >>> check_part_classes({"_target_": "shutil.copyfile", "_args_": ["a", "b"]}, "method.acquisition")
        Traceback (most recent call last):
        ...
        ValueError: method.acquisition._target_='shutil.copyfile' is not allowed: must name a class (the part's ...
    """
    for key, node in targets(part, where):
        path = node["_target_"]
        try:
            obj = locate(path)
        except ImportError as err:
            raise ValueError(f"{key}._target_={path!r} is not allowed: {err} (the import path of a class "
                             "on sys.path, e.g. pref_torchrl.acquisition.RankedInsertion)") from None
        require(inspect.isclass(obj), f"{key}._target_", path,
                f"must name a class (the part's type, e.g. pref_torchrl.acquisition.RankedInsertion); it names "
                f"{_kind(obj)}, and a config's parts are built by calling their target, so nothing but a class "
                "is called")
        role = re.sub(r"\[\d+\]$", "", key.rsplit(".", 1)[-1])
        wanted = PART_METHODS.get(role, ())
        # defined by the class or a base (not object; every class is callable through its metaclass, so
        # getattr alone would find a __call__ on any class): what its instances can be called with
        missing = [f for f in wanted if not callable(getattr(obj, f, None))
                   or not any(f in vars(k) for k in obj.__mro__ if k is not object)]
        if missing:
            require(False, f"{key}._target_", path,
                    f"{_NEEDS[role]}; its objects lack {missing} ({_PROTOCOL_NAMES[role]})")


def _kind(obj: Any) -> str:
    if inspect.isbuiltin(obj) or inspect.isfunction(obj):
        return f"the function {getattr(obj, '__module__', '?')}.{getattr(obj, '__qualname__', '?')}"
    if inspect.ismodule(obj):
        return f"the module {obj.__name__}"
    return f"a {type(obj).__name__} object"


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
    """Builds one part (``hydra.utils.instantiate``), the seed injected; errors name the failing key.

    Every ``_target_`` is checked first (:func:`check_part_classes`): nothing but a class with its
    part's methods is ever called.
    """
    if part is None:
        return None
    check_part_classes(part, where)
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


def check_method(m: dict, where: str = "method.") -> dict:
    """Checks a method group and fills it in place from its packaged YAML; returns it.

    A group that names a packaged method (``name`` plus overrides) is completed from
    ``conf/method/<name>.yaml``; one that brings its own parts (``acquisition._target_``) is
    used as given (:func:`method_config`). Then: K, beta, epsilon, resets, the threshold
    margin, PEBBLE batches; that every ``_target_`` imports and names a class with its part's
    methods (checked on the class, before anything is called); and that the parts build (with
    seed 0).

    Examples:
        >>> from pref_torchrl.config import check_method
        >>> check_method({"name": "hybrid", "acquisition": {"_target_": "mypkg.NoSuchRule"}})
        Traceback (most recent call last):
        ...
        ValueError: method.acquisition._target_='mypkg.NoSuchRule' is not allowed: cannot import ...
    """
    full = method_config(m, default_name=DEFAULT_METHOD, where=where)
    if isinstance(m, dict):  # callers that keep their dict see the whole config
        m.clear()
        m.update(full)
    m = full
    # every number, the parts' arguments too (a label weight of inf built and failed mid-run)
    check_finite_settings(m, where.rstrip("."))
    require(isinstance(m.get("name"), str) and bool(m["name"]), f"{where}name", m.get("name"),
            f"one of {list(METHODS)}, or a name for a method of your own")
    int_at_least(m, "num_members", where, 2, " (K, the ensemble size)")
    require(number(m, "beta", where) > 0, f"{where}beta", m["beta"], "must be > 0")
    require(0.0 <= number(m, "epsilon", where) <= 1.0, f"{where}epsilon", m["epsilon"], "must be in [0, 1]")
    int_at_least(m, "reset_every", where, 0, " (0 disables the defender reset)")
    require(number(m, "gamma", where) >= 0, f"{where}gamma", m["gamma"], "must be >= 0 (the threshold margin)")
    int_at_least(m, "queries_per_round", where, 1)
    int_at_least(m, "oversample", where, 1)
    require(isinstance(m.get("include_transitive"), bool), f"{where}include_transitive", m.get("include_transitive"),
            "must be true or false (train on the closure's transitive labels)")
    require(m.get("agent_reward", "learned") in AGENT_REWARDS, f"{where}agent_reward", m.get("agent_reward"),
            f"one of {list(AGENT_REWARDS)} (what the SAC agent learns from after the warm-up)")
    require(carries_parts(m), f"{where}acquisition", m.get("acquisition"),
            "a part with a _target_: the import path of its class, e.g. pref_torchrl.acquisition.PairAcquisition")
    optional = {"defender": "pref_torchrl.graph.RootPairwise", "label_weights": "pref_torchrl.graph.SourceWeights",
                "semi_supervised": "pref_torchrl.reward.ConfidentPairLabels",
                "augmentation": "pref_torchrl.reward.TemporalCrop",
                "representation": "pref_torchrl.reward.SelfFutureConsistency"}
    for key, example in optional.items():
        part = m.get(key)
        require(part is None or isinstance(part, dict) and "_target_" in part, f"{where}{key}", part,
                f"null, or a part with a _target_, e.g. {example}")
    # the classes first, all of them, before any is built
    for key in ("acquisition", *optional):
        check_part_classes(m.get(key), f"{where}{key}")
    instantiate_part(m["acquisition"], 0, f"{where}acquisition")  # builds: its arguments fit
    for key in optional:
        if m.get(key) is not None:
            instantiate_part(m[key], 0, f"{where}{key}")
    return m


def build_method(method_cfg: Any, seed: int = 0, *, where: str = "method.") -> Method:
    """Builds a :class:`Method` from its config (see :func:`method_config`).

    Args:
        method_cfg: a method config, e.g. ``cfg.method`` of a Hydra config, or a dict naming a
            packaged method and overrides (``{"name": "hybrid", "beta": 2.0}``).
        seed: the run's seed, given to every part whose constructor takes ``seed``.
        where: the key prefix the errors name.

    Raises:
        ValueError: an unknown name or key, a ``_target_`` that does not import or is not a class
            with its part's methods, or a part that cannot be built (the key and the cause are named).

    Examples:
        >>> from pref_torchrl.config import build_method
        >>> m = build_method({"name": "hybrid", "beta": 2.0}, seed=1)
        >>> m.acquisition.confidence_filter.beta, type(m.defender).__name__, m.include_transitive
        (2.0, 'RootPairwise', True)
        >>> m = build_method({"name": "mine", "include_transitive": False,
        ...                   "acquisition": {"_target_": "pref_torchrl.acquisition.PairAcquisition",
        ...                                   "mode": "entropy"}})
        >>> m.name, m.acquisition.mode, m.defender
        ('mine', 'entropy', None)
    """
    c = check_method(method_config(method_cfg, where=where), where)
    acquisition = instantiate_part(c["acquisition"], seed, f"{where}acquisition")
    defender = instantiate_part(c.get("defender"), seed, f"{where}defender")
    weights = instantiate_part(c.get("label_weights"), seed, f"{where}label_weights")
    model_side = {key: instantiate_part(c.get(key), seed, f"{where}{key}") for key in MODEL_PARTS}
    return Method(str(c["name"]), acquisition, defender, bool(c["include_transitive"]), weights,
                  str(c.get("agent_reward", "learned")), **model_side)


#: a method's parts that change the reward model and its training, not which pairs are asked
MODEL_PARTS = ("semi_supervised", "augmentation", "representation")


def build_model_parts(method_cfg: Any, seed: int = 0, *, where: str = "method.") -> dict:
    """The method's :data:`MODEL_PARTS`, built (``None`` where it has none): what
    :func:`~pref_torchrl.reward.make_reward_model` takes besides the ensemble's and trainer's settings.

    Examples:
        >>> from pref_torchrl.config import build_model_parts
        >>> parts = build_model_parts({"name": "surf"}, seed=0)
        >>> type(parts["semi_supervised"]).__name__, type(parts["augmentation"]).__name__, parts["representation"]
        ('ConfidentPairLabels', 'TemporalCrop', None)
    """
    c = check_method(method_config(method_cfg, where=where), where)
    return {key: instantiate_part(c.get(key), seed, f"{where}{key}") for key in MODEL_PARTS}


def check_truth_reader(method: dict, teacher: dict, where: str = "method.") -> None:
    """Refuses a method whose acquisition reads the true reward (``reads_true_reward``, e.g. the
    ``informed_oracle`` reference) with a teacher that is not a scripted one: its "oracle" would read
    a reward the person answering does not see.

    Raises:
        ValueError: naming the method, the teacher and what is allowed.
    """
    from .teachers import HUMAN_TEACHERS

    target = (method.get("acquisition") or {}).get("_target_")
    if target is None or not getattr(locate(target), "reads_true_reward", False):
        return
    require(teacher.get("preset") not in HUMAN_TEACHERS, "teacher.preset", teacher.get("preset"),
            f"{where}name={method.get('name')!r} ({target}) reads the true returns, a reference for scripted "
            "teachers only: use one of the B-Pref presets (e.g. teacher=oracle)")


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
        >>> from pref_torchrl.config import make_method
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
