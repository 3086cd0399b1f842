"""Runs every experiment of the report (the thesis's ``run_all``), then aggregates and draws it.

    python launch/run_all.py --scale quick --jobs 2     # ~100 min of sweeps + ~40 min online on our 2-core machine
    python launch/run_all.py --scale full --jobs 32     # one big node
    python launch/run_all.py --scale full --launcher slurm --launcher-override hydra.launcher.partition=cpu
    python launch/run_all.py --scale quick --dry-run    # print the Hydra commands only
    python launch/run_all.py --scale quick --skip-runs  # redo the tables and figures from the runs there
    python launch/run_all.py --scale online --jobs 2    # the online tables (CartPole, Pendulum, drawer-close; resumes)
    python launch/run_all.py --scale online_gpu --jobs 1  # the PEBBLE-scale MetaWorld table, on a CUDA machine

Each experiment (``scales.SCALES``) is a Hydra multirun of
``pref-torchrl-benchmark`` over methods x seeds on one pool and
teacher. Those with the default settings write into one sweep directory,
``results/<scale>/runs/<pool>/<teacher>/<method>/seed<k>``, so a run shared by two
experiments (hybrid seed 0 is in H1, H2, H3 and the ablations) runs once; an experiment
with its own overrides writes into ``results/<scale>/runs_<name>/``. A killed
``run_all`` resumes where it stopped (jobs with a ``summary.json`` are skipped); the runs tracked in
``results/<scale>/runs.jsonl.gz`` are written back first, so a clean checkout does not run them again. ``--jobs N``
splits each multirun's seeds over N processes with one thread each; ``--launcher NAME`` instead
sends each experiment as one multirun through a Hydra launcher (``conf/hydra/launcher/``:
``local`` (joblib, ``--jobs`` workers), ``submitit_local``, ``slurm``, ``slurm_gpu``).

Then ``launch/report.py`` writes each experiment's
tables under ``results/<scale>/<name>/`` and draws the report figures into ``results/<scale>/figures/``.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

from pref_torchrl.evaluation.records import RECORD_NAME, unpack_runs

# the scales and their experiments (launch/scales.py), which the report tables from the same list
from scales import ONLINE_RECORDED_WITH, PENDULUM, SCALE_OVERRIDES, SCALES, Experiment

ROOT = Path(__file__).resolve().parents[1]
LAUNCH = ROOT / "launch"
# the reward benchmark's console script, installed beside this python (pip install -e .)
BENCHMARK = str(Path(sys.executable).with_name("pref-torchrl-benchmark"))


def multirun_command(runs_dir: Path, exp: Experiment, seeds: list[int], extra: list[str],
                     launcher: list[str] = (), online_extra: list[str] = ()) -> list[str]:
    method, seed = f"method={','.join(exp.methods)}", f"seed={','.join(map(str, seeds))}"
    # Hydra's sweep runs the first override outermost; seeds added for paired tests (first_seed > 0) run
    # seed by seed, so that a sweep stopped part-way leaves whole pairs
    sweep = [f"teacher={exp.teacher}", *((seed, method) if exp.first_seed else (method, seed)),
             f"hydra.sweep.dir={runs_dir}"]
    if exp.online:  # the reward-benchmark --override settings do not apply to SAC runs
        return [sys.executable, "-m", "pref_torchrl", "-m", f"env={exp.pool}", *sweep,
                "hydra.sweep.subdir=${method.name}/seed${seed}", "progress=false", "resume=true",
                *ONLINE_RECORDED_WITH, *exp.overrides,
                *online_extra, *launcher]
    return [BENCHMARK, "-m", f"pool={exp.pool}", *sweep,
            *(o.format(pools=runs_dir.parent / "pools") for o in exp.overrides), *extra, *launcher]


def run_experiment(runs_dir: Path, exp: Experiment, jobs: int, extra: list[str], dry_run: bool,
                   launcher: str | None = None, launcher_overrides: list[str] = (),
                   online_extra: list[str] = ()) -> list[int]:
    if launcher:  # one multirun of every seed; the Hydra launcher runs the jobs (locally, or on Slurm)
        over = [f"hydra/launcher={launcher}", *([f"hydra.launcher.n_jobs={jobs}"] if launcher == "local" else []),
                *launcher_overrides]
        cmds = [multirun_command(runs_dir, exp, exp.seed_list(), extra, over, online_extra)]
    else:  # the seeds split over `jobs` processes, each a sequential multirun
        seeds = exp.seed_list()
        shards = [seeds[j::jobs] for j in range(min(jobs, len(seeds)))]
        cmds = [multirun_command(runs_dir, exp, seeds, extra, online_extra=online_extra) for seeds in shards]
    if dry_run:
        for c in cmds:
            print(" ".join(["pref-torchrl-benchmark" if c[0] == BENCHMARK else "python", *map(str, c[1:])]), flush=True)
        return [0] * len(cmds)
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"} if jobs > 1 else dict(os.environ)
    procs = [subprocess.Popen(c, env=env, stdout=subprocess.DEVNULL) for c in cmds]
    return [p.wait() for p in procs]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scale", choices=sorted(SCALES), default="quick")
    p.add_argument("--jobs", type=int, default=2, help="parallel processes per experiment")
    p.add_argument("--launcher", default=None,
                   help="run each experiment as one multirun through this Hydra launcher (conf/hydra/launcher/); "
                        "cluster settings by --launcher-override")
    p.add_argument("--launcher-override", nargs="*", default=[], metavar="KEY=VALUE",
                   help="launcher settings for every sweep, e.g. hydra.launcher.partition=gpu "
                        "hydra.launcher.timeout_min=600")
    p.add_argument("--only", nargs="*", default=None, help="run only these experiments")
    p.add_argument("--skip-online", action="store_true", help="leave out the SAC (online) experiments")
    p.add_argument("--out", type=Path, default=ROOT / "results")
    p.add_argument("--override", nargs="*", default=[], metavar="KEY=VALUE",
                   help="Hydra overrides for every reward-benchmark job, e.g. budget=200 reward_model.max_steps=100")
    p.add_argument("--online-override", nargs="*", default=[], metavar="KEY=VALUE",
                   help="Hydra overrides for every SAC (online) job, after the experiment's own, e.g. device=cpu "
                        "total_frames=3000")
    p.add_argument("--seeds", type=int, default=None,
                   help="run this many seeds per method instead of each experiment's own count (a shortcut: "
                        "the tables then say n=this; runs already done are kept)")
    p.add_argument("--dry-run", action="store_true")
    p.add_argument("--skip-runs", action="store_true", help="aggregate and draw what is there")
    args = p.parse_args(argv)
    if args.jobs < 1:
        p.error(f"--jobs must be >= 1, got {args.jobs}")
    if args.seeds is not None and args.seeds < 1:
        p.error(f"--seeds must be >= 1, got {args.seeds}")
    launchers = sorted({f.stem for f in (ROOT / "conf" / "hydra" / "launcher").glob("*.yaml")}
                       | {"joblib", "submitit_local", "submitit_slurm"})  # ours, and the plugins' own
    if args.launcher is not None and args.launcher not in launchers:
        p.error(f"--launcher {args.launcher!r} is not a launcher config; allowed: {launchers} "
                f"(add yours as conf/hydra/launcher/<name>.yaml)")
    if args.launcher_override and not args.launcher:
        p.error("--launcher-override needs --launcher")
    bad = [o for o in args.launcher_override if not o.startswith("hydra.launcher.")]
    if bad:
        p.error(f"--launcher-override takes hydra.launcher.KEY=VALUE settings, got {bad}")
    experiments = SCALES[args.scale]
    if args.seeds is not None:
        experiments = {n: replace(e, seeds=args.seeds) for n, e in experiments.items()}
    unknown = sorted(set(args.only or []) - set(experiments))
    if unknown:
        p.error(f"unknown experiment(s) {unknown} for --scale {args.scale}; allowed: {sorted(experiments)}")
    names = args.only or [n for n, e in experiments.items() if not (args.skip_online and e.online)]
    base = args.out / args.scale
    extra = [*SCALE_OVERRIDES.get(args.scale, []), *args.override]
    failed = []
    if not args.skip_runs and not args.dry_run:  # the tracked runs (the scale's record) are done: not run again
        restored = unpack_runs(base)
        if restored:
            print(f"[run_all] {len(restored)} runs restored from {base / RECORD_NAME}", flush=True)
    pendulum = base / "pools" / "pendulum"
    if not args.skip_runs and not args.dry_run and any(PENDULUM[0] in experiments[n].overrides for n in names) \
            and not (pendulum / "pool.json").exists():
        subprocess.run([sys.executable, str(LAUNCH / "make_pendulum_pool.py"), "--out", str(pendulum)], check=True)
    for name in [] if args.skip_runs else names:
        start = time.time()
        exp = experiments[name]
        codes = run_experiment(exp.runs_dir(base, name), exp, args.jobs, extra, args.dry_run, args.launcher,
                               args.launcher_override, args.online_override)
        if any(codes):
            failed.append(name)  # Hydra multirun stops a shard at its first failure; the others go on
        print(f"[run_all] {name}: exit codes {codes}, {time.time() - start:.0f} s", flush=True)
    model_method = "ranked_insertion" if args.scale == "feedback" else "hybrid"
    model_run = [BENCHMARK, "pool=cartpole", f"method={model_method}",
                 "seed=0", "save_model=true", f"hydra.run.dir={base / 'model_run'}", *extra]
    if args.dry_run:
        if any(not experiments[n].online for n in names):
            print(" ".join(["pref-torchrl-benchmark", *map(str, model_run[1:])]))
        return 0
    # (an online-only scale has no reward-benchmark figure to feed)
    if not args.skip_runs and any(not experiments[n].online for n in names) and \
            subprocess.run(model_run, stdout=subprocess.DEVNULL).returncode:
        failed.append("model_run")  # the run behind figures 5 and 7
    # the tables of the experiments run, from their runs, and the report's figures
    subprocess.run([sys.executable, str(LAUNCH / "report.py"), str(base), "--scale", args.scale,
                    "--only", *names, *(["--seeds", str(args.seeds)] if args.seeds is not None else [])], check=False)
    if failed:
        print(f"[run_all] experiments with failed jobs: {failed} (see their Hydra logs under {base})")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
