"""Episodes of a :func:`~pref_torchrl.envs.make_env` env without a TensorDict per step (:class:`PlainEnvLoop`).

A step of the ``TransformedEnv`` that ``make_env`` builds (``GymWrapper`` and five transforms) cost 1.3-1.6 ms
on CartPole and Pendulum here against 11-25 microseconds for the gymnasium env's own step: the TensorDicts,
specs and transforms built and checked per step, not the simulator. The online trainer's evaluation episodes
and held-out segments step the env some 3,000 times per 1,000 frames, so they step it here instead: the
wrapper's own readers (``read_action``, ``read_obs``, ``read_reward``, ``read_done``, its info readers) and
the transforms' arithmetic on plain tensors, one TensorDict per episode. Resets stay TorchRL's (``env.reset()``:
its seeding and the transforms' reset), so the episodes are the same bits as ``env.rollout``'s
(``tests/envs/test_plain_loop.py``).

Written by hand because TorchRL has no per-step path without TensorDicts for an unbatched gym env.
"""
from __future__ import annotations

from collections.abc import Callable

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.envs import Compose, GymLikeEnv, TransformedEnv

__all__ = ["PlainEnvLoop", "PlainStepEnv", "rollout_of"]

#: the transforms make_env appends, in order (InitTracker, StepCounter, DoubleToFloat, RewardSum, FiniteCheck)
_MAKE_ENV_TRANSFORMS = ("InitTracker", "StepCounter", "DoubleToFloat", "RewardSum", "FiniteCheck")


class PlainEnvLoop:
    """Runs episodes of a :func:`~pref_torchrl.envs.make_env` env and returns what ``env.rollout`` returns for
    the entries a policy's evaluation and a segment pool read.

    The rollout holds ``observation``, ``action`` and, under ``"next"``, ``observation``, ``reward``,
    ``done``, ``terminated``, ``truncated`` and what the env's info readers write (MetaWorld's ``success``),
    each the same tensor as ``env.rollout``'s. The policy is a ``td -> td`` callable (as for ``env.rollout``:
    it gets a TensorDict of the observation), an object with an ``act(observation)`` method that returns the
    action (:class:`~pref_torchrl.trainers.plain_sac.PlainActor`: no TensorDict at all), or ``None`` for
    random actions (the action spec's ``rand()``, as ``env.rollout`` draws them).

    Args:
        env: an unbatched env built by :func:`~pref_torchrl.envs.make_env` (``TransformedEnv`` over a
            ``GymWrapper`` with its five transforms). Anything else is refused, naming what differs:
            :meth:`supports` says beforehand.

    Examples:
        >>> import torch
        >>> from pref_torchrl.envs import make_env
        >>> from pref_torchrl.envs.plain_loop import PlainEnvLoop
        >>> env = make_env({"name": "pendulum", "horizon": 20})
        >>> _ = env.set_seed(0); _ = torch.manual_seed(0); theirs = env.rollout(20)
        >>> _ = env.set_seed(0); _ = torch.manual_seed(0); ours = PlainEnvLoop(env).rollout(20)
        >>> all(torch.equal(ours[k], theirs[k]) for k in ours.keys(True, True))
        True
    """

    def __init__(self, env) -> None:
        problem = self._problem(env)
        if problem:
            raise ValueError(f"PlainEnvLoop steps an unbatched make_env env; this one has {problem}")
        self.env = env
        self.base = env.base_env
        self.gym = self.base._env
        self.finite_check = env.transform[-1]
        self.action_spec = env.action_spec
        # DoubleToFloat: the base env's float64 entries reach the policy as float32
        self._floats = {key for key, spec in self.base.observation_spec.items(True, True)
                        if spec.dtype == torch.float64}
        self._reward_is_double = self.base.reward_spec.dtype == torch.float64

    @classmethod
    def supports(cls, env) -> bool:
        """Whether ``env`` is one this loop steps (else ``env.rollout`` is the way)."""
        return cls._problem(env) is None

    @staticmethod
    def _problem(env) -> str | None:
        if not isinstance(env, TransformedEnv) or not isinstance(env.base_env, GymLikeEnv):
            return f"type {type(env).__name__} (a TransformedEnv over a GymWrapper is stepped)"
        if env.batch_size != torch.Size([]):
            return f"batch size {tuple(env.batch_size)} (unbatched envs are stepped)"
        names = tuple(type(t).__name__ for t in _transforms(env))
        if names != _MAKE_ENV_TRANSFORMS:
            return f"transforms {list(names)} ({list(_MAKE_ENV_TRANSFORMS)} are stepped)"
        if env.transform[1].max_steps is not None:
            return "a StepCounter with max_steps (its truncation is not stepped)"
        if env.action_keys != ["action"] or env.reward_keys != ["reward"] or env.base_env.wrapper_frame_skip != 1:
            return "other action or reward keys, or a frame skip (one 'action', one 'reward', no skip stepped)"
        return None

    def step(self, action: torch.Tensor) -> tuple[dict, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """One env step: ``(observations {key: tensor}, reward, done, terminated, truncated)``, each as the
        transformed env's step writes it under ``"next"`` (the info readers' entries among the observations)."""
        base = self.base
        step_result = self.gym.step(base.read_action(action))
        obs, reward, terminated, truncated, done, info = base._output_transform(step_result)
        terminated, truncated, done, _ = base.read_done(terminated=terminated, truncated=truncated, done=done)
        reward = base.read_reward(0 if reward is None else reward)
        observations = base.read_obs(obs)
        if base.info_dict_reader and isinstance(info, dict):
            out = TensorDict(observations, batch_size=[])
            for reader in base.info_dict_reader:
                written = reader(info, out)
                out = out if written is None else written
            observations = out.to_dict()
        for key in self._floats.intersection(observations):
            observations[key] = observations[key].to(torch.float32)
        if self._reward_is_double:
            reward = reward.to(torch.float32)
        check = self.finite_check
        check.frames += 1  # FiniteCheck's count of the env's steps, as a transformed step keeps it
        check.check({key: observations.get(key, reward if key == "reward" else None) for key in check.in_keys},
                    f"env frame {check.frames}")
        return observations, reward, done, terminated, truncated

    def rollout(self, max_steps: int, policy: Callable | None = None,
                break_when_any_done: bool = True) -> TensorDictBase:
        """``env.rollout(max_steps, policy, break_when_any_done)``'s entries listed in the class docstring:
        one reset, then steps until ``max_steps`` or (``break_when_any_done``) the episode's end; without it a
        finished episode is reset and stepping goes on, as ``env.rollout`` does (but not after the last step)."""
        observation = self.env.reset().get("observation")
        act = getattr(policy, "act", None)
        rows: dict[str, list] = {"observation": [], "action": []}
        nexts: dict[str, list] = {}
        for step in range(max_steps):
            if policy is None:
                action = self.action_spec.rand()
            elif act is not None:
                action = act(observation)
            else:
                action = policy(TensorDict({"observation": observation}, batch_size=[])).get("action")
            observations, reward, done, terminated, truncated = self.step(action)
            rows["observation"].append(observation)
            rows["action"].append(action)
            for key, value in (*observations.items(), ("reward", reward), ("done", done),
                               ("terminated", terminated), ("truncated", truncated)):
                nexts.setdefault(key, []).append(value)
            observation = observations["observation"]
            if bool(done.any()):
                if break_when_any_done:
                    break
                if step < max_steps - 1:  # (env.rollout does not reset after its last step)
                    observation = self.env.reset().get("observation")
        n = len(rows["action"])
        stacked = {key: torch.stack(values) for key, values in rows.items()}
        stacked["next"] = {key: torch.stack(values) for key, values in nexts.items()}
        return TensorDict(stacked, batch_size=[n])



def rollout_of(env) -> Callable:
    """``env.rollout``'s stand-in for ``env``: :meth:`PlainEnvLoop.rollout` where the loop steps it (make_env's
    envs: the same episodes, a quarter of the seconds on CartPole), else ``env.rollout`` itself."""
    return PlainEnvLoop(env).rollout if PlainEnvLoop.supports(env) else env.rollout


def _transforms(env) -> tuple:
    """A TransformedEnv's transforms in order (its ``transform`` is a ``Compose``, or one transform)."""
    return tuple(env.transform) if isinstance(env.transform, Compose) else (env.transform,)


class PlainStepEnv(TransformedEnv):
    """The ``TransformedEnv`` :func:`~pref_torchrl.envs.make_env` returns: its step computes the five
    transforms' entries on plain tensors (:meth:`PlainEnvLoop.step`) instead of building and transforming the
    wrapper's TensorDict; everything else (specs, resets, seeding, ``rollout``, collectors) is
    ``TransformedEnv``'s. The same next TensorDict, to the bit (``tests/envs/test_plain_loop.py``); a step of
    a collector's CartPole frame took 1.39 ms instead of 2.01 here. With other transforms appended, or for a
    partial step, ``TransformedEnv``'s own step runs.

    Args:
        base_env: the ``GymWrapper`` (then append make_env's transforms, as for ``TransformedEnv``).

    Examples:
        >>> from pref_torchrl.envs import make_env
        >>> env = make_env({"name": "cartpole", "horizon": 5})
        >>> type(env).__name__, env.rollout(10)["next", "step_count"][-1].item()
        ('PlainStepEnv', 5)
    """

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        loop = self.__dict__.get("_plain_loop")
        transforms = _transforms(self)
        if loop is None or self.__dict__.get("_plain_transforms") != transforms:
            loop = PlainEnvLoop(self) if PlainEnvLoop.supports(self) else False
            self.__dict__["_plain_loop"], self.__dict__["_plain_transforms"] = loop, transforms
        keys = tensordict.keys()
        if loop is False or "_step" in keys or "next" in keys:
            return super()._step(tensordict)
        observations, reward, done, terminated, truncated = loop.step(tensordict.get("action"))
        # InitTracker, StepCounter and RewardSum's step entries, as those transforms compute them
        observations.update(reward=reward, done=done, terminated=terminated, truncated=truncated,
                            is_init=torch.zeros(done.shape, dtype=torch.bool, device=done.device),
                            step_count=tensordict.get("step_count") + 1,
                            episode_reward=tensordict.get("episode_reward", 0.0) + reward)
        return TensorDict(observations, batch_size=self.batch_size, device=self.device)
