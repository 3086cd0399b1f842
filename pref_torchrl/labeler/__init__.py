"""A human teacher's tools: segments rendered to animated images and a local web labeler."""
from __future__ import annotations

from .render import SegmentRenderer, render_cartpole_frames
from .server import CHOICES, LabelServer, PortInUseError, check_port

__all__ = ["CHOICES", "LabelServer", "PortInUseError", "SegmentRenderer", "check_port", "render_cartpole_frames"]
