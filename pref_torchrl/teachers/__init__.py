"""Teachers answer preference queries; all share the :class:`Teacher` protocol."""
from __future__ import annotations

from pathlib import Path

from .human import HumanTeacher
from .log import LoggedTeacher, LogLocked, PreferenceLog
from .replay import ReplayTeacher
from .scripted import TEACHER_PRESETS, ScriptedTeacher, Teacher, TeacherConfig

__all__ = ["Teacher", "ScriptedTeacher", "TeacherConfig", "TEACHER_PRESETS", "HUMAN_TEACHERS", "LoggedTeacher",
           "PreferenceLog", "LogLocked", "HumanTeacher", "ReplayTeacher", "make_teacher"]

#: teachers that are not B-Pref presets, with their keys and defaults (``pref_torchrl.config.check_teacher``
#: checks them); render_stride / render_width None: 2 and 300 px for CartPole, 5 and 128 px for MetaWorld
HUMAN_TEACHERS: dict[str, dict] = {
    "human": {"host": "127.0.0.1", "port": 8765, "timeout": None, "render_stride": None, "render_width": None},
    "replay": {"path": None, "missing": "error"},
}


def make_teacher(cfg: dict, *, seed: int = 0, log_path=None, env_name: str = "cartpole", budget=None,
                 media_dir=None, task: str | None = None):
    """A teacher from its config group: a B-Pref preset (with knobs), ``human`` or ``replay``.

    Args:
        cfg: ``{"preset": ..., **knobs}`` (already checked by ``config.check_teacher``).
        seed: scripted teachers' random stream.
        log_path: the run's preference log (the human labeler writes each answer there).
        env_name: what the human labeler renders (``cartpole`` or ``metaworld``, with ``task``).
        budget: shown to the human as progress.
        media_dir: where rendered segments are cached (default: beside the log).
    """
    cfg = dict(cfg)
    preset = cfg.pop("preset")
    if preset not in HUMAN_TEACHERS:
        return ScriptedTeacher(preset, seed=seed, **cfg)
    cfg = {**HUMAN_TEACHERS[preset], **cfg}
    if preset == "replay":
        return ReplayTeacher(cfg["path"], missing=cfg["missing"])
    from ..labeler import SegmentRenderer

    small = env_name == "metaworld"  # MuJoCo's software renderer: about 8 frames/s at 128 px here
    renderer = SegmentRenderer(env_name, media_dir or Path(log_path).parent / "media", task=task,
                               stride=cfg["render_stride"] or (5 if small else 2),
                               width=cfg["render_width"] or (128 if small else 300))
    return HumanTeacher(log_path, renderer, host=cfg["host"], port=cfg["port"], budget=budget, timeout=cfg["timeout"])
