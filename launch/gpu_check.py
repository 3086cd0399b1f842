"""A short MetaWorld check on a GPU (or the CPU): updates/s, memory, and a 1M-step wall-time estimate.

    python launch/gpu_check.py                               # device=auto, door_open_10k, ~5 min on an H100
    python launch/gpu_check.py --device cpu --frames 3000    # the same figures for this machine
    python launch/gpu_check.py --out gpu_check.json          # also as JSON

Sized for a 10-minute window. It runs, on one device, with the networks of a MetaWorld budget
preset (``conf/preset/``, default ``door_open_10k``: 3x256 SAC with batch 512, 3 reward members):

1. SAC updates per second (the trainer's ``_sac_update`` on a buffer on the device);
2. collection frames per second (the trainer's ``Collector`` with the SAC actor);
3. one eager relabel of a full replay buffer (``buffer_size`` transitions);
4. a real training run of ``--frames`` env steps (``pref_torchrl.trainers.pbrl.train``): random
   steps, the entropy warm-up, then query sessions of ``--queries`` queries every 1000 steps,
   timing each session (queries + ensemble update) and the peak GPU memory;

and prints the estimate for the preset's full run: ``total_frames x (1 / collect + utd / updates)``
plus, per query session, the measured session time scaled to the preset's queries per session,
an ensemble update of ``max_steps`` steps at the measured rate (an upper bound) and one relabel. It is an extrapolation
from a few thousand steps: later sessions train on more labels (bounded by ``max_steps``).
"""
from __future__ import annotations

import argparse
import json
import logging
import statistics
import sys
import tempfile
import time
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]


class _Sessions(logging.Handler):
    """Collects the trainer's ``query_session`` log records (their JSON has the seconds)."""

    def __init__(self) -> None:
        super().__init__()
        self.records: list[dict] = []

    def emit(self, record: logging.LogRecord) -> None:
        msg = record.getMessage()
        if msg.startswith("query_session "):
            self.records.append(json.loads(msg.split(" ", 1)[1]))


def compose_preset(preset: str, method: str, overrides: list[str]) -> dict:
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base=None):
        cfg = compose("config", overrides=[f"preset={preset}", f"method={method}", *overrides])
    return OmegaConf.to_container(cfg, resolve=True)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--device", default="auto", help="auto | cpu | cuda[:N]")
    p.add_argument("--preset", default="door_open_10k")
    p.add_argument("--method", default="hybrid")
    p.add_argument("--frames", type=int, default=6000, help="env steps of the short training run")
    p.add_argument("--queries", type=int, default=20, help="queries per session in the short run")
    p.add_argument("--random-steps", type=int, default=1000, help="of the short run")
    p.add_argument("--warmup-steps", type=int, default=1000, help="entropy warm-up steps of the short run")
    p.add_argument("--query-every", type=int, default=1000, help="env steps between the short run's sessions")
    p.add_argument("--episode-steps", type=int, default=None,
                   help="episode length of the short run (default: the preset's)")
    p.add_argument("--updates", type=int, default=500, help="SAC updates timed in step 1")
    p.add_argument("--ensemble-steps", type=int, default=30, help="reward-ensemble steps timed in step 3")
    p.add_argument("--out", type=Path, default=None, help="also write the figures as JSON here")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(message)s")

    from pref_torchrl.config import parse_config
    from pref_torchrl.envs import env_dims, make_env
    from pref_torchrl.reward import RewardEnsemble
    from pref_torchrl.trainers.agent import AgentConfig
    from pref_torchrl.trainers.pbrl import resolve_device, train
    from pref_torchrl.trainers.throughput import collection_rate, ensemble_step_rate, relabel_seconds, sac_update_rate

    full = parse_config(compose_preset(args.preset, args.method, []))  # the preset as a user runs it
    device = resolve_device(args.device)
    cuda = torch.device(device).type == "cuda"
    report: dict = {"preset": args.preset, "method": args.method, "device": str(device),
                    "device_name": torch.cuda.get_device_name(device) if cuda else "cpu",
                    "torch": torch.__version__, "threads": torch.get_num_threads()}
    print(f"device: {report['device_name']} ({device}), torch {torch.__version__}, preset {args.preset}", flush=True)

    agent = AgentConfig(**{**full.agent, "hidden": tuple(full.agent["hidden"])})
    start = time.perf_counter()
    report["sac_updates_per_s"] = sac_update_rate(full.env, agent, updates=args.updates, device=device)
    print(f"1. SAC updates ({len(agent.hidden)}x{agent.hidden[0]}, batch {agent.batch_size}): "
          f"{report['sac_updates_per_s']:.1f} /s", flush=True)
    report["collect_frames_per_s"] = collection_rate(full.env, 1, batches=2, agent_cfg=agent, device=device)
    print(f"2. collection (1 env, SAC actor): {report['collect_frames_per_s']:.0f} frames/s", flush=True)
    env = make_env(full.env, seed=0)
    dims = env_dims(env)
    ens = RewardEnsemble(dims["observation_dim"], dims["action_dim"], num_members=full.method["num_members"],
                         num_actions=dims["num_actions"], seed=0).to(device)
    report["relabel_s"] = relabel_seconds(ens, full.buffer_size, env.action_spec, device=device)
    print(f"3. eager relabel of {full.buffer_size:,} transitions: {report['relabel_s']:.2f} s", flush=True)
    rm = full.reward_model
    report["ensemble_steps_per_s"] = ensemble_step_rate(ens, batch_size=rm["batch_size"], steps=args.ensemble_steps,
                                                        segment_length=full.feedback["segment_length"], device=device)
    print(f"   reward-ensemble training: {report['ensemble_steps_per_s']:.1f} steps/s (K={full.method['num_members']}, "
          f"batch {rm['batch_size']}; at most {rm['max_steps']} steps per session)", flush=True)

    # 4. a real run, the preset's networks, a few thousand steps
    sessions = _Sessions()
    logging.getLogger("pref_torchrl.trainers.pbrl").addHandler(sessions)
    logging.getLogger("pref_torchrl.trainers.pbrl").setLevel(logging.INFO)
    if cuda:
        torch.cuda.reset_peak_memory_stats(device)
    with tempfile.TemporaryDirectory() as run_dir:
        short = compose_preset(args.preset, args.method, [
            f"total_frames={args.frames}", f"random_steps={args.random_steps}", f"warmup_steps={args.warmup_steps}",
            f"feedback.query_every={args.query_every}",
            f"feedback.queries_per_session={args.queries}", f"feedback.budget={10 * args.queries}",
            f"eval.every={args.frames}", "eval.heldout_segments=20", "progress=false", "logger=", f"run_dir={run_dir}",
            f"device={args.device}",
            *([f"env.max_episode_steps={args.episode_steps}"] if args.episode_steps else [])])
        t0 = time.perf_counter()
        summary = train(short)
        report["short_run_s"] = time.perf_counter() - t0
    report["short_run_frames"] = summary["frames"]
    report["short_run_queries"] = summary["queries"]
    secs = [s["seconds"] for s in sessions.records]
    report["session_s_median"] = statistics.median(secs) if secs else float("nan")
    report["session_queries"] = args.queries
    report["peak_gpu_memory_gib"] = torch.cuda.max_memory_allocated(device) / 2**30 if cuda else None
    print(f"4. training run: {summary['frames']} frames, {summary['queries']} queries in {len(secs)} sessions, "
          f"{report['short_run_s']:.0f} s; median session {report['session_s_median']:.1f} s for {args.queries} "
          f"queries", flush=True)
    if cuda:
        print(f"   peak GPU memory: {report['peak_gpu_memory_gib']:.2f} GiB", flush=True)

    # the preset's full run, extrapolated
    frames, utd = full.total_frames, agent.utd_ratio
    # a session: its queries at the measured rate, and an ensemble update that may run to max_steps
    # (the short run's early sessions stop early; late ones need not)
    per_session = (report["session_s_median"] * full.feedback["queries_per_session"] / args.queries
                   + rm["max_steps"] / report["ensemble_steps_per_s"])
    n_sessions = min(-(-full.feedback["budget"] // full.feedback["queries_per_session"]),
                     (frames - full.random_steps - full.warmup_steps) // full.feedback["query_every"] + 1)
    hours = (frames / report["collect_frames_per_s"] + frames * utd / report["sac_updates_per_s"]
             + n_sessions * (per_session + report["relabel_s"])) / 3600
    report.update({"estimate_sessions": n_sessions, "estimate_hours": hours, "estimate_frames": frames,
                   "wall_s": time.perf_counter() - start})
    print(f"estimate for {args.preset} ({frames:,} frames, {n_sessions} sessions): {hours:.1f} h on this device "
          f"({report['wall_s']:.0f} s for this check)", flush=True)
    if args.out:
        args.out.write_text(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
