"""One config schema: a dataclass per settings group, each default written once, registered in Hydra's ConfigStore.

The dataclasses are the settings of the two entry points: :class:`TrainConfig` (``pref-torchrl``,
with :class:`AgentConfig`, :class:`RewardModelConfig`, :class:`FeedbackConfig`,
:class:`EntropyConfig`, :class:`EvalConfig` and :class:`GraphConfig` as its groups) and
:class:`BenchmarkConfig` (``pref-torchrl-benchmark``: the same reward-model and graph groups with
the benchmark's own defaults). Each default stands once, as a field default here; each range check
stands once, in the class's ``__post_init__``, and names the setting, its value and what is allowed
(``feedback.budget=0 is not allowed: must be >= 1``). ``env``, ``method``, ``teacher`` and ``pool``
stay dicts: their options are files of ``conf/<group>/`` with keys of their own, checked by
``envs.make.parse_env_cfg``, :func:`~pref_torchrl.config.methods.check_method`,
:func:`~pref_torchrl.config.teachers.check_teacher` and
:meth:`BenchmarkConfig.__post_init__`.

Hydra sees the schema as two ConfigStore nodes, ``train_schema`` and ``benchmark_schema``, first in
the defaults lists of ``conf/config.yaml`` and ``conf/reward_benchmark.yaml`` (Hydra's "schema as
base config"), so those files hold no values, only the groups to compose and the ``hydra``
section; ``pref-torchrl --cfg job`` prints every setting with its default.

Why the ConfigStore nodes are not the dataclasses themselves: OmegaConf enforces a structured
config's field types before any check of ours runs, and converts where it can: for a ``bool``
field, ``resume=no`` becomes ``False`` (a typo silently accepted) and for an ``int`` field
``seed='3'`` becomes ``3``, while the values it refuses get OmegaConf's message, not the one that
names what is allowed. So each node is generated from its dataclass (:func:`schema_node`): the
same fields and defaults, every leaf typed ``Any``. Hydra keeps its part, struct mode: a key that
is not in the schema is refused on the command line (``Could not override 'feedback.bugdet'`` ...
``Key 'bugdet' not in 'FeedbackNode'``, naming the key), and a typo in a group file fails
composition. A config given as a dict (:meth:`TrainConfig.from_dict`) gets our own message,
``unknown setting(s) ['feedback.bugdet']; allowed: [...]``. The values reach ``__post_init__``
as written, so ``resume=no`` is refused as ``resume='no' is not allowed: must be true or false``.

Importing this module is light (no torch): the CLI imports it to register the nodes before Hydra
composes, and ``--help`` and tab completion stay fast. The vocabularies and the env, method and
teacher checks are imported when a config is checked.

The groups read like the dicts they were (``c.feedback["budget"]``, ``c.reward_model.items()``,
``AgentConfig(**c.agent)``); :meth:`TrainConfig.fingerprint` is a plain dict.

Which settings change a run's results, and what differs between two runs, is the business of
:mod:`pref_torchrl.run_settings`: :meth:`TrainConfig.fingerprint` is its ``result_settings`` (every
setting but ``NOT_RESULT_SETTINGS``: where and how verbosely a run writes, how the labeler is reached).
"""
from __future__ import annotations

import copy
import importlib.util
import re
from collections.abc import Mapping
from dataclasses import MISSING, Field, asdict, dataclass, field, fields, is_dataclass, make_dataclass
from functools import cache, partial
from pathlib import Path
from typing import Any, ClassVar

from ..run_settings import result_settings
from .paths import conf_file
from .validate import check_finite_settings, check_known, int_at_least, is_bool, number, require, widths

__all__ = ["AgentConfig", "RewardModelConfig", "FeedbackConfig", "EntropyConfig", "EvalConfig", "GraphConfig",
           "TrainConfig", "BenchmarkConfig", "MAX_CANDIDATES", "RELABEL_MODES",
           "DEFAULTS", "GRAPH_DEFAULTS", "defaults_of", "schema_node", "register_configs", "parse_config",
           "check_benchmark_config", "check_graph", "check_pool_config", "MADE_POOLS",
           "pool_defaults", "check_reward_model", "make_graph"]

#: the most candidates one query session may draw (M x M pair scores stay about 25M entries)
MAX_CANDIDATES = 5000

#: where the buffer's ``pref_reward`` is written (the ``mode`` of ``PreferenceReward``)
RELABEL_MODES = ("eager", "lazy")
#: how the SAC losses are computed (``agent.update``): plain tensor operations, or TorchRL's loss module
SAC_UPDATES = ("plain", "torchrl")
#: how the plain update computes the two critics (``agent.critics``; PlainSACLoss's ``critics``)
SAC_CRITICS = ("separate", "batched")

_LOGGERS = ("", "csv", "tensorboard", "wandb", "mlflow")

#: the package each torchrl logger needs, and the extra of ours that installs it
_LOGGER_PACKAGES = {"tensorboard": "tensorboard", "wandb": "wandb", "mlflow": "mlflow"}

_POOL_NAMES = ("cartpole", "metaworld", "navigation", "path", "pendulum")
#: how a made pool's episodes act: the scripted expert under a random-action ladder (the first pools),
#: or graded skill (pref_torchrl.pools.graded: four kinds of degradation, each over its ladder)
_POOL_BEHAVIOURS = ("noise_ladder", "graded")
#: how the benchmark holds segments out: whole episodes (no held-out step is a candidate) or windows
#: of the candidates' episodes (the first protocol, kept for comparison)
EVAL_SPLITS = ("episode", "window")


# ------------------------------------------------------------------------------------ checks


def _check_logger_installed(name: str) -> None:
    package = _LOGGER_PACKAGES.get(name)
    if package is not None and importlib.util.find_spec(package) is None:
        raise ValueError(f"logger={name!r} is not allowed here: it needs the {package} package, which is not "
                         f"installed; pip install 'pref_torchrl[{name}]' (or logger=csv)")


def _plain(cfg: Any) -> dict:
    """A plain, deep-copied dict of ``cfg``: a dict, a ``DictConfig`` (resolved) or a schema dataclass."""
    if cfg is None:
        return {}
    if type(cfg).__module__.startswith("omegaconf"):
        from omegaconf import OmegaConf

        return OmegaConf.to_container(cfg, resolve=True)
    if is_dataclass(cfg) and not isinstance(cfg, type):
        return asdict(cfg)
    return copy.deepcopy(dict(cfg))


# ------------------------------------------------------------------------------------ groups


def _group(cls: type, **overrides: Any) -> Field:
    """A field holding settings group ``cls``, with ``overrides`` of its defaults (the benchmark's own)."""
    return field(default_factory=partial(cls, **overrides) if overrides else cls,
                 metadata={"group": cls, "overrides": overrides})


def _open(default: dict) -> Field:
    """A field holding a dict group whose options are files of ``conf/<group>/``, each with keys of its own."""
    return field(default_factory=partial(copy.deepcopy, default), metadata={"open": True})


class _Group(Mapping):
    """A settings group: a dataclass that also reads like the dict it replaced (``g["key"]``, ``g.items()``)."""

    _where: ClassVar[str] = ""

    def __getitem__(self, key: str) -> Any:
        if isinstance(key, str) and key in {f.name for f in fields(self)}:
            return getattr(self, key)
        raise KeyError(key)

    def __iter__(self):
        return iter([f.name for f in fields(self)])

    def __len__(self) -> int:
        return len(fields(self))

    @classmethod
    def from_dict(cls, given: Any, **overrides: Any):
        """The group from a dict of some of its settings (the others keep their defaults, or ``overrides``).

        An unknown key is refused by name: ``unknown setting(s) ['feedback.bugdet']; allowed: [...]``.
        """
        require(given is None or isinstance(given, Mapping), cls._where.rstrip("."), given,
                 "must be a group of settings (key: value)")
        given = _plain(given)
        check_known(given, [f.name for f in fields(cls)], cls._where)
        return cls(**{**overrides, **given})


def _coerce_groups(obj: Any) -> None:
    """Turns each group field given as a dict (or left as None) into its dataclass, checking it."""
    for f in fields(obj):
        cls = f.metadata.get("group")
        value = getattr(obj, f.name)
        if cls is not None and not isinstance(value, cls):
            setattr(obj, f.name, cls.from_dict(value, **f.metadata["overrides"]))


@dataclass
class AgentConfig(_Group):
    """SAC hyperparameters (the sota-implementations defaults where they exist).

    Attributes:
        hidden: widths of the actor and critic MLPs.
        lr: Adam learning rate of actor, critic and temperature.
        gamma: discount. tau: target-network soft update rate (``SoftUpdate(eps=1 - tau)``).
        alpha_init: initial entropy temperature.
        target_entropy_weight: discrete SAC's target entropy as a fraction of the maximum.
        batch_size: transitions per SAC update.
        utd_ratio: SAC updates per collected frame.
        recent_share: QPA's hybrid experience replay: this share of each SAC batch is drawn from the
            last ``feedback.recent_episodes`` episodes (the rest uniformly from the whole buffer) while
            query budget is left; 0: uniform batches (PEBBLE). QPA uses 0.5 (``preset=qpa``).
        update: how the SAC losses are computed: ``plain`` (:class:`~pref_torchrl.trainers.plain_sac.PlainSACLoss`:
            the same losses from the same parameters in plain tensor operations) or ``torchrl`` (TorchRL's
            ``DiscreteSACLoss`` / ``SACLoss`` module, which every run made before this setting used). On CPU both
            give the same bits, losses, gradients and whole runs alike, so it is not a setting of the results;
            ``plain`` is the faster (``benchmarks/bench_online_loop.py``; docs/online.md). A network it does
            not compute is refused before the run starts.
        critics: how ``plain`` computes the two critics: ``separate`` (each its own ``addmm`` per layer, as
            ``nn.Linear`` does; the default) or ``batched`` (one batched product per layer for both, as TorchRL's
            ``vmap`` does: TorchRL's bits, what every run made before this setting used). ``separate`` is
            1.1-1.3x faster on 2 x 64 critics here, its losses and gradients within 4e-7 (relative) of TorchRL's, but
            not equal, so whole runs differ (chaos): a setting of the results. ``update=torchrl`` is ``batched``.
        compile: run the SAC loss's forward through ``torch.compile`` (TorchRL's module: 1.9-2.1x the update
            rate of its eager forward for the online presets' 2 x 64 networks on 2 CPU cores,
            ``benchmarks/bench_online_loop.py``; a one-off compilation of about half a minute per loss); its
            numerics differ from the eager loss's in the last bits, so it is a setting of the results, off by
            default.

    Examples:
        >>> from pref_torchrl.config import AgentConfig
        >>> AgentConfig(hidden=[64, 64]).hidden
        (64, 64)
        >>> AgentConfig(gamma=1.0)
        Traceback (most recent call last):
        ...
        ValueError: agent.gamma=1.0 is not allowed: must be in (0, 1)
    """

    _where: ClassVar[str] = "agent."

    hidden: tuple[int, ...] = (256, 256)
    lr: float = 3e-4
    gamma: float = 0.99
    tau: float = 0.005
    alpha_init: float = 1.0
    target_entropy_weight: float = 0.2
    batch_size: int = 256
    utd_ratio: float = 1.0
    recent_share: float = 0.0
    update: str = "plain"
    critics: str = "separate"
    compile: bool = False

    def __post_init__(self) -> None:
        check_finite_settings(vars(self), self._where.rstrip("."))  # a group built directly, too
        w = self._where
        require(widths(self.hidden), f"{w}hidden", self.hidden,
                 "must be a non-empty list of hidden-layer widths >= 1, e.g. [256, 256]")
        self.hidden = tuple(self.hidden)
        g = vars(self)
        for key in ("lr", "alpha_init", "utd_ratio"):
            require(number(g, key, w) > 0, f"{w}{key}", g[key], "must be > 0")
        require(0 < number(g, "gamma", w) < 1, f"{w}gamma", self.gamma, "must be in (0, 1)")
        require(0 < number(g, "tau", w) <= 1, f"{w}tau", self.tau, "must be in (0, 1]")
        number(g, "target_entropy_weight", w)
        self.batch_size = int_at_least(g, "batch_size", w, 1)
        require(0 <= number(g, "recent_share", w) < 1, f"{w}recent_share", self.recent_share,
                 "must be in [0, 1) (QPA's hybrid experience replay uses 0.5)")
        require(self.update in SAC_UPDATES, f"{w}update", self.update, f"one of {list(SAC_UPDATES)}")
        require(self.critics in SAC_CRITICS, f"{w}critics", self.critics, f"one of {list(SAC_CRITICS)}")
        require(self.update == "plain" or self.critics == "batched", f"{w}critics", self.critics,
                "agent.update=torchrl computes the critics batched (TorchRL's vmap): set agent.critics=batched "
                "with it")
        is_bool(g, "compile", w)

    def validate(self) -> None:
        """Checks the settings again (after they were changed in place)."""
        self.__post_init__()


@dataclass
class RewardModelConfig(_Group):
    """The reward ensemble's network and how each update trains it.

    The defaults are the benchmark's fair protocol, for the online trainer too:
    3 x 64 members, Adam at 1e-3, exactly 100 gradient steps per update, warm-started, no early
    stop. The anchors' presets (``conf/preset/metaworld_1m.yaml``, ``pebble_button_press_10k``,
    ``thesis_cartpole``, ``surf_threshold``) keep PEBBLE's: 3 x 256, 3e-4, at most 300 steps, stop
    at 97% train accuracy.

    Attributes:
        lr: Adam learning rate.
        batch_size: pairs per member per step. Each step forwards every *unique* segment once, and a
            closure reuses a few hundred segments in thousands of pairs, so 512 pairs cost about what
            128 do (the default run measured 25 s -> a few s per query session); PEBBLE uses 128.
        max_steps: gradient steps per update at most.
        target_accuracy: PEBBLE's early stop at this train accuracy; None trains exactly ``max_steps``.
        num_cells: each member's hidden widths.
        weight_decay: Adam's L2 penalty on the members' weights (0: none, as PEBBLE); a regulariser
            against a model that fits every label and then ranks unseen segments worse (on the suite, most
            falls of PEBBLE disagreement's rho after its best came at train accuracy 1.0).
    """

    _where: ClassVar[str] = "reward_model."

    lr: float = 1e-3
    batch_size: int = 512
    max_steps: int = 100
    target_accuracy: float | None = None
    num_cells: list[int] = field(default_factory=lambda: [64, 64, 64])
    weight_decay: float = 0.0

    def __post_init__(self) -> None:
        check_finite_settings(vars(self), self._where.rstrip("."))  # a group built directly, too
        w, g = self._where, vars(self)
        require(number(g, "lr", w) > 0, f"{w}lr", self.lr, "must be > 0")
        require(number(g, "weight_decay", w) >= 0, f"{w}weight_decay", self.weight_decay, "must be >= 0")
        require(widths(self.num_cells), f"{w}num_cells", self.num_cells,
                 "must be a list of hidden-layer widths >= 1, e.g. [64, 64, 64]")
        self.num_cells = list(self.num_cells)
        self.batch_size = int_at_least(g, "batch_size", w, 1)
        self.max_steps = int_at_least(g, "max_steps", w, 1)
        require(self.target_accuracy is None or 0 < number(g, "target_accuracy", w) <= 1,
                 f"{w}target_accuracy", self.target_accuracy, "must be in (0, 1] or null")


@dataclass
class FeedbackConfig(_Group):
    """When queries are asked and how many.

    Attributes:
        budget: teacher queries in the whole run.
        query_every: env frames between query sessions.
        queries_per_session: queries of one session at most.
        segment_length: steps per segment (within one episode).
        num_candidates: M, candidate segments drawn per session.
        min_labels_for_auto: labels before the UCB/LCB rule may add pseudo-labels.
        calibration: none | temperature | adaptive_beta.
        recent_episodes: QPA's policy-aligned queries: candidate segments come from the last this many
            episodes only (and ``agent.recent_share`` draws from them); null: from the whole buffer
            (PEBBLE). QPA uses 10 (``preset=qpa``).
    """

    _where: ClassVar[str] = "feedback."

    budget: int = 100
    query_every: int = 1_000
    queries_per_session: int = 10
    segment_length: int = 50
    num_candidates: int = 50
    min_labels_for_auto: int = 10
    calibration: str = "none"
    recent_episodes: int | None = None

    def __post_init__(self) -> None:
        check_finite_settings(vars(self), self._where.rstrip("."))  # a group built directly, too
        from ..collectors import CALIBRATIONS

        w, g = self._where, vars(self)
        if self.recent_episodes is not None:
            self.recent_episodes = int_at_least(g, "recent_episodes", w, 1, " (QPA: 10), or null for the whole buffer")
        for key in ("budget", "query_every", "queries_per_session"):
            setattr(self, key, int_at_least(g, key, w, 1))
        self.num_candidates = int_at_least(g, "num_candidates", w, 2, " (M)")
        self.segment_length = int_at_least(g, "segment_length", w, 1)
        require(self.calibration in CALIBRATIONS, f"{w}calibration", self.calibration, f"one of {list(CALIBRATIONS)}")
        self.min_labels_for_auto = int_at_least(g, "min_labels_for_auto", w, 0)


@dataclass
class EntropyConfig(_Group):
    """The warm-up's kNN state-entropy reward (PEBBLE phase 1).

    Attributes:
        k: the k of the kNN distance.
        reference_size: buffer states the distance is taken over.
    """

    _where: ClassVar[str] = "entropy."

    k: int = 5
    reference_size: int = 10_000

    def __post_init__(self) -> None:
        check_finite_settings(vars(self), self._where.rstrip("."))  # a group built directly, too
        self.k = int_at_least(vars(self), "k", self._where, 1)
        self.reference_size = int_at_least(vars(self), "reference_size", self._where, 1)


@dataclass
class EvalConfig(_Group):
    """Evaluation during training.

    Attributes:
        every: env frames between evaluations (true return, success, rho).
        heldout_segments: segments of the held-out set rho is measured on, at most (a spread subset of
            what the held-out episodes give); ``None`` (the default): every segment they give.
        episodes: deterministic-policy episodes per evaluation (each from its own seeded start); the
            true return and success of an evaluation are their means.
        heldout_episodes: episodes of varied behaviour rolled out once for the held-out set; they give
            at most ``heldout_episodes * (episode length // feedback.segment_length)`` segments.
    """

    _where: ClassVar[str] = "eval."

    every: int = 2_000
    heldout_segments: int | None = None
    episodes: int = 5
    heldout_episodes: int = 12

    def __post_init__(self) -> None:
        check_finite_settings(vars(self), self._where.rstrip("."))  # a group built directly, too
        self.every = int_at_least(vars(self), "every", self._where, 1)
        self.episodes = int_at_least(vars(self), "episodes", self._where, 1)
        if self.heldout_segments is not None:
            self.heldout_segments = int_at_least(vars(self), "heldout_segments", self._where, 10, ", or null for all")
        self.heldout_episodes = int_at_least(vars(self), "heldout_episodes", self._where, 1)


@dataclass
class GraphConfig(_Group):
    """How the preference graph turns answers into training labels (thesis 3.5.2 mitigations).

    The defaults are ``graph=hard``: the whole transitive closure, each inferred pair labelled like
    an answer; ``conf/graph/`` holds the other options (``soft``, ``depth2``, ``ratings``, ``reask``).

    Attributes:
        transitive_weight: lambda, the weight of inferred (transitive) labels; soft transitivity < 1
            (the thesis's example: 0.8).
        max_depth: export inferred pairs joined by at most this many direct edges (None: whole closure).
        propagation: closure | ratings (Bradley-Terry ratings give inferred pairs soft labels).
        rating_prior: precision of the ratings' Gaussian prior (larger: softer labels).
        reask_contradictions: ask again about an answer that contradicts the closure (costs a query).
        equal_closure: "equal" answers join tie classes the closure reasons over (a = b > c: a > c).
    """

    _where: ClassVar[str] = "graph."

    transitive_weight: float = 1.0
    max_depth: int | None = None
    propagation: str = "closure"
    rating_prior: float = 1.0
    reask_contradictions: bool = False
    equal_closure: bool = True

    def __post_init__(self) -> None:
        check_finite_settings(vars(self), self._where.rstrip("."))  # a group built directly, too
        from ..graph import PROPAGATIONS

        w, g = self._where, vars(self)
        require(0 < number(g, "transitive_weight", w) <= 1, f"{w}transitive_weight", self.transitive_weight,
                 "must be in (0, 1] (the thesis's soft transitivity uses 0.8)")
        if self.max_depth is not None:
            self.max_depth = int_at_least(g, "max_depth", w, 1,
                                           " (1: direct labels only), or null for the whole closure")
        require(self.propagation in PROPAGATIONS, f"{w}propagation", self.propagation, f"one of {list(PROPAGATIONS)}")
        require(number(g, "rating_prior", w) > 0, f"{w}rating_prior", self.rating_prior, "must be > 0")
        for key in ("reask_contradictions", "equal_closure"):
            is_bool(g, key, w)


# ------------------------------------------------------------------------------------ the two configs


class _FromDict:
    @classmethod
    def from_dict(cls, cfg: Any):
        """Checks ``cfg`` (a dict or a Hydra ``DictConfig``; missing settings keep their defaults).

        Raises ``ValueError`` naming the first bad setting; an unknown one is refused with
        ``unknown setting(s) [...]; allowed: [...]``.
        """
        require(cfg is None or isinstance(cfg, Mapping) or is_dataclass(cfg), "config", cfg,
                 "must be a mapping of settings (a dict or a Hydra DictConfig)")
        given = _plain(cfg)
        given.pop("hydra", None)
        check_known(given, [f.name for f in fields(cls)], "")
        return cls(**given)


@dataclass
class TrainConfig(_FromDict):
    """The settings of one PbRL training job (``pref-torchrl``); every one is checked on construction.

    Attributes:
        seed: seeds the env, the agent, the ensemble and the teacher.
        device: auto | cpu | cuda[:N].
        run_dir: where the run writes; Hydra chdirs into outputs/<date>/<time> (or multirun/...), so
            "." is the job's directory.
        resume: continue from ``<run_dir>/checkpoint.pt``.
        progress: a tqdm bar on stderr, drawn only when stderr is a terminal (none in log files).
        logger: csv | tensorboard | wandb | mlflow | "" (none).
        total_frames: env frames of the run.
        frames_per_batch: None: one episode per env per batch; else a multiple of num_envs x episode length.
        num_envs: training envs stepped in parallel worker processes (torchrl ``ParallelEnv``); 1: none.
        random_steps: PEBBLE: random actions first.
        warmup_steps: then SAC on the kNN state entropy (PEBBLE 9000; thesis 2000 for CartPole).
        buffer_size: replay buffer capacity in transitions.
        relabel: eager: rewrite the whole buffer after each ensemble update (PEBBLE); lazy: label
            each batch as it is sampled (``PreferenceReward``'s two modes).
        checkpoint_every_queries: query sessions between checkpoints.
        stop_after_checkpoint: testing aid: stop after the N-th query session's checkpoint.
        env: the env group (``conf/env/``, checked by ``parse_env_cfg``).
        method: the method group (``conf/method/``; a name given alone is completed from its packaged YAML by
            ``check_method``).
        teacher: the teacher group, a preset and overrides of its knobs (``conf/teacher/``).
        agent, reward_model, feedback, entropy, eval, graph: the groups of their own classes.

    Examples:
        >>> from pref_torchrl.config import TrainConfig
        >>> c = TrainConfig.from_dict({"feedback": {"budget": 20}, "num_envs": 2})
        >>> c.feedback["budget"], c.frames_per_batch, c.episode_length
        (20, 400, 200)
        >>> TrainConfig.from_dict({"resume": "no"})
        Traceback (most recent call last):
        ...
        ValueError: resume='no' is not allowed: must be true or false
    """

    seed: int = 0
    device: str = "auto"
    run_dir: str = "."
    resume: bool = False
    progress: bool = True
    logger: str = "csv"
    total_frames: int = 15_000
    frames_per_batch: int | None = None
    num_envs: int = 1
    random_steps: int = 1_000
    warmup_steps: int = 2_000
    buffer_size: int = 100_000
    relabel: str = "eager"
    checkpoint_every_queries: int = 10
    stop_after_checkpoint: int | None = None
    env: dict = _open({"name": "cartpole"})  # the env's own defaults: envs.make.ENV_DEFAULTS
    method: dict = _open({})  # completed from conf/method/<name>.yaml by check_method
    teacher: dict = _open({"preset": "oracle"})
    agent: AgentConfig = _group(AgentConfig)
    reward_model: RewardModelConfig = _group(RewardModelConfig)
    feedback: FeedbackConfig = _group(FeedbackConfig)
    entropy: EntropyConfig = _group(EntropyConfig)
    eval: EvalConfig = _group(EvalConfig)
    graph: GraphConfig = _group(GraphConfig)

    def __post_init__(self) -> None:
        # the groups check their own numbers, check_method the method's (its yaml's values too)
        check_finite_settings({k: v for k, v in vars(self).items() if k != "method" and not isinstance(v, _Group)})
        g = vars(self)
        self.seed = number(g, "seed", "", int)
        for key in ("total_frames", "buffer_size", "checkpoint_every_queries"):
            setattr(self, key, int_at_least(g, key, "", 1))
        for key in ("random_steps", "warmup_steps"):
            setattr(self, key, int_at_least(g, key, "", 0))
        allowed = f"one of {list(RELABEL_MODES)}"
        if self.relabel == "sample":
            allowed += " ('sample', labelling each batch as it is sampled, is called 'lazy' now)"
        require(self.relabel in RELABEL_MODES, "relabel", self.relabel, allowed)
        require(self.logger in _LOGGERS, "logger", self.logger, f"one of {list(_LOGGERS)}")
        require(isinstance(self.device, str) and re.fullmatch(r"auto|cpu|cuda(:\d+)?", self.device) is not None,
                 "device", self.device, "'auto', 'cpu' or 'cuda[:N]'")
        for key in ("resume", "progress"):
            is_bool(g, key, "")
        if self.stop_after_checkpoint is not None:
            self.stop_after_checkpoint = int_at_least(g, "stop_after_checkpoint", "", 1, " (query sessions), or null")
        _check_logger_installed(self.logger)
        _coerce_groups(self)
        from ..envs.make import parse_env_cfg
        from .methods import check_method, check_truth_reader
        from .teachers import check_teacher

        self.env = parse_env_cfg(self.env)  # names the offending env key and the allowed values
        self.method = check_method(_plain(self.method))  # filled from conf/method/<name>.yaml
        self.teacher = check_teacher(_plain(self.teacher))
        check_truth_reader(self.method, self.teacher)
        if self.teacher["preset"] == "human" and self.env["name"] == "metaworld":
            self.env["record_sim_state"] = True  # the labeler draws MetaWorld segments from each step's scene
        f = self.feedback
        require(self.agent.recent_share == 0 or f.recent_episodes is not None, "agent.recent_share",
                self.agent.recent_share, "needs feedback.recent_episodes (the recent episodes its share is drawn "
                "from; QPA: 10): set it, or agent.recent_share=0")
        require(self.teacher["preset"] != "human" or self.env["name"] in ("cartpole", "metaworld"), "teacher.preset",
                "human", f"the web labeler draws cartpole and metaworld segments, not env.name={self.env['name']!r}: "
                "use a scripted teacher (e.g. teacher=oracle)")
        require(f.segment_length <= self.episode_length, "feedback.segment_length", f.segment_length,
                 f"must be in [1, episode length {self.episode_length}]")
        self.num_envs = int_at_least(g, "num_envs", "", 1)
        per_batch = self.num_envs * self.episode_length
        self.frames_per_batch = fpb = per_batch if self.frames_per_batch is None else \
            number(g, "frames_per_batch", "", int)
        # each batch starts from a seeded reset (what makes resume exact), so a batch must hold whole
        # episodes of every env
        require(fpb >= 1 and fpb % per_batch == 0,
                 "frames_per_batch", fpb, f"must be a multiple of num_envs x episode length = {self.num_envs} x "
                                          f"{self.episode_length} (or null for one episode per env)")
        # the first query session comes after the random steps and the warm-up: a run that ends
        # before then asks nothing
        require(self.total_frames > self.random_steps + self.warmup_steps, "total_frames", self.total_frames,
                 f"must be > random_steps + warmup_steps = {self.random_steps + self.warmup_steps} (no query is "
                 "asked before the warm-up ends)")
        require(self.buffer_size >= fpb, "buffer_size", self.buffer_size,
                 f"must be >= frames_per_batch = {fpb} (a collected batch must fit in the buffer)")
        # a candidate is a window starting at a step of the buffer; some acquisition rules score all
        # M x M pairs, so a huge M never finishes a session
        room = min(self.buffer_size, self.total_frames, MAX_CANDIDATES)
        require(f.num_candidates <= room, "feedback.num_candidates", f.num_candidates,
                 f"must be <= min(buffer_size, total_frames, {MAX_CANDIDATES}) = {room} (candidate windows of one "
                 "query session; some acquisition rules score all M x M pairs)")

    @property
    def episode_length(self) -> int:
        return int(self.env.get("horizon") or self.env.get("max_episode_steps") or 500)

    def fingerprint(self) -> dict:
        """What must match for a resume, as a plain dict: every setting that can change the run's
        results (all but :data:`~pref_torchrl.run_settings.NOT_RESULT_SETTINGS`: where and how verbosely it
        runs, the device, the metric logger, the labeler's address and timeout)."""
        return result_settings(asdict(self))


#: the pool a benchmark config given as a dict uses (Hydra's default is conf/pool/cartpole.yaml)
_BENCHMARK_POOL = {"name": "navigation", "segment_length": 10, "horizon": 200}


@cache  # read once per process: every benchmark config and every made pool is checked against them
def _pool_keys() -> list[str]:
    """The keys a pool group may hold: those the ``conf/pool/*.yaml`` options use (the pool options
    are YAML files, not a dataclass, so their keys are read from there)."""
    from omegaconf import OmegaConf

    keys = {"name", "segment_length", "horizon"}
    for path in conf_file("pool", "x").parent.glob("*.yaml"):
        keys |= {k for k in OmegaConf.load(path) if k != "defaults"}
    return sorted(keys)


#: pools made from an env's rollouts (and cached under ``pool.cache_dir``); navigation is drawn, path is read
MADE_POOLS = ("cartpole", "metaworld", "pendulum")

#: which pools read each pool setting: (the ``pool.name`` values, the ``pool.behaviour`` or None for any).
#: ``name``, ``label`` (the results' name) and ``cache_dir`` (where a made pool is cached, not a result setting:
#: a sweep over pools shares it) are read by every pool
_POOL_READERS: dict[str, tuple[tuple[str, ...], str | None]] = {
    "path": (("path",), None),
    "task": (("metaworld",), None),
    "behaviour": (MADE_POOLS, None),
    "episodes": (MADE_POOLS, None),
    "horizon": (MADE_POOLS, None),
    "stride": (MADE_POOLS, None),
    "segment_length": (MADE_POOLS + ("navigation",), None),  # navigation: the length of its walks
    "random_episodes": (("metaworld",), "noise_ladder"),
    "max_level": (MADE_POOLS, "graded"),
    "kinds": (MADE_POOLS, "graded"),
    # applied to every pool, the one read from disk and the navigation pool too: the upper returns, then balanced
    "min_return_quantile": (_POOL_NAMES, None),
    "max_per_bin": (_POOL_NAMES, None),
}


def pool_defaults() -> dict:
    """The pool settings every ``conf/pool/`` option starts from (``cartpole.yaml``'s, which the others
    inherit): the values of the settings a pool does not read, which mean "not set"."""
    return copy.deepcopy(_pool_defaults())


@cache
def _pool_defaults() -> dict:
    from omegaconf import OmegaConf

    return OmegaConf.to_container(OmegaConf.load(conf_file("pool", "cartpole")), resolve=True)


def _readers(key: str) -> str:
    names, behaviour = _POOL_READERS[key]
    where = "every pool" if names == _POOL_NAMES else f"pool.name {', '.join(names)}"
    return where + (f" with pool.behaviour={behaviour}" if behaviour else "")


def check_pool_config(p: dict) -> dict:
    """Checks a benchmark's pool group (``conf/pool/``) before any pool is made; returns it, whole numbers as ints.

    Every key is known, every value in its range, and every key the pool does not read keeps the
    value it has in ``conf/pool/cartpole.yaml`` (what each option starts from): a setting that
    changes nothing (``pool=navigation pool.max_level=0.5``) is refused, naming each such key and
    the pools that read it, instead of being recorded in the run's config as if it had made the pool.

    Examples:
        >>> from pref_torchrl.config.schema import check_pool_config
        >>> check_pool_config({"name": "navigation", "segment_length": 10, "max_level": 0.5})
        Traceback (most recent call last):
        ...
        ValueError: pool.max_level=0.5 is not allowed: pool.name='navigation' does not read it (pool.max_level: ...
    """
    p = dict(p)
    name = p.get("name")
    require(name in _POOL_NAMES, "pool.name", name, f"one of {list(_POOL_NAMES)}")
    check_known(p, _pool_keys(), "pool.")  # +pool.bugdet=3 or a typo in a dict: named, not ignored
    behaviour = p.get("behaviour", "noise_ladder")
    if name in MADE_POOLS:
        require(behaviour in _POOL_BEHAVIOURS, "pool.behaviour", behaviour, f"one of {list(_POOL_BEHAVIOURS)}")
    base = pool_defaults()
    ignored = []
    for key, (names, only) in _POOL_READERS.items():
        if key in p and p[key] != base.get(key) and (name not in names or only not in (None, behaviour)):
            ignored.append(key)
    if ignored:
        what = f"pool.name={name!r}" + (f" with pool.behaviour={behaviour!r}" if name in MADE_POOLS else "")
        given = ", ".join(f"pool.{k}={p[k]!r}" for k in ignored)
        readers = "; ".join(f"pool.{k}: read by {_readers(k)}" for k in ignored)
        one = len(ignored) == 1
        raise ValueError(f"{given} {'is' if one else 'are'} not allowed: {what} does not read "
                         f"{'it' if one else 'them'} ({readers}); remove {'it' if one else 'them'}, or use a pool "
                         f"that reads {'it' if one else 'them'} (the run would record a setting that changed nothing)")
    if p.get("max_per_bin") is not None:
        p["max_per_bin"] = int_at_least(p, "max_per_bin", "pool.", 1, " (segments per tenth of the return range), "
                                                                      "or null to keep them all")
    if "min_return_quantile" in p:
        require(0 <= number(p, "min_return_quantile", "pool.") < 1, "pool.min_return_quantile",
                p["min_return_quantile"], "a number in [0, 1) (0 keeps every segment)")
    if name == "path":
        require(isinstance(p.get("path"), (str, Path)) and bool(str(p["path"])), "pool.path", p.get("path"),
                "pool.name=path needs a directory written by save_pool")
        require(Path(p["path"]).is_dir(), "pool.path", p["path"], "no such directory")
        return p
    p["segment_length"] = int_at_least(p, "segment_length", "pool.", 1)
    if name == "navigation":
        return p
    p["horizon"] = int_at_least(p, "horizon", "pool.", 1)
    require(p["segment_length"] <= p["horizon"], "pool.segment_length", p["segment_length"],
            f"must be in [1, pool.horizon={p['horizon']}] (a segment lies within one episode)")
    for key in ("episodes", "stride"):
        if key in p:
            p[key] = int_at_least(p, key, "pool.", 1)
    if "random_episodes" in p:
        p["random_episodes"] = int_at_least(p, "random_episodes", "pool.", 0)
    require(name != "pendulum" or behaviour == "graded", "pool.behaviour", behaviour,
            "pool.name=pendulum is made with pool.behaviour=graded (the noise-ladder Pendulum pool is made by "
            "launch/make_pendulum_pool.py, read with pool=path)")
    if "max_level" in p:
        require(0 < number(p, "max_level", "pool.") <= 1, "pool.max_level", p["max_level"],
                "must be in (0, 1] (the most degraded level of the graded ladder; 1: the whole ladder)")
    if p.get("kinds") is not None:
        from ..pools.graded import check_kinds  # a ValueError naming pool.kinds and the allowed kinds

        require(isinstance(p["kinds"], (list, tuple)), "pool.kinds", p["kinds"], "a list, e.g. [offset, lag]")
        check_kinds(p["kinds"])
    if "cache_dir" in p:
        require(isinstance(p["cache_dir"], (str, Path)) and bool(str(p["cache_dir"])), "pool.cache_dir",
                p["cache_dir"], "a directory to cache the made pool in")
    if name == "metaworld":
        from ..envs.metaworld import normalize_task_name

        require(isinstance(p.get("task"), str) and bool(p["task"]), "pool.task", p.get("task"),
                "a MetaWorld task name, e.g. door-open-v3")
        normalize_task_name(p["task"])  # names the unknown task and where the allowed ones are listed
    return p


@dataclass
class BenchmarkConfig(_FromDict):
    """The settings of one reward-learning benchmark job (``pref-torchrl-benchmark``; no RL).

    The reward model is the same, trained the same way, for every method (the fair protocol): each
    update takes exactly ``max_steps`` gradient steps on batches of at most ``batch_size`` labels,
    warm-started from the last update, whatever the label mix (PEBBLE's stop at 97% train accuracy
    fired after 1-3 steps once pseudo- and closure labels dominated; set ``target_accuracy`` for
    parity runs only). ``num_cells``: 3 x 64 instead of the thesis's 3 x 256 to fit a 2-core machine
    (15x cheaper per step; ``benchmarks/bench_reward_update.py``), with the same ceiling where
    measured (``results/feedback/README.md``).

    Attributes:
        seed: seeds the split, the ensemble, the method and the teacher.
        save_model: also write ``model.pt`` (ensemble + preference graph) for the report figures.
        skip_done: a job whose directory already holds ``summary.json`` returns at once (resume a sweep).
        budget: teacher queries.
        update_every: queries between ensemble updates (= evaluations), unless ``update_at`` is set.
        update_at: the query counts to update and evaluate at: every 2 queries up to 20 (the early
            curve decides "queries to rho 0.9"), every 5 up to 50, every 10 after; a round never runs
            past the next one. None: every ``update_every``.
        num_candidates: M. eval_size: held-out segments, stratified by true return, in ``eval_bins`` bins.
        eval_split: ``"episode"``: the held-out segments come from whole episodes none of whose
            windows is ever a candidate (``pref_torchrl.pools.splits.episode_split``; a pool that
            records no episodes falls back to ``"window"``, named in the log and summary.json);
            ``"window"``: any windows, so held-out segments share steps with candidates of the
            same episode (the earlier protocol, kept for comparison).
        min_labels_for_auto, calibration: as in :class:`FeedbackConfig`.
        method, teacher: as in :class:`TrainConfig`. pool: the segment pool (``conf/pool/``).

    Examples:
        >>> from pref_torchrl.config import BenchmarkConfig
        >>> c = BenchmarkConfig.from_dict({"budget": 20})
        >>> c.reward_model["num_cells"], c.reward_model["max_steps"], c.pool["name"]
        ([64, 64, 64], 100, 'navigation')
    """

    seed: int = 0
    save_model: bool = False
    skip_done: bool = True
    budget: int = 100
    update_every: int = 10
    update_at: list[int] | None = field(default_factory=lambda: [2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 25, 30, 35,
                                                                  40, 45, 50, 60, 70, 80, 90, 100])
    num_candidates: int = 50
    eval_size: int = 100
    eval_bins: int = 10
    eval_split: str = "episode"
    min_labels_for_auto: int = 10
    calibration: str = "none"
    method: dict = _open({})  # completed from conf/method/<name>.yaml by check_method
    teacher: dict = _open({"preset": "oracle"})
    reward_model: RewardModelConfig = _group(RewardModelConfig)  # the fair protocol: its defaults
    graph: GraphConfig = _group(GraphConfig)
    pool: dict = _open(_BENCHMARK_POOL)

    def __post_init__(self) -> None:
        # the groups check their own numbers, check_method the method's (its yaml's values too)
        check_finite_settings({k: v for k, v in vars(self).items() if k != "method" and not isinstance(v, _Group)})
        from ..collectors import CALIBRATIONS

        g = vars(self)
        self.seed = number(g, "seed", "", int)
        self.budget = int_at_least(g, "budget", "", 1)
        self.update_every = int_at_least(g, "update_every", "", 1)
        if self.update_at is not None:
            at = self.update_at
            require(isinstance(at, (list, tuple)) and all(isinstance(q, int) and not isinstance(q, bool) and q >= 1
                                                           for q in at),
                     "update_at", at, "a list of query counts >= 1 (those past the budget are not reached), or null "
                                      "for every update_every")
            self.update_at = list(at)
            default_every = type(self).__dataclass_fields__["update_every"].default
            # update_at decides when there is one: an update_every of its own would be ignored silently
            require(self.update_every == default_every, "update_every", self.update_every,
                    f"it has no effect while update_at is a list ({self.update_at}): the ensemble is updated at "
                    f"those query counts. Add update_at=null to update every {self.update_every} queries, or "
                    "set the counts in update_at")
        self.num_candidates = int_at_least(g, "num_candidates", "", 2, " (M)")
        self.eval_size = int_at_least(g, "eval_size", "", 10)
        self.eval_bins = int_at_least(g, "eval_bins", "", 1)
        require(self.eval_split in EVAL_SPLITS, "eval_split", self.eval_split, f"one of {list(EVAL_SPLITS)}")
        self.min_labels_for_auto = int_at_least(g, "min_labels_for_auto", "", 0)
        for key in ("skip_done", "save_model"):
            is_bool(g, key, "")
        require(self.calibration in CALIBRATIONS, "calibration", self.calibration, f"one of {list(CALIBRATIONS)}")
        from .methods import check_method, check_truth_reader
        from .teachers import check_teacher

        self.method = check_method(_plain(self.method))  # filled from conf/method/<name>.yaml
        require(self.method.get("agent_reward", "learned") == "learned", "method.name", self.method["name"],
                "a method that learns a reward from queries: this one trains the SAC agent on "
                f"agent_reward={self.method.get('agent_reward')!r} and asks none (an online bound: run it with "
                "python -m pref_torchrl)")
        self.teacher = check_teacher(_plain(self.teacher))
        check_truth_reader(self.method, self.teacher)
        _coerce_groups(self)
        given = _plain(self.pool)
        # a made pool starts from the settings it is made with (pools.cache.get_pool makes it from these), so
        # the config records them; a pool read from disk has its own segments: the default's length would be
        # recorded as theirs
        default = pool_defaults() if given.get("name") in MADE_POOLS else \
            {k: v for k, v in _BENCHMARK_POOL.items() if given.get("name") != "path" or k == "name"}
        self.pool = check_pool_config({**default, **given})


# ------------------------------------------------------------------------------------ Hydra


def _yaml_value(value: Any) -> Any:
    """A default as YAML holds it (tuples as lists), deep-copied."""
    if isinstance(value, (list, tuple)):
        return [_yaml_value(v) for v in value]
    if isinstance(value, dict):
        return {k: _yaml_value(v) for k, v in value.items()}
    return value


def defaults_of(cls: type, **overrides: Any) -> dict[str, Any]:
    """Every setting of schema class ``cls`` with its default, as plain values, without checking anything.

    Examples:
        >>> from pref_torchrl.config import BenchmarkConfig, defaults_of
        >>> defaults_of(BenchmarkConfig)["reward_model"]["lr"]
        0.001
    """
    out = {}
    for f in fields(cls):
        if f.name in overrides:
            value = overrides[f.name]
        elif "group" in f.metadata:
            value = defaults_of(f.metadata["group"], **f.metadata["overrides"])
        elif f.default is not MISSING:
            value = f.default
        else:
            value = f.default_factory()
        out[f.name] = _yaml_value(value)
    return out


def schema_node(cls: type, name: str, **overrides: Any) -> type:
    """The ConfigStore node of schema class ``cls``: its fields and defaults, every leaf typed ``Any``.

    Groups become nodes of their own (Hydra refuses a key that is not in them); dict groups whose
    options are files of ``conf/<group>/`` become open dicts with no defaults (the file gives them).
    The node classes are module attributes (``<name>Node``), so a composed config pickles (as
    Hydra's submitit launcher does).
    """
    specs = []
    for f in fields(cls):
        if f.metadata.get("open"):
            specs.append((f.name, dict[str, Any], field(default_factory=dict)))
        elif "group" in f.metadata:
            sub_name = f.metadata["group"].__name__.removesuffix("Config")
            sub = schema_node(f.metadata["group"], (name if name != "Train" else "") + sub_name,
                              **f.metadata["overrides"])
            specs.append((f.name, sub, field(default_factory=sub)))
        else:
            value = _yaml_value(overrides.get(f.name, defaults_of(cls)[f.name]))
            spec = field(default_factory=partial(copy.deepcopy, value)) if isinstance(value, (list, dict)) else \
                field(default=value)
            specs.append((f.name, Any, spec))
    node = make_dataclass(f"{name}Node", specs)
    node.__module__, node.__qualname__ = __name__, node.__name__
    node.__doc__ = f"The ConfigStore node of {cls.__name__} (every leaf typed Any; {cls.__name__} checks the values)."
    globals()[node.__name__] = node
    return node


TrainNode = schema_node(TrainConfig, "Train")
BenchmarkNode = schema_node(BenchmarkConfig, "Benchmark")


def config_groups(*groups: str) -> str:
    """``group: option, option, ...`` per line for each of ``groups`` (the files of ``conf/<group>/``), as
    Hydra's help lists them, less the online bounds (:data:`~pref_torchrl.config.methods.BOUNDS`), which ask no
    query. ``conf/reward_benchmark.yaml``'s help names the groups it composes: Hydra's own listing names every
    group of ``conf/``, the training job's ``env``, ``agent`` and ``preset`` too, which this job refuses."""
    from .methods import BOUNDS

    lines = []
    for group in groups:
        options = sorted(f.stem for f in conf_file(group, "x").parent.glob("*.yaml"))
        lines.append(f"{group}: {', '.join(o for o in options if group != 'method' or o not in BOUNDS)}")
    return "\n".join(lines)


def register_configs() -> None:
    """Stores ``train_schema`` and ``benchmark_schema`` in Hydra's ConfigStore, and the resolver the benchmark's
    help lists its groups with (:func:`config_groups`; done on import; idempotent)."""
    from hydra.core.config_store import ConfigStore
    from omegaconf import OmegaConf

    cs = ConfigStore.instance()
    cs.store(name="train_schema", node=TrainNode)
    cs.store(name="benchmark_schema", node=BenchmarkNode)
    OmegaConf.register_new_resolver("pref_torchrl_config_groups", config_groups, replace=True)


register_configs()


# ------------------------------------------------------------------------------------ entry points' checks

#: how the preference graph turns answers into training labels: :class:`GraphConfig`'s defaults, as a dict
GRAPH_DEFAULTS: dict[str, Any] = defaults_of(GraphConfig)

#: every training setting with its default, as a dict (derived from :class:`TrainConfig`, but for the method
#: group's, whose options are ``conf/method/*.yaml``)
DEFAULTS: dict[str, Any] = {
    **defaults_of(TrainConfig),
    # the method group as given (a name and overrides) is completed from conf/method/<name>.yaml by
    # check_method, which also adds the parts (acquisition, defender); these are hybrid.yaml's values
    "method": {"name": "hybrid", "num_members": 5, "beta": 3.0, "epsilon": 0.1, "reset_every": 50,
               "gamma": 1.0, "queries_per_round": 1, "oversample": 10},
}


def parse_config(cfg: Any) -> TrainConfig:
    """Checks every value of ``cfg`` (missing ones take :class:`TrainConfig`'s defaults), naming the offending key.

    Examples:
        >>> from pref_torchrl.config import parse_config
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


def check_benchmark_config(cfg: Any) -> dict:
    """Checks the reward-benchmark config (``conf/reward_benchmark.yaml``) before any pool is made.

    Missing settings take :class:`BenchmarkConfig`'s defaults. Returns the config as a plain dict.
    Raises ``ValueError`` naming the offending key.

    Examples:
        >>> from pref_torchrl.config import check_benchmark_config
        >>> check_benchmark_config({"budget": 0})
        Traceback (most recent call last):
        ...
        ValueError: budget=0 is not allowed: must be >= 1
    """
    return asdict(BenchmarkConfig.from_dict(cfg))


def check_graph(g: dict) -> dict:
    """Checks a whole graph group (see :class:`GraphConfig`); returns it as a dict."""
    return asdict(GraphConfig.from_dict(g))


def check_reward_model(r: dict) -> dict:
    """Checks a whole reward-model group (see :class:`RewardModelConfig`); returns it as a dict."""
    return asdict(RewardModelConfig.from_dict(r))


def make_graph(g: dict):
    """A :class:`~pref_torchrl.graph.PreferenceGraph` with the graph group's export settings."""
    from ..graph import PreferenceGraph

    return PreferenceGraph(transitive_weight=g["transitive_weight"], max_depth=g["max_depth"],
                           propagation=g["propagation"], rating_prior=g["rating_prior"],
                           equal_closure=g.get("equal_closure", False))
