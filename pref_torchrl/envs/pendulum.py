"""Pendulum-v1's scripted swing-up: energy pumping far from the top, PD balancing near it.

The expert of the Pendulum pools (:func:`~pref_torchrl.pools.make.make_pendulum_pool` under
:func:`~pref_torchrl.pools.controllers.swing_up_controller`, the suite's graded pool in
:mod:`pref_torchrl.pools.graded`). Pendulum-v1's observation is ``(cos theta, sin theta,
theta_dot)`` with theta 0 upright; m = l = 1, g = 10.

Examples:
    >>> import torch
    >>> from pref_torchrl.envs.pendulum import swing_up_torque
    >>> swing_up_torque(torch.tensor([1.0, 0.0, 0.0]))   # upright, at rest: nothing to do
    tensor(-0.)
"""
from __future__ import annotations

import torch

__all__ = ["MAX_TORQUE", "swing_up_torque"]

MAX_TORQUE = 2.0  # Pendulum-v1's action bound


def swing_up_torque(observation: torch.Tensor) -> torch.Tensor:
    """The expert's torque in [-2, 2] for one observation ``(cos, sin, theta_dot)``."""
    cos, sin, speed = observation.unbind(-1)
    angle = torch.atan2(sin, cos)  # 0 is upright
    energy = 0.5 * speed**2 + 10.0 * cos  # 10 at rest upright
    if cos > 0.85:
        torque = -(12.0 * angle + 2.5 * speed)
    else:
        torque = 2.0 * (10.0 - energy) * torch.sign(speed + 1e-6)
    return torque.clamp(-MAX_TORQUE, MAX_TORQUE)

