"""Scripted teachers: B-Pref's simulated humans and the thesis's oracle."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Protocol

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.utils import NestedKey

__all__ = ["Teacher", "ScriptedTeacher", "TeacherConfig", "TEACHER_PRESETS", "TIE_RULES"]

#: how a scripted teacher answers a pair whose (discounted, noisy) returns are exactly equal:
#: ``first`` prefers seg_0 (B-Pref's rational teacher: ``label = ret_1 > ret_0``), ``equal``
#: answers 0.5 (what a person shown two equally good segments says), ``random`` flips a coin
TIE_RULES = ("first", "equal", "random")


class Teacher(Protocol):
    """What every teacher does: answer a batch of pairs.

    ``teacher(seg_0, seg_1)`` takes two segment batches ``[B, H]`` and returns a TensorDict
    ``[B]`` with ``label`` (0: seg_0 preferred, 1: seg_1 preferred, 0.5: equal; NaN where
    skipped) and ``skipped`` (bool).
    """

    def __call__(self, seg_0: TensorDictBase, seg_1: TensorDictBase) -> TensorDict: ...


@dataclass(frozen=True)
class TeacherConfig:
    """B-Pref's teacher knobs (Lee et al., 2021) plus the thesis's return noise.

    Attributes:
        beta: rationality; ``<= 0`` (B-Pref's -1) is perfectly rational, ``> 0`` samples
            the label from a Bradley-Terry model with returns scaled by ``beta``.
        gamma: myopic discount; step ``t`` of an ``H``-step segment weighs ``gamma**(H-1-t)``.
        eps_mistake: probability of flipping a (non-equal) label.
        eps_skip: skip a query when both returns are below ``eps_skip * return_scale``.
        eps_equal: answer "equal" when the returns differ by less than ``eps_equal * return_scale``.
        noise_std: Gaussian noise added to each segment return before comparing (thesis C.3).
        ties: the answer for exactly equal returns, one of :data:`TIE_RULES`. B-Pref's
            teachers use ``first``; a tie is common where rewards are discrete (two CartPole
            segments that both balance for all 50 steps), and ``first`` then labels an
            arbitrary half of equal pairs as strict preferences.
    """

    beta: float = -1.0
    gamma: float = 1.0
    eps_mistake: float = 0.0
    eps_skip: float = 0.0
    eps_equal: float = 0.0
    noise_std: float = 0.0
    ties: str = "first"

    def validate(self) -> None:
        if self.ties not in TIE_RULES:
            raise ValueError(f"teacher ties must be one of {list(TIE_RULES)}, got {self.ties!r}")
        if not 0.0 < self.gamma <= 1.0:
            raise ValueError(f"teacher gamma must be in (0, 1], got {self.gamma}")
        for name in ("eps_mistake", "eps_skip", "eps_equal"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"teacher {name} must be in [0, 1], got {value}")
        if self.noise_std < 0:
            raise ValueError(f"teacher noise_std must be >= 0, got {self.noise_std}")


#: B-Pref's six named teachers, and the thesis's noisy oracle (Appendix C.3).
TEACHER_PRESETS: dict[str, TeacherConfig] = {
    "oracle": TeacherConfig(),
    "stoc": TeacherConfig(beta=1.0),
    "mistake": TeacherConfig(eps_mistake=0.1),
    "skip": TeacherConfig(eps_skip=0.1),
    "equal": TeacherConfig(eps_equal=0.1),
    "myopic": TeacherConfig(gamma=0.9),
    "thesis": TeacherConfig(noise_std=0.1),
}


class ScriptedTeacher:
    """Answers preference queries from the ground-truth reward, with B-Pref's imperfections.

    The ground truth is the env reward kept under ``reward_key`` (``("next", "reward")``).
    The order of operations follows B-Pref's ``get_label``: skip (both segments poor),
    equal (returns within a margin), rational or Bradley-Terry label on the (myopically
    discounted) returns, then mistakes.

    ``eps_skip`` and ``eps_equal`` are scaled, as in B-Pref, by ``return_scale`` = mean
    episode return x segment length / episode length; set it with :meth:`set_return_scale`
    (default 1). The equal margin uses ``|return_scale|``; the skip rule ("both returns at
    most ``eps_skip * return_scale``") is B-Pref's and assumes positive returns.

    Args:
        config (TeacherConfig | str): the knobs, or the name of a preset in
            :data:`TEACHER_PRESETS`.
        reward_key (NestedKey): where segments keep the true per-step reward.
        seed (int | None): seed of the teacher's randomness.
        **overrides: fields of :class:`TeacherConfig` replacing the preset's.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from pref_torchrl.teachers import ScriptedTeacher
        >>> def segs(r):
        ...     return TensorDict({("next", "reward"): torch.tensor(r).unsqueeze(-1)}, [len(r), len(r[0])])
        >>> teacher = ScriptedTeacher("oracle")
        >>> teacher(segs([[1.0, 1.0], [0.0, 0.0]]), segs([[0.0, 0.0], [1.0, 0.0]]))["label"].tolist()
        [0.0, 1.0]
    """

    def __init__(
        self,
        config: TeacherConfig | str = "oracle",
        *,
        reward_key: NestedKey = ("next", "reward"),
        seed: int | None = None,
        **overrides: float,
    ) -> None:
        if isinstance(config, str):
            if config not in TEACHER_PRESETS:
                raise ValueError(f"unknown teacher preset {config!r}; allowed: {sorted(TEACHER_PRESETS)}")
            config = TEACHER_PRESETS[config]
        unknown = set(overrides) - {f.name for f in dataclasses.fields(TeacherConfig)}
        if unknown:
            raise ValueError(f"unknown teacher settings {sorted(unknown)}; allowed: "
                             f"{[f.name for f in dataclasses.fields(TeacherConfig)]}")
        config = dataclasses.replace(config, **overrides)
        config.validate()
        self.config = config
        self.reward_key = reward_key
        self.return_scale = 1.0
        self.generator = torch.Generator()
        self.generator.manual_seed(0 if seed is None else int(seed))

    def set_return_scale(self, mean_episode_return: float, segment_length: int, episode_length: int) -> None:
        """B-Pref's threshold scale: mean episode return x segment length / episode length."""
        if segment_length < 1 or episode_length < segment_length:
            raise ValueError(
                f"need 1 <= segment_length <= episode_length, got {segment_length} and {episode_length}"
            )
        self.return_scale = float(mean_episode_return) * segment_length / episode_length

    def _rewards(self, segments: TensorDictBase, name: str) -> torch.Tensor:
        if self.reward_key not in segments.keys(include_nested=True):
            raise KeyError(f"{name} has no ground-truth reward entry {self.reward_key!r}")
        r = segments.get(self.reward_key).float()
        if r.ndim == segments.batch_dims + 1 and r.shape[-1] == 1:
            r = r.squeeze(-1)
        if r.ndim != 2:
            raise ValueError(f"{name} must be a segment batch [B, H]; reward has shape {tuple(r.shape)}")
        return r

    def __call__(self, seg_0: TensorDictBase, seg_1: TensorDictBase) -> TensorDict:
        return self.label_rewards(self._rewards(seg_0, "seg_0"), self._rewards(seg_1, "seg_1"))

    def label_rewards(self, rewards_0: torch.Tensor, rewards_1: torch.Tensor) -> TensorDict:
        """Labels pairs from per-step true rewards ``[B, H]`` each."""
        if rewards_0.shape != rewards_1.shape:
            raise ValueError(f"seg_0 and seg_1 rewards differ in shape: {tuple(rewards_0.shape)} vs "
                             f"{tuple(rewards_1.shape)}")
        if not (torch.isfinite(rewards_0).all() and torch.isfinite(rewards_1).all()):
            raise ValueError("ground-truth rewards hold NaN or inf")
        cfg, gen = self.config, self.generator
        batch, horizon = rewards_0.shape
        ret_0, ret_1 = rewards_0.sum(-1), rewards_1.sum(-1)
        if cfg.noise_std > 0:
            ret_0 = ret_0 + cfg.noise_std * torch.randn(batch, generator=gen)
            ret_1 = ret_1 + cfg.noise_std * torch.randn(batch, generator=gen)
        skipped = torch.zeros(batch, dtype=torch.bool)
        if cfg.eps_skip > 0:
            skipped = torch.maximum(ret_0, ret_1) <= cfg.eps_skip * self.return_scale
        # a margin is a magnitude: |scale| keeps "equal" working on tasks with negative returns
        equal = (ret_0 - ret_1).abs() < cfg.eps_equal * abs(self.return_scale) if cfg.eps_equal > 0 else skipped & False
        if cfg.gamma < 1.0:
            discount = cfg.gamma ** torch.arange(horizon - 1, -1, -1, dtype=rewards_0.dtype)
            ret_0, ret_1 = (rewards_0 * discount).sum(-1), (rewards_1 * discount).sum(-1)
            if cfg.noise_std > 0:  # same noise model on the discounted returns
                ret_0 = ret_0 + cfg.noise_std * torch.randn(batch, generator=gen)
                ret_1 = ret_1 + cfg.noise_std * torch.randn(batch, generator=gen)
        if cfg.beta > 0:
            p_1 = torch.sigmoid(cfg.beta * (ret_1 - ret_0))
            label = torch.bernoulli(p_1, generator=gen)
        else:
            label = (ret_1 > ret_0).float()
        tie = ret_0 == ret_1
        if cfg.ties == "random" and tie.any():  # drawn only when there is a tie: other streams stay as they were
            label = torch.where(tie, torch.bernoulli(torch.full_like(label, 0.5), generator=gen), label)
        if cfg.eps_mistake > 0:
            flip = torch.rand(batch, generator=gen) <= cfg.eps_mistake
            label = torch.where(flip, 1.0 - label, label)
        if cfg.ties == "equal":  # like B-Pref's equal margin: an equal answer is not flipped by a mistake
            equal = equal | tie
        label = torch.where(equal, torch.full_like(label, 0.5), label)
        label = torch.where(skipped, torch.full_like(label, float("nan")), label)
        return TensorDict({"label": label, "skipped": skipped}, batch_size=[batch])

    def replayed(self, seg_0: TensorDictBase, seg_1: TensorDictBase) -> TensorDict:
        """Answers as if asked, for a query whose logged answer is being replayed: the random
        stream advances exactly as it would have (see :class:`~pref_torchrl.teachers.LoggedTeacher`)."""
        return self(seg_0, seg_1)

    def state_dict(self) -> dict:
        return {"generator": self.generator.get_state(), "return_scale": self.return_scale}

    def load_state_dict(self, state: dict) -> None:
        self.generator.set_state(state["generator"])
        self.return_scale = state["return_scale"]
