"""The trainer's settings: parsed from Hydra (or a dict) and checked before anything is built."""
from __future__ import annotations

import copy
import importlib.util
import re
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

from ..collectors import CALIBRATIONS
from ..teachers import HUMAN_TEACHERS, TEACHER_PRESETS, PreferenceLog, ReplayTeacher, TeacherConfig
from ..teachers.scripted import TIE_RULES
from .methods import METHODS

__all__ = ["TrainConfig", "parse_config", "DEFAULTS", "GRAPH_DEFAULTS", "check_method", "check_teacher",
           "check_graph", "check_reward_model", "check_benchmark_config", "make_graph"]

#: how the preference graph turns answers into training labels (thesis 3.5.2 mitigations)
GRAPH_DEFAULTS: dict[str, Any] = {
    "transitive_weight": 1.0,  # soft transitivity: lambda < 1 (the thesis's example: 0.8)
    "max_depth": None,  # cap on closure depth in direct edges (null: whole closure)
    "propagation": "closure",  # closure | ratings (Bradley-Terry ratings give soft labels)
    "rating_prior": 1.0,  # precision of the ratings' Gaussian prior
    "reask_contradictions": False,  # ask a contradicted answer again (costs a query)
    "equal_closure": True,  # "equal" answers join tie classes that the closure reasons over
}

DEFAULTS: dict[str, Any] = {
    "seed": 0,
    "device": "auto",
    "run_dir": ".",
    "resume": False,
    "progress": True,
    "logger": "csv",
    "total_frames": 15_000,
    "frames_per_batch": None,  # None: one episode per env per batch
    "num_envs": 1,  # training envs stepped in parallel processes (ParallelEnv); 1: no worker process
    "random_steps": 1_000,
    "warmup_steps": 2_000,
    "buffer_size": 100_000,
    "relabel": "eager",
    "checkpoint_every_queries": 10,
    "stop_after_checkpoint": None,
    "env": {"name": "cartpole", "horizon": 200, "continuous": False},
    # the method group as given (a name and overrides) is completed from conf/method/<name>.yaml by
    # check_method, which also adds the parts (acquisition, defender); these are hybrid.yaml's values
    "method": {"name": "hybrid", "num_members": 5, "beta": 3.0, "epsilon": 0.1, "reset_every": 50,
               "gamma": 1.0, "queries_per_round": 1, "oversample": 10},
    "teacher": {"preset": "oracle"},
    "agent": {"hidden": [256, 256], "lr": 3e-4, "gamma": 0.99, "tau": 0.005, "alpha_init": 1.0,
              "target_entropy_weight": 0.2, "batch_size": 256, "utd_ratio": 1.0},
    "reward_model": {"lr": 3e-4, "batch_size": 512, "max_steps": 300, "target_accuracy": 0.97,
                     "num_cells": [256, 256, 256]},
    "feedback": {"budget": 100, "query_every": 1_000, "queries_per_session": 10, "segment_length": 50,
                 "num_candidates": 50, "min_labels_for_auto": 10, "calibration": "none"},
    "entropy": {"k": 5, "reference_size": 10_000},
    "eval": {"every": 2_000, "heldout_segments": 200},
    "graph": dict(GRAPH_DEFAULTS),
}

_GROUPS = ("env", "method", "teacher", "agent", "reward_model", "feedback", "entropy", "eval", "graph")


@dataclass
class TrainConfig:
    seed: int
    device: str
    run_dir: str
    resume: bool
    progress: bool
    logger: str
    total_frames: int
    frames_per_batch: int | None
    num_envs: int
    random_steps: int
    warmup_steps: int
    buffer_size: int
    relabel: str
    checkpoint_every_queries: int
    stop_after_checkpoint: int | None
    env: dict = field(default_factory=dict)
    method: dict = field(default_factory=dict)
    teacher: dict = field(default_factory=dict)
    agent: dict = field(default_factory=dict)
    reward_model: dict = field(default_factory=dict)
    feedback: dict = field(default_factory=dict)
    entropy: dict = field(default_factory=dict)
    eval: dict = field(default_factory=dict)
    graph: dict = field(default_factory=dict)

    @property
    def episode_length(self) -> int:
        return int(self.env.get("horizon") or self.env.get("max_episode_steps") or 500)

    def fingerprint(self) -> dict:
        """What must match for a resume: everything but where and how verbosely it runs."""
        d = asdict(self)
        for k in ("run_dir", "resume", "progress", "stop_after_checkpoint", "device"):
            d.pop(k)
        return d


def _plain(cfg: Any) -> dict:
    try:
        from omegaconf import DictConfig, OmegaConf

        if isinstance(cfg, DictConfig):
            return OmegaConf.to_container(cfg, resolve=True)
    except ImportError:  # pragma: no cover
        pass
    return copy.deepcopy(dict(cfg))


def _merge(defaults: dict, given: dict, where: str) -> dict:
    unknown = set(given) - set(defaults)
    if unknown:
        raise ValueError(f"unknown setting(s) {sorted(f'{where}{k}' for k in unknown)}; "
                         f"allowed: {sorted(f'{where}{k}' for k in defaults)}")
    out = dict(defaults)
    out.update(given)
    return out


def _require(cond: bool, key: str, value: Any, allowed: str) -> None:
    if not cond:
        raise ValueError(f"{key}={value!r} is not allowed: {allowed}")


def _number(group: dict, key: str, where: str, kind: type = float) -> float | int:
    """``group[key]`` as a number, or an error naming ``where.key`` (a string or a list is not one)."""
    value = group.get(key)
    ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    if kind is int:
        ok = ok and float(value) == int(value)
    _require(ok, f"{where}{key}", value, "must be an integer" if kind is int else "must be a number")
    return kind(value)


#: the most candidates one query session may draw (M x M pair scores stay about 25M entries)
MAX_CANDIDATES = 5000

#: the package each torchrl logger needs, and the extra of ours that installs it
_LOGGER_PACKAGES = {"tensorboard": "tensorboard", "wandb": "wandb", "mlflow": "mlflow"}


def _check_logger_installed(name: str) -> None:
    package = _LOGGER_PACKAGES.get(name)
    if package is not None and importlib.util.find_spec(package) is None:
        raise ValueError(f"logger={name!r} is not allowed here: it needs the {package} package, which is not "
                         f"installed; pip install 'pref_torchrl[{name}]' (or logger=csv)")


def _int_at_least(group: dict, key: str, where: str, low: int, why: str = "") -> None:
    value = _number(group, key, where, int)
    _require(value >= low, f"{where}{key}", group[key], f"must be >= {low}{why}")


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


def check_teacher(t: dict, where: str = "teacher.") -> dict:
    """Checks a teacher group (a preset name plus overrides of its knobs); returns it with the preset first."""
    t = dict(t)
    preset = t.pop("preset", "oracle")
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


def check_graph(g: dict, where: str = "graph.") -> None:
    """Checks the graph group (:data:`GRAPH_DEFAULTS`)."""
    from ..graph import PROPAGATIONS

    _require(0 < _number(g, "transitive_weight", where) <= 1, f"{where}transitive_weight", g["transitive_weight"],
             "must be in (0, 1] (the thesis's soft transitivity uses 0.8)")
    if g.get("max_depth") is not None:
        _int_at_least(g, "max_depth", where, 1, " (1: direct labels only), or null for the whole closure")
    _require(g.get("propagation") in PROPAGATIONS, f"{where}propagation", g.get("propagation"),
             f"one of {list(PROPAGATIONS)}")
    _require(_number(g, "rating_prior", where) > 0, f"{where}rating_prior", g["rating_prior"], "must be > 0")
    for key in ("reask_contradictions", "equal_closure"):
        _require(isinstance(g.get(key), bool), f"{where}{key}", g.get(key), "must be true or false")


def check_reward_model(r: dict, where: str = "reward_model.") -> None:
    """Checks the reward-model group (lr, batch_size, max_steps, target_accuracy, num_cells)."""
    _require(_number(r, "lr", where) > 0, f"{where}lr", r["lr"], "must be > 0")
    cells = r.get("num_cells")
    _require(isinstance(cells, (list, tuple)) and len(cells) >= 1
             and all(isinstance(c, int) and not isinstance(c, bool) and c >= 1 for c in cells),
             f"{where}num_cells", cells, "must be a list of hidden-layer widths >= 1, e.g. [64, 64, 64]")
    _int_at_least(r, "batch_size", where, 1)
    _int_at_least(r, "max_steps", where, 1)
    _require(r.get("target_accuracy") is None or 0 < _number(r, "target_accuracy", where) <= 1,
             f"{where}target_accuracy", r.get("target_accuracy"), "must be in (0, 1] or null")


def make_graph(g: dict):
    """A :class:`~pref_torchrl.graph.PreferenceGraph` with the graph group's export settings."""
    from ..graph import PreferenceGraph

    return PreferenceGraph(transitive_weight=g["transitive_weight"], max_depth=g["max_depth"],
                           propagation=g["propagation"], rating_prior=g["rating_prior"],
                           equal_closure=g.get("equal_closure", False))


_POOL_NAMES = ("cartpole", "metaworld", "navigation", "path")


def check_benchmark_config(cfg: Any) -> dict:
    """Checks the reward-benchmark config (``conf/reward_benchmark.yaml``) before any pool is made.

    Returns the config as a plain dict. Raises ``ValueError`` naming the offending key.

    Examples:
        >>> from pref_torchrl.trainers.config import check_benchmark_config
        >>> check_benchmark_config({"budget": 0})
        Traceback (most recent call last):
        ...
        ValueError: budget=0 is not allowed: must be >= 1
    """
    c = _plain(cfg or {})
    c.pop("hydra", None)
    full = {"seed": 0, "budget": 100, "update_every": 10, "update_at": None, "num_candidates": 50, "eval_size": 100,
            "eval_bins": 10, "min_labels_for_auto": 10, "calibration": "none", "method": dict(DEFAULTS["method"]),
            "teacher": {"preset": "oracle"}, "reward_model": {"lr": 1e-3, "batch_size": 512, "max_steps": 100,
                                                               "target_accuracy": None, "num_cells": [64, 64, 64]},
            "graph": dict(GRAPH_DEFAULTS), "pool": {"name": "navigation", "segment_length": 10, "horizon": 200}}
    for key, value in c.items():
        if isinstance(value, dict) and isinstance(full.get(key), dict) and key not in ("teacher", "method"):
            full[key] = {**full[key], **value}
        else:
            full[key] = value
    _number(full, "seed", "", int)
    _int_at_least(full, "budget", "", 1)
    _int_at_least(full, "update_every", "", 1)
    if full["update_at"] is not None:
        at = full["update_at"]
        _require(isinstance(at, (list, tuple)) and all(isinstance(q, int) and not isinstance(q, bool) and q >= 1
                                                       for q in at),
                 "update_at", at, "a list of query counts >= 1 (those past the budget are not reached), or null "
                                  "for every update_every")
    _int_at_least(full, "num_candidates", "", 2, " (M)")
    _int_at_least(full, "eval_size", "", 10)
    _int_at_least(full, "eval_bins", "", 1)
    _int_at_least(full, "min_labels_for_auto", "", 0)
    for key in ("skip_done", "save_model"):
        if key in full:
            _require(isinstance(full[key], bool), key, full[key], "must be true or false")
    _require(full["calibration"] in CALIBRATIONS, "calibration", full["calibration"], f"one of {list(CALIBRATIONS)}")
    check_method(full["method"])
    full["teacher"] = check_teacher(full["teacher"])
    check_reward_model(full["reward_model"])
    check_graph(full["graph"])
    p = full["pool"]
    _require(p.get("name") in _POOL_NAMES, "pool.name", p.get("name"), f"one of {list(_POOL_NAMES)}")
    if p["name"] == "path":
        _require(bool(p.get("path")), "pool.path", p.get("path"), "pool.name=path needs a directory written by save_pool")
        _require(Path(str(p["path"])).is_dir(), "pool.path", p["path"], "no such directory")
    else:
        _int_at_least(p, "horizon", "pool.", 1)
        _int_at_least(p, "segment_length", "pool.", 1)
        _require(int(p["segment_length"]) <= int(p["horizon"]), "pool.segment_length", p["segment_length"],
                 f"must be in [1, pool.horizon={p['horizon']}] (a segment lies within one episode)")
        for key in ("episodes", "stride"):
            if key in p:
                _int_at_least(p, key, "pool.", 1)
    if p["name"] == "metaworld":
        from ..envs.metaworld import normalize_task_name

        _require(bool(p.get("task")), "pool.task", p.get("task"), "a MetaWorld task name, e.g. door-open-v3")
        normalize_task_name(p["task"])  # names the unknown task and where the allowed ones are listed
    return full


def parse_config(cfg: Any) -> TrainConfig:
    """Merges ``cfg`` over :data:`DEFAULTS` and checks every value, naming the offending key.

    Examples:
        >>> from pref_torchrl.trainers.config import parse_config
        >>> parse_config({"method": {"name": "seqrank_root"}}).method["beta"]
        3.0
        >>> parse_config({"feedback": {"budget": 0}})
        Traceback (most recent call last):
        ...
        ValueError: feedback.budget=0 is not allowed: must be >= 1
    """
    given = _plain(cfg or {})
    given.pop("hydra", None)
    top = _merge({k: v for k, v in DEFAULTS.items() if k not in _GROUPS} | {g: {} for g in _GROUPS}, given, "")
    groups = {}
    for g in _GROUPS:
        if g in ("env", "teacher", "method"):  # method: filled from its packaged YAML by check_method
            groups[g] = dict(given.get(g, DEFAULTS[g])) if g in given else dict(DEFAULTS[g])
        else:
            groups[g] = _merge(DEFAULTS[g], dict(given.get(g) or {}), f"{g}.")
    c = TrainConfig(**{k: top[k] for k in DEFAULTS if k not in _GROUPS}, **groups)

    _number(vars(c), "seed", "", int)
    for key in ("total_frames", "buffer_size", "checkpoint_every_queries"):
        _int_at_least(vars(c), key, "", 1)
    for key in ("random_steps", "warmup_steps"):
        _int_at_least(vars(c), key, "", 0)
    _require(c.relabel in ("eager", "sample"), "relabel", c.relabel, "one of ['eager', 'sample']")
    _require(c.logger in ("", "csv", "tensorboard", "wandb", "mlflow"), "logger", c.logger,
             "one of ['', 'csv', 'tensorboard', 'wandb', 'mlflow']")
    _require(isinstance(c.device, str) and re.fullmatch(r"auto|cpu|cuda(:\d+)?", c.device) is not None, "device",
             c.device, "'auto', 'cpu' or 'cuda[:N]'")
    for key in ("resume", "progress"):  # `resume=no` is the string 'no' to Hydra, not false
        _require(isinstance(getattr(c, key), bool), key, getattr(c, key), "must be true or false")
    if c.stop_after_checkpoint is not None:
        _int_at_least(vars(c), "stop_after_checkpoint", "", 1, " (query sessions), or null")
    _check_logger_installed(c.logger)
    from ..envs.make import parse_env_cfg

    c.env = parse_env_cfg(c.env)  # names the offending env key and the allowed values
    check_method(c.method)
    c.teacher = check_teacher(c.teacher)
    if c.teacher["preset"] == "human" and c.env["name"] == "metaworld":
        c.env["record_sim_state"] = True  # the labeler draws MetaWorld segments from each step's scene
    check_graph(c.graph)
    check_reward_model(c.reward_model)
    f = c.feedback
    for key in ("budget", "query_every", "queries_per_session"):
        _int_at_least(f, key, "feedback.", 1)
    _int_at_least(f, "num_candidates", "feedback.", 2, " (M)")
    _int_at_least(f, "segment_length", "feedback.", 1)
    _require(f["calibration"] in CALIBRATIONS, "feedback.calibration", f["calibration"], f"one of {list(CALIBRATIONS)}")
    _require(1 <= int(f["segment_length"]) <= c.episode_length, "feedback.segment_length", f["segment_length"],
             f"must be in [1, episode length {c.episode_length}]")
    _int_at_least(vars(c), "num_envs", "", 1)
    per_batch = c.num_envs * c.episode_length
    if c.frames_per_batch is None:
        c.frames_per_batch = per_batch
    # each batch starts from a seeded reset (what makes resume exact), so a batch must hold whole
    # episodes of every env
    _require(int(c.frames_per_batch) >= 1 and c.frames_per_batch % per_batch == 0, "frames_per_batch",
             c.frames_per_batch, f"must be a multiple of num_envs x episode length = {c.num_envs} x "
                                 f"{c.episode_length} (or null for one episode per env)")
    # the first query session comes after the random steps and the warm-up: a run that ends
    # before then asks nothing
    _require(c.total_frames > c.random_steps + c.warmup_steps, "total_frames", c.total_frames,
             f"must be > random_steps + warmup_steps = {c.random_steps + c.warmup_steps} (no query is asked "
             "before the warm-up ends)")
    _require(c.buffer_size >= c.frames_per_batch, "buffer_size", c.buffer_size,
             f"must be >= frames_per_batch = {c.frames_per_batch} (a collected batch must fit in the buffer)")
    # a candidate is a window starting at a step of the buffer; some acquisition rules score all
    # M x M pairs, so a huge M never finishes a session
    room = min(c.buffer_size, c.total_frames, MAX_CANDIDATES)
    _require(int(f["num_candidates"]) <= room, "feedback.num_candidates", f["num_candidates"],
             f"must be <= min(buffer_size, total_frames, {MAX_CANDIDATES}) = {room} (candidate windows of one "
             "query session; some acquisition rules score all M x M pairs)")
    _int_at_least(c.entropy, "k", "entropy.", 1)
    _int_at_least(c.eval, "every", "eval.", 1)
    _int_at_least(c.eval, "heldout_segments", "eval.", 10)
    _int_at_least(c.entropy, "reference_size", "entropy.", 1)
    _int_at_least(c.feedback, "min_labels_for_auto", "feedback.", 0)
    from .agent import AgentConfig

    c.agent["hidden"] = tuple(c.agent["hidden"])
    AgentConfig(**c.agent).validate()
    return c
