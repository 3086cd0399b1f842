"""A reward-learning demo without RL (about a minute): learn a reward from scripted preferences.

Runs one method of the reward-only loop on the built-in 2-D navigation pool (true reward
``-||s - goal||``) with a scripted teacher, and prints Spearman rho of the learned reward
against the true one on a held-out, return-stratified set after each ensemble update.

    pref-torchrl-demo --method hybrid --budget 40 --seed 0
"""
from __future__ import annotations

import argparse
import logging
import sys
import time

import torch

from .config import METHODS, make_method
from .pools.toy import make_navigation_pool
from .reward import EnsembleTrainer, RewardEnsemble
from .teachers import TEACHER_PRESETS, ScriptedTeacher
from .trainers import CALIBRATIONS, run_reward_learning


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="pref-torchrl-demo", description=__doc__.splitlines()[0])
    p.add_argument("--method", default="hybrid", choices=METHODS)
    p.add_argument("--teacher", default="oracle", choices=sorted(TEACHER_PRESETS))
    p.add_argument("--budget", type=int, default=40, help="teacher queries")
    p.add_argument("--members", type=int, default=5, help="ensemble size K")
    p.add_argument("--beta", type=float, default=3.0)
    p.add_argument("--candidates", type=int, default=50, help="M, candidates per round")
    p.add_argument("--update-every", type=int, default=5, help="queries between ensemble updates")
    p.add_argument("--segments", type=int, default=400)
    p.add_argument("--horizon", type=int, default=20)
    p.add_argument("--max-steps", type=int, default=100,
                   help="gradient steps per update, exactly (the reward benchmark's protocol: no early stop)")
    p.add_argument("--num-cells", default="64,64,64",
                   help="each member's hidden widths, comma-separated (the benchmark's 3 x 64; "
                        "the thesis: 256,256,256)")
    p.add_argument("--calibration", default="none", choices=CALIBRATIONS,
                   help="thesis 3.5.3 mitigations (UCB/LCB methods only)")
    p.add_argument("--eval-size", type=int, default=None,
                   help="held-out segments, stratified by true return (default: a quarter of the pool, at most 100)")
    p.add_argument("--seed", type=int, default=0)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        cells = [int(c) for c in args.num_cells.split(",")]
    except ValueError:
        cells = []
    if not cells or min(cells) < 1:
        parser.error(f"--num-cells takes positive integers separated by commas, got {args.num_cells!r}")
    if args.eval_size is None:
        # at most half of each return bin may be held out (stratified_split): a quarter leaves room
        args.eval_size = min(100, args.segments // 4)
    logging.basicConfig(level=logging.WARNING)
    torch.manual_seed(args.seed)
    pool = make_navigation_pool(num_segments=args.segments, horizon=args.horizon, seed=args.seed)
    ensemble = RewardEnsemble(observation_dim=2, action_dim=2, num_members=args.members, num_cells=cells,
                              seed=args.seed)
    trainer = EnsembleTrainer(ensemble, max_steps=args.max_steps, seed=args.seed)
    teacher = ScriptedTeacher(args.teacher, seed=args.seed)
    method = make_method(args.method, beta=args.beta, queries_per_round=args.update_every, seed=args.seed)
    print(f"pref_torchrl demo: method={args.method} teacher={args.teacher} budget={args.budget} "
          f"K={args.members} M={args.candidates} pool={args.segments}x{args.horizon} (2-D navigation)")
    print(f"{'queries':>7} {'rho':>6} {'human':>5} {'auto':>5} {'trans':>6} {'R_aug':>6} {'auto_prec':>9}")
    start = time.perf_counter()

    def show(log):
        print(f"{log.queries:7d} {log.rho:6.3f} {log.human:5d} {log.auto:5d} {log.transitive:6d} "
              f"{log.r_aug:6.2f} {log.auto_precision:9.3f}", flush=True)

    logs = run_reward_learning(pool, method, ensemble, trainer, teacher, budget=args.budget,
                               num_candidates=args.candidates, update_every=args.update_every,
                               eval_size=args.eval_size, calibration=args.calibration, seed=args.seed,
                               callback=show)
    final = logs[-1]
    print(f"final: rho={final.rho:.3f} after {final.queries} queries "
          f"(R_aug {final.r_aug:.2f}, {time.perf_counter() - start:.1f}s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
