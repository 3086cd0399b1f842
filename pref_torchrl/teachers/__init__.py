"""Teachers answer preference queries; all share the :class:`Teacher` protocol.

The scripted teachers, a saved log's replay and the preference log every answer goes to live here; the
human teacher lives with its web labeler (:class:`pref_torchrl.labeler.HumanTeacher`), above this
package, and a teacher is built from its config group by :func:`pref_torchrl.config.make_teacher`.
"""
from __future__ import annotations

from .log import LoggedTeacher, LogLocked, PreferenceLog
from .replay import ReplayTeacher
from .scripted import TEACHER_PRESETS, ScriptedTeacher, Teacher, TeacherConfig

__all__ = ["Teacher", "ScriptedTeacher", "TeacherConfig", "TEACHER_PRESETS", "LoggedTeacher",
           "PreferenceLog", "LogLocked", "ReplayTeacher"]
