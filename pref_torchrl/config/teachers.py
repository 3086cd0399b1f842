"""The teacher group: its check (a preset name plus overrides of its knobs, ``conf/teacher/``) and the
teacher it builds (:func:`make_teacher`: a scripted B-Pref preset, a saved log's replay, or a person
through the web labeler; the teachers and the labeler are imported when one is built)."""
from __future__ import annotations

from dataclasses import asdict, fields
from pathlib import Path
from typing import Any

from .paths import conf_file
from .validate import int_at_least, number, require

__all__ = ["HUMAN_TEACHERS", "check_teacher", "make_teacher"]

#: teachers that are not B-Pref presets, with their keys and defaults (:func:`check_teacher` checks them);
#: render_stride / render_width None: 2 and 300 px for CartPole, 5 and 128 px for MetaWorld
HUMAN_TEACHERS: dict[str, dict] = {
    "human": {"host": "127.0.0.1", "port": 8765, "timeout": None, "render_stride": None, "render_width": None},
    "replay": {"path": None, "missing": "error"},
}


def _packaged_teacher(preset: Any) -> dict:
    """The knobs ``conf/teacher/<preset>.yaml`` sets (e.g. ``ties: equal``), so that a teacher given as
    a dict (``{"preset": "oracle"}``) answers as the same preset chosen on the command line."""
    from omegaconf import OmegaConf

    if not isinstance(preset, str) or not conf_file("teacher", preset).is_file():
        return {}
    node = OmegaConf.load(conf_file("teacher", preset))
    return {k: node[k] for k in node if k != "preset" and not OmegaConf.is_missing(node, k)}


def check_teacher(t: dict, where: str = "teacher.") -> dict:
    """Checks a teacher group (a preset name plus overrides of its knobs); returns it with the preset first.

    Examples:
        >>> from pref_torchrl.config import check_teacher
        >>> check_teacher({"preset": "mistake", "eps_mistake": 0.3})["eps_mistake"]
        0.3
        >>> check_teacher({"preset": "mistake", "eps_mistake": 1.2})
        Traceback (most recent call last):
        ...
        ValueError: teacher.eps_mistake=1.2 is not allowed: must be in [0, 1] (a probability or a share)
    """
    from ..teachers import TEACHER_PRESETS, TeacherConfig
    from ..teachers.scripted import TIE_RULES

    t = dict(t)
    preset = t.pop("preset", "oracle")
    t = {**_packaged_teacher(preset), **t}  # a preset named in a dict gets what its conf/teacher/ YAML gives
    if preset in HUMAN_TEACHERS:
        return _check_human_teacher(preset, t, where, HUMAN_TEACHERS[preset])
    require(preset in TEACHER_PRESETS, f"{where}preset", preset,
            f"one of {sorted([*TEACHER_PRESETS, *HUMAN_TEACHERS])}")
    allowed = {f.name for f in fields(TeacherConfig)}
    bad = sorted(set(t) - allowed)
    require(not bad, where.rstrip("."), bad, f"teacher overrides must be among {sorted(allowed)}")
    for key in t:
        if key == "ties":
            require(t[key] in TIE_RULES, f"{where}ties", t[key], f"one of {list(TIE_RULES)}")
        else:
            number(t, key, where)
    for key in ("eps_mistake", "eps_skip", "eps_equal"):
        if key in t:
            require(0 <= t[key] <= 1, f"{where}{key}", t[key], "must be in [0, 1] (a probability or a share)")
    if "gamma" in t:
        require(0 < t["gamma"] <= 1, f"{where}gamma", t["gamma"], "must be in (0, 1] (the myopic discount)")
    if "noise_std" in t:
        require(t["noise_std"] >= 0, f"{where}noise_std", t["noise_std"], "must be >= 0")
    TeacherConfig(**{**asdict(TEACHER_PRESETS[preset]), **t}).validate()  # the presets themselves
    return {"preset": preset, **t}


def _check_human_teacher(preset: str, t: dict, where: str, allowed: dict) -> dict:
    from ..teachers import PreferenceLog, ReplayTeacher

    bad = sorted(set(t) - set(allowed))
    require(not bad, where.rstrip("."), bad, f"teacher={preset} takes only {sorted(allowed)}")
    t = {**allowed, **t}
    if preset == "human":
        require(isinstance(t["host"], str) and t["host"], f"{where}host", t["host"], "must be a host name or address")
        require(isinstance(t["port"], int) and not isinstance(t["port"], bool) and 0 <= t["port"] <= 65535,
                f"{where}port", t["port"], "must be an integer in [0, 65535] (0: any free port)")
        if t["timeout"] is not None:
            require(number(t, "timeout", where) > 0, f"{where}timeout", t["timeout"], "must be > 0 seconds, or null")
        if t["render_stride"] is not None:  # null: 2 for CartPole, 5 for MetaWorld
            int_at_least(t, "render_stride", where, 1)
        if t["render_width"] is not None:  # null: 300 px for CartPole, 128 for MetaWorld (software rendering)
            int_at_least(t, "render_width", where, 16)
        from ..labeler.server import check_port

        check_port(t["host"], t["port"], f"{where}port=N")  # a busy port is named before the env is built
    else:
        require(isinstance(t["path"], str) and Path(t["path"]).is_file(), f"{where}path", t["path"],
                "must be an existing preference log (preferences.jsonl)")
        require(t["missing"] in ReplayTeacher.MISSING, f"{where}missing", t["missing"],
                f"one of {list(ReplayTeacher.MISSING)}")
        PreferenceLog(t["path"]).read()  # every record checked now, not after the warm-up
    return {"preset": preset, **t}


def make_teacher(cfg: dict, *, seed: int = 0, log_path=None, env_name: str = "cartpole", budget=None,
                 media_dir=None, task: str | None = None):
    """A teacher from its config group: a B-Pref preset (with knobs), ``human`` or ``replay``.

    Args:
        cfg: ``{"preset": ..., **knobs}`` (already checked by :func:`check_teacher`).
        seed: scripted teachers' random stream.
        log_path: the run's preference log (the human labeler writes each answer there).
        env_name: what the human labeler renders (``cartpole`` or ``metaworld``, with ``task``).
        budget: shown to the human as progress.
        media_dir: where rendered segments are cached (default: beside the log).
    """
    from ..teachers import ReplayTeacher, ScriptedTeacher

    cfg = dict(cfg)
    preset = cfg.pop("preset")
    if preset not in HUMAN_TEACHERS:
        return ScriptedTeacher(preset, seed=seed, **cfg)
    cfg = {**HUMAN_TEACHERS[preset], **cfg}
    if preset == "replay":
        return ReplayTeacher(cfg["path"], missing=cfg["missing"])
    from ..labeler import HumanTeacher, SegmentRenderer

    small = env_name == "metaworld"  # MuJoCo's software renderer: about 8 frames/s at 128 px here
    renderer = SegmentRenderer(env_name, media_dir or Path(log_path).parent / "media", task=task,
                               stride=cfg["render_stride"] or (5 if small else 2),
                               width=cfg["render_width"] or (128 if small else 300))
    return HumanTeacher(log_path, renderer, host=cfg["host"], port=cfg["port"], budget=budget, timeout=cfg["timeout"])
