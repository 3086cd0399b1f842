"""Trains a RewardEnsemble on a preference batch, PEBBLE style, with unique-segment batching."""
from __future__ import annotations

import copy
import logging
from dataclasses import dataclass

import torch
from tensordict import TensorDictBase

from ..graph.segment_store import segment_ids_of
from .ensemble import RewardEnsemble
from .loss import bradley_terry_loss, check_preferences, preference_accuracy
from .unlabelled import UnlabelledSegments

__all__ = ["EnsembleTrainer", "TrainResult", "RewardModelDiverged"]

logger = logging.getLogger(__name__)


class RewardModelDiverged(ValueError):
    """The ensemble's loss or parameters became NaN or inf during an update.

    :meth:`EnsembleTrainer.train` restores the ensemble and its optimizer to their state
    before the update, then raises this: the preference graph and the last checkpoint stay
    good, and the round can be retried with other settings.
    """


#: a per-step reward this close to the tanh output's bound (1) counts as saturated
SATURATED = 0.999
#: the share of saturated per-step rewards above which an update is reported as saturated
SATURATION_WARNING = 0.5


@dataclass
class TrainResult:
    steps: int
    epochs: int
    loss: float
    accuracy: float  # mean over members of the last epoch's train accuracy
    stopped_early: bool
    saturation: float = 0.0  # share of the trained-on steps whose per-member reward sits at the tanh bound
    confident_share: float = float("nan")  # share of the unlabelled pairs pseudo-labelled (semi_supervised)
    pretrain_steps: int = 0  # the representation's steps before this update


class EnsembleTrainer:
    """Fits every member of a :class:`RewardEnsemble` to a preference batch.

    Each call of :meth:`train` (one ensemble update) takes ``max_steps`` gradient steps,
    whatever the labels are: a rule that does not depend on the label mix, so every method's
    model is trained to the same standard (the thesis: 200 steps per update). The ensemble
    is warm-started: each update continues from the last one's weights and Adam state.
    PEBBLE's rule, stop after the epoch whose train accuracy exceeds ``target_accuracy``
    (0.97), stays available for parity runs; it fires after one or two steps once easy
    pseudo- and closure labels dominate the set, so it trains a graph method far less than
    a method of free pairs.

    Each member walks its own shuffle of the edges (or, with ``bootstrap=True``, its own
    resample with replacement), ``batch_size`` edges per step (all of them when there are
    fewer). A step forwards each distinct *step row* of the member's batch once: segments
    of a graph are reused by many edges, and windows cut from one episode share most of
    their steps, so the rows forwarded (``[K, U, D]``, U distinct (observation, action)
    rows) are far fewer than 2 x batch x H. Per-segment returns are then sums of those rows.

    Args:
        ensemble (RewardEnsemble): the model to train.
        lr (float): Adam learning rate (PEBBLE: 3e-4).
        batch_size (int): edges per member per step.
        max_steps (int): gradient steps per :meth:`train` call (exactly this many unless
            ``target_accuracy`` stops it earlier).
        target_accuracy (float | None): PEBBLE's early stop on train accuracy; ``None``
            (default) trains exactly ``max_steps`` steps.
        bootstrap (bool): per-member resampling with replacement instead of shuffles.
        weight_decay (float): Adam weight decay.
        distinct_rows (bool): forward each distinct step row once (exact; ``False`` forwards
            every step of every segment, for comparison: ``benchmarks/bench_reward_update.py``).
        seed (int | None): seed of the shuffles.
        semi_supervised (ConfidentPairLabels | None): SURF's term on random pairs of the unlabelled
            segments (:meth:`add_unlabelled`), added to every step's loss.
        augmentation (TemporalCrop | None): every pair's two segments, labelled and unlabelled, are
            scored on random windows (SURF's temporal cropping).
        representation (SelfFutureConsistency | None): pretrains the ensemble's encoders on the
            unlabelled segments' transitions before each update (REED); its ensemble must be the one it
            made (``representation.make_ensemble``).
        unlabelled_capacity (int): unlabelled segments kept at most (the newest).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from pref_torchrl.reward import RewardEnsemble, EnsembleTrainer
        >>> _ = torch.manual_seed(0)  # the data's draw (unseeded, the accuracy depended on the tests run before)
        >>> obs = torch.randn(20, 5, 2)
        >>> segs = TensorDict({"observation": obs, "action": torch.zeros(20, 5, 1),
        ...                    "segment_id": torch.arange(20)[:, None].expand(20, 5)}, [20, 5])
        >>> true = obs[..., 0].sum(-1)
        >>> i, j = torch.randint(0, 20, (2, 200))
        >>> keep = i != j
        >>> prefs = TensorDict({"seg_0": i[keep], "seg_1": j[keep],
        ...                     "label": (true[j[keep]] > true[i[keep]]).float()}, [int(keep.sum())])
        >>> ens = RewardEnsemble(2, 1, num_members=3, num_cells=[32], seed=0)
        >>> result = EnsembleTrainer(ens, lr=1e-2, max_steps=300, seed=0).train(prefs, segs)
        >>> result.steps, result.accuracy > 0.9
        (300, True)
    """

    def __init__(
        self,
        ensemble: RewardEnsemble,
        *,
        lr: float = 3e-4,
        batch_size: int = 128,
        max_steps: int = 200,
        target_accuracy: float | None = None,
        bootstrap: bool = False,
        weight_decay: float = 0.0,
        distinct_rows: bool = True,
        seed: int | None = None,
        semi_supervised=None,
        augmentation=None,
        representation=None,
        unlabelled_capacity: int = 10_000,
    ) -> None:
        if not lr > 0:
            raise ValueError(f"lr must be > 0, got {lr}")
        if batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        if max_steps < 1:
            raise ValueError(f"max_steps must be >= 1, got {max_steps}")
        if target_accuracy is not None and not 0.0 < target_accuracy <= 1.0:
            raise ValueError(f"target_accuracy must be in (0, 1] or None, got {target_accuracy}")
        self.ensemble = ensemble
        self.batch_size = int(batch_size)
        self.max_steps = int(max_steps)
        self.target_accuracy = target_accuracy
        self.bootstrap = bool(bootstrap)
        self.distinct_rows = bool(distinct_rows)
        self.optimizer = torch.optim.Adam(ensemble.member_parameters(), lr=lr, weight_decay=weight_decay)
        self.generator = torch.Generator()
        self.generator.manual_seed(0 if seed is None else int(seed))
        self.total_steps = 0
        self.rows_forwarded = 0  # step rows forwarded by all members, over all calls (cost accounting)
        self.saturated_updates = 0  # updates after which most per-step rewards sat at the tanh bound
        self.semi_supervised, self.augmentation, self.representation = semi_supervised, augmentation, representation
        self.unlabelled = (UnlabelledSegments(unlabelled_capacity, keys=ensemble.in_keys)
                           if semi_supervised is not None or representation is not None else None)

    @property
    def wants_unlabelled(self) -> bool:
        """Whether a part learns from unlabelled segments (give them with :meth:`add_unlabelled`)."""
        return self.unlabelled is not None

    def add_unlabelled(self, segments: TensorDictBase) -> None:
        """Adds segments ``[N, H]`` (with ``segment_id``) nobody labelled; a no-op without a part that reads them."""
        if self.unlabelled is not None:
            self.unlabelled.add(segments)

    # ------------------------------------------------------------------ helpers
    @staticmethod
    def _rows_of(ids: torch.Tensor, segment_ids: torch.Tensor) -> torch.Tensor:
        order = torch.argsort(segment_ids)
        sorted_ids = segment_ids[order]
        pos = torch.searchsorted(sorted_ids, ids).clamp_max(len(sorted_ids) - 1)
        found = sorted_ids[pos] == ids
        if not found.all():
            raise KeyError(f"preferences name segment ids that are not in segments: {ids[~found][:10].tolist()}")
        return order[pos]

    def _epoch_order(self, n: int) -> torch.Tensor:
        k = self.ensemble.num_members
        if self.bootstrap:
            return torch.randint(0, n, (k, n), generator=self.generator)
        return torch.argsort(torch.rand(k, n, generator=self.generator), dim=1)

    def _distinct_rows(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``features [S, H, D]`` -> (distinct rows ``[R, D]``, row index of every step ``[S, H]``).

        Exact: two steps share a row only when their (observation, action) features are equal.
        """
        s, h, d = features.shape
        if not self.distinct_rows:
            return features.reshape(s * h, d), torch.arange(s * h).view(s, h)
        rows, index = torch.unique(features.reshape(s * h, d), dim=0, return_inverse=True)
        return rows, index.view(s, h)

    def _member_returns(self, rows: torch.Tensor, row_index: torch.Tensor, segs: torch.Tensor,
                        masks: torch.Tensor | None = None) -> torch.Tensor:
        """Segment returns ``[K, 2b]`` for per-member segment indices ``segs [K, 2b]`` (with ``masks
        [K, 2b, H]``: the per-step rewards of each occurrence as the masks weigh them, e.g. windows).

        Every member's distinct step rows are gathered once into a padded ``[K, U, D]``
        tensor (rows are offset by member, so one ``torch.unique`` serves all members), the
        ensemble scores them in one vectorized pass, and each segment's return is the sum
        over its H steps of its rows' rewards.
        """
        k = segs.shape[0]
        n_seg, h = row_index.shape
        n_rows = rows.shape[0]
        member_off = torch.arange(k).unsqueeze(1)
        useg, seg_inverse = torch.unique(segs + n_seg * member_off, return_inverse=True)  # (member, segment)
        seg_member, seg = useg // n_seg, useg % n_seg
        step_keys = row_index[seg] + n_rows * seg_member.unsqueeze(1)  # [Us, H] (member, row)
        urow, row_inverse = torch.unique(step_keys.reshape(-1), return_inverse=True)
        row_member = urow // n_rows
        counts = torch.bincount(row_member, minlength=k)
        starts = torch.cumsum(counts, 0) - counts
        slot = torch.arange(len(urow)) - starts[row_member]
        gather = torch.zeros(k, int(counts.max()), dtype=torch.long)
        gather[row_member, slot] = urow % n_rows
        self.rows_forwarded += int(counts.sum())
        rewards = self.ensemble.member_rewards_from_features(rows[gather], per_member=True)  # [K, U]
        step_slot = slot[row_inverse].view(-1, h)  # [Us, H]
        step_rewards = rewards[seg_member.unsqueeze(1).expand(-1, h), step_slot]  # [Us, H]
        if masks is not None:
            return (step_rewards[seg_inverse] * masks).sum(-1)
        return step_rewards.sum(-1)[seg_inverse]

    # ------------------------------------------------------------------ train
    def train(self, preferences: TensorDictBase, segments: TensorDictBase) -> TrainResult:
        """Trains on ``preferences [B]`` whose ``seg_0``/``seg_1`` ids index ``segments [N, H]``.

        Raises:
            ValueError: on an empty or malformed preference batch (see
                :func:`~pref_torchrl.reward.loss.check_preferences`).
            RewardModelDiverged: the loss or the parameters became NaN or inf; the ensemble
                and the optimizer are restored to their state before this call.
        """
        if preferences.batch_size[0] == 0:
            raise ValueError("cannot train the reward ensemble on an empty preference batch")
        check_preferences(preferences)
        ids = segment_ids_of(segments)
        seg_0 = self._rows_of(preferences.get("seg_0").long(), ids)
        seg_1 = self._rows_of(preferences.get("seg_1").long(), ids)
        # only the segments the labels name are featurised (a graph's store holds more)
        used, inverse = torch.unique(torch.cat([seg_0, seg_1]), return_inverse=True)
        scored = segments[used]
        n_unlabelled = len(self.unlabelled) if self.semi_supervised is not None else 0
        if n_unlabelled >= 2:  # SURF's unlabelled pairs index the rows after the labelled segments
            keys = list(self.ensemble.in_keys)
            scored = torch.cat([scored.select(*keys), self.unlabelled.data.select(*keys)], 0)
        features = self.ensemble.features_of(scored)  # [S, H, D], computed once per call
        if not torch.isfinite(features).all():
            raise ValueError("segments hold NaN or inf in the observation or action entries")
        rows, row_index = self._distinct_rows(features)
        rows_0, rows_1 = inverse[: seg_0.numel()], inverse[seg_0.numel():]
        label = preferences.get("label").float()
        weight = preferences.get("weight").float() if "weight" in preferences.keys() else torch.ones_like(label)

        # the state to go back to if this update diverges (a few MB at most; cheap next to training)
        # (REED's pretraining optimizer and generator too: the pretraining below moves them first)
        before = ({k: v.clone() for k, v in self.ensemble.state_dict().items()},
                  copy.deepcopy(self.optimizer.state_dict()), self.generator.get_state(), self.total_steps,
                  None if self.representation is None else copy.deepcopy(self.representation.state_dict()))
        pretrain_steps = 0
        if self.representation is not None:  # REED: the encoders learn the dynamics first
            source = self.unlabelled.data if len(self.unlabelled) else segments[used]
            pretrain_steps = self.representation.update(self.ensemble, source)["steps"]
        n = label.shape[0]
        horizon = features.shape[1]
        confident = confident_seen = 0.0
        b = min(self.batch_size, n)
        steps = epochs = 0
        stopped_early = False
        loss_value, accuracy = float("nan"), 0.0
        self.ensemble.train()
        while steps < self.max_steps:
            order = self._epoch_order(n)
            correct = torch.zeros(self.ensemble.num_members)
            seen = torch.zeros(self.ensemble.num_members)
            epoch_loss, epoch_steps = 0.0, 0
            for start in range(0, n, b):
                idx = order[:, start : start + b]  # [K, b]
                masks = None
                if self.augmentation is not None:
                    masks = torch.cat(self.augmentation(idx.shape[0], idx.shape[1], horizon, self.generator), dim=1)
                r = self._member_returns(rows, row_index, torch.cat([rows_0[idx], rows_1[idx]], dim=1), masks)
                r0, r1 = r[:, : idx.shape[1]], r[:, idx.shape[1] :]
                loss = bradley_terry_loss(r0, r1, label[idx], weight[idx])
                if n_unlabelled >= 2:
                    term, sure = self._unlabelled_term(rows, row_index, used.numel(), n_unlabelled, idx.shape,
                                                       horizon)
                    loss = loss + term
                    confident += sure
                    confident_seen += 1
                if not torch.isfinite(loss):
                    self._restore(before)
                    raise RewardModelDiverged(
                        f"reward ensemble loss diverged (loss={loss.item()}) at step {steps} of this update "
                        f"({n} preferences); the ensemble was restored to its state before the update. "
                        "Lower reward_model.lr or check the segments"
                    )
                self.optimizer.zero_grad(set_to_none=True)
                loss.backward()
                self.optimizer.step()
                with torch.no_grad():
                    strict = (label[idx] != 0.5).float()
                    correct += preference_accuracy(r0, r1, label[idx]) * strict.sum(-1)
                    seen += strict.sum(-1)
                epoch_loss += loss.item()
                epoch_steps += 1
                steps += 1
                self.total_steps += 1
                if steps >= self.max_steps:
                    break
            epochs += 1
            loss_value = epoch_loss / epoch_steps
            accuracy = float((correct / seen.clamp_min(1)).mean())
            if self.target_accuracy is not None and accuracy > self.target_accuracy:
                stopped_early = True
                break
        self.ensemble.eval()
        if not all(torch.isfinite(p).all() for p in self.ensemble.parameters()):
            self._restore(before)
            raise RewardModelDiverged(f"reward ensemble parameters became NaN or inf after {steps} steps; the "
                                      "ensemble was restored to its state before the update. Lower reward_model.lr")
        saturation = self._saturation(rows)
        logger.debug("ensemble trained: %d steps, %d epochs, acc %.3f, saturation %.2f", steps, epochs, accuracy,
                     saturation)
        return TrainResult(steps=steps, epochs=epochs, loss=loss_value, accuracy=accuracy, stopped_early=stopped_early,
                           saturation=saturation, pretrain_steps=pretrain_steps,
                           confident_share=confident / confident_seen if confident_seen else float("nan"))

    def _unlabelled_term(self, rows, row_index, offset: int, n_unlabelled: int, shape, horizon: int):
        """SURF's loss on ``ratio x b`` random unlabelled pairs per member, and the share it pseudo-labelled.

        The pseudo-labels come from each member's returns of the whole segments; the loss is on the
        cropped windows when there is an augmentation (as SURF: labels from the clean view, loss on the
        augmented one)."""
        k, b = shape
        u = self.semi_supervised.ratio * b
        i = torch.randint(0, n_unlabelled, (k, u), generator=self.generator)
        j = (i + torch.randint(1, n_unlabelled, (k, u), generator=self.generator)) % n_unlabelled
        segs = torch.cat([i, j], dim=1) + offset
        if self.augmentation is None:
            clean = view = self._member_returns(rows, row_index, segs)
        else:  # both views in one pass: the rows forwarded are the distinct ones either way
            crop = torch.cat(self.augmentation(k, u, horizon, self.generator), dim=1)
            both = self._member_returns(rows, row_index, torch.cat([segs, segs], dim=1),
                                        torch.cat([torch.ones_like(crop), crop], dim=1))
            clean, view = both[:, : 2 * u], both[:, 2 * u:]
        label, sure = self.semi_supervised.pseudo_labels(clean[:, :u], clean[:, u:])
        term = self.semi_supervised.loss(view[:, :u], view[:, u:], label, sure)
        return term, float(sure.float().mean())

    def _saturation(self, rows: torch.Tensor) -> float:
        """The share of per-member, per-step rewards of the trained-on steps at the tanh bound; warns when most are.

        A member whose outputs all sit at +-1 scores every segment of a length alike: its rankings are
        ties, and rho against the true returns says nothing (a too large learning rate does this), which
        would otherwise pass unnoticed.
        """
        with torch.no_grad():
            rewards = self.ensemble.member_rewards_from_features(rows)  # [K, R], one pass
        saturation = float((rewards.abs() > SATURATED).float().mean())
        if saturation > SATURATION_WARNING:
            self.saturated_updates += 1
            if self.saturated_updates == 1:  # once per trainer: every later update says the same
                lr = self.optimizer.param_groups[0]["lr"]
                logger.warning("the reward ensemble is saturated: %.0f%% of its per-step rewards sit at the tanh "
                               "output's bound (|r| > %g) after this update, so segments score alike and its "
                               "rankings (rho) say little. Its learning rate %g is likely too large "
                               "(reward_model.lr; defaults: 0.0003 for training, 0.001 for the benchmark)",
                               100 * saturation, SATURATED, lr)
        return saturation

    def _restore(self, before) -> None:
        weights, optimizer, generator, total_steps, representation = before
        self.ensemble.load_state_dict(weights)
        self.optimizer.load_state_dict(optimizer)
        self.generator.set_state(generator)
        self.total_steps = total_steps
        if representation is not None:
            self.representation.load_state_dict(representation)
        self.ensemble.eval()

    def state_dict(self) -> dict:
        state = {"optimizer": self.optimizer.state_dict(), "generator": self.generator.get_state(),
                 "total_steps": self.total_steps}
        if self.representation is not None:
            state["representation"] = self.representation.state_dict()
        if self.unlabelled is not None and len(self.unlabelled):
            # the segments SURF / REED learn from: a resumed run's next update sees what it would have
            # (online: the sessions' draws so far, at most unlabelled_capacity segments)
            state["unlabelled"] = self.unlabelled.data
        return state

    def load_state_dict(self, state: dict) -> None:
        self.optimizer.load_state_dict(state["optimizer"])
        self.generator.set_state(state["generator"])
        self.total_steps = state["total_steps"]
        if self.representation is not None and "representation" in state:
            self.representation.load_state_dict(state["representation"])
        if self.unlabelled is not None and state.get("unlabelled") is not None:
            self.unlabelled.data = state["unlabelled"]
