"""``PreferenceReward``: the reward ensemble's per-step mean and std as a TorchRL transform.

The transform labels transitions with ``r(s_t, a_t)`` predicted by a
:class:`~pref_torchrl.reward.RewardEnsemble`: the mean over members goes to
``("next", "pref_reward")`` (what SAC trains on, ``loss.set_keys(reward="pref_reward")``) and
the std over members to ``("next", "pref_reward_std")``. The env's own ``("next", "reward")`` is
never touched: it stays the ground truth for teachers and metrics.

Where it runs:

- **replay buffer** (``TensorDictReplayBuffer(..., transform=PreferenceReward(ens))``): with
  ``mode="lazy"`` (default) every ``sample()`` / ``rb[idx]`` labels the batch with the *current*
  ensemble, so nothing in storage goes stale; ``extend`` stores the data unchanged. With
  ``mode="eager"`` the labels are computed at ``extend`` time and stored, ``sample()`` returns
  the stored values, and :meth:`PreferenceReward.relabel` rewrites the whole storage after each
  ensemble update (PEBBLE's relabeling).
- **env** (``TransformedEnv(env, PreferenceReward(ens))``): each step writes the labels into the
  step's ``"next"`` tensordict, so rollouts and collectors carry them; the keys are registered
  in the reward spec.
"""
from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase, is_tensor_collection
from tensordict.utils import NestedKey, unravel_key
from torchrl.data import Composite, Unbounded
from torchrl.envs.transforms import Transform

__all__ = ["PreferenceReward"]

logger = logging.getLogger(__name__)

_MODES = ("lazy", "eager")


# --------------------------------------------------------------------------- key helpers
# Shared with state_entropy.py (same package).
def _as_key(key: NestedKey) -> NestedKey:
    key = unravel_key(key)
    return key


def _split_next(key: NestedKey) -> tuple[bool, NestedKey | None]:
    """``("next", *rest)`` -> ``(True, rest)``; any other key -> ``(False, key)``.

    On an env, a transform's ``_step`` gets the root (time t) tensordict and the ``"next"``
    (time t+1) tensordict separately: a ``("next", ...)`` key lives in the latter without
    its prefix.
    """
    key = unravel_key(key)
    if isinstance(key, tuple) and key[0] == "next":
        rest = key[1:]
        return True, (rest[0] if len(rest) == 1 else rest) if rest else None
    return False, key


def _require(td: TensorDictBase, key: NestedKey, owner: str, where: str = "tensordict") -> torch.Tensor:
    value = td.get(key, None)
    if value is None:
        raise KeyError(
            f"{owner}: in_key {key!r} not found in the {where}; available keys: "
            f"{sorted(map(str, td.keys(True, True)))}"
        )
    return value


def _storage_of(buffer: Any, owner: str):
    """The raw storage of a ``ReplayBuffer`` or a torchrl ``Storage`` itself."""
    storage = getattr(buffer, "storage", None)
    if storage is not None and not callable(storage):
        buffer = storage
    if not hasattr(buffer, "max_size") or not hasattr(buffer, "get") or not hasattr(buffer, "set"):
        raise TypeError(
            f"{owner}: expected a torchrl ReplayBuffer or Storage, got {type(buffer).__name__}"
        )
    return buffer


def _raw_storage_data(storage, owner: str) -> TensorDictBase | None:
    """``storage[:]``: the stored transitions in physical (ring) order, no transform applied.

    For tensor storages this is a TensorDict of *views* of the storage (it respects ``len``:
    a storage that is not yet full gives its first ``len`` rows). ``None`` when empty.
    """
    if len(storage) == 0:
        return None
    data = storage[:]
    if not is_tensor_collection(data):
        raise TypeError(
            f"{owner}: needs a tensor storage holding TensorDicts (LazyTensorStorage, "
            f"LazyMemmapStorage), got {type(storage).__name__} returning {type(data).__name__}"
        )
    return data


def _reward_like_spec(reward_spec: Composite) -> tuple[tuple[int, ...], Any]:
    """Shape ``[*batch, 1]`` and device for a new per-step scalar in the reward spec."""
    return (*reward_spec.shape, 1), reward_spec.device


def _register_reward_keys(reward_spec: Composite, keys: Sequence[NestedKey], owner: str) -> Composite:
    """Add ``Unbounded`` float32 entries for ``("next", *rest)`` keys to the reward spec.

    torchrl 0.14.1 raises ``KeyError`` from ``transform_output_spec`` for new keys that are
    not in a spec, and specs are locked: register on the (cloned) spec we are handed.
    """
    shape, device = _reward_like_spec(reward_spec)
    for key in keys:
        is_next, rest = _split_next(key)
        if not is_next or rest is None:
            raise ValueError(
                f"{owner}: on an env, out_keys must live under 'next' (the reward of step t is "
                f"part of the step's output), got {key!r}"
            )
        rest_t = rest if isinstance(rest, tuple) else (rest,)
        # Create intermediate composites for nested out keys, e.g. ("next", "pref", "mean").
        node = reward_spec
        for part in rest_t[:-1]:
            if part not in node.keys():
                node[part] = Composite(shape=reward_spec.shape, device=device)
            node = node[part]
        node[rest_t[-1]] = Unbounded(shape=shape, device=device, dtype=torch.float32)
    return reward_spec


class PreferenceReward(Transform):
    """Writes the reward ensemble's per-step mean and std ``r(s_t, a_t)`` for each transition.

    For each transition the ensemble is evaluated on ``(observation, action)`` (one vectorised
    pass over all members, in chunks of ``chunk_size`` rows, under ``torch.no_grad()``) and
    the mean and std over members, each ``[*B, 1]`` float32, are written to ``out_keys``. The
    std uses the same estimator as :class:`~pref_torchrl.reward.RewardEnsemble` (ddof 1).

    **Replay buffer** (``forward``): results are written with ``set`` on a shallow copy of
    the batch, never in place: ``rb[:]`` hands the transform views of the storage (and, once
    the storage is full, the storage's own TensorDict, since ``td[:] is td``), so an in-place
    write, or even a ``set`` on the batch itself, would change stored data. ``forward``
    therefore returns a new TensorDict sharing the input's tensors. ``mode`` picks where the
    labels come from:

    - ``"lazy"`` (default): ``sample()`` / ``rb[idx]`` label the batch with the current
      ensemble, ``extend`` (``inv``) stores data unchanged. No relabeling is ever needed.
    - ``"eager"``: ``extend`` (``inv``) labels the incoming data with the current ensemble so
      the ``out_keys`` columns exist in storage; ``sample()`` returns the stored labels, and
      :meth:`relabel` rewrites them for the whole storage after each ensemble update.

    **Env** (``TransformedEnv(env, PreferenceReward(ens))``): ``_step`` reads the observation
    and action of step t from the root tensordict (keys under ``"next"`` from the next one)
    and writes the labels into the step's ``"next"`` tensordict; the ``out_keys`` (which must
    be under ``"next"``) are registered in the reward spec. With ``ParallelEnv`` each worker
    gets a pickled *copy* of the ensemble that does not follow later updates: label in the
    replay buffer instead (or use ``SerialEnv``, which shares it).

    **Why the ensemble is not a submodule.** It is kept in ``self.__dict__``, outside
    ``nn.Module``'s registry, because a ``ReplayBuffer`` calls ``.eval()`` on its transform
    (which would flip the ensemble's training flag under its trainer) and ``rb.dumps()``
    saves the transform's ``state_dict`` (which would copy the ensemble's weights into every
    buffer checkpoint). Checkpoint the ensemble yourself, move it yourself (``.to()`` on the
    transform does not move it), and swap it with :meth:`set_ensemble`.

    Args:
        ensemble (RewardEnsemble): the reward model; anything with ``features(obs, action)``
            and ``member_rewards_from_features(x) -> [K, N]`` works.
        in_keys (pair of NestedKey): observation and action keys of step t. Default
            ``("observation", "action")``.
        out_keys (pair of NestedKey): keys for the mean and std. Default
            ``(("next", "pref_reward"), ("next", "pref_reward_std"))``.
        chunk_size (int): max rows per ensemble call (bounds memory on large batches and in
            :meth:`relabel`). Default 65536.
        mode (str): ``"lazy"`` (label at sample time) or ``"eager"`` (label at extend time,
            refresh with :meth:`relabel`). Default ``"lazy"``. Ignored on an env.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
        >>> from pref_torchrl.reward import RewardEnsemble
        >>> from pref_torchrl.transforms import PreferenceReward
        >>> ens = RewardEnsemble(3, 1, num_members=3, num_cells=[16], seed=0)
        >>> data = TensorDict({"observation": torch.randn(20, 3), "action": torch.randn(20, 1),
        ...                    "next": {"reward": torch.randn(20, 1)}}, [20])
        >>> rb = TensorDictReplayBuffer(storage=LazyTensorStorage(50), batch_size=8,
        ...                             transform=PreferenceReward(ens))
        >>> _ = rb.extend(data)
        >>> batch = rb.sample()
        >>> batch["next", "pref_reward"].shape, batch["next", "pref_reward_std"].dtype
        (torch.Size([8, 1]), torch.float32)
        >>> ("next", "pref_reward") in rb.storage[:].keys(True)   # lazy: storage untouched
        False
        >>> eager = PreferenceReward(ens, mode="eager")
        >>> rb2 = TensorDictReplayBuffer(storage=LazyTensorStorage(50), transform=eager)
        >>> _ = rb2.extend(data)
        >>> eager.set_ensemble(RewardEnsemble(3, 1, num_members=3, num_cells=[16], seed=1))
        >>> eager.relabel(rb2)     # after each ensemble update
        20
    """

    def __init__(
        self,
        ensemble: Any,
        in_keys: Sequence[NestedKey] = ("observation", "action"),
        out_keys: Sequence[NestedKey] = (("next", "pref_reward"), ("next", "pref_reward_std")),
        chunk_size: int = 65536,
        *,
        mode: str = "lazy",
    ) -> None:
        in_keys = [_as_key(k) for k in in_keys]
        out_keys = [_as_key(k) for k in out_keys]
        if len(in_keys) != 2:
            raise ValueError(f"PreferenceReward: in_keys must be (observation, action), got {in_keys}")
        if len(out_keys) != 2:
            raise ValueError(f"PreferenceReward: out_keys must be (mean, std), got {out_keys}")
        if out_keys[0] == out_keys[1]:
            raise ValueError(f"PreferenceReward: the mean and std out_keys must differ, got {out_keys}")
        if int(chunk_size) < 1:
            raise ValueError(f"PreferenceReward: chunk_size must be >= 1, got {chunk_size}")
        if mode not in _MODES:
            raise ValueError(f"PreferenceReward: mode must be one of {_MODES}, got {mode!r}")
        super().__init__(in_keys=in_keys, out_keys=out_keys)
        self.chunk_size = int(chunk_size)
        self.mode = mode
        self.set_ensemble(ensemble)

    # ------------------------------------------------------------------ the model
    @property
    def ensemble(self) -> Any:
        """The reward ensemble (held outside the module registry, see the class docstring)."""
        return self.__dict__["_ensemble"]

    def set_ensemble(self, ensemble: Any) -> None:
        """Swap the ensemble (e.g. a re-trained or re-loaded one). Not a submodule: see above."""
        for attr in ("features", "member_rewards_from_features"):
            if not callable(getattr(ensemble, attr, None)):
                raise TypeError(
                    f"PreferenceReward: ensemble must provide {attr}() like RewardEnsemble, "
                    f"got {type(ensemble).__name__}"
                )
        # __dict__, not setattr: nn.Module.__setattr__ would register it as a submodule.
        self.__dict__["_ensemble"] = ensemble

    # ------------------------------------------------------------------ compute
    @torch.no_grad()
    def reward_stats(self, observation: torch.Tensor, action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Ensemble mean and std of ``r(s, a)``, each ``[*B, 1]`` float32, in chunks.

        Args:
            observation: ``[*B, obs_dim]``.
            action: ``[*B, act_dim]`` (continuous or one-hot) or ``[*B]`` / ``[*B, 1]`` indices.
        """
        batch = observation.shape[:-1]
        n = batch.numel()
        obs = observation.reshape(n, observation.shape[-1])
        if action.ndim == observation.ndim:
            act = action.reshape(n, action.shape[-1])
        elif action.shape == batch:  # discrete indices without a trailing dim
            act = action.reshape(n)
        else:
            raise ValueError(
                f"PreferenceReward: action shape {tuple(action.shape)} does not match the "
                f"observation batch {tuple(batch)}"
            )
        device = observation.device
        if n == 0:
            empty = torch.zeros(*batch, 1, dtype=torch.float32, device=device)
            return empty, empty.clone()
        means, stds = [], []
        ens = self.ensemble
        for start in range(0, n, self.chunk_size):
            stop = min(start + self.chunk_size, n)
            rewards = ens.member_rewards_from_features(ens.features(obs[start:stop], act[start:stop]))
            if not torch.isfinite(rewards).all():  # never hand SAC a silent NaN reward
                self._explain_nonfinite(obs[start:stop], act[start:stop], start)
            means.append(rewards.mean(0))
            stds.append(rewards.std(0))
        mean = torch.cat(means).to(device=device, dtype=torch.float32).reshape(*batch, 1)
        std = torch.cat(stds).to(device=device, dtype=torch.float32).reshape(*batch, 1)
        return mean, std

    def _explain_nonfinite(self, obs: torch.Tensor, act: torch.Tensor, offset: int) -> None:
        for key, value in zip(self.in_keys, (obs, act), strict=True):
            if torch.is_floating_point(value) and not torch.isfinite(value).all():
                row = int((~torch.isfinite(value)).reshape(value.shape[0], -1).any(-1).nonzero()[0]) + offset
                raise ValueError(f"PreferenceReward: input {key!r} holds NaN or inf (row {row}); "
                                 "the reward of a non-finite observation or action is undefined")
        raise FloatingPointError(
            "PreferenceReward: the reward ensemble returned NaN or inf for finite inputs: its parameters "
            "have diverged (check reward_model.lr); refusing to write NaN rewards for SAC")

    def _label(self, tensordict: TensorDictBase, where: str = "tensordict") -> TensorDictBase:
        obs = _require(tensordict, self.in_keys[0], "PreferenceReward", where)
        act = _require(tensordict, self.in_keys[1], "PreferenceReward", where)
        mean, std = self.reward_stats(obs, act)
        # set() replaces the entry: never write into a tensor that may be a storage view.
        tensordict.set(self.out_keys[0], mean)
        tensordict.set(self.out_keys[1], std)
        return tensordict

    # ------------------------------------------------------------------ replay buffer
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Label a batch (lazy mode) or check the stored labels are there (eager mode)."""
        if self.mode == "lazy":
            # Shallow copy first: on a full buffer ``rb[:]`` hands us the storage's own
            # TensorDict (``td[:] is td``), so even ``set`` would swap the stored column.
            return self._label(tensordict.clone(recurse=False))
        for key in self.out_keys:
            if tensordict.get(key, None) is None:
                raise KeyError(
                    f"PreferenceReward(mode='eager'): {key!r} is missing from the sampled batch: "
                    "the data was stored without passing through this transform's extend (inv). "
                    "Extend through the buffer holding this transform, or call add_placeholder() "
                    "before extending and relabel() after."
                )
        return tensordict

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        # On an env, inv runs on the policy's output before the step: nothing to label there.
        if self.mode == "lazy" or self.parent is not None:
            return tensordict
        # Transform.inv hands us a shallow clone: set() does not reach the caller's data.
        return self._label(tensordict, where="data being extended")

    def add_placeholder(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Set zero ``out_keys`` columns (``[*B, 1]`` float32) where missing, in place.

        For data written into a storage by a path that bypasses this transform (e.g. another
        buffer over the same storage), so that :meth:`relabel` finds the columns.
        """
        for key in self.out_keys:
            if tensordict.get(key, None) is None:
                tensordict.set(
                    key,
                    torch.zeros(*tensordict.batch_size, 1, dtype=torch.float32, device=tensordict.device),
                )
        return tensordict

    @torch.no_grad()
    def relabel(self, buffer: Any, chunk_size: int | None = None) -> int:
        """Rewrite the ``out_keys`` of every stored transition with the current ensemble.

        PEBBLE's eager relabeling: call it after each ensemble update. It reads the raw
        storage (``buffer.storage[:]``: physical ring order, no transform, respects ``len``,
        so a wrapped-around buffer is fully covered) in chunks of ``chunk_size`` rows and
        writes each chunk back with the storage's own ``storage[slice] = TensorDict(...)``
        (only the two out columns are written; the storage's mutation revision is bumped).

        The columns must already exist in storage: they are created at extend time by this
        transform in ``mode="eager"``, by the env transform, or by :meth:`add_placeholder`.
        Relabel does not create them, because a memory-mapped storage is locked to its keys
        (torchrl silently drops new keys written to it).

        Args:
            buffer: a ``TensorDictReplayBuffer`` / ``ReplayBuffer`` or a torchrl tensor
                ``Storage`` (e.g. ``LazyTensorStorage``, ``LazyMemmapStorage``).
            chunk_size (int, optional): rows per ensemble call; default ``self.chunk_size``.

        Returns:
            The number of transitions relabelled.
        """
        chunk = self.chunk_size if chunk_size is None else int(chunk_size)
        if chunk < 1:
            raise ValueError(f"PreferenceReward.relabel: chunk_size must be >= 1, got {chunk_size}")
        storage = _storage_of(buffer, "PreferenceReward.relabel")
        data = _raw_storage_data(storage, "PreferenceReward.relabel")
        if data is None:
            return 0
        stored = set(data.keys(True, True))
        for key in self.in_keys:
            if key not in stored:
                raise KeyError(
                    f"PreferenceReward.relabel: in_key {key!r} is not in the storage; stored keys: "
                    f"{sorted(map(str, stored))}"
                )
        for key in self.out_keys:
            if key not in stored:
                raise KeyError(
                    f"PreferenceReward.relabel: {key!r} is not a column of the storage. Create it at "
                    "extend time: PreferenceReward(..., mode='eager') as the buffer's transform, the "
                    "env transform, or add_placeholder(data) before extending."
                )
        # Chunk along the storage's first dim; a multi-dim storage ([N, T]) has T rows per index.
        rows_per_index = max(1, math.prod(data.batch_size[1:]))
        step = max(1, chunk // rows_per_index)
        length = data.batch_size[0]
        for start in range(0, length, step):
            stop = min(start + step, length)
            part = data[start:stop]
            mean, std = self.reward_stats(part.get(self.in_keys[0]), part.get(self.in_keys[1]))
            storage[start:stop] = TensorDict(
                {self.out_keys[0]: mean, self.out_keys[1]: std}, batch_size=part.batch_size
            )
        count = data.numel()
        logger.debug("PreferenceReward.relabel: relabelled %d transitions", count)
        return count

    # ------------------------------------------------------------------ env
    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        raise RuntimeError(
            "PreferenceReward needs the observation and action of step t: use it on an env "
            "(TransformedEnv runs _step), on a replay buffer or as a module (forward)."
        )

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        # A reset has no transition, hence no reward: nothing to write.
        return tensordict_reset

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        values = []
        for key in self.in_keys:
            is_next, rest = _split_next(key)
            source = next_tensordict if is_next else tensordict
            values.append(_require(source, rest if is_next else key, "PreferenceReward",
                                   "step's next tensordict" if is_next else "step's input tensordict"))
        mean, std = self.reward_stats(*values)
        for key, value in zip(self.out_keys, (mean, std), strict=True):
            _, rest = _split_next(key)
            next_tensordict.set(rest, value)
        return next_tensordict

    def _check_env_keys(self, observation_spec: Composite) -> None:
        """Fail early, naming the key, when the env cannot provide the in_keys."""
        parent = self.parent
        obs_keys = set(observation_spec.keys(True, True))
        other_keys: set = set()
        if parent is not None:
            other_keys = set(parent.full_action_spec.keys(True, True)) | set(
                parent.full_state_spec.keys(True, True)
            )
        for key, kind in zip(self.in_keys, ("observation", "action"), strict=True):
            is_next, rest = _split_next(key)
            name = rest if is_next else key
            allowed = obs_keys if is_next or parent is None else obs_keys | other_keys
            if parent is None and kind == "action" and not is_next:
                continue  # the action spec is only reachable through the parent env
            if name not in allowed:
                raise KeyError(
                    f"PreferenceReward: in_key {key!r} ({kind}) is not provided by the env; its "
                    f"observation/action/state keys are {sorted(map(str, allowed))}"
                )
        obs_is_next, obs_rest = _split_next(self.in_keys[0])
        obs_name = obs_rest if obs_is_next else self.in_keys[0]
        expected = getattr(self.ensemble, "observation_dim", None)
        if obs_name in obs_keys and expected is not None:
            got = observation_spec[obs_name].shape[-1]
            if got != expected:
                raise ValueError(
                    f"PreferenceReward: the env's {self.in_keys[0]!r} has last dimension {got}, the "
                    f"ensemble expects observation_dim={expected}"
                )

    def transform_output_spec(self, output_spec: Composite) -> Composite:
        # Overridden because the base check compares our ("next", ...) out_keys against the
        # unprefixed output-spec keys and would raise KeyError for them.
        output_spec = output_spec.clone()
        self._check_env_keys(output_spec["full_observation_spec"])
        output_spec["full_reward_spec"] = self.transform_reward_spec(output_spec["full_reward_spec"])
        return output_spec

    def transform_reward_spec(self, reward_spec: Composite) -> Composite:
        return _register_reward_keys(reward_spec, self.out_keys, "PreferenceReward")

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(in_keys={self.in_keys}, out_keys={self.out_keys}, "
            f"mode={self.mode!r}, chunk_size={self.chunk_size})"
        )
