"""Benchmark: the whole online loop's frames per second, what each part of a frame costs,
against a minimal plain-PyTorch SAC update on the same networks and batch.

    python benchmarks/bench_online_loop.py                       # CartPole, preset cartpole_online; ~3 min
    python benchmarks/bench_online_loop.py --preset pendulum_online
    python benchmarks/bench_online_loop.py --device cuda                   # on a GPU (not run here: none lent)

Ours: ``pref_torchrl.trainers.pbrl.train`` on the preset (its agent, reward model and schedule) for
``--frames`` frames with ``--budget`` queries, the trainer's parts timed where they are called
(collection is the rest of the wall time: the env steps, the actor's forward, the collector).
The baseline: a SAC update written in plain PyTorch on the same sizes (the preset's hidden
widths, batch, observation and action dims): tensors preallocated and index-sampled, the actor
and two critics as ``nn.Sequential``, one ``torch.optim.Adam`` over everything, a Polyak target
update by ``torch._foreach_lerp_``; discrete SAC for CartPole, tanh-Gaussian SAC otherwise. Its
rate is what one update per frame (``agent.utd_ratio=1``) could cost at best here. It runs in
alternating blocks with the trainer's own update step (``sample_sac_batch`` + ``_sac_update`` on a
filled buffer; the defaults, ``agent.critics=batched`` and ``agent.update=torchrl``) so that machine noise
hits both, with Adam's three implementations (``foreach``,
the default; ``fused``; the plain for-loop) and, with ``--compile``, ``torch.compile`` of the
plain update's loss.
"""
from __future__ import annotations

import argparse
import contextlib
import logging
import tempfile
import time
from pathlib import Path

import torch
from torch import nn


def _mlp(inp: int, out: int, hidden: tuple[int, ...]) -> nn.Sequential:
    layers, width = [], inp
    for h in hidden:
        layers += [nn.Linear(width, h), nn.ReLU()]
        width = h
    return nn.Sequential(*layers, nn.Linear(width, out))


class PlainSAC:
    """The minimal SAC update: discrete (CartPole) or tanh-Gaussian (continuous), one Adam."""

    def __init__(self, obs_dim: int, act_dim: int, discrete: bool, hidden: tuple[int, ...], batch: int,
                 buffer: int = 20_000, adam: str = "foreach", compile_loss: bool = False, gamma: float = 0.99,
                 tau: float = 0.005, device: str = "cpu") -> None:
        g = torch.Generator().manual_seed(0)
        self.discrete, self.batch, self.gamma, self.tau = discrete, batch, gamma, tau
        self.obs = torch.randn(buffer, obs_dim, generator=g)
        self.next_obs = self.obs + 0.01
        self.reward = torch.randn(buffer, generator=g)
        self.done = torch.zeros(buffer)
        if discrete:
            self.action = torch.randint(act_dim, (buffer,), generator=g)
            q_in, actor_out = obs_dim, act_dim
        else:
            self.action = torch.rand(buffer, act_dim, generator=g) * 2 - 1
            q_in, actor_out = obs_dim + act_dim, 2 * act_dim
        q_out = act_dim if discrete else 1
        self.actor = _mlp(obs_dim, actor_out, hidden)
        self.qs = nn.ModuleList([_mlp(q_in, q_out, hidden) for _ in range(2)])
        self.targets = nn.ModuleList([_mlp(q_in, q_out, hidden) for _ in range(2)])
        self.targets.load_state_dict(self.qs.state_dict())
        for name in ("obs", "next_obs", "reward", "done", "action"):
            setattr(self, name, getattr(self, name).to(device))
        self.actor, self.qs, self.targets = self.actor.to(device), self.qs.to(device), self.targets.to(device)
        self.log_alpha = nn.Parameter(torch.zeros((), device=device))
        self.target_entropy = 0.2 * torch.log(torch.tensor(float(act_dim))) if discrete else -float(act_dim)
        params = [*self.actor.parameters(), *self.qs.parameters(), self.log_alpha]
        kwargs = {"foreach": {"foreach": True}, "fused": {"fused": True}, "loop": {"foreach": False}}[adam]
        self.optimizer = torch.optim.Adam(params, lr=3e-4, **kwargs)
        self.loss = torch.compile(self._loss) if compile_loss else self._loss

    def _policy(self, obs):
        if self.discrete:
            logp = torch.log_softmax(self.actor(obs), -1)
            return logp.exp(), logp
        mean, log_std = self.actor(obs).chunk(2, -1)
        std = log_std.clamp(-5, 2).exp()
        u = mean + std * torch.randn_like(mean)
        a = torch.tanh(u)
        logp = (torch.distributions.Normal(mean, std).log_prob(u) - torch.log1p(-a.pow(2) + 1e-6)).sum(-1)
        return a, logp

    def _loss(self, obs, action, reward, next_obs, done):
        alpha = self.log_alpha.exp().detach()
        with torch.no_grad():
            if self.discrete:
                p_next, logp_next = self._policy(next_obs)
                q_next = torch.min(*(t(next_obs) for t in self.targets))
                v_next = (p_next * (q_next - alpha * logp_next)).sum(-1)
            else:
                a_next, logp_next = self._policy(next_obs)
                x = torch.cat([next_obs, a_next], -1)
                v_next = torch.min(*(t(x).squeeze(-1) for t in self.targets)) - alpha * logp_next
            target = reward + self.gamma * (1 - done) * v_next
        if self.discrete:
            q_taken = [q(obs).gather(-1, action.unsqueeze(-1)).squeeze(-1) for q in self.qs]
            p, logp = self._policy(obs)
            q_pi = torch.min(*(q(obs) for q in self.qs))
            loss_actor = (p * (alpha * logp - q_pi)).sum(-1).mean()
            entropy = -(p * logp).sum(-1).detach()
            loss_alpha = (self.log_alpha * (entropy - self.target_entropy)).mean()
        else:
            x = torch.cat([obs, action], -1)
            q_taken = [q(x).squeeze(-1) for q in self.qs]
            a, logp = self._policy(obs)
            xa = torch.cat([obs, a], -1)
            q_pi = torch.min(*(q(xa).squeeze(-1) for q in self.qs))
            loss_actor = (alpha * logp - q_pi).mean()
            loss_alpha = -(self.log_alpha * (logp.detach() + self.target_entropy)).mean()
        loss_q = sum(((qt - target) ** 2).mean() for qt in q_taken)
        return loss_actor + loss_q + loss_alpha

    def update(self) -> None:
        idx = torch.randint(len(self.obs), (self.batch,), device=self.obs.device)
        loss = self.loss(self.obs[idx], self.action[idx], self.reward[idx], self.next_obs[idx], self.done[idx])
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.optimizer.step()
        with torch.no_grad():
            torch._foreach_lerp_(list(self.targets.parameters()), list(self.qs.parameters()), self.tau)


def _ours(env_cfg: dict, agent_cfg, fused: bool = False, compile_loss: bool = False, update: str | None = None,
          critics: str | None = None, device: str = "cpu"):
    """The trainer's update step (``sample_sac_batch`` + ``_sac_update``) on a filled buffer, its losses computed
    as ``update`` and ``critics`` say (``agent.update``: ``plain``, the default, or ``torchrl``;
    ``agent.critics``: ``separate``, the default, or ``batched``); ``compile_loss``: that forward through
    ``torch.compile``."""
    from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

    from pref_torchrl.envs import env_dims, make_env
    from pref_torchrl.trainers.agent import make_agent, make_loss, make_optimizers, make_qvalue
    from pref_torchrl.trainers.pbrl import _compiler, _sac_update, sample_sac_batch
    from pref_torchrl.trainers.throughput import _random_transitions

    env = make_env(env_cfg, seed=0)
    dims = env_dims(env)
    torch.manual_seed(0)
    actor = make_agent(agent_cfg, env.action_spec, dims, device=device)
    loss, target = make_loss(agent_cfg, actor, make_qvalue(agent_cfg, dims, device), dims, reward_key="reward")
    optimizer = make_optimizers(agent_cfg, loss)
    if fused:
        for group in optimizer.param_groups:
            group["fused"], group["foreach"] = True, False
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(20_000, device=device), batch_size=agent_cfg.batch_size)
    rb.extend(_random_transitions(20_000, dims["observation_dim"], env.action_spec).to(device))
    step = _compiler(compile_loss, update or agent_cfg.update, critics or agent_cfg.critics)(loss)
    return lambda: _sac_update(step, optimizer, target, sample_sac_batch(rb, agent_cfg.batch_size)), dims


@contextlib.contextmanager
def _timed(obj, name: str, totals: dict, key: str):
    """Adds the seconds spent in ``obj.name`` to ``totals[key]`` while the block runs."""
    original = getattr(obj, name)

    def wrapper(*args, **kwargs):
        start = time.perf_counter()
        try:
            return original(*args, **kwargs)
        finally:
            totals[key] += time.perf_counter() - start

    setattr(obj, name, wrapper)
    try:
        yield
    finally:
        setattr(obj, name, original)


def whole_loop(preset: str, frames: int, budget: int, device: str = "cpu") -> tuple[float, dict, int]:
    """(frames per second, seconds per part, frames) of one ``train`` run of the preset, shortened."""
    from hydra import compose, initialize_config_dir
    from torchrl.data import TensorDictReplayBuffer

    from pref_torchrl.config import CONF_DIR
    from pref_torchrl.trainers import pbrl
    from pref_torchrl.transforms import PreferenceReward

    with tempfile.TemporaryDirectory() as run_dir:
        with initialize_config_dir(config_dir=str(Path(CONF_DIR).resolve()), version_base=None):
            cfg = compose(config_name="config", overrides=[
                f"preset={preset}", "method=pebble_disagreement", f"total_frames={frames}", "random_steps=1000",
                "warmup_steps=1000", f"feedback.budget={budget}", f"run_dir={run_dir}", "progress=false",
                "logger=", f"device={device}"])
        totals = dict.fromkeys(["SAC batch sampling", "SAC update (loss, backward, Adam, target)",
                                "query sessions (acquisition, teacher, reward update)", "relabel",
                                "buffer writes (eager labelling)", "evaluation (5 episodes, rho)"], 0.0)
        parts = list(totals)
        with _timed(pbrl, "sample_sac_batch", totals, parts[0]), _timed(pbrl, "_sac_update", totals, parts[1]), \
                _timed(pbrl, "query_and_update", totals, parts[2]), _timed(PreferenceReward, "relabel", totals,
                                                                           parts[3]), \
                _timed(TensorDictReplayBuffer, "extend", totals, parts[4]), _timed(pbrl, "_evaluate", totals, parts[5]):
            start = time.perf_counter()
            summary = pbrl.train(cfg)
            wall = time.perf_counter() - start
    totals["collection (env steps, actor, collector; the rest)"] = wall - sum(totals.values())
    return summary["frames"] / wall, totals, summary["frames"]


#: the presets the benchmark runs, and the env each one's update loops are measured on
PRESETS = {"cartpole_online": "cartpole", "pendulum_online": "pendulum", "drawer_close_online": "drawer_close"}


def preset_settings(preset: str) -> tuple[dict, object]:
    """The preset's env config and its agent settings (:class:`~pref_torchrl.config.AgentConfig`)."""
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from pref_torchrl.config import CONF_DIR, AgentConfig

    with initialize_config_dir(config_dir=str(Path(CONF_DIR).resolve()), version_base=None):
        cfg = OmegaConf.to_container(compose(config_name="config", overrides=[f"preset={preset}"]), resolve=True)
    return cfg["env"], AgentConfig(**cfg["agent"])


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--preset", default="cartpole_online", choices=list(PRESETS))
    p.add_argument("--frames", type=int, default=4000, help="frames of the whole-loop run (> 2000)")
    p.add_argument("--budget", type=int, default=20, help="queries of the whole-loop run")
    p.add_argument("--updates", type=int, default=300, help="updates per update loop per block")
    p.add_argument("--blocks", type=int, default=3)
    p.add_argument("--compile", action="store_true", help="also time torch.compile of the plain update's loss")
    p.add_argument("--device", default="cpu", help="where the networks, batches and buffers live (cuda: a GPU)")
    args = p.parse_args(argv)
    device = torch.device(args.device)  # a bad name fails here, before any run
    if device.type == "cuda" and not torch.cuda.is_available():
        raise SystemExit(f"--device {args.device}: no CUDA device here (torch.cuda.is_available() is False)")
    # a GPU runs its kernels asynchronously: each timed block ends by waiting for them
    sync = torch.cuda.synchronize if device.type == "cuda" else (lambda: None)
    logging.getLogger("torchrl").setLevel(logging.WARNING)
    env_cfg, agent_cfg = preset_settings(args.preset)
    fps, parts, frames = whole_loop(args.preset, args.frames, args.budget, args.device)
    ours, dims = _ours(env_cfg, agent_cfg, device=args.device)
    discrete = dims["discrete"]
    make = lambda **kw: PlainSAC(dims["observation_dim"], dims["action_dim"], discrete, agent_cfg.hidden,  # noqa: E731
                                 agent_cfg.batch_size, device=args.device, **kw).update
    default = f"our trainer's update (the default: {agent_cfg.update}, critics {agent_cfg.critics})"
    loops = {"plain PyTorch SAC update (Adam foreach)": make(),
             "plain PyTorch SAC update (Adam fused)": make(adam="fused"),
             "plain PyTorch SAC update (Adam for-loop)": make(adam="loop"),
             default: ours,
             "our trainer's update, agent.critics=batched (TorchRL's bits)": _ours(env_cfg, agent_cfg,
                                                                                  critics="batched",
                                                                                  device=args.device)[0],
             "our trainer's update, agent.update=torchrl (TorchRL's loss)": _ours(env_cfg, agent_cfg,
                                                                                 update="torchrl",
                                                                                 critics="batched",
                                                                                 device=args.device)[0],
             "our trainer's update, Adam fused": _ours(env_cfg, agent_cfg, fused=True, device=args.device)[0]}
    if args.compile:
        loops["plain PyTorch SAC update, torch.compile'd loss"] = make(compile_loss=True)
        loops["our trainer's update, torch.compile'd loss"] = _ours(env_cfg, agent_cfg, compile_loss=True,
                                                                    device=args.device)[0]
    for step in loops.values():  # warm-up (and compilation)
        for _ in range(10):
            step()
    seconds = dict.fromkeys(loops, 0.0)
    for _ in range(args.blocks):
        for name, step in loops.items():
            sync()
            start = time.perf_counter()
            for _ in range(args.updates):
                step()
            sync()
            seconds[name] += time.perf_counter() - start
    n = args.updates * args.blocks
    base = n / seconds["plain PyTorch SAC update (Adam foreach)"]
    widths = " x ".join(map(str, agent_cfg.hidden))
    print(f"{args.preset} on {args.device}: {'discrete' if discrete else 'continuous'} SAC, {widths} networks, batch "
          f"{agent_cfg.batch_size}; update loops: {n} updates each in {args.blocks} alternating blocks")
    for name, s in seconds.items():
        print(f"  {name:52s} {n / s:7.1f} updates/s = {n / s / base:.2f}x the plain update")
    print(f"whole loop ({frames} frames, {args.budget} queries, utd 1): {fps:.1f} frames/s = {fps / base:.2f}x the "
          f"plain update's rate; per frame:")
    total = sum(parts.values())
    for name, s in sorted(parts.items(), key=lambda kv: -kv[1]):
        print(f"  {name:55s} {1000 * s / frames:6.2f} ms  ({100 * s / total:4.1f}%)")
    # the goal's two numbers, measured in this process: the default update's rate and the whole loop's
    # frames per second, each over the plain eager update's rate
    print(f"ratio: update {n / seconds[default] / base:.2f} frames {fps / base:.2f}")


if __name__ == "__main__":
    main()
