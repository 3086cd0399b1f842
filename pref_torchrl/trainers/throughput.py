"""How fast the trainer's parts run on a device: sizing a sweep before sending it to a cluster.

Used by ``launch/gpu_check.py`` (a short MetaWorld check on a GPU, or on the CPU) and by
``benchmarks/bench_vector_envs.py``. Each function times the part exactly as the trainer
runs it (the same networks, ``_sac_update``, ``PreferenceReward.relabel``, ``Collector``).
"""
from __future__ import annotations

import time
from typing import Any

import torch
from tensordict import TensorDict
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

from ..envs import env_dims, make_env, make_parallel_env
from ..envs.make import parse_env_cfg
from .agent import AgentConfig, make_agent, make_loss, make_optimizers, make_qvalue

__all__ = ["collection_rate", "ensemble_step_rate", "relabel_seconds", "sac_update_rate", "synchronize"]


def synchronize(device: Any) -> None:
    """Waits for queued CUDA work, so that a timer stops when the work is done."""
    if torch.device(device).type == "cuda":
        torch.cuda.synchronize(device)


def _random_transitions(n: int, obs_dim: int, action_spec, seed: int = 0) -> TensorDict:
    g = torch.Generator().manual_seed(seed)
    obs = torch.randn(n, obs_dim, generator=g)
    return TensorDict({"observation": obs, "action": action_spec.rand(torch.Size([n])),
                       "next": {"observation": obs + 0.01, "reward": torch.randn(n, 1, generator=g),
                                "done": torch.zeros(n, 1, dtype=torch.bool),
                                "terminated": torch.zeros(n, 1, dtype=torch.bool)}}, [n])


def sac_update_rate(env_cfg: Any, agent_cfg: AgentConfig | None = None, *, updates: int = 300,
                    device: Any = "cpu", buffer_size: int = 20_000) -> float:
    """SAC updates per second: ``rb.sample()`` + the trainer's ``_sac_update``, on ``device``.

    Args:
        env_cfg: the env config (its observation and action sizes matter, not its dynamics).
        agent_cfg: networks and batch size (default: ``conf/agent/sac.yaml``).
        updates: updates timed, after 5 untimed ones.
        device: where the networks and the buffer live.
        buffer_size: random transitions in the buffer.

    Examples:
        >>> from pref_torchrl.trainers.throughput import sac_update_rate
        >>> sac_update_rate({"name": "cartpole", "horizon": 20}, updates=2) > 0
        True
    """
    from .pbrl import _sac_update  # the trainer's own update step

    env = make_env(env_cfg, seed=0)
    dims = env_dims(env)
    cfg = agent_cfg or AgentConfig()
    torch.manual_seed(0)
    actor = make_agent(cfg, env.action_spec, dims, device=device)
    loss, target = make_loss(cfg, actor, make_qvalue(cfg, dims, device), dims, reward_key="reward")
    opts = make_optimizers(cfg, loss)
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(buffer_size, device=device), batch_size=cfg.batch_size)
    rb.extend(_random_transitions(buffer_size, dims["observation_dim"], env.action_spec).to(device))
    for _ in range(5):
        _sac_update(loss, opts, target, rb.sample())
    synchronize(device)
    start = time.perf_counter()
    for _ in range(updates):
        _sac_update(loss, opts, target, rb.sample())
    synchronize(device)
    return updates / (time.perf_counter() - start)


def collection_rate(env_cfg: Any, num_envs: int = 1, *, batches: int = 2, agent_cfg: AgentConfig | None = None,
                    device: Any = "cpu") -> float:
    """Frames per second of the trainer's collector: ``Collector`` over ``make_parallel_env``
    with the SAC actor, a reset per batch, one episode per env per batch; the first batch
    (worker start-up) is not timed.

    Examples:
        >>> from pref_torchrl.trainers.throughput import collection_rate
        >>> collection_rate({"name": "cartpole", "horizon": 20}, batches=1) > 0
        True
    """
    env = make_parallel_env(env_cfg, num_envs, seed=0)
    dims = env_dims(env)
    torch.manual_seed(0)
    actor = make_agent(agent_cfg or AgentConfig(), env.action_spec_unbatched, dims, device=device)
    params = parse_env_cfg(env_cfg)
    horizon = int(params.get("max_episode_steps") or params["horizon"])
    per_batch = num_envs * horizon
    collector = Collector(env, actor, frames_per_batch=per_batch, total_frames=per_batch * (1 + batches),
                          reset_at_each_iter=True, device=device)
    it = iter(collector)
    next(it)
    start = time.perf_counter()
    for _ in range(batches):
        next(it)
    synchronize(device)
    elapsed = time.perf_counter() - start
    collector.shutdown()
    return per_batch * batches / elapsed


def relabel_seconds(ensemble, transitions: int, action_spec, *, device: Any = "cpu") -> float:
    """Seconds for ``PreferenceReward.relabel`` to rewrite a buffer of ``transitions`` (PEBBLE's
    eager relabel after every reward update); ``action_spec`` is the env's (random actions)."""
    from ..transforms import PreferenceReward

    pref = PreferenceReward(ensemble, mode="eager")
    data = _random_transitions(transitions, ensemble.observation_dim, action_spec)
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(transitions, device=device))
    rb.extend(pref.add_placeholder(data).to(device))
    pref.relabel(rb)  # warm-up
    synchronize(device)
    start = time.perf_counter()
    pref.relabel(rb)
    synchronize(device)
    return time.perf_counter() - start


def ensemble_step_rate(ensemble, *, segments: int = 200, pairs: int = 2000, segment_length: int = 50,
                       batch_size: int = 128, steps: int = 30, device: Any = "cpu") -> float:
    """Reward-ensemble training steps per second (``EnsembleTrainer``, no early stop) on random
    segments and pairs: with ``max_steps`` it bounds a query session's ensemble update.

    Examples:
        >>> from pref_torchrl.reward import RewardEnsemble
        >>> from pref_torchrl.trainers.throughput import ensemble_step_rate
        >>> ens = RewardEnsemble(3, 2, num_members=2, num_cells=[8])
        >>> ensemble_step_rate(ens, segments=10, pairs=20, segment_length=4, batch_size=8, steps=2) > 0
        True
    """
    from ..reward import EnsembleTrainer

    g = torch.Generator().manual_seed(0)
    obs = torch.randn(segments, segment_length, ensemble.observation_dim, generator=g)
    ids = torch.arange(segments).unsqueeze(1).expand(segments, segment_length).clone()
    data = TensorDict({"observation": obs, "action": torch.rand(segments, segment_length, ensemble.action_dim,
                                                                generator=g) * 2 - 1,
                       "segment_id": ids}, [segments, segment_length]).to(device)
    s0 = torch.randint(segments, (pairs,), generator=g)
    s1 = (s0 + 1 + torch.randint(segments - 1, (pairs,), generator=g)) % segments
    prefs = TensorDict({"seg_0": s0, "seg_1": s1, "label": torch.randint(2, (pairs,), generator=g).float(),
                        "weight": torch.ones(pairs)}, [pairs]).to(device)
    trainer = EnsembleTrainer(ensemble, batch_size=batch_size, max_steps=steps, target_accuracy=None, seed=0)
    trainer.train(prefs, data)  # warm-up
    synchronize(device)
    start = time.perf_counter()
    trainer.train(prefs, data)
    synchronize(device)
    return steps / (time.perf_counter() - start)
