"""``StateEntropyReward``: PEBBLE's kNN particle state-entropy intrinsic reward as a transform.

PEBBLE's unsupervised pre-training (Phase 1, warm-up) trains SAC on
``r_int(s) = log(eps + ||s - s^(k)||_2)``, ``s^(k)`` the k-th nearest neighbour of ``s`` in a
reference set of states, normalised by the running std of ``r_int``. High where the visited
states are sparse, so the policy learns to cover the state space before any preference query.
"""
from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import Any

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import Composite
from torchrl.envs.transforms import RunningMeanStd, Transform

from .preference_reward import _as_key, _raw_storage_data, _register_reward_keys, _require, _split_next, _storage_of

__all__ = ["StateEntropyReward"]

logger = logging.getLogger(__name__)

_REFERENCES = ("batch", "storage")


def kth_neighbour_distance(
    queries: torch.Tensor,
    reference: torch.Tensor,
    k: int,
    *,
    exclude_self: bool = False,
    chunk_size: int = 256,
) -> torch.Tensor:
    """Euclidean distance from each query to its k-th nearest reference point, ``[N]`` float64.

    Memory is bounded by ``chunk_size x M`` (queries are processed in chunks; the full
    ``[N, M]`` distance matrix is never built). Candidates are found with ``torch.cdist`` in
    float64 (matrix-product form: fast, accurate to ~1e-8), then the distances to the
    selected candidates are recomputed exactly as ``||q - r||``.

    Args:
        queries: ``[N, D]``.
        reference: ``[M, D]``.
        k: which neighbour (1 = nearest).
        exclude_self: ``queries`` *is* ``reference`` (same rows, same order): query ``i``
            is not its own neighbour.
        chunk_size: queries per chunk.
    """
    q_all = queries.to(torch.float64)
    ref = reference.to(q_all)
    out = []
    for start in range(0, q_all.shape[0], chunk_size):
        q = q_all[start:start + chunk_size]
        dist = torch.cdist(q, ref, compute_mode="use_mm_for_euclid_dist")
        if exclude_self:
            rows = torch.arange(q.shape[0], device=q.device)
            dist[rows, rows + start] = float("inf")
        idx = dist.topk(k, dim=1, largest=False).indices  # [c, k]
        # Exact distances to the k candidates: no cancellation error for near points.
        exact = (q.unsqueeze(1) - ref[idx]).norm(dim=-1)
        out.append(exact.max(dim=1).values)
    return torch.cat(out) if out else q_all.new_zeros(0)


class StateEntropyReward(Transform):
    """kNN particle state-entropy intrinsic reward ``log(eps + ||s - s^(k)||_2)`` (PEBBLE).

    The state ``s`` is the concatenation of ``in_keys`` (flattened batch ``[N, D]``; default
    the next observation). Its k-th nearest neighbour ``s^(k)`` is searched in a reference set:

    - ``reference="batch"``: the batch itself (all ``N`` states of a sample, e.g. a ``[B, H]``
      slice batch), excluding the point itself; needs ``k < N``.
    - ``reference="storage"``: a fresh uniform random sample (without replacement) of
      ``reference_size`` states from ``reference_buffer``'s raw storage (``storage[:]``,
      respecting its ``len``; all of it when smaller). A query that is itself in the sample
      (exactly zero distance) is skipped once, so it is not its own neighbour (PEBBLE's
      ``topk(k + 1)`` on the full buffer); needs more than ``k`` reference states.

    Queries are processed in chunks of ``chunk_size``: no distance matrix larger than
    ``chunk_size x N_ref`` is built. Output ``[*B, 1]`` float32 at ``out_keys[0]``, set on a
    shallow copy of the batch that ``forward`` returns (never in place: buffer samples may be
    views of storage, or the storage's own TensorDict for ``rb[:]`` on a full buffer).

    **Normalisation** (``normalize=True``): as in PEBBLE, ``r_int`` is divided by its running
    std (no centring). The statistics are torchrl's ``RunningMeanStd`` (Welford's parallel
    form) held as the submodule ``running_stats``, with an initial count of 0 (so the first
    batch's moments are taken exactly) and float64 accumulators; its buffers are in
    ``state_dict`` (``running_stats.mean`` / ``.var`` / ``.count``), hence in ``rb.dumps``.
    ``count``, ``running_mean`` and ``running_var`` read them. ``RunningMeanStd`` takes each
    batch's mean and variance in float32 (the reward handed to SAC is float32 too). Statistics
    are folded in (before normalising the batch) only when allowed by ``update_stats``:

    - ``None`` (default): on an env, every step (``TransformedEnv`` keeps its transforms in
      eval mode, so the mode cannot say); as a module, when ``self.training``. A
      ``ReplayBuffer`` calls ``.eval()`` on its transform, so on a buffer this means *never*:
      set ``update_stats=True`` (attribute or argument) during warm-up, then ``False`` to
      freeze, or feed values explicitly with :meth:`update_statistics`.
    - ``True`` / ``False``: always / never, whatever the mode.

    Until ``min_count`` raw values have been folded in, the std is 1 (``r_int`` passes
    unscaled): the std of one step is 0, and dividing by it gave first rewards of 5e5 on an env.

    **Env**: supported with ``reference="storage"`` (each step's next state is compared with a
    sample of the buffer being filled; steps taken while the buffer holds ``<= k`` states get
    0 and one warning). ``reference="batch"`` raises on an env: a single step has no batch.

    Args:
        k (int): neighbour order (PEBBLE: 5). ``k >= 1``.
        in_keys (sequence of NestedKey): state keys, concatenated along the last dim.
            Default ``(("next", "observation"),)``.
        out_keys (sequence of NestedKey): one key for the reward. Default
            ``(("next", "intrinsic_reward"),)``.
        reference (str): ``"batch"`` or ``"storage"``.
        reference_buffer: a ``ReplayBuffer`` or torchrl ``Storage`` holding ``in_keys``
            (required with ``reference="storage"``). Held outside the module registry.
        reference_size (int): states sampled from the storage per call (PEBBLE: 10000).
        chunk_size (int): queries per distance chunk.
        normalize (bool): divide by the running std.
        eps (float): inside the log, ``log(eps + d)``.
        update_stats (bool | None): see above.
        min_count (int): raw values the statistics need before they scale the reward.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
        >>> from pref_torchrl.transforms import StateEntropyReward
        >>> ent = StateEntropyReward(k=3, update_stats=True)
        >>> rb = TensorDictReplayBuffer(storage=LazyTensorStorage(100), batch_size=16, transform=ent)
        >>> _ = rb.extend(TensorDict({"next": {"observation": torch.randn(50, 3)}}, [50]))
        >>> batch = rb.sample()
        >>> batch["next", "intrinsic_reward"].shape
        torch.Size([16, 1])
        >>> int(ent.count)      # statistics updated although the buffer put it in eval mode
        16
        >>> from_storage = StateEntropyReward(k=3, reference="storage", reference_buffer=rb,
        ...                                   reference_size=32, normalize=False)
        >>> from_storage(batch.clone())["next", "intrinsic_reward"].shape
        torch.Size([16, 1])
    """

    def __init__(
        self,
        k: int = 5,
        in_keys: Sequence[NestedKey] = (("next", "observation"),),
        out_keys: Sequence[NestedKey] = (("next", "intrinsic_reward"),),
        reference: str = "batch",
        reference_buffer: Any = None,
        reference_size: int = 10000,
        chunk_size: int = 256,  # benchmarks/bench_knn_entropy.py: 1,024 x 100k states peak 715 MiB (1,045 at 1,024)
        normalize: bool = True,
        eps: float = 1e-6,
        *,
        update_stats: bool | None = None,
        min_count: int = 10,
    ) -> None:
        if isinstance(k, bool) or not isinstance(k, int) or k < 1:
            raise ValueError(f"StateEntropyReward: k must be an integer >= 1, got k={k!r}")
        in_keys = [_as_key(key) for key in in_keys]
        out_keys = [_as_key(key) for key in out_keys]
        if not in_keys:
            raise ValueError("StateEntropyReward: in_keys must name at least one state key")
        if len(out_keys) != 1:
            raise ValueError(f"StateEntropyReward: out_keys must hold exactly one key, got {out_keys}")
        if reference not in _REFERENCES:
            raise ValueError(f"StateEntropyReward: reference must be one of {_REFERENCES}, got {reference!r}")
        if reference == "storage" and reference_buffer is None:
            raise ValueError("StateEntropyReward: reference='storage' needs a reference_buffer")
        if reference == "batch" and reference_buffer is not None:
            raise ValueError("StateEntropyReward: reference_buffer is only used with reference='storage'")
        if int(reference_size) < 1:
            raise ValueError(f"StateEntropyReward: reference_size must be >= 1, got {reference_size}")
        if int(chunk_size) < 1:
            raise ValueError(f"StateEntropyReward: chunk_size must be >= 1, got {chunk_size}")
        if not eps > 0:
            raise ValueError(f"StateEntropyReward: eps must be > 0, got {eps}")
        if isinstance(min_count, bool) or not isinstance(min_count, int) or min_count < 2:
            raise ValueError(f"StateEntropyReward: min_count must be an integer >= 2, got {min_count!r}")
        super().__init__(in_keys=in_keys, out_keys=out_keys)
        self.k = int(k)
        self.reference = reference
        self.reference_size = int(reference_size)
        self.chunk_size = int(chunk_size)
        self.normalize = bool(normalize)
        self.eps = float(eps)
        self.update_stats = update_stats
        self.min_count = min_count
        # Outside the registry: a buffer is no module, and the transform may sit inside it.
        self.__dict__["_reference_buffer"] = reference_buffer
        if reference_buffer is not None:
            _storage_of(reference_buffer, "StateEntropyReward")
        # epsilon=0: no pseudo-count, the first batch's mean and variance are taken as they are;
        # float64 accumulators: the count stays exact past 2**24 folded values.
        self.running_stats = RunningMeanStd(shape=(), epsilon=0.0).double()
        self._warned_small_reference = False

    # ------------------------------------------------------------------ statistics
    @property
    def reference_buffer(self) -> Any:
        """The buffer (or storage) the ``"storage"`` reference is sampled from."""
        return self.__dict__["_reference_buffer"]

    @property
    def count(self) -> torch.Tensor:
        """Raw values folded into the statistics so far (float64 scalar)."""
        return self.running_stats.count

    @property
    def running_mean(self) -> torch.Tensor:
        """Running mean of the raw reward (float64 scalar; 0 before any update)."""
        return self.running_stats.mean

    @property
    def running_var(self) -> torch.Tensor:
        """Running (population) variance of the raw reward (float64 scalar; 1 before any update)."""
        return self.running_stats.var

    @property
    def running_std(self) -> torch.Tensor:
        """Current running std of the raw reward (1 until ``min_count`` values were folded in)."""
        if self.count < self.min_count:
            return torch.ones_like(self.running_var)
        return self.running_var.clamp_min(1e-12).sqrt()

    def _should_update(self, on_env: bool = False) -> bool:
        if self.update_stats is None:
            return on_env or self.training
        return bool(self.update_stats)

    @torch.no_grad()
    def update_statistics(self, raw_reward: torch.Tensor) -> None:
        """Fold raw (unnormalised) rewards into the running mean/var (``RunningMeanStd.update``)."""
        x = raw_reward.detach().reshape(-1)
        if x.numel() == 0:  # with a count of 0, an empty batch would make the statistics 0 / 0
            return
        # First update: count is 0, so the initial var of 1 drops out.
        self.running_stats.update(x.to(self.running_stats.mean.device))

    def reset_statistics(self) -> None:
        """Forget the running statistics."""
        self.running_stats.count.zero_()
        self.running_stats.mean.zero_()
        self.running_stats.var.fill_(1.0)

    # ------------------------------------------------------------------ compute
    def _states(self, td: TensorDictBase, keys: Sequence[NestedKey], where: str) -> torch.Tensor:
        parts = [_require(td, key, "StateEntropyReward", where) for key in keys]
        batch = parts[0].shape[:-1]
        for key, part in zip(keys, parts, strict=True):
            if part.shape[:-1] != batch:
                raise ValueError(
                    f"StateEntropyReward: in_key {key!r} has batch {tuple(part.shape[:-1])}, "
                    f"expected {tuple(batch)}"
                )
        return torch.cat([p.reshape(batch.numel(), p.shape[-1]).to(torch.float64) for p in parts], dim=-1)

    def _sample_reference(self) -> torch.Tensor | None:
        storage = _storage_of(self.reference_buffer, "StateEntropyReward")
        data = _raw_storage_data(storage, "StateEntropyReward")
        if data is None:
            return None
        n = data.numel()
        # Only the state columns: indexing the whole TensorDict would copy every field.
        flat = data.select(*self.in_keys, strict=False)
        flat = flat.reshape(-1) if flat.batch_dims > 1 else flat
        if n > self.reference_size:
            idx = torch.randperm(n)[: self.reference_size]
            flat = flat[idx]
        return self._states(flat, self.in_keys, "reference storage")

    @torch.no_grad()
    def raw_reward(self, states: torch.Tensor, on_env: bool = False) -> torch.Tensor | None:
        """Unnormalised ``log(eps + d_k)`` for flat states ``[N, D]``, float64 ``[N]``.

        ``None`` when the storage reference is too small on an env (see the class docstring).
        """
        n = states.shape[0]
        if self.reference == "batch":
            if self.k >= n:
                raise ValueError(
                    f"StateEntropyReward: k={self.k} needs a batch of more than k states (the point "
                    f"itself is excluded), got a batch of {n}"
                )
            dist = kth_neighbour_distance(states, states, self.k, exclude_self=True, chunk_size=self.chunk_size)
        else:
            ref = self._sample_reference()
            m = 0 if ref is None else ref.shape[0]
            if m <= self.k:
                if on_env:
                    if not self._warned_small_reference:
                        logger.warning(
                            "StateEntropyReward: the reference storage holds %d states (<= k=%d): "
                            "writing 0 intrinsic reward until it holds more", m, self.k,
                        )
                        self._warned_small_reference = True
                    return None
                raise ValueError(
                    f"StateEntropyReward: k={self.k} needs more than k reference states, the "
                    f"reference storage holds {m}"
                )
            if ref.shape[-1] != states.shape[-1]:
                raise ValueError(
                    f"StateEntropyReward: reference states have dimension {ref.shape[-1]}, queries {states.shape[-1]}"
                )
            ref = ref.to(states.device)
            # k + 1 candidates: one exact zero-distance match is the query itself and skipped.
            c = min(self.k + 1, m)
            cand = []
            for start in range(0, n, self.chunk_size):
                q = states[start:start + self.chunk_size]
                dist = torch.cdist(q, ref, compute_mode="use_mm_for_euclid_dist")
                idx = dist.topk(c, dim=1, largest=False).indices
                exact = (q.unsqueeze(1) - ref[idx]).norm(dim=-1).sort(dim=1).values
                self_hit = exact[:, 0] == 0
                col = torch.full((q.shape[0],), self.k - 1, device=q.device) + self_hit.long()
                cand.append(exact.gather(1, col.clamp_max(c - 1).unsqueeze(1)).squeeze(1))
            dist = torch.cat(cand)
        return torch.log(self.eps + dist)

    def _reward_for(self, states: torch.Tensor, batch: torch.Size, device, on_env: bool = False) -> torch.Tensor:
        raw = self.raw_reward(states, on_env=on_env)
        if raw is None:
            return torch.zeros(*batch, 1, dtype=torch.float32, device=device)
        if self.normalize:
            if self._should_update(on_env):
                self.update_statistics(raw)
            raw = raw / self.running_std
        return raw.to(device=device, dtype=torch.float32).reshape(*batch, 1)

    # ------------------------------------------------------------------ replay buffer / module
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        states = self._states(tensordict, self.in_keys, "tensordict")
        batch = _require(tensordict, self.in_keys[0], "StateEntropyReward").shape[:-1]
        reward = self._reward_for(states, batch, tensordict.device or states.device)
        # Shallow copy: a full buffer's rb[:] is the storage's own TensorDict (td[:] is td).
        tensordict = tensordict.clone(recurse=False)
        tensordict.set(self.out_keys[0], reward)
        return tensordict

    # ------------------------------------------------------------------ env
    def _check_env_use(self) -> None:
        if self.reference == "batch":
            raise ValueError(
                "StateEntropyReward(reference='batch') cannot run on an env: a single step has no "
                "batch of states to compare with. Use it as a replay-buffer transform, or use "
                "reference='storage' with reference_buffer=<the buffer being filled>."
            )

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        raise RuntimeError(
            "StateEntropyReward runs on a replay buffer / as a module (forward) or on an env (_step)."
        )

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        # The reward belongs to a transition; a reset has none.
        return tensordict_reset

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        self._check_env_use()
        parts = []
        for key in self.in_keys:
            is_next, rest = _split_next(key)
            source = next_tensordict if is_next else tensordict
            parts.append(_require(source, rest if is_next else key, "StateEntropyReward", "step tensordict"))
        batch = parts[0].shape[:-1]
        states = torch.cat([p.reshape(batch.numel(), p.shape[-1]).to(torch.float64) for p in parts], -1)
        reward = self._reward_for(states, batch, parts[0].device, on_env=True)
        _, rest = _split_next(self.out_keys[0])
        next_tensordict.set(rest, reward)
        return next_tensordict

    def transform_output_spec(self, output_spec: Composite) -> Composite:
        # The base check compares ("next", ...) out_keys with unprefixed spec keys: overridden.
        self._check_env_use()
        output_spec = output_spec.clone()
        output_spec["full_reward_spec"] = self.transform_reward_spec(output_spec["full_reward_spec"])
        return output_spec

    def transform_reward_spec(self, reward_spec: Composite) -> Composite:
        return _register_reward_keys(reward_spec, self.out_keys, "StateEntropyReward")

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(k={self.k}, in_keys={self.in_keys}, out_keys={self.out_keys}, "
            f"reference={self.reference!r}, normalize={self.normalize})"
        )
