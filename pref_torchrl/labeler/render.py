"""Segments as short animated images for a human labeler, rendered once and cached by content.

CartPole segments are drawn by gymnasium's own CartPole renderer (``render_mode="rgb_array"``,
pygame, no display needed) from each step's observation, which is the full cart-pole state.
MetaWorld segments are drawn by MuJoCo's offscreen renderer from each step's recorded scene
(``("next", "sim_state")``: joints, mocap, and the body and site positions a reset randomises;
``env.record_sim_state=true``, which ``teacher=human`` turns on). With no display, OSMesa
(``MUJOCO_GL=osmesa``, Debian's ``libosmesa6``) renders about 8 frames of 128x128 per second
here once warm, so segments are drawn small, every few steps, and once (cached by content: a
segment id alone is not enough, since a second run or another pool reuses the ids).
"""
from __future__ import annotations

import hashlib
import logging
import os
from pathlib import Path
from typing import Any

import numpy as np
import torch

__all__ = ["SegmentRenderer", "metaworld_render_env", "render_cartpole_frames", "render_metaworld_frames"]

logger = logging.getLogger(__name__)


def render_cartpole_frames(observation: Any, *, stride: int = 2, width: int = 300) -> list[np.ndarray]:
    """RGB frames ``[h, w, 3]`` of a CartPole segment, one per ``stride`` steps.

    Args:
        observation: ``[H, 4]`` states (x, x_dot, theta, theta_dot), as in the segments.
        stride: draw every ``stride``-th step (a 50-step segment at stride 2 is 25 frames).
        width: frame width in pixels (gymnasium draws 600x400; frames are scaled down).

    Raises:
        ValueError: the observation is not ``[H, 4]``: any other shape is not a CartPole state, and
            reshaping it would draw frames of nothing.

    Examples:
        >>> import torch
        >>> from pref_torchrl.labeler.render import render_cartpole_frames
        >>> frames = render_cartpole_frames(torch.zeros(6, 4), stride=3, width=150)
        >>> len(frames), frames[0].shape
        (2, (100, 150, 3))
    """
    states = torch.as_tensor(observation)
    if states.ndim != 2 or states.shape[-1] != 4:
        raise ValueError(f"a CartPole segment's observation must be [H, 4] (x, x_dot, theta, theta_dot: the state each "
                         f"frame is drawn from), got shape {tuple(states.shape)}")
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # pygame draws off screen
    try:
        import pygame  # noqa: F401  (gymnasium's CartPole renderer needs it)
    except ImportError as err:
        raise ImportError("rendering CartPole segments needs pygame: pip install 'pref_torchrl[human]'") from err
    from gymnasium.envs.classic_control.cartpole import CartPoleEnv
    from PIL import Image

    env = CartPoleEnv(render_mode="rgb_array")
    env.reset(seed=0)
    states = states.double().numpy()
    frames = []
    for state in states[::stride]:
        env.state = state.copy()
        img = Image.fromarray(env.render())
        height = round(img.height * width / img.width)
        frames.append(np.asarray(img.resize((width, height), Image.BILINEAR)))
    env.close()
    return frames


def metaworld_render_env(task: str, width: int):
    """An env of ``task`` that renders ``width`` x ``width`` frames (OSMesa when there is no display)."""
    from ..envs.metaworld import make_metaworld_env

    env = make_metaworld_env(task, render_mode="rgb_array", width=width, height=width)
    env.reset(seed=0)
    return env


def render_metaworld_frames(task: str, sim_states: Any, *, stride: int = 5, width: int = 96, env=None
                            ) -> list[np.ndarray]:
    """RGB frames of a MetaWorld segment from its recorded scenes (``[H, D]`` ``sim_state``).

    Args:
        task: the MT1 task the states come from.
        sim_states: ``[H, D]`` from ``("next", "sim_state")``.
        stride: draw every ``stride``-th step.
        width: square frame size in pixels.
        env: a render env to reuse (:func:`metaworld_render_env`); built when None.
    """
    from ..envs.metaworld import set_sim_state

    if env is None:
        env = metaworld_render_env(task, width)
    states = torch.as_tensor(sim_states).double()
    states = states.reshape(states.shape[0], -1).numpy()
    frames = []
    for state in states[::stride]:
        set_sim_state(env.unwrapped, state)
        frames.append(np.ascontiguousarray(env.render()))
    return frames


class SegmentRenderer:
    """Renders segments to animated GIFs in ``cache_dir``, once per segment content.

    A GIF is named ``<segment_id>-<digest>.gif``, the digest a sha256 of the data it is drawn from
    (and of the drawing settings): a second run in the same directory, or another pool, whose
    segment 7 holds other steps gets its own picture, and the same segment is drawn once.

    Args:
        env_name (str): ``"cartpole"`` or ``"metaworld"`` (then give ``task``).
        cache_dir: where the GIFs go; a rendered segment is never drawn again.
        stride (int): draw every ``stride``-th step.
        width (int): frame width in pixels.
        fps (int): playback speed of the GIF.
        observation_key: the segment entry holding CartPole's states.
        task (str | None): MetaWorld's task.
        sim_state_key: the segment entry holding MetaWorld's recorded scenes.

    Examples:
        >>> import tempfile, torch
        >>> from tensordict import TensorDict
        >>> from pref_torchrl.labeler import SegmentRenderer
        >>> seg = TensorDict({"observation": torch.zeros(4, 4), "segment_id": torch.full((4,), 7)}, [4])
        >>> r = SegmentRenderer("cartpole", tempfile.mkdtemp(), stride=2, width=120)
        >>> r.path(seg).name.startswith("7-"), r.path(seg).suffix
        (True, '.gif')
    """

    def __init__(self, env_name: str = "cartpole", cache_dir: str | Path = ".", *, stride: int = 2,
                 width: int = 300, fps: int = 25, observation_key: Any = "observation", task: str | None = None,
                 sim_state_key: Any = ("next", "sim_state")) -> None:
        if env_name not in ("cartpole", "metaworld"):
            raise ValueError(f"env_name={env_name!r} is not allowed: one of ['cartpole', 'metaworld']")
        if env_name == "metaworld" and not task:
            raise ValueError("rendering MetaWorld segments needs the task (task='door-open-v3', ...)")
        if stride < 1 or width < 16 or fps < 1:
            raise ValueError(f"stride={stride}, width={width}, fps={fps}: need stride >= 1, width >= 16, fps >= 1")
        self.env_name = env_name
        self.cache_dir = Path(cache_dir)
        self.stride, self.width, self.fps = int(stride), int(width), int(fps)
        self.observation_key = observation_key
        self.task, self.sim_state_key = task, sim_state_key
        self._env = None  # MetaWorld's render env, built on first use

    def path(self, segment) -> Path:
        """The GIF of one segment (``[H]`` TensorDict with ``segment_id``), rendered if not cached."""
        segment_id = int(torch.as_tensor(segment.get("segment_id")).reshape(-1)[0])
        if self.env_name == "cartpole":
            data = torch.as_tensor(segment.get(self.observation_key))
        else:
            if self.sim_state_key not in segment.keys(include_nested=True):
                raise KeyError(f"segment {segment_id} has no {self.sim_state_key!r}: collect with "
                               f"env.record_sim_state=true (teacher=human turns it on)")
            data = torch.as_tensor(segment.get(self.sim_state_key))
        out = self.cache_dir / f"{segment_id}-{self._digest(data)}.gif"
        if out.exists():
            return out
        if self.env_name == "cartpole":
            frames = render_cartpole_frames(data, stride=self.stride, width=self.width)
        else:
            if self._env is None:
                self._env = metaworld_render_env(self.task, self.width)
            frames = render_metaworld_frames(self.task, data, stride=self.stride, width=self.width, env=self._env)
        from PIL import Image

        self.cache_dir.mkdir(parents=True, exist_ok=True)
        tmp = out.with_name(out.name + ".tmp")
        images = [Image.fromarray(f) for f in frames]
        images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:],
                       duration=round(1000 * self.stride / self.fps),
                       loop=0)
        os.replace(tmp, out)  # a half-written GIF is never served
        logger.debug("rendered segment %d (%d frames) to %s", segment_id, len(frames), out)
        return out

    def _digest(self, data: torch.Tensor) -> str:
        """16 hex digits of a sha256 of what the picture shows: the steps and how they are drawn."""
        arr = data.detach().cpu().contiguous().numpy()
        h = hashlib.sha256(repr((self.env_name, self.task, self.stride, self.width, self.fps, arr.dtype.str,
                                 arr.shape)).encode())
        h.update(arr.tobytes())
        return h.hexdigest()[:16]
