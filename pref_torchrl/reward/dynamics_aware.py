"""REED's dynamics-aware reward model: a self-supervised encoder under the ensemble's reward heads.

REED (Metcalf et al., CoRL 2023; github.com/apple/ml-reed) trains the reward network's state-action
encoder on every transition, not only on the labelled segments: from the embedding of ``(s, a)``
it predicts the embedding of the next state ``s'`` (its "self-future consistency", SimSiam's
negative cosine between the prediction and a stop-gradient target), then trains the Bradley-Terry
reward head, and the encoder with it, on the preferences. Here every member of the ensemble is a
whole REED network with its own initialisation (each its own encoder and head), so the members'
spread still measures what the labels leave open.

As in ml-reed's ``StateActionSelfPredictiveRepresentationsNetwork`` with the "mosaic" consistency
architecture: a state encoder (``Linear -> LeakyReLU``, 20 units), an action encoder (10 units), a
trunk on their concatenation, the reward head (``Linear -> tanh``), a next-state predictor
(``Linear`` to the state embedding) and the projector and predictor of the comparison. Where this
departs from it, and why:

* the trunk is the benchmark's reward model (3 x 64 LeakyReLU) instead of ml-reed's 3 x 256, so
  REED is compared with the same capacity as every other method (the fair protocol);
* the projector's BatchNorm is a LayerNorm: the members run in one ``torch.vmap`` pass, under
  which BatchNorm's running statistics cannot be updated.
"""
from __future__ import annotations

import logging
import time
from collections.abc import Sequence

import torch
from tensordict import TensorDict, TensorDictBase
from torch import nn

from .ensemble import _INPUT, _OUTPUT, RewardEnsemble

__all__ = ["DynamicsAwareRewardEnsemble", "SelfFutureConsistency"]

logger = logging.getLogger(__name__)


class _ReedMember(nn.Module):
    """One REED network. ``forward(x)`` on ``x = concat(s, a)`` is the per-step reward ``[*B, 1]``;
    on ``x = concat(s, a, s')`` it is ``concat(prediction, target)`` of the consistency objective
    ``[*B, 2P]`` (the target without gradient). One forward for both keeps the members one
    ``EnsembleModule`` (stacked parameters, one vectorized pass), whose modules take one input."""

    def __init__(self, observation_dim: int, action_dim: int, num_cells: Sequence[int], state_embed: int,
                 action_embed: int, projection: int, comparison_hidden: int) -> None:
        super().__init__()
        self.observation_dim, self.action_dim = observation_dim, action_dim
        self.state_encoder = nn.Sequential(nn.Linear(observation_dim, state_embed), nn.LeakyReLU())
        self.action_encoder = nn.Sequential(nn.Linear(action_dim, action_embed), nn.LeakyReLU())
        layers: list[nn.Module] = []
        width = state_embed + action_embed
        for cells in num_cells:
            layers += [nn.Linear(width, cells), nn.LeakyReLU()]
            width = cells
        self.trunk = nn.Sequential(*layers)
        self.reward_head = nn.Sequential(nn.Linear(width, 1), nn.Tanh())
        self.next_state_predictor = nn.Linear(width, state_embed)
        self.projector = nn.Sequential(nn.LayerNorm(state_embed), nn.ReLU(), nn.Linear(state_embed, comparison_hidden),
                                       nn.ReLU(), nn.Linear(comparison_hidden, projection), nn.LayerNorm(projection))
        self.predictor = nn.Sequential(nn.ReLU(), nn.Linear(projection, comparison_hidden), nn.ReLU(),
                                       nn.Linear(comparison_hidden, projection), nn.LayerNorm(projection))

    def _embed(self, x: torch.Tensor) -> torch.Tensor:
        s, a = x[..., : self.observation_dim], x[..., self.observation_dim: self.observation_dim + self.action_dim]
        return self.trunk(torch.cat([self.state_encoder(s), self.action_encoder(a)], dim=-1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        d = self.observation_dim + self.action_dim
        if x.shape[-1] == d:
            return self.reward_head(self._embed(x))
        prediction = self.predictor(self.projector(self.next_state_predictor(self._embed(x[..., :d]))))
        target = self.projector(self.state_encoder(x[..., d:])).detach()
        return torch.cat([prediction, target], dim=-1)


class DynamicsAwareRewardEnsemble(RewardEnsemble):
    """A :class:`RewardEnsemble` of REED networks: the same interface (segment returns, mean and std,
    a TorchRL module), plus :meth:`consistency_loss` on transitions for the encoder's pretraining.

    Args:
        observation_dim, action_dim, num_members, num_cells, num_actions, in_keys, out_keys, seed: as
            :class:`RewardEnsemble` (``num_cells``: the trunk's widths).
        state_embed (int): the state embedding's size (REED: 20).
        action_embed (int): the action embedding's size (REED: 10).
        projection (int): the consistency projection's size (REED: 128).
        comparison_hidden (int): the projector's and predictor's hidden width (REED: 256).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from pref_torchrl.reward import DynamicsAwareRewardEnsemble
        >>> ens = DynamicsAwareRewardEnsemble(3, 2, num_members=4, num_cells=[32], seed=0)
        >>> segs = TensorDict({"observation": torch.randn(6, 10, 3), "action": torch.randn(6, 10, 2)}, [6, 10])
        >>> ens.segment_returns(segs).shape
        torch.Size([4, 6])
        >>> x = ens.features(torch.randn(8, 3), torch.randn(8, 2))
        >>> ens.consistency_loss(x, torch.randn(8, 3)).shape   # one loss per member
        torch.Size([4])
    """

    def __init__(self, observation_dim: int, action_dim: int, *, state_embed: int = 20, action_embed: int = 10,
                 projection: int = 128, comparison_hidden: int = 256, **kwargs) -> None:
        for name, value in (("state_embed", state_embed), ("action_embed", action_embed),
                            ("projection", projection), ("comparison_hidden", comparison_hidden)):
            if int(value) < 1:
                raise ValueError(f"DynamicsAwareRewardEnsemble {name}={value}: must be >= 1")
        self.sizes = {"state_embed": int(state_embed), "action_embed": int(action_embed),
                      "projection": int(projection), "comparison_hidden": int(comparison_hidden)}
        super().__init__(observation_dim, action_dim, **kwargs)

    def _member_network(self) -> nn.Module:
        return _ReedMember(self.observation_dim, self.action_dim, self.num_cells, **self.sizes)

    def consistency_loss(self, features: torch.Tensor, next_observation: torch.Tensor,
                         per_member: bool = False) -> torch.Tensor:
        """SimSiam's negative cosine between each member's prediction of ``s'``'s embedding from
        ``(s, a)`` and its (stop-gradient) embedding of ``s'``, averaged over the batch: ``[K]``.

        Args:
            features: ``[B, D]`` (:meth:`features` of ``s, a``), or ``[K, B, D]`` with ``per_member``.
            next_observation: ``[B, obs]``, or ``[K, B, obs]`` with ``per_member``.
        """
        x = torch.cat([features, next_observation.to(features)], dim=-1)
        if not per_member:
            x = x.expand(self.num_members, *x.shape)
        out = self.members(TensorDict({_INPUT: x}, batch_size=x.shape[:-1])).get(_OUTPUT)
        p = self.sizes["projection"]
        prediction, target = out[..., :p], out[..., p:]
        return -nn.functional.cosine_similarity(prediction, target, dim=-1).mean(-1)


def transitions_of(ensemble: RewardEnsemble, segments: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
    """The distinct transitions inside ``segments [N, H]``: features of ``(s_t, a_t)`` ``[T, D]`` and
    ``s_{t+1}`` ``[T, obs]``, for ``t < H - 1`` (windows cut from one episode share most of theirs)."""
    obs_key, _ = ensemble.in_keys
    features = ensemble.features_of(segments)[:, :-1]
    nxt = segments.get(obs_key)[:, 1:].to(features)
    rows = torch.cat([features, nxt], dim=-1).reshape(-1, features.shape[-1] + nxt.shape[-1])
    rows = torch.unique(rows, dim=0)
    return rows[:, : features.shape[-1]], rows[:, features.shape[-1]:]


class SelfFutureConsistency:
    """REED's pretraining of the reward networks' encoders, a method part (``method.representation``).

    It builds the method's ensemble (:meth:`make_ensemble`, a :class:`DynamicsAwareRewardEnsemble`)
    and, before each preference update, trains the members on the consistency objective over the
    transitions of the segments a run has drawn (:meth:`update`; the trainer calls it): offline
    every training candidate of the pool (never a held-out episode), online the replay buffer's
    segments. As ml-reed's ``train_REED.yaml``: one epoch per update, batches of 128, SGD at 3e-4,
    each member its own shuffle; the encoder is not frozen afterwards (``freeze_pretrained_parameters:
    false``), so the preference loss trains it too.

    Args:
        epochs_per_update (float): passes over the transitions before each update (REED: 1).
        max_steps_per_update (int | None): at most this many steps per update (``None``: no cap).
        batch_size (int): transitions per member per step (REED: 128).
        lr (float): the consistency optimizer's learning rate (REED: 3e-4).
        optimizer (str): ``"sgd"`` (REED) or ``"adam"``.
        state_embed, action_embed, projection, comparison_hidden (int): the network's sizes
            (:class:`DynamicsAwareRewardEnsemble`).
        seed (int | None): seed of the shuffles.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from pref_torchrl.reward import SelfFutureConsistency
        >>> rep = SelfFutureConsistency(epochs_per_update=3, max_steps_per_update=5, batch_size=16, seed=0)
        >>> ens = rep.make_ensemble(observation_dim=3, action_dim=1, num_members=2, num_cells=[16], seed=0)
        >>> segs = TensorDict({"observation": torch.randn(8, 6, 3), "action": torch.randn(8, 6, 1)}, [8, 6])
        >>> rep.update(ens, segs)["steps"]   # 3 epochs of 40 transitions in 16s would be 6
        5
    """

    OPTIMIZERS = ("sgd", "adam")

    def __init__(self, epochs_per_update: float = 1.0, max_steps_per_update: int | None = None,
                 batch_size: int = 128, lr: float = 3e-4, optimizer: str = "sgd", state_embed: int = 20,
                 action_embed: int = 10, projection: int = 128, comparison_hidden: int = 256,
                 seed: int | None = None) -> None:
        if not epochs_per_update >= 0:
            raise ValueError(f"SelfFutureConsistency epochs_per_update={epochs_per_update}: must be >= 0")
        if max_steps_per_update is not None and max_steps_per_update < 0:
            raise ValueError(f"SelfFutureConsistency max_steps_per_update={max_steps_per_update}: must be >= 0 or null")
        if batch_size < 2:
            raise ValueError(f"SelfFutureConsistency batch_size={batch_size}: must be >= 2")
        if not lr > 0:
            raise ValueError(f"SelfFutureConsistency lr={lr}: must be > 0")
        if optimizer not in self.OPTIMIZERS:
            raise ValueError(f"SelfFutureConsistency optimizer={optimizer!r}: one of {list(self.OPTIMIZERS)}")
        self.epochs_per_update, self.max_steps_per_update = float(epochs_per_update), max_steps_per_update
        self.batch_size, self.lr, self.optimizer_name = int(batch_size), float(lr), optimizer
        self.sizes = {"state_embed": state_embed, "action_embed": action_embed, "projection": projection,
                      "comparison_hidden": comparison_hidden}
        self.generator = torch.Generator().manual_seed(0 if seed is None else int(seed))
        self.optimizer: torch.optim.Optimizer | None = None
        self.total_steps, self.seconds = 0, 0.0
        self._pending_optimizer_state: dict | None = None
        # the segments the transitions were computed from, and those transitions: the trainer's store is
        # one object between updates until segments are added, so an update featurises only a changed store
        self._cache: tuple[TensorDictBase, torch.Tensor, torch.Tensor] | None = None

    def make_ensemble(self, **ensemble_args) -> DynamicsAwareRewardEnsemble:
        """The method's ensemble (the arguments of :class:`RewardEnsemble`)."""
        return DynamicsAwareRewardEnsemble(**ensemble_args, **self.sizes)

    def _optimizer(self, ensemble: RewardEnsemble) -> torch.optim.Optimizer:
        if self.optimizer is None:
            params = list(ensemble.member_parameters())
            self.optimizer = (torch.optim.SGD(params, lr=self.lr) if self.optimizer_name == "sgd"
                              else torch.optim.Adam(params, lr=self.lr))
            if self._pending_optimizer_state is not None:
                self.optimizer.load_state_dict(self._pending_optimizer_state)
                self._pending_optimizer_state = None
        return self.optimizer

    def update(self, ensemble: RewardEnsemble, segments: TensorDictBase) -> dict:
        """Trains ``ensemble``'s members on the consistency objective over ``segments``' transitions.

        Returns:
            ``{"steps", "loss_first", "loss_last", "seconds"}`` (losses: the members' mean).
        """
        if not isinstance(ensemble, DynamicsAwareRewardEnsemble):
            raise TypeError(f"SelfFutureConsistency trains a DynamicsAwareRewardEnsemble (make_ensemble), got "
                            f"{type(ensemble).__name__}")
        start = time.perf_counter()
        if self._cache is None or self._cache[0] is not segments:
            features, nxt = transitions_of(ensemble, segments)
            self._cache = (segments, features.detach(), nxt)
        features, nxt = self._cache[1], self._cache[2]
        n, k = features.shape[0], ensemble.num_members
        b = min(self.batch_size, n)
        steps = int(self.epochs_per_update * max(1, n // b)) if n >= 2 else 0
        if self.max_steps_per_update is not None:
            steps = min(steps, int(self.max_steps_per_update))
        optimizer = self._optimizer(ensemble)
        first = last = float("nan")
        ensemble.train()
        order, at = torch.argsort(torch.rand(k, n, generator=self.generator), dim=1), 0
        for step in range(steps):
            if at + b > n:
                order, at = torch.argsort(torch.rand(k, n, generator=self.generator), dim=1), 0
            idx = order[:, at: at + b]
            at += b
            loss = ensemble.consistency_loss(features[idx], nxt[idx], per_member=True).sum()
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
            value = loss.item() / k
            first = value if step == 0 else first
            last = value
        ensemble.eval()
        self.total_steps += steps
        seconds = time.perf_counter() - start
        self.seconds += seconds
        logger.debug("self-future consistency: %d steps over %d transitions, loss %.3f -> %.3f", steps, n, first, last)
        return {"steps": steps, "loss_first": first, "loss_last": last, "seconds": seconds}

    def state_dict(self) -> dict:
        return {"generator": self.generator.get_state(), "total_steps": self.total_steps, "seconds": self.seconds,
                "optimizer": None if self.optimizer is None else self.optimizer.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        self.generator.set_state(state["generator"])
        self.total_steps, self.seconds = state["total_steps"], state["seconds"]
        if self.optimizer is None:  # built at the first update, over the ensemble's parameters
            self._pending_optimizer_state = state["optimizer"]
        elif state["optimizer"] is None:  # the state of before the first update: a fresh optimizer then
            self.optimizer, self._pending_optimizer_state = None, None
        else:  # already built (a trainer restoring the state of before a diverged update)
            self.optimizer.load_state_dict(state["optimizer"])

    def __repr__(self) -> str:
        return (f"SelfFutureConsistency(epochs_per_update={self.epochs_per_update}, batch_size={self.batch_size}, "
                f"lr={self.lr}, optimizer={self.optimizer_name!r})")
