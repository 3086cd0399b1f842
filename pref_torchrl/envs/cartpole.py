"""Fixed-horizon CartPole with a ground-truth reward whose segment returns vary.

CartPole-v1 pays +1 on every step until the episode terminates, so every segment that
does not contain the termination step has exactly the same return: a scripted teacher
comparing two such segments sees a tie, and a learned reward has nothing to rank. This
module keeps the CartPole-v1 physics but removes termination and pays 1 only while the
system is inside the CartPole-v1 "alive" region, so segment returns count the steps
spent upright.
"""
from __future__ import annotations

import logging
import math

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.envs.classic_control.cartpole import CartPoleEnv

__all__ = ["CARTPOLE_ID", "FixedHorizonCartPole", "register_cartpole"]

logger = logging.getLogger(__name__)

CARTPOLE_ID = "pref_torchrl/FixedHorizonCartPole-v0"
"""Gymnasium id under which :class:`FixedHorizonCartPole` is registered."""


class FixedHorizonCartPole(CartPoleEnv):
    """CartPole-v1 dynamics, no termination, reward 1 only while upright and on the track.

    Ground-truth reward (documented choice, see DESIGN.md "Ground truth and benchmarks"):
    after each step, ``reward = 1.0`` if ``|theta| <= 12 deg`` (0.2095 rad) and
    ``|x| <= 2.4`` -- i.e. exactly when CartPole-v1 would *not* terminate -- else ``0.0``.
    ``terminated`` is always ``False``; ``truncated`` becomes ``True`` after ``horizon``
    steps. After leaving the region the cart and pole keep simulating under the same
    equations (the pole swings down and may come back up; the cart may leave the track),
    so no "step() after terminated" warning is ever emitted.

    Why: CartPole-v1's +1/step reward gives the same return to every segment that does
    not cross termination, so preferences between such segments are all ties. Here a
    segment's return is the number of its steps spent in the upright region, which
    varies with policy quality. The "CartPole trap" (a learned reward that cannot tell
    upright from fallen states) sits exactly on that upright/fallen boundary. While the
    pole is upright, trajectories and rewards are identical to CartPole-v1's.

    The observation is CartPole-v1's ``(x, x_dot, theta, theta_dot)`` as float32, but its
    Box is unbounded (``theta`` and ``x`` leave CartPole-v1's declared bounds once the
    pole falls; ``theta`` is not wrapped).

    Args:
        horizon: Steps per episode; ``truncated`` is ``True`` on step ``horizon``.
        continuous: If ``True``, the action is ``Box(-1, 1, (1,))`` and the force is
            ``action * force_mag`` (for continuous SAC); otherwise ``Discrete(2)`` as in
            CartPole-v1 (0: push left, 1: push right).
        render_mode: Passed to :class:`CartPoleEnv` (``None``, ``"human"``, ``"rgb_array"``).

    Examples:
        >>> from pref_torchrl.envs.cartpole import FixedHorizonCartPole
        >>> env = FixedHorizonCartPole(horizon=3)
        >>> obs, info = env.reset(seed=0)
        >>> obs.shape, obs.dtype
        ((4,), dtype('float32'))
        >>> [env.step(1)[1:4] for _ in range(3)]
        [(1.0, False, False), (1.0, False, False), (1.0, False, True)]
        >>> FixedHorizonCartPole(continuous=True).action_space
        Box(-1.0, 1.0, (1,), float32)
    """

    metadata = {**CartPoleEnv.metadata}

    def __init__(
        self, horizon: int = 200, continuous: bool = False, render_mode: str | None = None
    ) -> None:
        if isinstance(horizon, bool) or not isinstance(horizon, (int, np.integer)) or horizon < 1:
            raise ValueError(f"horizon must be an int >= 1, got {horizon!r}")
        super().__init__(render_mode=render_mode)
        self.horizon = int(horizon)
        self.continuous = bool(continuous)
        if self.continuous:
            self.action_space = spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)
        high = np.full(4, np.inf, dtype=np.float32)
        self.observation_space = spaces.Box(-high, high, dtype=np.float32)
        self._elapsed = 0

    def in_region(self, state: np.ndarray | None = None) -> bool:
        """Whether ``state`` (default: the current one) earns reward 1.

        Args:
            state: ``(x, x_dot, theta, theta_dot)``; defaults to ``self.state``.

        Returns:
            ``True`` iff ``|x| <= 2.4`` and ``|theta| <= 12 deg`` (CartPole-v1 not terminated).

        Examples:
            >>> import numpy as np
            >>> from pref_torchrl.envs.cartpole import FixedHorizonCartPole
            >>> env = FixedHorizonCartPole()
            >>> env.in_region(np.zeros(4)), env.in_region(np.array([0.0, 0.0, 0.3, 0.0]))
            (True, False)
        """
        x, _, theta, _ = self.state if state is None else state
        return bool(
            -self.x_threshold <= x <= self.x_threshold
            and -self.theta_threshold_radians <= theta <= self.theta_threshold_radians
        )

    def _force(self, action) -> float:
        if self.continuous:
            a = float(np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[0], -1.0, 1.0))
            return a * self.force_mag
        return self.force_mag if int(action) == 1 else -self.force_mag

    def _integrate(self, force: float) -> None:
        """One CartPole-v1 physics step (same equations as ``CartPoleEnv.step``)."""
        x, x_dot, theta, theta_dot = self.state
        costheta = math.cos(theta)
        sintheta = math.sin(theta)
        temp = (force + self.polemass_length * theta_dot**2 * sintheta) / self.total_mass
        thetaacc = (self.gravity * sintheta - costheta * temp) / (
            self.length * (4.0 / 3.0 - self.masspole * costheta**2 / self.total_mass)
        )
        xacc = temp - self.polemass_length * thetaacc * costheta / self.total_mass
        if self.kinematics_integrator == "euler":
            x = x + self.tau * x_dot
            x_dot = x_dot + self.tau * xacc
            theta = theta + self.tau * theta_dot
            theta_dot = theta_dot + self.tau * thetaacc
        else:  # semi-implicit euler
            x_dot = x_dot + self.tau * xacc
            x = x + self.tau * x_dot
            theta_dot = theta_dot + self.tau * thetaacc
            theta = theta + self.tau * theta_dot
        self.state = np.array((x, x_dot, theta, theta_dot), dtype=np.float64)

    def step(self, action):
        """Advance one step; see the class docstring for reward and truncation."""
        assert self.action_space.contains(
            np.asarray(action, dtype=np.float32) if self.continuous else action
        ), f"{action!r} ({type(action)}) invalid"
        assert self.state is not None, "Call reset before using step method."
        self._integrate(self._force(action))
        self._elapsed += 1
        reward = 1.0 if self.in_region() else 0.0
        truncated = self._elapsed >= self.horizon
        if self.render_mode == "human":
            self.render()
        return np.array(self.state, dtype=np.float32), reward, False, truncated, {}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Reset as CartPole-v1 (state ~ U(-0.05, 0.05)^4) and restart the step count."""
        self._elapsed = 0
        return super().reset(seed=seed, options=options)


def register_cartpole() -> str:
    """Register :class:`FixedHorizonCartPole` with gymnasium (idempotent).

    Returns:
        The id, ``"pref_torchrl/FixedHorizonCartPole-v0"``; ``gymnasium.make(id, horizon=...,
        continuous=...)`` then builds the env (no extra TimeLimit: the env truncates itself).

    Examples:
        >>> import gymnasium
        >>> from pref_torchrl.envs.cartpole import register_cartpole
        >>> env = gymnasium.make(register_cartpole(), horizon=5)
        >>> env.unwrapped.horizon
        5
    """
    if CARTPOLE_ID not in gym.registry:
        gym.register(id=CARTPOLE_ID, entry_point=FixedHorizonCartPole)
        logger.debug("registered %s", CARTPOLE_ID)
    return CARTPOLE_ID
