"""The human teacher and its tools: segments rendered to animated images, a local web labeler, and
:class:`HumanTeacher`, which asks a person through them."""
from __future__ import annotations

from .render import SegmentRenderer, render_cartpole_frames
from .server import CHOICES, LabelServer, PortInUseError, check_port
from .teacher import HumanTeacher

__all__ = ["CHOICES", "HumanTeacher", "LabelServer", "PortInUseError", "SegmentRenderer", "check_port",
           "render_cartpole_frames"]
