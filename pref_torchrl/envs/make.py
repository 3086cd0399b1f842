"""Build the project's TorchRL environments from a config.

``make_env(cfg)`` returns a ``TransformedEnv`` over ``GymWrapper`` (not ``GymEnv``: MetaWorld's
``env_name`` argument clashes with it) with ``InitTracker``, ``StepCounter``,
``DoubleToFloat`` and ``RewardSum``. The env reward stays under ``("next", "reward")`` as the
ground truth; ``RewardSum`` adds ``episode_reward``.

Config keys (a Mapping or an omegaconf ``DictConfig``):

* ``name: cartpole`` -- ``horizon`` (int >= 1, default 200), ``continuous`` (bool, default
  False). See :class:`~pref_torchrl.envs.cartpole.FixedHorizonCartPole`.
* ``name: pendulum`` -- gymnasium's ``Pendulum-v1`` (swing-up: continuous torque, the dense reward
  ``-(theta^2 + 0.1 theta_dot^2 + 0.001 u^2)``, no termination), ``horizon`` (int >= 1, default 200:
  its ``TimeLimit``).
* ``name: metaworld`` -- ``task`` (str, default ``"door-open-v3"``, ``-v3`` optional),
  ``max_episode_steps`` (int in [1, 500], default 500), ``render`` (bool, default False:
  ``True`` passes ``render_mode="rgb_array"``), ``record_sim_state`` (bool, default False: adds
  ``("next", "sim_state")``, the scene of each step, which the human labeler renders from). Adds
  ``("next", "success")`` (bool).
"""
from __future__ import annotations

import logging
from collections.abc import Mapping
from typing import Any

__all__ = ["ENV_DEFAULTS", "env_dims", "make_env", "make_parallel_env", "parse_env_cfg"]

logger = logging.getLogger(__name__)

ENV_DEFAULTS: dict[str, dict[str, Any]] = {
    "cartpole": {"horizon": 200, "continuous": False},
    "pendulum": {"horizon": 200},
    "metaworld": {"task": "door-open-v3", "max_episode_steps": 500, "render": False, "record_sim_state": False},
}
"""Allowed ``name`` values and, for each, its allowed keys with their defaults."""


def _to_dict(cfg: Any) -> dict[str, Any]:
    if type(cfg).__module__.startswith("omegaconf"):
        from omegaconf import OmegaConf

        cfg = OmegaConf.to_container(cfg, resolve=True)
    if not isinstance(cfg, Mapping):
        raise ValueError(f"env cfg must be a Mapping or DictConfig, got {type(cfg).__name__}")
    return dict(cfg)


def _check_int(key: str, value: Any, low: int, high: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low or (
        high is not None and value > high
    ):
        allowed = f"an int >= {low}" if high is None else f"an int in [{low}, {high}]"
        raise ValueError(f"env cfg key {key!r} must be {allowed}, got {value!r}")
    return value


def _check_bool(key: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ValueError(f"env cfg key {key!r} must be a bool (true/false), got {value!r}")
    return value


def parse_env_cfg(cfg: Any) -> dict[str, Any]:
    """Validate an env config and fill in defaults, without building anything.

    Args:
        cfg: Mapping or ``DictConfig`` with ``name`` in ``{"cartpole", "metaworld", "pendulum"}`` and
            that env's keys (see the module docstring).

    Returns:
        A plain dict with ``name`` and every key of that env. For MetaWorld, ``task`` is
        normalized to its ``-v3`` name.

    Raises:
        ValueError: Unknown ``name``, unknown key or bad value; the message names the key
            and the allowed values.

    Examples:
        >>> from pref_torchrl.envs.make import parse_env_cfg
        >>> parse_env_cfg({"name": "cartpole", "horizon": 50})
        {'name': 'cartpole', 'horizon': 50, 'continuous': False}
        >>> parse_env_cfg({"name": "pong"})
        Traceback (most recent call last):
        ...
        ValueError: env cfg key 'name' must be one of ['cartpole', 'metaworld', 'pendulum'], got 'pong'
    """
    cfg = _to_dict(cfg)
    name = cfg.get("name")
    if name not in ENV_DEFAULTS:
        raise ValueError(f"env cfg key 'name' must be one of {sorted(ENV_DEFAULTS)}, got {name!r}")
    defaults = ENV_DEFAULTS[name]
    unknown = sorted(set(cfg) - set(defaults) - {"name"}, key=str)
    if unknown:
        raise ValueError(
            f"unknown env cfg key(s) {unknown} for name={name!r}; allowed keys: "
            f"{['name', *defaults]}"
        )
    out = {"name": name, **defaults, **{k: v for k, v in cfg.items() if k != "name"}}
    if name == "cartpole":
        _check_int("horizon", out["horizon"], 1)
        _check_bool("continuous", out["continuous"])
    elif name == "pendulum":
        _check_int("horizon", out["horizon"], 1)
    else:
        from .metaworld import MAX_PATH_LENGTH, normalize_task_name

        _check_int("max_episode_steps", out["max_episode_steps"], 1, MAX_PATH_LENGTH)
        _check_bool("render", out["render"])
        _check_bool("record_sim_state", out["record_sim_state"])
        out["task"] = normalize_task_name(out["task"])
    return out


def make_env(cfg: Any, *, seed: int = 0, device: Any = "cpu"):
    """Build a seeded TorchRL env from a config.

    Args:
        cfg: Mapping or ``DictConfig``; see :func:`parse_env_cfg` and the module docstring.
        seed: Seed for the env (``env.set_seed``; MetaWorld also gets it at construction).
        device: Torch device of the env's tensors.

    Returns:
        ``torchrl.envs.TransformedEnv`` (:class:`~pref_torchrl.envs.plain_loop.PlainStepEnv`, whose step
        computes the transforms' entries on plain tensors): ``GymWrapper`` + ``InitTracker``, ``StepCounter``,
        ``DoubleToFloat``, ``RewardSum``, ``FiniteCheck`` (a NaN or inf observation or reward
        stops the run where it enters). Discrete CartPole actions are one-hot.

    Raises:
        ValueError: Bad config (checked before anything is built).

    Examples:
        >>> from pref_torchrl.envs.make import make_env
        >>> env = make_env({"name": "cartpole", "horizon": 5}, seed=0)
        >>> td = env.rollout(10)
        >>> td.batch_size, td["action"].shape, td["next", "truncated"][-1].item()
        (torch.Size([5]), torch.Size([5, 2]), True)
        >>> make_env({"name": "pendulum", "horizon": 7}, seed=0).rollout(10)["action"].shape
        torch.Size([7, 1])
        >>> mw = make_env({"name": "metaworld", "task": "drawer-open", "max_episode_steps": 20})
        >>> mw.reset()["observation"].shape
        torch.Size([39])
    """
    params = parse_env_cfg(cfg)
    from torchrl.envs import (
        DoubleToFloat,
        GymWrapper,
        InitTracker,
        RewardSum,
        StepCounter,
    )

    if params["name"] == "cartpole":
        from .cartpole import FixedHorizonCartPole

        gym_env = FixedHorizonCartPole(horizon=params["horizon"], continuous=params["continuous"])
        base = GymWrapper(gym_env, device=device)
    elif params["name"] == "pendulum":
        import gymnasium

        base = GymWrapper(gymnasium.make("Pendulum-v1", max_episode_steps=params["horizon"]), device=device)
    else:
        from .metaworld import make_metaworld_env, sim_state_of, success_info_reader

        gym_env = make_metaworld_env(
            params["task"],
            seed=seed,
            max_episode_steps=params["max_episode_steps"],
            render_mode="rgb_array" if params["render"] else None,
            record_sim_state=params["record_sim_state"],
        )
        base = GymWrapper(gym_env, device=device)
        size = int(sim_state_of(gym_env.unwrapped).size) if params["record_sim_state"] else None
        base.set_info_dict_reader(success_info_reader(size))
    from ..transforms.finite_check import FiniteCheck
    from .plain_loop import PlainStepEnv

    env = PlainStepEnv(base)  # a TransformedEnv whose step skips the per-step TensorDict plumbing (same bits)
    for t in (InitTracker(), StepCounter(), DoubleToFloat(), RewardSum(), FiniteCheck()):
        env.append_transform(t)
    env.set_seed(seed)
    logger.debug("built env %s (seed=%s, device=%s)", params, seed, device)
    return env


def make_parallel_env(cfg: Any, num_envs: int = 1, *, seed: int = 0, device: Any = "cpu"):
    """``num_envs`` copies of :func:`make_env`, each stepped in its own process (``ParallelEnv``).

    The collector then gets ``[num_envs, T]`` batches; flattened row by row (as the trainer
    does) each env's episode stays contiguous, so segments never straddle two envs. One env is
    plain :func:`make_env` (no worker process). Worth it where the simulator, not the network,
    is the cost: docs/scale_out.md has frames/s for 1, 2 and 4 envs.

    Args:
        cfg: the env config, as for :func:`make_env`.
        num_envs (int): envs stepped in parallel; >= 1.
        seed: the first env's seed; env ``i`` is built with ``seed + i`` (a collector's
            ``set_seed`` then reseeds them all).
        device: device of the env's output tensors.

    Examples:
        >>> from pref_torchrl.envs.make import make_parallel_env
        >>> env = make_parallel_env({"name": "cartpole", "horizon": 5}, 1)
        >>> env.batch_size
        torch.Size([])
    """
    if not isinstance(num_envs, int) or isinstance(num_envs, bool) or num_envs < 1:
        raise ValueError(f"num_envs={num_envs!r} is not allowed: must be an integer >= 1")
    if num_envs == 1:
        return make_env(cfg, seed=seed, device=device)
    import functools

    from torchrl.envs import ParallelEnv

    parse_env_cfg(cfg)  # a bad config fails here, not in a worker
    plain = dict(cfg)  # workers get a picklable dict, not a DictConfig
    return ParallelEnv(num_envs, [functools.partial(make_env, plain, seed=seed + i, device="cpu")
                                  for i in range(num_envs)], device=device)


def env_dims(env) -> dict[str, Any]:
    """Observation / action sizes of an env, read from its specs.

    Args:
        env: A TorchRL env with an ``"observation"`` entry and a single action.

    Returns:
        ``{"observation_dim": int, "action_dim": int, "num_actions": int | None,
        "discrete": bool}``; for a discrete env ``action_dim == num_actions``.

    Examples:
        >>> from pref_torchrl.envs.make import env_dims, make_env
        >>> env_dims(make_env({"name": "cartpole"}))
        {'observation_dim': 4, 'action_dim': 2, 'num_actions': 2, 'discrete': True}
        >>> env_dims(make_env({"name": "cartpole", "continuous": True}))
        {'observation_dim': 4, 'action_dim': 1, 'num_actions': None, 'discrete': False}
    """
    from torchrl.data import Categorical, OneHot

    obs_spec = env.observation_spec["observation"]
    action_spec = env.action_spec
    observation_dim = int(obs_spec.shape[-1]) if len(obs_spec.shape) else 1
    if isinstance(action_spec, (OneHot, Categorical)):
        n = int(action_spec.space.n)
        return {"observation_dim": observation_dim, "action_dim": n, "num_actions": n, "discrete": True}
    action_dim = int(action_spec.shape[-1]) if len(action_spec.shape) else 1
    return {"observation_dim": observation_dim, "action_dim": action_dim, "num_actions": None,
            "discrete": False}
