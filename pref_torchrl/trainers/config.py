"""The trainer's and the benchmark's settings, checked before anything is built.

The settings themselves, each default and each range check, are the dataclasses of
:mod:`pref_torchrl.schema` (registered in Hydra's ConfigStore; its docstring says why the nodes
Hydra composes are typed loosely). This module parses a config into them (:func:`parse_config`,
:func:`check_benchmark_config`) and holds the checks of the groups that stay dicts: the method
(:func:`check_method`) and the teacher (:func:`check_teacher`).
"""
from __future__ import annotations

from dataclasses import asdict, fields
from pathlib import Path
from typing import Any

from ..schema import (
    MAX_CANDIDATES,
    BenchmarkConfig,
    GraphConfig,
    RewardModelConfig,
    TrainConfig,
    _check_known,
    _int_at_least,
    _number,
    _require,
    defaults_of,
)
from ..teachers import HUMAN_TEACHERS, TEACHER_PRESETS, PreferenceLog, ReplayTeacher, TeacherConfig
from ..teachers.scripted import TIE_RULES
from .methods import METHODS

__all__ = ["TrainConfig", "BenchmarkConfig", "parse_config", "DEFAULTS", "GRAPH_DEFAULTS", "MAX_CANDIDATES",
           "check_method", "check_teacher", "check_graph", "check_reward_model", "check_benchmark_config",
           "make_graph"]

#: how the preference graph turns answers into training labels: :class:`~pref_torchrl.schema.GraphConfig`'s
#: defaults, as a dict (derived: edit the dataclass)
GRAPH_DEFAULTS: dict[str, Any] = defaults_of(GraphConfig)

#: every training setting with its default, as a dict (derived from :class:`~pref_torchrl.schema.TrainConfig`,
#: but for the method group's, whose options are ``conf/method/*.yaml``)
DEFAULTS: dict[str, Any] = {
    **defaults_of(TrainConfig),
    # the method group as given (a name and overrides) is completed from conf/method/<name>.yaml by
    # check_method, which also adds the parts (acquisition, defender); these are hybrid.yaml's values
    "method": {"name": "hybrid", "num_members": 5, "beta": 3.0, "epsilon": 0.1, "reset_every": 50,
               "gamma": 1.0, "queries_per_round": 1, "oversample": 10},
}


def _merge(defaults: dict, given: dict, where: str) -> dict:
    """``given`` over ``defaults``; a key that is not in ``defaults`` is refused by name."""
    _check_known(given, list(defaults), where)
    return {**defaults, **given}


def check_method(m: dict, where: str = "method.") -> dict:
    """Checks a method group and fills it in place from its packaged YAML; returns it.

    A group that names a packaged method (``name`` plus overrides) is completed from
    ``conf/method/<name>.yaml``; one that brings its own parts (``acquisition._target_``) is
    used as given (:func:`~pref_torchrl.trainers.methods.method_config`). Then: K, beta,
    epsilon, resets, the threshold margin, PEBBLE batches, and that every ``_target_``
    imports and the parts build (with seed 0) into an acquisition with ``select``,
    ``state_dict`` and ``load_state_dict`` and a defender strategy.

    Examples:
        >>> from pref_torchrl.trainers.config import check_method
        >>> check_method({"name": "hybrid", "acquisition": {"_target_": "mypkg.NoSuchRule"}})
        Traceback (most recent call last):
        ...
        ValueError: method.acquisition._target_='mypkg.NoSuchRule' is not allowed: cannot import ...
    """
    from .methods import carries_parts, instantiate_part, locate, method_config, targets

    full = method_config(m, default_name=DEFAULTS["method"]["name"], where=where)
    if isinstance(m, dict):  # callers that keep their dict see the whole config
        m.clear()
        m.update(full)
    m = full
    _require(isinstance(m.get("name"), str) and bool(m["name"]), f"{where}name", m.get("name"),
             f"one of {list(METHODS)}, or a name for a method of your own")
    _int_at_least(m, "num_members", where, 2, " (K, the ensemble size)")
    _require(_number(m, "beta", where) > 0, f"{where}beta", m["beta"], "must be > 0")
    _require(0.0 <= _number(m, "epsilon", where) <= 1.0, f"{where}epsilon", m["epsilon"], "must be in [0, 1]")
    _int_at_least(m, "reset_every", where, 0, " (0 disables the defender reset)")
    _require(_number(m, "gamma", where) >= 0, f"{where}gamma", m["gamma"], "must be >= 0 (the threshold margin)")
    _int_at_least(m, "queries_per_round", where, 1)
    _int_at_least(m, "oversample", where, 1)
    _require(isinstance(m.get("include_transitive"), bool), f"{where}include_transitive", m.get("include_transitive"),
             "must be true or false (train on the closure's transitive labels)")
    _require(carries_parts(m), f"{where}acquisition", m.get("acquisition"),
             "a part with a _target_: the import path of its class, e.g. pref_torchrl.acquisition.PairAcquisition")
    defender = m.get("defender")
    _require(defender is None or isinstance(defender, dict) and "_target_" in defender, f"{where}defender", defender,
             "null, or a part with a _target_, e.g. pref_torchrl.graph.RootPairwise")
    for key, node in targets(m["acquisition"], f"{where}acquisition") + targets(defender, f"{where}defender"):
        try:
            locate(node["_target_"])
        except ImportError as err:
            raise ValueError(f"{key}._target_={node['_target_']!r} is not allowed: {err} (the import path of a class "
                             "on sys.path, e.g. pref_torchrl.acquisition.RankedInsertion)") from None
    acq = instantiate_part(m["acquisition"], 0, f"{where}acquisition")
    missing = [f for f in ("select", "state_dict", "load_state_dict") if not callable(getattr(acq, f, None))]
    _require(not missing, f"{where}acquisition._target_", m["acquisition"]["_target_"],
             f"an acquisition needs select(context), state_dict() and load_state_dict(state); its objects lack "
             f"{missing} (pref_torchrl.acquisition.Acquisition)")
    if defender is not None:
        d = instantiate_part(defender, 0, f"{where}defender")
        missing = [f for f in ("select", "set_defender", "observe", "state_dict", "load_state_dict")
                   if not callable(getattr(d, f, None))]
        _require(not missing, f"{where}defender._target_", defender["_target_"],
                 f"a defender strategy needs select, set_defender, observe, state_dict and load_state_dict; its "
                 f"objects lack {missing} (subclass pref_torchrl.graph.DefenderStrategy)")
    return m


def _packaged_teacher(preset: Any) -> dict:
    """The knobs ``conf/teacher/<preset>.yaml`` sets (e.g. ``ties: equal``), so that a teacher given as
    a dict (``{"preset": "oracle"}``) answers as the same preset chosen on the command line."""
    from omegaconf import OmegaConf

    from ..cli import CONF_DIR

    path = Path(CONF_DIR) / "teacher" / f"{preset}.yaml"
    if not isinstance(preset, str) or not path.is_file():
        return {}
    node = OmegaConf.load(path)
    return {k: node[k] for k in node if k != "preset" and not OmegaConf.is_missing(node, k)}


def check_teacher(t: dict, where: str = "teacher.") -> dict:
    """Checks a teacher group (a preset name plus overrides of its knobs); returns it with the preset first."""
    t = dict(t)
    preset = t.pop("preset", "oracle")
    t = {**_packaged_teacher(preset), **t}  # a preset named in a dict gets what its conf/teacher/ YAML gives
    if preset in HUMAN_TEACHERS:
        return _check_human_teacher(preset, t, where)
    _require(preset in TEACHER_PRESETS, f"{where}preset", preset, f"one of {sorted([*TEACHER_PRESETS, *HUMAN_TEACHERS])}")
    allowed = {f.name for f in fields(TeacherConfig)}
    bad = sorted(set(t) - allowed)
    _require(not bad, where.rstrip("."), bad, f"teacher overrides must be among {sorted(allowed)}")
    for key in t:
        if key == "ties":
            _require(t[key] in TIE_RULES, f"{where}ties", t[key], f"one of {list(TIE_RULES)}")
        else:
            _number(t, key, where)
    for key in ("eps_mistake", "eps_skip", "eps_equal"):
        if key in t:
            _require(0 <= t[key] <= 1, f"{where}{key}", t[key], "must be in [0, 1] (a probability or a share)")
    if "gamma" in t:
        _require(0 < t["gamma"] <= 1, f"{where}gamma", t["gamma"], "must be in (0, 1] (the myopic discount)")
    if "noise_std" in t:
        _require(t["noise_std"] >= 0, f"{where}noise_std", t["noise_std"], "must be >= 0")
    TeacherConfig(**{**asdict(TEACHER_PRESETS[preset]), **t}).validate()  # the presets themselves
    return {"preset": preset, **t}


def _check_human_teacher(preset: str, t: dict, where: str) -> dict:
    allowed = HUMAN_TEACHERS[preset]
    bad = sorted(set(t) - set(allowed))
    _require(not bad, where.rstrip("."), bad, f"teacher={preset} takes only {sorted(allowed)}")
    t = {**allowed, **t}
    if preset == "human":
        _require(isinstance(t["host"], str) and t["host"], f"{where}host", t["host"], "must be a host name or address")
        _require(isinstance(t["port"], int) and not isinstance(t["port"], bool) and 0 <= t["port"] <= 65535,
                 f"{where}port", t["port"], "must be an integer in [0, 65535] (0: any free port)")
        if t["timeout"] is not None:
            _require(_number(t, "timeout", where) > 0, f"{where}timeout", t["timeout"], "must be > 0 seconds, or null")
        if t["render_stride"] is not None:  # null: 2 for CartPole, 5 for MetaWorld
            _int_at_least(t, "render_stride", where, 1)
        if t["render_width"] is not None:  # null: 300 px for CartPole, 128 for MetaWorld (software rendering)
            _int_at_least(t, "render_width", where, 16)
        from ..labeler.server import check_port
        check_port(t["host"], t["port"], f"{where}port=N")  # a busy port is named before the env is built
    else:
        _require(isinstance(t["path"], str) and Path(t["path"]).is_file(), f"{where}path", t["path"],
                 "must be an existing preference log (preferences.jsonl)")
        _require(t["missing"] in ReplayTeacher.MISSING, f"{where}missing", t["missing"],
                 f"one of {list(ReplayTeacher.MISSING)}")
        PreferenceLog(t["path"]).read()  # every record checked now, not after the warm-up
    return {"preset": preset, **t}


def check_graph(g: dict) -> dict:
    """Checks a whole graph group (see :class:`~pref_torchrl.schema.GraphConfig`); returns it as a dict."""
    return asdict(GraphConfig.from_dict(g))


def check_reward_model(r: dict) -> dict:
    """Checks a whole reward-model group (see :class:`~pref_torchrl.schema.RewardModelConfig`); returns it as a dict."""
    return asdict(RewardModelConfig.from_dict(r))


def make_graph(g: dict):
    """A :class:`~pref_torchrl.graph.PreferenceGraph` with the graph group's export settings."""
    from ..graph import PreferenceGraph

    return PreferenceGraph(transitive_weight=g["transitive_weight"], max_depth=g["max_depth"],
                           propagation=g["propagation"], rating_prior=g["rating_prior"],
                           equal_closure=g.get("equal_closure", False))


def check_benchmark_config(cfg: Any) -> dict:
    """Checks the reward-benchmark config (``conf/reward_benchmark.yaml``) before any pool is made.

    Missing settings take :class:`~pref_torchrl.schema.BenchmarkConfig`'s defaults. Returns the
    config as a plain dict. Raises ``ValueError`` naming the offending key.

    Examples:
        >>> from pref_torchrl.trainers.config import check_benchmark_config
        >>> check_benchmark_config({"budget": 0})
        Traceback (most recent call last):
        ...
        ValueError: budget=0 is not allowed: must be >= 1
    """
    return asdict(BenchmarkConfig.from_dict(cfg))


def parse_config(cfg: Any) -> TrainConfig:
    """Checks every value of ``cfg`` (missing ones take :class:`TrainConfig`'s defaults), naming the offending key.

    Examples:
        >>> from pref_torchrl.trainers.config import parse_config
        >>> parse_config({"method": {"name": "seqrank_root"}}).method["beta"]
        3.0
        >>> parse_config({"feedback": {"budget": 0}})
        Traceback (most recent call last):
        ...
        ValueError: feedback.budget=0 is not allowed: must be >= 1
        >>> parse_config({"feedback": {"bugdet": 10}})
        Traceback (most recent call last):
        ...
        ValueError: unknown setting(s) ['feedback.bugdet']; allowed: ['feedback.budget', ...]
    """
    return TrainConfig.from_dict(cfg)
