"""MetaWorld v3 MT1 tasks as gymnasium envs that TorchRL's ``GymWrapper`` accepts.

``gymnasium.make("Meta-World/MT1", env_name=task, seed=seed)`` (metaworld 3.1.1) gives a
single env: observation ``Box(39,)`` float64, action ``Box(-1, 1, (4,))``, a 500-step
time limit, and on every reset one of the task's 50 goal variations drawn at random. Two
things stop it from going straight into TorchRL (see reference/torchrl-notes.md):

1. Observation dims 36-38 (the goal position) are declared ``low == high == 0`` but carry
   the goal, so ``check_env_specs`` fails. :class:`MetaWorldWrapper` relaxes every dim
   with ``low == high`` to ``(-inf, inf)``.
2. ``info["success"]`` is a Python float, which ``default_info_dict_reader`` cannot read.
   The wrapper casts it to a numpy bool array of shape ``(1,)`` (also on reset, as
   ``False``) and :func:`success_info_reader` reads it with an explicit spec, so it
   lands in the TensorDict as ``("next", "success")``.

``metaworld`` is imported lazily (it pulls in mujoco), so importing this module is cheap.
The env reward is the ground truth; task success is the max of ``success`` over an episode.
"""
from __future__ import annotations

import difflib
import logging
import os

import gymnasium as gym
import numpy as np

__all__ = [
    "MAX_PATH_LENGTH",
    "MetaWorldWrapper",
    "make_metaworld_env",
    "metaworld_task_names",
    "normalize_task_name",
    "success_info_reader",
]

logger = logging.getLogger(__name__)

MAX_PATH_LENGTH = 500
"""MetaWorld's hard episode cap: stepping past it raises inside the simulator."""


def metaworld_task_names() -> list[str]:
    """All MetaWorld v3 MT1 task names (``metaworld.MT1.ENV_NAMES``), sorted.

    Returns:
        Names such as ``"door-open-v3"``; 50 in metaworld 3.1.1.

    Examples:
        >>> from pref_torchrl.envs.metaworld import metaworld_task_names
        >>> names = metaworld_task_names()
        >>> "door-open-v3" in names, "drawer-open-v3" in names
        (True, True)
    """
    import metaworld  # lazy: pulls in mujoco

    return sorted(metaworld.MT1.ENV_NAMES)


def normalize_task_name(task: str) -> str:
    """Return the MT1 name for ``task``, adding the ``-v3`` suffix when missing.

    Args:
        task: A task name with or without ``-v3``, e.g. ``"drawer-open"``.

    Returns:
        The full name, e.g. ``"drawer-open-v3"``.

    Raises:
        ValueError: ``task`` is not a MetaWorld v3 MT1 task; the message lists close
            matches and a few allowed names.

    Examples:
        >>> from pref_torchrl.envs.metaworld import normalize_task_name
        >>> normalize_task_name("drawer-open"), normalize_task_name("door-open-v3")
        ('drawer-open-v3', 'door-open-v3')
        >>> normalize_task_name("door-shut")  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        ValueError: unknown MetaWorld task 'door-shut' ...
    """
    if not isinstance(task, str) or not task:
        raise ValueError(f"MetaWorld task must be a non-empty str, got {task!r}")
    names = metaworld_task_names()
    full = task if task.endswith("-v3") else f"{task}-v3"
    if full in names:
        return full
    close = difflib.get_close_matches(full, names, n=3)
    examples = ["door-open-v3", "drawer-open-v3", "button-press-v3", "reach-v3", "pick-place-v3"]
    hint = f"; did you mean {close}?" if close else ""
    raise ValueError(
        f"unknown MetaWorld task {task!r} (key 'task'){hint} Allowed: {len(names)} MT1 v3 names "
        f"such as {examples} (the '-v3' suffix is optional; see metaworld.MT1.ENV_NAMES)"
    )


class MetaWorldWrapper(gym.Wrapper):
    """Make a MetaWorld env's observation Box truthful and its ``success`` info numpy.

    Dims whose declared bounds satisfy ``low == high`` are relaxed to ``(-inf, inf)``;
    ``info["success"]`` becomes ``np.array([bool])`` on step and reset (``False`` on
    reset). Everything else passes through unchanged.

    With ``record_sim_state``, ``info["sim_state"]`` also holds what it takes to draw the scene
    again later (:func:`sim_state_of`): the joint positions and velocities, the mocap pose, and
    the body and site positions that a reset randomises (where the door or the goal is). The
    human labeler renders MetaWorld segments from it.

    Args:
        env: A gymnasium env from ``gymnasium.make("Meta-World/MT1", ...)``.
        record_sim_state (bool): add ``info["sim_state"]`` (float32) on reset and step.

    Examples:
        >>> import numpy as np
        >>> from pref_torchrl.envs.metaworld import make_metaworld_env
        >>> env = make_metaworld_env("door-open", seed=0)
        >>> bool(np.isinf(env.observation_space.high[36:]).all())
        True
        >>> obs, info = env.reset(seed=0)
        >>> obs.shape, info["success"]
        ((39,), array([False]))
    """

    def __init__(self, env: gym.Env, record_sim_state: bool = False) -> None:
        super().__init__(env)
        self.record_sim_state = bool(record_sim_state)
        space = env.observation_space
        if not isinstance(space, gym.spaces.Box):
            raise TypeError(f"expected a Box observation space, got {space}")
        low, high = space.low.copy(), space.high.copy()
        fixed = low == high
        low[fixed], high[fixed] = -np.inf, np.inf
        self.observation_space = gym.spaces.Box(low, high, shape=space.shape, dtype=space.dtype)
        if fixed.any():
            logger.debug("relaxed observation dims %s (declared low == high)", np.flatnonzero(fixed))

    def _cast(self, info: dict) -> dict:
        info = dict(info)
        info["success"] = np.array([bool(info.get("success", False))], dtype=np.bool_)
        if self.record_sim_state:
            info["sim_state"] = sim_state_of(self.env.unwrapped)
        return info

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Reset the wrapped env; ``info["success"]`` is ``array([False])``."""
        obs, info = self.env.reset(seed=seed, options=options)
        return obs, self._cast(info)

    def step(self, action):
        """Step the wrapped env; ``info["success"]`` is cast to ``np.array([bool])``."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, self._cast(info)


def sim_state_of(env) -> np.ndarray:
    """A MetaWorld env's scene as one float32 vector: qpos, qvel, mocap pose, body and site positions.

    :func:`set_sim_state` puts it back (on an env of the same task), for rendering.
    """
    m, d = env.model, env.data
    return np.concatenate([d.qpos, d.qvel, d.mocap_pos.ravel(), d.mocap_quat.ravel(), m.body_pos.ravel(),
                           m.site_pos.ravel()]).astype(np.float32)


def set_sim_state(env, state) -> None:
    """Restores :func:`sim_state_of` into ``env`` (same task) and recomputes the scene (``mj_forward``)."""
    import mujoco

    m, d = env.model, env.data
    state = np.asarray(state, dtype=np.float64).reshape(-1)
    sizes = [d.qpos.size, d.qvel.size, d.mocap_pos.size, d.mocap_quat.size, m.body_pos.size, m.site_pos.size]
    if state.size != sum(sizes):
        raise ValueError(f"a sim_state of {state.size} values does not fit this env ({sum(sizes)}: another task?)")
    parts = np.split(state, np.cumsum(sizes)[:-1])
    d.qpos[:], d.qvel[:] = parts[0], parts[1]
    d.mocap_pos[:] = parts[2].reshape(d.mocap_pos.shape)
    d.mocap_quat[:] = parts[3].reshape(d.mocap_quat.shape)
    m.body_pos[:] = parts[4].reshape(m.body_pos.shape)
    m.site_pos[:] = parts[5].reshape(m.site_pos.shape)
    mujoco.mj_forward(m, d)


def make_metaworld_env(
    task: str = "door-open-v3",
    *,
    seed: int = 0,
    max_episode_steps: int = MAX_PATH_LENGTH,
    render_mode: str | None = None,
    record_sim_state: bool = False,
    width: int | None = None,
    height: int | None = None,
) -> MetaWorldWrapper:
    """Build one MetaWorld v3 MT1 task as a gymnasium env ready for ``GymWrapper``.

    Args:
        task: MT1 task name, with or without ``-v3`` (``"door-open"``, ``"drawer-open-v3"``).
        seed: Passed to ``gymnasium.make`` (goal-variation sampling and the simulator).
        max_episode_steps: Episode length, 1 to 500 (MetaWorld's own cap).
        render_mode: ``None`` or e.g. ``"rgb_array"``, passed through to MetaWorld.
        record_sim_state: add ``info["sim_state"]`` (see :class:`MetaWorldWrapper`).
        width, height: rendered frame size (MetaWorld's default 480x480).

    Returns:
        The env wrapped in :class:`MetaWorldWrapper`.

    Raises:
        ValueError: Unknown task or ``max_episode_steps`` outside ``[1, 500]``.

    Examples:
        >>> from pref_torchrl.envs.metaworld import make_metaworld_env
        >>> env = make_metaworld_env("button-press", seed=1, max_episode_steps=10)
        >>> env.action_space.shape, env.observation_space.shape
        ((4,), (39,))
    """
    name = normalize_task_name(task)
    if (
        isinstance(max_episode_steps, bool)
        or not isinstance(max_episode_steps, (int, np.integer))
        or not 1 <= max_episode_steps <= MAX_PATH_LENGTH
    ):
        raise ValueError(
            f"max_episode_steps must be an int in [1, {MAX_PATH_LENGTH}], got {max_episode_steps!r}"
        )
    import metaworld  # noqa: F401  (lazy: registers the "Meta-World/*" gymnasium ids)

    kwargs = {"env_name": name, "seed": seed, "disable_env_checker": True}
    if render_mode is not None:
        kwargs["render_mode"] = render_mode
        if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
            # no screen: MuJoCo's software renderer (Debian's libosmesa6); EGL failed on our machines
            os.environ["MUJOCO_GL"] = "osmesa"
            os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
        kwargs.update({k: int(v) for k, v in (("width", width), ("height", height)) if v is not None})
    if max_episode_steps < MAX_PATH_LENGTH:
        kwargs["max_episode_steps"] = int(max_episode_steps)
    env = gym.make("Meta-World/MT1", **kwargs)
    logger.debug("built MetaWorld %s (seed=%s, max_episode_steps=%s)", name, seed, max_episode_steps)
    return MetaWorldWrapper(env, record_sim_state=record_sim_state)


def success_info_reader(sim_state_size: int | None = None):
    """A TorchRL info reader that writes ``info["success"]`` as a bool ``(1,)`` entry.

    Args:
        sim_state_size: also read ``info["sim_state"]`` of this many values.

    Returns:
        ``torchrl.envs.default_info_dict_reader(["success"], spec=...)``; pass it to
        ``GymWrapper(...).set_info_dict_reader(...)``.

    Examples:
        >>> from pref_torchrl.envs.metaworld import success_info_reader
        >>> success_info_reader().info_spec["success"].dtype
        torch.bool
    """
    import torch
    from torchrl.data import Categorical
    from torchrl.envs import default_info_dict_reader

    spec = {"success": Categorical(2, shape=(1,), dtype=torch.bool)}
    if sim_state_size:  # the scene of each step, for rendering (MetaWorldWrapper(record_sim_state=True))
        from torchrl.data import Unbounded

        spec["sim_state"] = Unbounded(shape=(sim_state_size,), dtype=torch.float32)
    return default_info_dict_reader(list(spec), spec=spec)
