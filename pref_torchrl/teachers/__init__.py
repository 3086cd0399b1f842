"""Teachers answer preference queries; all share the :class:`Teacher` protocol."""
from __future__ import annotations

from .log import LoggedTeacher, PreferenceLog
from .scripted import TEACHER_PRESETS, ScriptedTeacher, Teacher, TeacherConfig

__all__ = ["Teacher", "ScriptedTeacher", "TeacherConfig", "TEACHER_PRESETS", "LoggedTeacher", "PreferenceLog"]
