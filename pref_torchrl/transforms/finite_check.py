"""FiniteCheck: an env transform that stops a NaN or inf where it enters, naming the step and key."""
from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.envs.transforms import Transform

__all__ = ["FiniteCheck"]


class FiniteCheck(Transform):
    """Raises when an env hands out a non-finite observation or reward.

    A NaN observation reaches the policy (whose action distribution then fails somewhere deep
    inside torch), the replay buffer, the entropy reward and the reward ensemble; caught here it
    is one clear message with the env step and the entry. Checks cost a few microseconds a step.

    Args:
        in_keys (sequence of NestedKey): entries of each step's output checked on reset and
            step (default ``["observation", "reward"]``; ``reward`` is only there on steps).

    Examples:
        >>> import torch
        >>> from torchrl.envs import GymEnv, TransformedEnv
        >>> from pref_torchrl.transforms import FiniteCheck
        >>> env = TransformedEnv(GymEnv("CartPole-v1"), FiniteCheck())
        >>> env.rollout(3).batch_size
        torch.Size([3])
        >>> env.transform.frames
        3
    """

    def __init__(self, in_keys: Sequence[NestedKey] | None = None) -> None:
        keys = list(in_keys) if in_keys is not None else ["observation", "reward"]
        super().__init__(in_keys=keys, out_keys=keys)
        self.frames = 0  # env steps seen through this transform

    def _check(self, tensordict: TensorDictBase, when: str) -> None:
        step_count = tensordict.get("step_count") if "step_count" in tensordict.keys() else None
        self.check({key: tensordict.get(key, None) for key in self.in_keys}, when, step_count)

    def check(self, entries: dict, when: str, step_count: torch.Tensor | None = None) -> None:
        """Raises on the first entry (``{key: tensor or None}``) that holds a NaN or inf; ``when`` and the
        episode's ``step_count`` name where (what a step without a TensorDict calls:
        :class:`~pref_torchrl.envs.PlainEnvLoop`)."""
        for key, value in entries.items():
            if value is not None and torch.is_floating_point(value) and not torch.isfinite(value).all():
                where = when if step_count is None else f"{when} (step {int(step_count.max())} of the episode)"
                raise ValueError(f"FiniteCheck: the env returned NaN or inf in {key!r} at {where}; "
                                 "check the env or its observation transforms")

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        self.frames += 1
        self._check(next_tensordict, f"env frame {self.frames}")
        return next_tensordict

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        self._check(tensordict_reset, f"reset after env frame {self.frames}")
        return tensordict_reset
