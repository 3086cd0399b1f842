"""The trainer's settings: parsed from Hydra (or a dict) and checked before anything is built."""
from __future__ import annotations

import copy
from dataclasses import asdict, dataclass, field, fields
from typing import Any

from ..collectors import CALIBRATIONS
from ..teachers import TEACHER_PRESETS, TeacherConfig
from .methods import METHODS

__all__ = ["TrainConfig", "parse_config", "DEFAULTS"]

DEFAULTS: dict[str, Any] = {
    "seed": 0,
    "device": "auto",
    "run_dir": ".",
    "resume": False,
    "progress": True,
    "logger": "csv",
    "total_frames": 15_000,
    "frames_per_batch": None,  # None: one episode per batch
    "random_steps": 1_000,
    "warmup_steps": 2_000,
    "buffer_size": 100_000,
    "relabel": "eager",
    "checkpoint_every_queries": 10,
    "stop_after_checkpoint": None,
    "env": {"name": "cartpole", "horizon": 200, "continuous": False},
    "method": {"name": "hybrid", "num_members": 5, "beta": 3.0, "epsilon": 0.1, "reset_every": 50,
               "gamma": 1.0, "queries_per_round": 1, "oversample": 10},
    "teacher": {"preset": "oracle"},
    "agent": {"hidden": [256, 256], "lr": 3e-4, "gamma": 0.99, "tau": 0.005, "alpha_init": 1.0,
              "target_entropy_weight": 0.2, "batch_size": 256, "utd_ratio": 1.0},
    "reward_model": {"lr": 3e-4, "batch_size": 512, "max_steps": 300, "target_accuracy": 0.97},
    "feedback": {"budget": 100, "query_every": 1_000, "queries_per_session": 10, "segment_length": 50,
                 "num_candidates": 50, "min_labels_for_auto": 10, "calibration": "none"},
    "entropy": {"k": 5, "reference_size": 10_000},
    "eval": {"every": 2_000, "heldout_segments": 200},
}

_GROUPS = ("env", "method", "teacher", "agent", "reward_model", "feedback", "entropy", "eval")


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
        if g in ("env", "teacher"):
            groups[g] = dict(given.get(g, DEFAULTS[g])) if g in given else dict(DEFAULTS[g])
        else:
            groups[g] = _merge(DEFAULTS[g], dict(given.get(g) or {}), f"{g}.")
    c = TrainConfig(**{k: top[k] for k in DEFAULTS if k not in _GROUPS}, **groups)

    for key in ("total_frames", "buffer_size", "checkpoint_every_queries"):
        _require(int(getattr(c, key)) >= 1, key, getattr(c, key), "must be >= 1")
    for key in ("random_steps", "warmup_steps"):
        _require(int(getattr(c, key)) >= 0, key, getattr(c, key), "must be >= 0")
    _require(c.relabel in ("eager", "sample"), "relabel", c.relabel, "one of ['eager', 'sample']")
    _require(c.logger in ("", "csv", "tensorboard", "wandb", "mlflow"), "logger", c.logger,
             "one of ['', 'csv', 'tensorboard', 'wandb', 'mlflow']")
    _require(c.device == "auto" or c.device == "cpu" or c.device.startswith("cuda"), "device", c.device,
             "'auto', 'cpu' or 'cuda[:N]'")
    from ..envs.make import parse_env_cfg

    c.env = parse_env_cfg(c.env)  # names the offending env key and the allowed values
    m = c.method
    _require(m["name"] in METHODS, "method.name", m["name"], f"one of {list(METHODS)}")
    _require(int(m["num_members"]) >= 2, "method.num_members", m["num_members"], "K must be >= 2")
    _require(float(m["beta"]) > 0, "method.beta", m["beta"], "must be > 0")
    _require(0.0 <= float(m["epsilon"]) <= 1.0, "method.epsilon", m["epsilon"], "must be in [0, 1]")
    _require(int(m["reset_every"]) >= 0, "method.reset_every", m["reset_every"], "must be >= 0 (0 disables)")
    t = dict(c.teacher)
    _require(t.get("preset", "oracle") in TEACHER_PRESETS, "teacher.preset", t.get("preset"),
             f"one of {sorted(TEACHER_PRESETS)}")
    c.teacher = {"preset": t.pop("preset", "oracle"), **t}
    allowed_teacher = {f.name for f in fields(TeacherConfig)}
    bad = set(t) - allowed_teacher
    _require(not bad, "teacher", sorted(bad), f"teacher overrides must be among {sorted(allowed_teacher)}")
    TeacherConfig(**{**asdict(TEACHER_PRESETS[c.teacher["preset"]]), **t}).validate()
    f = c.feedback
    _require(int(f["budget"]) >= 1, "feedback.budget", f["budget"], "must be >= 1")
    _require(int(f["query_every"]) >= 1, "feedback.query_every", f["query_every"], "must be >= 1")
    _require(int(f["queries_per_session"]) >= 1, "feedback.queries_per_session", f["queries_per_session"], "must be >= 1")
    _require(int(f["num_candidates"]) >= 2, "feedback.num_candidates", f["num_candidates"], "M must be >= 2")
    _require(f["calibration"] in CALIBRATIONS, "feedback.calibration", f["calibration"], f"one of {list(CALIBRATIONS)}")
    _require(1 <= int(f["segment_length"]) <= c.episode_length, "feedback.segment_length", f["segment_length"],
             f"must be in [1, episode length {c.episode_length}]")
    if c.frames_per_batch is None:
        c.frames_per_batch = c.episode_length
    # each batch starts from a seeded reset (what makes resume exact), so a batch must hold whole episodes
    _require(int(c.frames_per_batch) >= 1 and c.frames_per_batch % c.episode_length == 0, "frames_per_batch",
             c.frames_per_batch, f"must be a multiple of the episode length {c.episode_length} (or null for one episode)")
    _require(int(c.entropy["k"]) >= 1, "entropy.k", c.entropy["k"], "must be >= 1")
    _require(int(c.eval["every"]) >= 1, "eval.every", c.eval["every"], "must be >= 1")
    _require(int(c.eval["heldout_segments"]) >= 10, "eval.heldout_segments", c.eval["heldout_segments"], "must be >= 10")
    _require(c.reward_model["target_accuracy"] is None or 0 < float(c.reward_model["target_accuracy"]) <= 1,
             "reward_model.target_accuracy", c.reward_model["target_accuracy"], "must be in (0, 1] or null")
    from .agent import AgentConfig

    c.agent["hidden"] = tuple(c.agent["hidden"])
    AgentConfig(**c.agent).validate()
    return c
