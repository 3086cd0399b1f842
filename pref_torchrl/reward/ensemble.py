"""Deep-ensemble reward model: K MLPs evaluated in one vectorized pass."""
from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import EnsembleModule, TensorDictModule, TensorDictModuleBase
from tensordict.utils import NestedKey
from torch import nn

from ..graph.segment_store import check_finite

__all__ = ["RewardEnsemble"]

_INPUT, _OUTPUT = "_reward_input", "_reward_member"


def _member_mlp(in_features: int, num_cells: Sequence[int]) -> nn.Sequential:
    layers: list[nn.Module] = []
    width = in_features
    for cells in num_cells:
        layers += [nn.Linear(width, cells), nn.LeakyReLU()]
        width = cells
    layers += [nn.Linear(width, 1), nn.Tanh()]
    return nn.Sequential(*layers)


class RewardEnsemble(TensorDictModuleBase):
    """K reward networks r_k(s, a) on ``concat(observation, action)``, tanh-bounded.

    The members are one ``tensordict.nn.EnsembleModule`` (stacked parameters, ``torch.vmap``):
    a single call evaluates all of them, with no Python loop over members. Each member is
    initialised independently (``EnsembleModule`` resets every copy). Discrete actions
    (``num_actions`` set) given as integer indices are one-hot encoded; one-hot actions are
    used as they are.

    As a TensorDict module it reads ``in_keys`` (observation, action) of a batch of steps and
    writes the ensemble mean and std of the per-step reward, shaped ``[*B, 1]``, to
    ``out_keys``. The segment methods take TensorDicts of batch ``[*B, H]`` and reduce over
    the last (time) dimension.

    Args:
        observation_dim (int): size of the (flat) observation.
        action_dim (int): size of a continuous action, or ignored when ``num_actions`` is set.
        num_members (int): ensemble size K (>= 2; the thesis uses 5, PEBBLE 3).
        num_cells (sequence of int): hidden widths (default three layers of 256).
        num_actions (int | None): number of discrete actions; enables one-hot encoding.
        in_keys (pair of NestedKey): observation and action keys.
        out_keys (pair of NestedKey): keys for the mean and std of the per-step reward.
        seed (int | None): seed for the members' initialisation.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from pref_torchrl.reward import RewardEnsemble
        >>> ens = RewardEnsemble(observation_dim=3, action_dim=2, num_members=4, num_cells=[32], seed=0)
        >>> steps = TensorDict({"observation": torch.randn(7, 3), "action": torch.randn(7, 2)}, [7])
        >>> ens(steps)["pref_reward"].shape
        torch.Size([7, 1])
        >>> segs = TensorDict({"observation": torch.randn(6, 10, 3), "action": torch.randn(6, 10, 2)}, [6, 10])
        >>> ens.segment_returns(segs).shape    # [K, B]
        torch.Size([4, 6])
        >>> mu, s = ens.segment_stats(segs)
        >>> mu.shape, s.shape
        (torch.Size([6]), torch.Size([6]))
    """

    def __init__(
        self,
        observation_dim: int,
        action_dim: int,
        *,
        num_members: int = 5,
        num_cells: Sequence[int] = (256, 256, 256),
        num_actions: int | None = None,
        in_keys: Sequence[NestedKey] = ("observation", "action"),
        out_keys: Sequence[NestedKey] = ("pref_reward", "pref_reward_std"),
        seed: int | None = None,
    ) -> None:
        super().__init__()
        if int(num_members) < 2:
            raise ValueError(
                f"num_members (K) must be >= 2: the ensemble's spread is its uncertainty; got {num_members}"
            )
        if observation_dim < 1:
            raise ValueError(f"observation_dim must be >= 1, got {observation_dim}")
        if num_actions is not None and num_actions < 2:
            raise ValueError(f"num_actions must be >= 2 for a discrete action space, got {num_actions}")
        if num_actions is None and action_dim < 1:
            raise ValueError(f"action_dim must be >= 1 for a continuous action space, got {action_dim}")
        if len(in_keys) != 2 or len(out_keys) != 2:
            raise ValueError("in_keys must be (observation, action) and out_keys (mean, std)")
        self.in_keys = list(in_keys)
        self.out_keys = list(out_keys)
        self.observation_dim = int(observation_dim)
        self.num_actions = None if num_actions is None else int(num_actions)
        self.action_dim = self.num_actions if self.num_actions is not None else int(action_dim)
        self.num_members = int(num_members)
        self.num_cells = tuple(int(c) for c in num_cells)
        template = TensorDictModule(
            self._member_network(),
            in_keys=[_INPUT],
            out_keys=[_OUTPUT],
        )
        gen_state = None
        if seed is not None:
            gen_state = torch.random.get_rng_state()
            torch.manual_seed(seed)
        try:
            # expand_input=False: inputs are always [K, ...]; shared inputs are expanded views.
            self.members = EnsembleModule(template, num_copies=self.num_members, expand_input=False)
        finally:
            if gen_state is not None:
                torch.random.set_rng_state(gen_state)

    def _member_network(self) -> nn.Module:
        """One member's network on ``concat(observation, action)`` (a subclass may give its own)."""
        return _member_mlp(self.observation_dim + self.action_dim, self.num_cells)

    # ----------------------------------------------------------------- inputs
    def member_parameters(self):
        """The trainable parameters (stacked over members); give these to the optimizer."""
        return self.members.params_td.parameters()

    def features(self, observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """``concat(observation, action)`` with discrete actions one-hot encoded: ``[*B, D]``."""
        if observation.shape[-1] != self.observation_dim:
            raise ValueError(
                f"observation has last dimension {observation.shape[-1]}, the ensemble expects "
                f"observation_dim={self.observation_dim}"
            )
        if self.num_actions is not None:
            one_hot = action.ndim == observation.ndim and action.shape[-1] == self.num_actions
            if not one_hot:
                idx = action.long()
                if idx.shape[-1:] == (1,) and idx.ndim == observation.ndim:
                    idx = idx.squeeze(-1)
                if idx.min() < 0 or idx.max() >= self.num_actions:
                    raise ValueError(f"discrete action index out of range [0, {self.num_actions})")
                action = nn.functional.one_hot(idx, self.num_actions)
        elif action.shape[-1] != self.action_dim:
            raise ValueError(
                f"action has last dimension {action.shape[-1]}, the ensemble expects action_dim={self.action_dim}"
            )
        if action.shape[:-1] != observation.shape[:-1]:
            raise ValueError(
                f"observation batch {tuple(observation.shape[:-1])} and action batch "
                f"{tuple(action.shape[:-1])} differ"
            )
        param = next(iter(self.members.params_td.values(True, True)))
        return torch.cat([observation.to(param), action.to(param)], dim=-1)

    def features_of(self, td: TensorDictBase) -> torch.Tensor:
        """:meth:`features` of the ``in_keys`` of a TensorDict."""
        obs_key, act_key = self.in_keys
        return self.features(td.get(obs_key), td.get(act_key))

    # ----------------------------------------------------------------- forward
    def member_rewards_from_features(self, x: torch.Tensor, per_member: bool = False) -> torch.Tensor:
        """Per-step rewards of every member from features.

        Args:
            x: ``[*B, D]`` shared by all members, or ``[K, *B, D]`` with ``per_member=True``
                (each member sees its own rows, e.g. its own training batch).

        Returns:
            ``[K, *B]``.
        """
        if not per_member:
            x = x.expand(self.num_members, *x.shape)
        elif x.shape[0] != self.num_members:
            raise ValueError(f"per-member input must have leading dim K={self.num_members}, got {x.shape[0]}")
        td = TensorDict({_INPUT: x}, batch_size=x.shape[:-1])
        return self.members(td).get(_OUTPUT).squeeze(-1)

    def member_rewards(self, steps: TensorDictBase) -> torch.Tensor:
        """Per-step, per-member rewards ``[K, *B]`` of a batch of steps ``[*B]``."""
        return self.member_rewards_from_features(self.features_of(steps))

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        rewards = self.member_rewards(tensordict)
        tensordict.set(self.out_keys[0], rewards.mean(0).unsqueeze(-1))
        tensordict.set(self.out_keys[1], rewards.std(0).unsqueeze(-1))
        return tensordict

    # ----------------------------------------------------------------- segments
    def _check_segments(self, segments: TensorDictBase, name: str) -> None:
        if segments.batch_dims < 1:
            raise ValueError(f"{name} must have a time dimension: batch [*B, H], got {tuple(segments.batch_size)}")
        check_finite(segments.select(*self.in_keys), name=name)

    def segment_returns(self, segments: TensorDictBase) -> torch.Tensor:
        """Summed predicted reward of each segment, per member: ``[K, *B]`` for ``[*B, H]``."""
        self._check_segments(segments, "segments")
        return self.member_rewards(segments).sum(-1)

    def segment_stats(self, segments: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        """Mean ``mu`` and sample std ``s`` (ddof 1) of the segment return over members.

        Thesis eq. 3.8-3.9. Returns two tensors ``[*B]``.
        """
        returns = self.segment_returns(segments)
        return returns.mean(0), returns.std(0, correction=1)

    def paired_difference(self, seg_a: TensorDictBase, seg_b: TensorDictBase) -> torch.Tensor:
        """Per-member difference ``d_k = R_k(a) - R_k(b)``, ``[K, *B]``.

        Its mean and std are the honest uncertainty of a comparison: an offset a member
        adds to every segment cancels in ``d_k``, while it inflates ``s(a)`` and ``s(b)``.
        """
        if seg_a.batch_size != seg_b.batch_size:
            raise ValueError(
                f"seg_a and seg_b must have the same batch shape, got {tuple(seg_a.batch_size)} "
                f"and {tuple(seg_b.batch_size)}"
            )
        return self.segment_returns(seg_a) - self.segment_returns(seg_b)
