"""Teachers answer preference queries; all share the :class:`Teacher` protocol."""
from __future__ import annotations

from pathlib import Path

from .human import HumanTeacher
from .log import LoggedTeacher, PreferenceLog
from .replay import ReplayTeacher
from .scripted import TEACHER_PRESETS, ScriptedTeacher, Teacher, TeacherConfig

__all__ = ["Teacher", "ScriptedTeacher", "TeacherConfig", "TEACHER_PRESETS", "LoggedTeacher", "PreferenceLog",
           "HumanTeacher", "ReplayTeacher", "make_teacher"]


def make_teacher(cfg: dict, *, seed: int = 0, log_path=None, env_name: str = "cartpole", budget=None,
                 media_dir=None, task: str | None = None):
    """A teacher from its config group: a B-Pref preset (with knobs), ``human`` or ``replay``.

    Args:
        cfg: ``{"preset": ..., **knobs}`` (already checked by ``trainers.config.check_teacher``).
        seed: scripted teachers' random stream.
        log_path: the run's preference log (the human labeler writes each answer there).
        env_name: what the human labeler renders (``cartpole`` or ``metaworld``, with ``task``).
        budget: shown to the human as progress.
        media_dir: where rendered segments are cached (default: beside the log).
    """
    cfg = dict(cfg)
    preset = cfg.pop("preset")
    if preset == "human":
        from ..labeler import SegmentRenderer

        media = media_dir or Path(log_path).parent / "media"
        small = env_name == "metaworld"  # MuJoCo's software renderer: about 4 frames/s at 96x96
        renderer = SegmentRenderer(env_name, media, stride=cfg.get("render_stride") or (5 if small else 2),
                                   width=cfg.get("render_width") or (128 if small else 300), task=task)
        return HumanTeacher(log_path, renderer, host=cfg.get("host", "127.0.0.1"), port=cfg.get("port", 8765),
                            budget=budget, timeout=cfg.get("timeout"))
    if preset == "replay":
        return ReplayTeacher(cfg["path"], missing=cfg.get("missing", "error"))
    return ScriptedTeacher(preset, seed=seed, **cfg)
