"""Behaviour of graded skill: a scripted expert degraded along a ladder of noise kinds and levels.

Pools of "expert versus random" saturate: a reward model (even an untrained one) tells a
solved episode from flailing at once, so every acquisition rule ranks them within a handful
of queries. The pools of the benchmark suite are made of episodes whose skill is spread
between those extremes instead, degraded in different ways so that no single state feature
orders them:

- ``gaussian``: the expert's action plus Gaussian noise of std ``0.05 + 0.95 level``;
- ``epsilon``: a uniformly random action with probability ``0.9 level`` per step;
- ``stop``: the expert for the first ``1 - 0.9 level`` of the episode, then the env's "hold"
  action (zero force or torque; the last push for CartPole): sub-goals reached, then missed;
- ``lag``: the expert's action for the observation ``1 + 11 level`` steps ago (late reactions:
  overshoot, oscillation);
- ``offset`` (not in the default ladder: ``pool.kinds``): the expert acting on a misperceived
  world, its object and goal positions shifted by ``level`` times the env's largest offset in a
  direction drawn per episode: purposeful motion to the wrong place, so that where the arm goes
  (or the angle the pendulum is held at) no longer orders the episodes by return.

Episode ``e`` of ``E`` takes kind ``kinds[e % K]`` at level ``(e // K) / (E // K - 1)``, so each
of the ``K`` kinds runs its whole ladder (:func:`graded_ladder`).

Examples:
    >>> from pref_torchrl.pools.graded import graded_ladder
    >>> graded_ladder(8)[:5]
    [('gaussian', 0.0), ('epsilon', 0.0), ('stop', 0.0), ('lag', 0.0), ('gaussian', 1.0)]
"""
from __future__ import annotations

from collections import deque
from collections.abc import Callable

import torch
from tensordict import TensorDictBase

__all__ = ["ALL_KINDS", "KINDS", "check_kinds", "graded_controller", "graded_ladder", "make_graded_pool"]

#: the default ladder's kinds (the pools of the suite's first screen)
KINDS = ("gaussian", "epsilon", "stop", "lag")
#: every kind a ladder may use (``pool.kinds``)
ALL_KINDS = (*KINDS, "offset")

#: the largest misperception of the ``offset`` kind: CartPole's pole angle (rad; it falls past 0.21),
#: Pendulum's angle (rad; gravity outweighs the 2 Nm motor past about 0.41), MetaWorld's object
#: and goal positions (m; a task's success radius is 0.05-0.08)
CARTPOLE_MAX_OFFSET, PENDULUM_MAX_OFFSET, METAWORLD_MAX_OFFSET = 0.15, 0.6, 0.12


def check_kinds(kinds) -> tuple[str, ...]:
    """``kinds`` as a tuple, or a ValueError naming the unknown kind and the allowed ones."""
    kinds = tuple(kinds)
    if not kinds:
        raise ValueError(f"pool.kinds is empty: a list of some of {list(ALL_KINDS)}")
    for kind in kinds:
        if kind not in ALL_KINDS:
            raise ValueError(f"pool.kinds has {kind!r}, which is not allowed: some of {list(ALL_KINDS)}")
    if len(set(kinds)) != len(kinds):
        raise ValueError(f"pool.kinds={list(kinds)} names a kind twice")
    return kinds


def graded_ladder(episodes: int, max_level: float = 1.0, kinds=KINDS) -> list[tuple[str, float]]:
    """``(kind, level)`` of each of ``episodes`` episodes: the kinds in turn, each over levels 0 .. ``max_level``."""
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    if not 0.0 < max_level <= 1.0:
        raise ValueError(f"max_level must be in (0, 1], got {max_level}")
    kinds = check_kinds(kinds)
    rungs = max(1, -(-episodes // len(kinds)))  # ceil: episodes per kind
    return [(kinds[e % len(kinds)], max_level * (e // len(kinds)) / max(1, rungs - 1)) for e in range(episodes)]


def graded_controller(expert: Callable[[torch.Tensor], torch.Tensor], kind: str, level: float, *,
                      random_action: Callable[[], torch.Tensor], hold_action: Callable[[torch.Tensor], torch.Tensor],
                      horizon: int, generator: torch.Generator,
                      to_env: Callable[[torch.Tensor], torch.Tensor] = lambda a: a,
                      misperceive: Callable[[torch.Tensor, torch.Tensor], torch.Tensor] | None = None):
    """A policy ``td -> td`` for one episode: ``expert`` degraded by ``kind`` at ``level`` in [0, 1].

    Args:
        expert: observation ``[D]`` -> the expert's action in [-1, 1]^A.
        kind: one of :data:`KINDS`. level: 0 (the expert, nearly) .. 1 (most degraded).
        random_action: a uniformly random action in [-1, 1]^A.
        hold_action: the last action -> the action a ``stop`` episode takes after it stops.
        horizon: the episode's steps (``stop`` stops after ``(1 - 0.9 level) horizon`` of them).
        generator: the noise's random numbers.
        to_env: [-1, 1]^A -> the env's action (a one-hot for discrete CartPole, a torque scale).
        misperceive: ``(observation, shift)`` -> the observation an ``offset`` expert sees, ``shift``
            a 3-vector of norm ``level`` drawn once per episode (needed by the ``offset`` kind only).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from pref_torchrl.pools.graded import graded_controller
        >>> policy = graded_controller(lambda obs: -obs.clamp(-1, 1), "stop", 1.0, horizon=10,
        ...                            random_action=lambda: torch.zeros(1), hold_action=torch.zeros_like,
        ...                            generator=torch.Generator().manual_seed(0))
        >>> [float(policy(TensorDict({"observation": torch.ones(1)}))["action"]) for _ in range(3)]
        [-1.0, 0.0, 0.0]
    """
    if kind not in ALL_KINDS:
        raise ValueError(f"kind={kind!r} is not allowed: one of {list(ALL_KINDS)}")
    if not 0.0 <= level <= 1.0:
        raise ValueError(f"level must be in [0, 1], got {level}")
    if kind == "offset":
        if misperceive is None:
            raise ValueError("the offset kind needs misperceive (this env has no world positions to shift)")
        direction = torch.randn(3, generator=generator)
        shift = level * direction / direction.norm()
    std = 0.05 + 0.95 * level
    p_random = 0.9 * level
    stop_at = max(1, round((1 - 0.9 * level) * horizon))
    lag = 1 + round(11 * level)
    seen: deque[torch.Tensor] = deque(maxlen=lag + 1)
    state = {"t": 0, "last": None}

    def policy(td: TensorDictBase) -> TensorDictBase:
        obs = td.get("observation")
        t = state["t"]
        state["t"] += 1
        if kind == "lag":
            seen.append(obs.clone())
            action = expert(seen[0])  # the oldest kept: ``lag`` steps ago once the deque is full
        elif kind == "stop" and t >= stop_at:
            action = hold_action(state["last"])
        elif kind == "offset":
            action = expert(misperceive(obs, shift))
        else:
            action = expert(obs)
        if kind == "gaussian":
            action = action + std * torch.randn(action.shape, generator=generator)
        elif kind == "epsilon" and torch.rand((), generator=generator) < p_random:
            action = random_action()
        action = action.clamp(-1, 1)
        state["last"] = action
        td.set("action", to_env(action))
        return td

    return policy


def _uniform(shape, generator: torch.Generator) -> Callable[[], torch.Tensor]:
    return lambda: torch.rand(shape, generator=generator) * 2 - 1


def _cartpole_parts(horizon: int, seed: int, generator: torch.Generator):
    """CartPole (fixed horizon, discrete): push toward theta + 0.5 theta_dot; "hold" keeps the last push."""
    from ..envs.make import make_env

    env = make_env({"name": "cartpole", "horizon": horizon}, seed=seed)

    def expert(obs: torch.Tensor) -> torch.Tensor:
        return torch.tanh(10.0 * (obs[..., 2:3] + 0.5 * obs[..., 3:4]))

    def to_env(a: torch.Tensor) -> torch.Tensor:
        return torch.nn.functional.one_hot((a[..., 0] > 0).long(), 2)

    def misperceive(obs: torch.Tensor, shift: torch.Tensor) -> torch.Tensor:  # the pole's angle, off by <= 0.15 rad
        seen = obs.clone()
        seen[..., 2] += CARTPOLE_MAX_OFFSET * _signed_norm(shift)
        return seen

    return env, expert, _uniform((1,), generator), torch.sign, to_env, misperceive


def _signed_norm(shift: torch.Tensor) -> torch.Tensor:
    """A one-dimensional offset of the shift's size (its level), with the sign of its first component."""
    return torch.where(shift[0] < 0, -1.0, 1.0) * shift.norm()


def _pendulum_parts(horizon: int, seed: int, generator: torch.Generator):
    """Pendulum-v1: energy swing-up + PD near the top (:func:`~pref_torchrl.envs.pendulum.swing_up_torque`)."""
    from torchrl.envs import DoubleToFloat, GymEnv, TransformedEnv

    from ..envs.pendulum import MAX_TORQUE, swing_up_torque

    env = TransformedEnv(GymEnv("Pendulum-v1"), DoubleToFloat())
    env.set_seed(seed)

    def misperceive(obs: torch.Tensor, shift: torch.Tensor) -> torch.Tensor:  # the angle, rotated by <= 0.6 rad
        theta = torch.atan2(obs[..., 1], obs[..., 0]) + PENDULUM_MAX_OFFSET * _signed_norm(shift)
        return torch.stack([theta.cos(), theta.sin(), obs[..., 2]], -1)

    return (env, lambda obs: (swing_up_torque(obs) / MAX_TORQUE).reshape(1), _uniform((1,), generator),
            torch.zeros_like, lambda a: a * MAX_TORQUE, misperceive)


def _metaworld_parts(task: str, horizon: int, seed: int, generator: torch.Generator):
    """A MetaWorld v3 task and its scripted expert (``metaworld.policies``); "hold" is the zero action."""
    import numpy as np

    from ..envs.make import make_env
    from .controllers import scripted_expert

    env = make_env({"name": "metaworld", "task": task, "max_episode_steps": horizon}, seed=seed)
    policy = scripted_expert(task)

    def expert(obs: torch.Tensor) -> torch.Tensor:
        return torch.as_tensor(np.asarray(policy.get_action(obs.double().numpy())), dtype=torch.float32)

    def misperceive(obs: torch.Tensor, shift: torch.Tensor) -> torch.Tensor:
        # v3 observations: hand 0:3, gripper 3, first object 4:7 (+ quaternion), second object 11:14,
        # the previous frame 18:36, goal 36:39; the world moves, the hand is where it is
        seen = obs.clone()
        for start in (4, 36):
            seen[..., start:start + 3] += METAWORLD_MAX_OFFSET * shift
        return seen

    return env, expert, _uniform(env.action_spec.shape, generator), torch.zeros_like, lambda a: a, misperceive


def make_graded_pool(env: str, task: str | None = None, *, episodes: int = 64, horizon: int = 150,
                     segment_length: int = 50, stride: int = 5, max_level: float = 1.0,
                     kinds=KINDS, seed: int = 0) -> TensorDictBase:
    """Segments of ``episodes`` episodes of graded skill (:func:`graded_ladder`) in ``env``.

    Args:
        env: ``"cartpole"`` (fixed-horizon, discrete), ``"pendulum"`` (gymnasium Pendulum-v1) or
            ``"metaworld"`` (then ``task``, e.g. ``"sweep-into-v3"``).
        episodes / horizon: episodes rolled out and their steps (each a fresh start: a new goal
            variation for MetaWorld).
        segment_length / stride: windows cut from each episode (:func:`~pref_torchrl.pools.rollout.rollout_segments`,
            which records each segment's ``episode``).
        max_level: the most degraded level (1: the whole ladder; less: every episode nearer the expert).
        kinds: the kinds of degradation, taken in turn (:data:`ALL_KINDS`; default :data:`KINDS`).
        seed: the env's and the noise's seed.

    Examples:
        >>> from pref_torchrl.pools.graded import make_graded_pool
        >>> pool = make_graded_pool("cartpole", episodes=4, horizon=20, segment_length=10, stride=10)
        >>> pool.batch_size, pool["episode"][:, 0].tolist()
        (torch.Size([8, 10]), [0, 0, 1, 1, 2, 2, 3, 3])
    """
    from .rollout import rollout_segments

    gen = torch.Generator().manual_seed(seed)
    if env == "cartpole":
        parts = _cartpole_parts(horizon, seed, gen)
    elif env == "pendulum":
        parts = _pendulum_parts(horizon, seed, gen)
    elif env == "metaworld":
        if not task:
            raise ValueError("make_graded_pool('metaworld') needs task, e.g. 'sweep-into-v3'")
        parts = _metaworld_parts(task, horizon, seed, gen)
    else:
        raise ValueError(f"env={env!r} is not allowed: one of ['cartpole', 'metaworld', 'pendulum']")
    rollout_env, expert, random_action, hold, to_env, misperceive = parts
    controllers = [graded_controller(expert, kind, level, random_action=random_action, hold_action=hold,
                                     horizon=horizon, generator=gen, to_env=to_env, misperceive=misperceive)
                   for kind, level in graded_ladder(episodes, max_level, kinds)]
    return rollout_segments(rollout_env, controllers, max_steps=horizon, segment_length=segment_length, stride=stride)
