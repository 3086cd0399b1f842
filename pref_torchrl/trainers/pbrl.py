"""The three-phase PbRL trainer: PEBBLE warm-up, the hybrid active loop, SAC with relabeling.

A readable sota-style loop rather than ``torchrl.trainers.Trainer`` with hooks: the phases
and the query sessions happen at points a reader should see in order, and resuming needs
every RNG and counter in one place. Built from TorchRL parts: ``Collector``,
``TensorDictReplayBuffer``, ``SACLoss`` / ``DiscreteSACLoss``, ``SoftUpdate``, ``group_optimizers``,
torchrl loggers; and ours: ``PreferenceReward`` / ``StateEntropyReward``, the replay buffer's
transforms, ``StepIds`` (the collector's postproc), ``PreferenceCollector`` and its
query-and-update step ``query_and_update``, and the ``GroundTruthEvaluator`` of its pseudo-labels.

Phase 1: ``random_steps`` random actions, then SAC on the kNN state-entropy reward until
``random_steps + warmup_steps``; then the critic is reset. Phase 2/3: every ``query_every``
frames a query session (``queries_per_session`` teacher queries through the configured
acquisition) until the budget is spent, an ensemble update after each session, and SAC on
``("next", "pref_reward")`` in between: ``relabel=eager`` labels each batch as it is stored and
relabels the whole buffer after each session, ``relabel=lazy`` labels each sample as it is drawn.

The online bounds are methods too (``method.agent_reward``): ``true_reward`` trains SAC on the
env's own ``("next", "reward")`` after the same warm-up, ``no_feedback`` on the frozen, untrained
ensemble; neither asks a query. QPA's two options: ``feedback.recent_episodes`` draws the
candidates from the last N episodes only, and ``agent.recent_share`` draws that share of each SAC
batch from them while query budget is left (:func:`sample_sac_batch`).
"""
from __future__ import annotations

import contextlib
import json
import logging
import math
import random
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase, is_tensor_collection
from tensordict.nn.utils import _set_dispatch_td_nn_modules
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, RandomSampler, TensorDictReplayBuffer, TensorStorage
from torchrl.envs.utils import ExplorationType, set_exploration_type

from ..collectors import STEP_ID_KEY, BufferSegmentSampler, PreferenceCollector, StepIds, query_and_update
from ..config import (
    MODEL_PARTS,
    Method,
    TrainConfig,
    build_method,
    build_model_parts,
    make_graph,
    make_teacher,
    parse_config,
)
from ..envs import env_dims, make_env, make_parallel_env
from ..envs.plain_loop import rollout_of
from ..graph import check_finite
from ..metrics import spearman_rho, strict_json
from ..metrics.ground_truth import GroundTruthEvaluator
from ..pools.splits import true_returns
from ..reward import EnsembleTrainer, RewardEnsemble
from ..reward import make_reward_model as build_reward_model
from ..teachers import LoggedTeacher, PreferenceLog
from ..transforms import PreferenceReward, StateEntropyReward
from .agent import AgentConfig, make_agent, make_loss, make_optimizers, make_qvalue
from .checkpoint import load_checkpoint, save_checkpoint
from .heldout import make_heldout_segments
from .plain_sac import PlainActor, PlainSACLoss, foreach_soft_update
from .run_lock import RunDirLock

__all__ = ["SAC_REWARD_KEYS", "evaluate_policy", "recent_indices", "sample_sac_batch", "train"]

#: the reward SAC reads after the warm-up, by the method's ``agent_reward`` (``("next", key)``)
SAC_REWARD_KEYS = {"learned": "pref_reward", "untrained": "pref_reward", "env": "reward"}

logger = logging.getLogger(__name__)


def resolve_device(name: str) -> torch.device:
    """``auto``, ``cpu``, ``cuda`` or ``cuda:N`` as a device this machine has, or an error naming ``device``."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name.startswith("cuda"):
        if not torch.cuda.is_available():
            raise ValueError(f"device={name!r} is not allowed: this machine has no CUDA device "
                             "(torch.cuda.is_available() is False); use device=cpu or device=auto")
        index = torch.device(name).index
        if index is not None and index >= torch.cuda.device_count():
            raise ValueError(f"device={name!r} is not allowed: this machine has {torch.cuda.device_count()} "
                             f"CUDA device(s), cuda:0..cuda:{torch.cuda.device_count() - 1}")
    return torch.device(name)


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def _rng_state() -> dict:
    state = {"python": random.getstate(), "numpy": np.random.get_state(), "torch": torch.get_rng_state()}
    if torch.cuda.is_available():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def _set_rng_state(state: dict) -> None:
    random.setstate(state["python"])
    np.random.set_state(state["numpy"])
    torch.set_rng_state(state["torch"])
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


def _sac_update(loss, optimizer, target, batch) -> dict[str, float]:
    """One SAC step on ``batch``: ``loss`` (TorchRL's module or :class:`PlainSACLoss`), ``optimizer``
    (``make_optimizers``'s grouped Adam), ``target`` (TorchRL's ``SoftUpdate``, stepped as one foreach lerp)."""
    out = loss(batch)
    total = out["loss_actor"] + out["loss_qvalue"] + out["loss_alpha"]
    optimizer.zero_grad(set_to_none=True)
    total.backward()
    optimizer.step()
    foreach_soft_update(target)
    return {"loss_actor": out["loss_actor"].item(), "loss_qvalue": out["loss_qvalue"].item(),
            "alpha": out["alpha"].item()}


def recent_indices(frames: int, window: int, capacity: int) -> torch.Tensor:
    """Storage positions of the last ``min(window, frames, capacity)`` frames written.

    The trainer writes every frame once, in order, through the buffer's round-robin writer, so
    frame ``f`` sits at position ``f % capacity`` (what lets a recent window be found without
    scanning the storage).

    Examples:
        >>> from pref_torchrl.trainers.pbrl import recent_indices
        >>> recent_indices(frames=12, window=4, capacity=10).tolist()
        [8, 9, 0, 1]
    """
    n = min(window, frames, capacity)
    return torch.arange(frames - n, frames) % capacity


def sample_sac_batch(rb: TensorDictReplayBuffer, batch_size: int, recent_share: float = 0.0,
                     recent: torch.Tensor | None = None) -> TensorDictBase:
    """One SAC batch: uniform over ``rb``, or QPA's hybrid experience replay.

    With ``recent_share > 0`` and ``recent`` (storage positions, :func:`recent_indices`),
    ``round(recent_share * batch_size)`` samples are drawn uniformly (with replacement) from
    ``recent`` and the rest uniformly from the whole buffer, the recent ones last; the batch
    passes through the buffer's transforms (``rb[index]`` applies them as ``rb.sample`` does).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
        >>> from pref_torchrl.trainers.pbrl import sample_sac_batch
        >>> rb = TensorDictReplayBuffer(storage=LazyTensorStorage(100), batch_size=8)
        >>> _ = rb.extend(TensorDict({"x": torch.arange(100)}, [100]))
        >>> batch = sample_sac_batch(rb, 8, recent_share=0.5, recent=torch.arange(90, 100))
        >>> batch.batch_size, bool((batch["x"][4:] >= 90).all())
        (torch.Size([8]), True)
    """
    if recent_share <= 0 or recent is None or not len(recent):
        if type(rb.sampler) is not RandomSampler or not isinstance(rb.storage, TensorStorage) or \
                rb.storage.ndim != 1:
            return rb.sample(batch_size)
        index = rb.storage._rand_given_ndim(batch_size)  # RandomSampler's draw, from the storage's generator
    else:
        k = int(round(recent_share * batch_size))
        # with replacement, as torchrl's RandomSampler draws the uniform batches
        index = torch.cat([torch.randint(len(rb), (batch_size - k,)), recent[torch.randint(len(recent), (k,))]])
    return _rows(rb, index)


def _rows(rb: TensorDictReplayBuffer, index: torch.Tensor) -> TensorDictBase:
    """``rb.sample``'s batch for the storage positions ``index`` (each < ``len(rb)``): the rows, their
    ``"index"``, then the buffer's transforms. Written out because the buffer's locks, info dict and storage
    view cost more than the rows themselves: 0.6-0.8 ms against 0.11 ms for a 256-row batch of the trainer's
    entries here (TensorDict's own indexing: 0.18 ms)."""
    storage = rb.storage._storage if isinstance(rb.storage, TensorStorage) else None
    rows = _gathered(storage, index) if is_tensor_collection(storage) else None
    if rows is None:
        return rb[index]
    rows["index"] = index
    data = TensorDict(rows, batch_size=index.shape, device=storage.device)
    if rb.transform is not None and len(rb.transform):
        with data.unlock_(), _set_dispatch_td_nn_modules(True):  # as rb.sample calls them
            data = rb.transform(data)
    return data


def _gathered(td: TensorDictBase, index: torch.Tensor) -> dict | None:
    """The rows ``index`` of every entry of ``td`` as nested dicts of tensors; None if an entry is not a tensor
    (then TensorDict's own indexing is the one that knows it)."""
    rows = {}
    for key, value in td.items():
        if isinstance(value, torch.Tensor):
            rows[key] = value[index]
        elif is_tensor_collection(value) and type(value) is TensorDict:
            rows[key] = _gathered(value, index)
            if rows[key] is None:
                return None
        else:
            return None
    return rows


def _compiler(enabled: bool, update: str = "torchrl", critics: str = "batched"):
    """``loss -> what SAC's update calls``: the TorchRL module itself (``agent.update=torchrl``) or its
    :class:`PlainSACLoss` (``plain``, its critics as ``critics`` says), or (``agent.compile``) the
    ``torch.compile`` of either, made once per loss module (they share its parameters)."""
    if not enabled and update == "torchrl":
        return lambda loss: loss
    made: dict[int, Any] = {}

    def compiled(loss):
        if id(loss) not in made:
            made.clear()  # the warm-up's loss is gone once the critic is reset
            forward = PlainSACLoss(loss, critics) if update == "plain" else loss
            # (a PlainSACLoss is not a module: its __call__ is what dynamo traces)
            made[id(loss)] = (torch.compile(forward if update == "torchrl" else forward.__call__) if enabled
                              else forward)
        return made[id(loss)]

    return compiled


def _end_warmup(rb: TensorDictReplayBuffer, entropy_reward: StateEntropyReward) -> None:
    """Phase 1 is over: the buffer's samples stop carrying (and paying for) the kNN entropy reward."""
    for index, transform in enumerate(rb.transform):
        if transform is entropy_reward:
            rb.transform.pop(index)
            return


#: entries of every collected batch that must be finite (the frame index is named on failure)
_CHECKED_KEYS = ("observation", "action", ("next", "observation"), ("next", "reward"))


def train(cfg: Any) -> dict:
    """Runs one PbRL training job; returns its summary (also written to ``summary.json``).

    The run holds ``<run_dir>/run.lock`` while it runs: a second run started in the same
    directory stops at once with :class:`~pref_torchrl.trainers.run_lock.RunDirLocked`
    naming the holder's pid.
    """
    c: TrainConfig = parse_config(cfg)  # every setting checked before anything is built
    device = resolve_device(c.device)
    # cleanup: what must end with the run however it ends (the labeler's web server and its log lock)
    with RunDirLock(c.run_dir), contextlib.ExitStack() as cleanup:
        return _train(c, device, cleanup)


@dataclass
class _Run:
    """What one training run builds, built in this order (the RNG draws follow it), and what the loop changes:
    the critic's ``loss``, ``target`` and ``optimizer`` are built anew at the end of the warm-up."""

    env: Any
    eval_env: Any
    dims: dict
    agent_cfg: AgentConfig
    actor: Any
    loss: Any
    target: Any
    optimizer: Any
    compiled: Any
    ensemble: RewardEnsemble
    reward_trainer: EnsembleTrainer
    teacher: LoggedTeacher
    prefs: PreferenceCollector
    truth: GroundTruthEvaluator
    step_ids: StepIds
    pref_reward: PreferenceReward
    rb: TensorDictReplayBuffer
    entropy_reward: StateEntropyReward
    segments: BufferSegmentSampler
    recent_frames: int
    heldout: TensorDictBase
    heldout_true: torch.Tensor
    metrics_logger: Any
    sac_reward_key: str  # the reward SAC reads after the warm-up (SAC_REWARD_KEYS)
    device: torch.device

    @property
    def policy(self):
        """What the collector and the evaluation call: the actor, or (``agent.update=plain``) its
        :class:`PlainActor` (the same actions from the same draws, without the TensorDict plumbing)."""
        if self.agent_cfg.update == "torchrl":
            return self.actor
        if getattr(self, "_plain_actor", None) is None:
            self._plain_actor = PlainActor(self.actor)
        return self._plain_actor

    def reset_critic(self) -> None:
        """PEBBLE: a fresh critic (and its optimizer) on the reward SAC reads after the warm-up."""
        qvalue = make_qvalue(self.agent_cfg, self.dims, self.device)
        self.loss, self.target = make_loss(self.agent_cfg, self.actor, qvalue, self.dims,
                                           reward_key=self.sac_reward_key)
        self.optimizer = make_optimizers(self.agent_cfg, self.loss)


def make_sac(c: TrainConfig, device: torch.device) -> tuple:
    """The envs (training, batched over ``num_envs``; evaluation), their dims, and SAC: actor, loss, target,
    optimizer, and the loss's forward (``agent.compile``: through torch.compile, built once per loss module; the
    checkpoint keeps the plain module's state, as an OptimizedModule renames its keys)."""
    env = make_parallel_env(c.env, c.num_envs, seed=c.seed, device=device)  # one env, or [num_envs] batches
    eval_env = make_env(c.env, seed=c.seed + 10_000, device=device)
    dims = env_dims(env)
    agent_cfg = AgentConfig(**c.agent)
    actor = make_agent(agent_cfg, env.action_spec_unbatched, dims, device=device)
    loss, target = make_loss(agent_cfg, actor, make_qvalue(agent_cfg, dims, device), dims,
                             reward_key="intrinsic_reward")
    if agent_cfg.update == "plain":  # refused here, before any frame, if the networks are not what it computes
        PlainSACLoss(loss, agent_cfg.critics), PlainActor(actor)
    return env, eval_env, dims, agent_cfg, actor, loss, target, make_optimizers(agent_cfg, loss), \
        _compiler(agent_cfg.compile, agent_cfg.update, agent_cfg.critics)


def make_reward_model(c: TrainConfig, dims: dict, device: torch.device,
                      parts: dict | None = None) -> tuple[RewardEnsemble, EnsembleTrainer]:
    """The reward ensemble and its trainer (``reward_model.*``); ``parts``: the method's model parts
    (:data:`~pref_torchrl.config.MODEL_PARTS` of a built method; none: built from ``c.method``)."""
    ensemble_args = {"observation_dim": dims["observation_dim"], "action_dim": dims["action_dim"],
                     "num_members": c.method["num_members"], "num_cells": c.reward_model["num_cells"],
                     "num_actions": dims["num_actions"]}
    trainer_args = {k: v for k, v in c.reward_model.items() if k != "num_cells"}
    # a method's model parts (SURF's pseudo-labels, REED's encoder) learn from the segments each session draws
    return build_reward_model(ensemble_args, trainer_args, seed=c.seed, device=device,
                              segment_length=c.feedback["segment_length"],
                              **(parts if parts is not None else build_model_parts(c.method, c.seed)))


def make_feedback(c: TrainConfig, ensemble: RewardEnsemble, cleanup: contextlib.ExitStack,
                  method: Method | None = None) -> tuple:
    """The teacher behind its log, the preference collector (method, graph, ensemble) and the ground-truth check
    of its pseudo-labels. Every answer reaches preferences.jsonl before it is used, and a resume replays the ones
    after the checkpoint (``teacher=human``: the web labeler writes each answer there before the browser hears
    "saved"); a log written under other settings is set aside, not replayed (the same check as the checkpoint's).
    ``method``: the run's built method (none: built from ``c.method``)."""
    method = method if method is not None else build_method(c.method, c.seed)
    log_path = Path(c.run_dir) / "preferences.jsonl"
    answerer = make_teacher(c.teacher, seed=c.seed, log_path=log_path, env_name=c.env["name"],
                            budget=c.feedback["budget"], task=c.env.get("task"))
    if hasattr(answerer, "close"):  # teacher=human: the labeler's web server
        cleanup.callback(answerer.close)
    teacher = LoggedTeacher(answerer, log_path, resume=c.resume, settings=c.fingerprint())
    prefs = PreferenceCollector(method, ensemble, teacher, graph=make_graph(c.graph),
                                min_labels_for_auto=c.feedback["min_labels_for_auto"],
                                calibration=c.feedback["calibration"],
                                reask_contradictions=c.graph["reask_contradictions"])
    if hasattr(answerer, "attach"):  # the labeler page shows the augmentation counters
        answerer.attach(prefs.counts)
    truth = GroundTruthEvaluator(prefs.graph)  # auto-label precision (evaluation: reads the true reward)
    truth.watch(prefs)
    return teacher, prefs, truth


def make_replay_buffer(c: TrainConfig, agent_cfg: AgentConfig, ensemble: RewardEnsemble,
                       device: torch.device) -> tuple:
    """The replay buffer with the rewards as its transforms, and the sampler of query candidates from it.

    relabel=eager: extend labels each batch with the current ensemble and relabel(rb) rewrites the storage
    after each ensemble update; relabel=lazy: each sample is labelled at sample time. During the warm-up
    (Phase 1) samples also carry the kNN state entropy of the buffer's own storage; that transform leaves
    the buffer at the critic reset (_end_warmup). QPA's policy-aligned queries: candidates (and the hybrid
    replay's share) from the last ``feedback.recent_episodes`` episodes.
    """
    pref_reward = PreferenceReward(ensemble, mode=c.relabel)
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(c.buffer_size, device=device),
                                batch_size=agent_cfg.batch_size, transform=pref_reward)
    entropy_reward = StateEntropyReward(k=c.entropy["k"], reference="storage", reference_buffer=rb,
                                        reference_size=c.entropy["reference_size"], update_stats=True)
    rb.append_transform(entropy_reward)
    recent_frames = (c.feedback["recent_episodes"] or 0) * c.episode_length
    segments = BufferSegmentSampler(rb.storage, segment_length=c.feedback["segment_length"],
                                    num_segments=c.feedback["num_candidates"], recent_frames=recent_frames or None)
    return pref_reward, rb, entropy_reward, segments, recent_frames


def make_heldout(c: TrainConfig, eval_env) -> tuple[TensorDictBase, torch.Tensor]:
    """The held-out segments rho is measured on, and their true returns."""
    heldout = make_heldout_segments(eval_env, c.env["name"], num_segments=c.eval["heldout_segments"],
                                    segment_length=c.feedback["segment_length"], seed=c.seed + 20_000,
                                    max_steps=c.episode_length, episodes=c.eval["heldout_episodes"])
    if c.eval["heldout_segments"] is not None and heldout.batch_size[0] < c.eval["heldout_segments"]:  # say so
        logger.info("the held-out set holds %d segments (eval.heldout_segments=%d): eval.heldout_episodes=%d "
                    "episodes of up to %d steps give no more; raise eval.heldout_episodes for a larger set",
                    heldout.batch_size[0], c.eval["heldout_segments"], c.eval["heldout_episodes"], c.episode_length)
    return heldout, true_returns(heldout)


def make_run(c: TrainConfig, device: torch.device, cleanup: contextlib.ExitStack) -> _Run:
    """Everything :func:`train` builds, in the order the RNG draws follow."""
    env, eval_env, dims, agent_cfg, actor, loss, target, optimizer, compiled = make_sac(c, device)
    # one build of the method: its model parts go to the reward model (a REED encoder, SURF's pseudo-labels),
    # the same objects then sit in the method the collector runs (its parts draw from their own generators,
    # so building it before the ensemble leaves the global RNG's order as it was)
    method = build_method(c.method, c.seed)
    ensemble, reward_trainer = make_reward_model(c, dims, device, {key: getattr(method, key) for key in MODEL_PARTS})
    teacher, prefs, truth = make_feedback(c, ensemble, cleanup, method)
    step_ids = StepIds()  # the collector's postproc: global frame ids, the segments' ids
    pref_reward, rb, entropy_reward, segments, recent_frames = make_replay_buffer(c, agent_cfg, ensemble, device)
    heldout, heldout_true = make_heldout(c, eval_env)
    from torchrl.record.loggers import get_logger

    metrics_logger = get_logger(c.logger, logger_name=str(Path(c.run_dir)), experiment_name="pbrl") \
        if c.logger else None
    return _Run(env=env, eval_env=eval_env, dims=dims, agent_cfg=agent_cfg, actor=actor, loss=loss, target=target,
                optimizer=optimizer, compiled=compiled, ensemble=ensemble, reward_trainer=reward_trainer,
                teacher=teacher, prefs=prefs, truth=truth, step_ids=step_ids, pref_reward=pref_reward, rb=rb,
                entropy_reward=entropy_reward, segments=segments, recent_frames=recent_frames, heldout=heldout,
                heldout_true=heldout_true, metrics_logger=metrics_logger,
                sac_reward_key=SAC_REWARD_KEYS[c.method.get("agent_reward", "learned")], device=device)


def _restore(run: _Run, ckpt: dict) -> None:
    """A resume: every part as the checkpoint saved it (the phase-2 critic rebuilt first where it was reset)."""
    if ckpt["state"]["critic_reset"]:
        run.reset_critic()
        _end_warmup(run.rb, run.entropy_reward)  # the buffer's transforms as they were saved
    run.loss.load_state_dict(ckpt["loss"])
    run.optimizer.load_state_dict(ckpt["optimizer"])
    run.target.load_state_dict(ckpt["target"])
    run.ensemble.load_state_dict(ckpt["ensemble"])
    run.reward_trainer.load_state_dict(ckpt["reward_trainer"])
    run.prefs.load_state_dict(ckpt["collector"])
    run.truth.load_state_dict(ckpt["ground_truth"])
    run.step_ids.load_state_dict(ckpt["step_ids"])
    run.rb.load_state_dict(ckpt["replay_buffer"])  # storage, sampler, writer and the transforms' statistics


def _checkpoint(c: TrainConfig, run: _Run, state: dict, history: list[dict]) -> dict:
    return {"config": c.fingerprint(), "state": state, "history": history, "rng": _rng_state(),
            "loss": run.loss.state_dict(), "target": run.target.state_dict(), "optimizer": run.optimizer.state_dict(),
            "ensemble": run.ensemble.state_dict(), "reward_trainer": run.reward_trainer.state_dict(),
            "collector": run.prefs.state_dict(), "ground_truth": run.truth.state_dict(),
            "step_ids": run.step_ids.state_dict(), "replay_buffer": run.rb.state_dict()}


def _query_session(c: TrainConfig, run: _Run, state: dict, budget_left: int) -> None:
    """One query session: queries through the method's acquisition, an ensemble update, the relabel."""
    frames = state["frames"]
    if state["episode_returns"]:
        run.teacher.set_return_scale(float(np.mean(state["episode_returns"])), c.feedback["segment_length"],
                                     c.episode_length)
    session = _session_log(run.prefs, query_and_update(
        run.prefs, run.segments.sample, run.reward_trainer,
        max_queries=min(c.feedback["queries_per_session"], budget_left)))
    if c.relabel == "eager":
        run.pref_reward.relabel(run.rb)
    state["last_session"] = frames
    state["sessions"] += 1
    logger.info("query_session %s", json.dumps({"session": state["sessions"], "frames": frames, **session},
                                               default=float))
    if run.metrics_logger is not None:
        for k, v in session.items():
            run.metrics_logger.log_scalar(f"feedback/{k}", v, step=frames)


def _train_step(c: TrainConfig, run: _Run, state: dict, n: int) -> dict:
    """What follows a batch of ``n`` frames after the random steps: SAC on the entropy reward (Phase 1), or the
    critic reset, a query session when one is due, and SAC on the reward (Phases 2 and 3)."""
    frames, update_info = state["frames"], {}
    agent_reward = c.method.get("agent_reward", "learned")  # the bounds: env, untrained (no query is asked)
    num_updates = max(1, int(run.agent_cfg.utd_ratio * n))
    if frames <= c.random_steps + c.warmup_steps:
        # Phase 1: SAC on the kNN state entropy of the buffer (written by entropy_reward at sample time)
        for _ in range(num_updates):
            update_info = _sac_update(run.compiled(run.loss), run.optimizer, run.target,
                                      sample_sac_batch(run.rb, run.agent_cfg.batch_size))
        return update_info
    if not state["critic_reset"]:  # PEBBLE: reset the critic after the warm-up
        run.reset_critic()
        _end_warmup(run.rb, run.entropy_reward)
        state["critic_reset"] = True
    budget_left = c.feedback["budget"] - run.prefs.counters.queries if agent_reward == "learned" else 0
    if budget_left > 0 and frames - state["last_session"] >= c.feedback["query_every"]:
        _query_session(c, run, state, budget_left)
    if run.prefs.ensemble_updates or agent_reward != "learned":
        # QPA's hybrid replay while queries are left: a share of each batch from the recent episodes
        recent = recent_indices(frames, run.recent_frames, c.buffer_size) \
            if run.agent_cfg.recent_share > 0 and budget_left > 0 else None
        for _ in range(num_updates):  # relabel=lazy: pref_reward labels each sample here
            batch = sample_sac_batch(run.rb, run.agent_cfg.batch_size, run.agent_cfg.recent_share, recent)
            update_info = _sac_update(run.compiled(run.loss), run.optimizer, run.target, batch)
    return update_info


def _train(c: TrainConfig, device: torch.device, cleanup: contextlib.ExitStack) -> dict:
    run_dir = Path(c.run_dir)
    ckpt_path = run_dir / "checkpoint.pt"
    if c.resume and not ckpt_path.exists():
        logged = len(PreferenceLog(run_dir / "preferences.jsonl").read())
        if logged:
            logger.warning("resume=true: %s holds no checkpoint.pt; starting from frame 0 and replaying the %d "
                           "answers of its preference log", run_dir, logged)
        else:
            logger.warning("resume=true but %s holds no checkpoint.pt and no preference log: starting a fresh "
                           "run (is run_dir the directory you meant?)", run_dir.resolve())
    # a checkpoint of other settings is refused before anything is built, and above all before the teacher's
    # log is opened: LoggedTeacher sets aside a log of other settings, which would move the answers of the
    # run this resume belongs to out of the way of the right resume
    ckpt = load_checkpoint(ckpt_path, expected_config=c.fingerprint()) if c.resume and ckpt_path.exists() else None
    seed_everything(c.seed)
    start_time = time.perf_counter()
    run = make_run(c, device, cleanup)
    history: list[dict] = []
    state = {"frames": 0, "iteration": 0, "critic_reset": False, "last_session": -math.inf,
             "sessions": 0, "next_checkpoint": c.checkpoint_every_queries, "episode_returns": []}
    if ckpt is not None:
        state, history = ckpt["state"], ckpt["history"]
        _restore(run, ckpt)
        logger.info("resumed from %s at frame %d (%d queries)", ckpt_path, state["frames"], run.prefs.counters.queries)
    # the run's wall time over all its sittings: each checkpoint saves the time so far, a resume adds to it
    prior_wall = state.get("wall_time_s", 0.0)

    def wall_time() -> float:
        return prior_wall + time.perf_counter() - start_time

    remaining = c.total_frames - state["frames"]
    if remaining <= 0:  # a finished run resumed (a sweep's resume=true): nothing runs, its files stay as written
        if (run_dir / "summary.json").exists():  # (strict JSON wrote each non-finite metric as null)
            written = json.loads((run_dir / "summary.json").read_text())
            return {k: float("nan") if v is None else v for k, v in written.items()}
        # (it stopped between its last checkpoint and its summary: the checkpoint holds the run's time)
        return _finish(c, run_dir, run.prefs, run.truth, history, state, state.get("wall_time_s", wall_time()))
    collector = Collector(run.env, run.policy, frames_per_batch=c.frames_per_batch, total_frames=remaining,
                          init_random_frames=max(0, c.random_steps - state["frames"]), reset_at_each_iter=True,
                          device=device, postproc=run.step_ids)
    collector.set_seed(c.seed + state["iteration"])  # each batch starts from a reset seeded by its index
    if ckpt is not None:
        _set_rng_state(ckpt["rng"])

    from tqdm import tqdm

    # progress=true: a bar only if stderr (tqdm's stream) is a terminal (disable=None), none in logs or Slurm .err
    bar = tqdm(total=c.total_frames, initial=state["frames"], disable=None if c.progress else True, desc="frames")
    for batch in collector:
        n = batch.numel()
        batch = batch.reshape(-1)  # [num_envs, T] -> row by row: each env's episodes stay contiguous (and step ids)
        # a NaN that reaches the buffer poisons the entropy reward, the segments and the ensemble: stop here
        check_finite(batch, f"env {c.env['name']} (collected batch)", keys=_CHECKED_KEYS, index_key=STEP_ID_KEY)
        run.rb.extend(batch)  # relabel=eager: labelled here by pref_reward
        state["frames"] += n
        state["iteration"] += 1
        frames = state["frames"]
        done_returns = batch.get(("next", "episode_reward"))[batch.get(("next", "done")).squeeze(-1)]
        state["episode_returns"] = (state["episode_returns"] + done_returns.squeeze(-1).tolist())[-20:]
        bar.update(n)

        update_info: dict = {}
        if frames > c.random_steps:
            update_info = _train_step(c, run, state, n)
            collector.update_policy_weights_()

        if frames % c.eval["every"] < n or frames >= c.total_frames:
            row = _evaluate(c, run.eval_env, run.policy, run.ensemble, run.heldout, run.heldout_true, run.prefs,
                            run.truth, frames, update_info)
            history.append(row)
            if run.metrics_logger is not None:
                for k, v in row.items():
                    if isinstance(v, (int, float)) and math.isfinite(v):
                        run.metrics_logger.log_scalar(f"eval/{k}", v, step=frames)
            bar.set_postfix(ret=f"{row['true_return']:.1f}", rho=f"{row['rho']:.2f}", q=row["queries"])

        collector.set_seed(c.seed + state["iteration"])
        if run.prefs.counters.queries >= state["next_checkpoint"] or frames >= c.total_frames:
            every = c.checkpoint_every_queries
            state["next_checkpoint"] = (run.prefs.counters.queries // every + 1) * every
            state["wall_time_s"] = wall_time()
            save_checkpoint(ckpt_path, _checkpoint(c, run, state, history))
            if c.stop_after_checkpoint is not None and state["sessions"] >= c.stop_after_checkpoint:
                logger.warning("stopping after checkpoint as asked (stop_after_checkpoint=%d)", c.stop_after_checkpoint)
                break
    bar.close()
    collector.shutdown()
    return _finish(c, run_dir, run.prefs, run.truth, history, state, wall_time())


def _session_log(prefs: PreferenceCollector, session) -> dict:
    """The log line of one query session (a :class:`~pref_torchrl.collectors.SessionResult`)."""
    counts = prefs.counts()
    train = session.train  # None: no training label yet (every answer skipped), no update
    return {"queries": counts["queries"], "asked": session.queries, "auto_this_session": session.auto,
            "human": counts["human"], "auto": counts["auto"], "transitive": counts["transitive"],
            "r_aug": counts["r_aug"], "contradictions": counts["contradictions"], "skipped": counts["skipped"],
            "ensemble_loss": train.loss if train else float("nan"),
            "ensemble_accuracy": train.accuracy if train else float("nan"),
            "ensemble_steps": train.steps if train else 0,
            "seconds": session.seconds}  # queries + ensemble update (relabel not included)


def evaluate_policy(env, actor, episodes: int, max_steps: int, seed: int) -> tuple[list[float], list[float]]:
    """``(returns, successes)`` of ``episodes`` deterministic-policy episodes of ``env`` seeded ``seed``.

    Each rollout resets the env, so after one ``set_seed`` the episodes start from the seeded env's
    successive start states. ``successes`` (1.0 or 0.0: whether any step succeeded) is empty for an env
    without a ``("next", "success")`` entry.

    Examples:
        >>> from pref_torchrl.envs import make_env
        >>> from pref_torchrl.trainers.pbrl import evaluate_policy
        >>> env = make_env({"name": "cartpole", "horizon": 20})
        >>> returns, successes = evaluate_policy(env, None, episodes=3, max_steps=20, seed=0)
        >>> len(returns), successes
        (3, [])
    """
    env.set_seed(seed)
    returns, successes = [], []
    rollout_fn = rollout_of(env)
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        for _ in range(episodes):
            rollout = rollout_fn(max_steps, actor, break_when_any_done=True)
            returns.append(rollout.get(("next", "reward")).sum().item())
            if ("next", "success") in rollout.keys(include_nested=True):
                successes.append(float(rollout.get(("next", "success")).any()))
    return returns, successes


def _evaluate(c, eval_env, actor, ensemble, heldout, heldout_true, prefs, truth, frames, update_info) -> dict:
    # the same start states whether or not the run was resumed
    returns, successes = evaluate_policy(eval_env, actor, c.eval["episodes"], c.episode_length,
                                         seed=c.seed + 10_000 + frames)
    with torch.no_grad():
        mu, _ = ensemble.segment_stats(heldout)
    row = {"frames": frames, "true_return": float(np.mean(returns)), "true_return_std": float(np.std(returns)),
           "rho": spearman_rho(mu, heldout_true), **prefs.counts(), "auto_precision": truth.auto_precision}
    if successes:
        row["success"] = float(np.mean(successes))  # the share of the evaluation's episodes that succeed
    row.update(update_info)
    return row


def _finish(c, run_dir: Path, prefs, truth, history, state, wall_time_s: float) -> dict:
    last = history[-1] if history else {}
    summary = {
        "env": c.env["name"], "method": c.method["name"], "teacher": c.teacher["preset"], "seed": c.seed,
        "frames": state["frames"], "queries": prefs.counters.queries,
        "final_true_return": last.get("true_return", float("nan")), "final_rho": last.get("rho", float("nan")),
        "success": last.get("success", float("nan")), **prefs.counts(), "auto_precision": truth.auto_precision,
        "replayed": getattr(prefs.teacher, "num_replayed", 0),  # answers taken from preferences.jsonl
        # replayed answers the teacher would now give otherwise (each also a warning in the log)
        "replay_mismatches": getattr(prefs.teacher, "replay_mismatches", 0),
        "set_aside_logs": [p.name for p in getattr(prefs.teacher, "set_aside_logs", [])],
        "wall_time_s": round(wall_time_s, 1),  # over every sitting of a resumed run
        "config": c.fingerprint(),  # what decides the results: tables compare runs that agree on it
    }
    # strict JSON: a metric that is not a finite number (no evaluation yet, rho undefined) is null
    (run_dir / "summary.json").write_text(strict_json(summary, indent=2))
    _write_history(run_dir, history)
    return summary


def _write_history(run_dir: Path, history: list[dict]) -> None:
    if not history:
        return
    import csv

    keys = sorted({k for row in history for k in row})
    with open(run_dir / "history.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=keys)
        writer.writeheader()
        writer.writerows(history)
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(1, 2, figsize=(9, 3.2))
        frames = [r["frames"] for r in history]
        axes[0].plot(frames, [r["true_return"] for r in history], marker="o")
        axes[0].set(xlabel="env frames", ylabel="true episode return", title="policy")
        axes[1].plot([r["queries"] for r in history], [r["rho"] for r in history], marker="o")
        axes[1].set(xlabel="teacher queries", ylabel="Spearman rho (held-out)", title="reward", ylim=(-1, 1))
        fig.tight_layout()
        fig.savefig(run_dir / "learning_curve.png", dpi=110)
        plt.close(fig)
    except Exception as err:  # a figure must never cost a run its results
        logger.warning("learning-curve figure not written: %s", err)
