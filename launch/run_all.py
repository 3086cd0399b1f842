"""Runs every experiment of the report (the thesis's ``run_all``), then aggregates and draws it.

    python launch/run_all.py --scale quick --jobs 2     # ~100 min of sweeps + ~40 min online on our 2-core machine
    python launch/run_all.py --scale full --jobs 32     # one big node
    python launch/run_all.py --scale full --launcher slurm --launcher-override hydra.launcher.partition=cpu
    python launch/run_all.py --scale quick --dry-run    # print the Hydra commands only
    python launch/run_all.py --scale quick --skip-runs  # redo the tables and figures from the runs there

Each experiment is a Hydra multirun of ``launch/reward_benchmark.py`` over methods x seeds
on one pool and teacher. Those with the default settings write into one sweep directory,
``results/<scale>/runs/<pool>/<teacher>/<method>/seed<k>``, so a run shared by two
experiments (hybrid seed 0 is in H1, H2, H3 and the ablations) runs once; an experiment
with its own overrides writes into ``results/<scale>/runs_<name>/``. A killed
``run_all`` resumes where it stopped (jobs with a ``summary.json`` are skipped). ``--jobs N``
splits each multirun's seeds over N processes with one thread each; ``--launcher NAME`` instead
sends each experiment as one multirun through a Hydra launcher (``conf/hydra/launcher/``:
``local`` (joblib, ``--jobs`` workers), ``submitit_local``, ``slurm``, ``slurm_gpu``).

Then ``launch/aggregate.py`` writes one table per experiment under ``results/<scale>/<name>/``
and ``launch/report.py`` draws the report figures into ``results/<scale>/figures/``.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LAUNCH = ROOT / "launch"

H1 = ["hybrid", "pebble_uniform", "seqrank_root"]
H2 = ["seqrank_root", "no_ucb_lcb", "hybrid"]  # SeqRank alone, + dethroning, + UCB/LCB pseudo-labels
H3 = ["seqrank_root", "proximity", "no_ucb_lcb", "hybrid"]  # random vs proximity vs dethroning (+ UCB/LCB)
ABLATIONS = ["hybrid", "hybrid_paired", "no_transitivity", "no_ucb_lcb", "no_dethroning", "threshold",
             "proximity", "seqrank_root", "seqrank_sequential", "pebble_uniform", "pebble_disagreement",
             "pebble_entropy"]
# door-open is learnt within 10-20 queries: evaluate every 2 queries to tell the methods apart
# (the quick scale predates update_at; the feedback scale evaluates every 2 queries up to 20 anyway)
FINE = ("budget=40", "update_every=2", "update_at=null")
# issue 13: every method under one protocol (conf/reward_benchmark.yaml), against PEBBLE uniform
FEEDBACK = ["ranked_insertion", "closure_gain", "lire_insertion", "hybrid", "seqrank_root", "pebble_uniform",
            "pebble_disagreement"]
# the tie-rule comparison: the graph methods most and least touched by ties, against both PEBBLE rules
TIES = ["ranked_insertion", "hybrid", "pebble_uniform", "pebble_disagreement"]


@dataclass(frozen=True)
class Experiment:
    """One Hydra multirun: ``methods`` x ``seeds`` seeds on ``pool`` with ``teacher``."""

    pool: str
    teacher: str
    methods: tuple[str, ...]
    seeds: int
    threshold: float  # rho a run must exceed (H1: 0.9, H3: 0.85)
    what: str
    overrides: tuple[str, ...] = ()  # experiments with their own settings get their own runs directory
    online: bool = False  # SAC runs of ``python -m pref_torchrl`` (``pool`` names the env config)
    reference: str = "hybrid"  # the method the paired tests compare with
    label: str | None = None  # the pool's label in the results, when it is not ``pool`` (pool=path)

    def runs_dir(self, base: Path, name: str) -> Path:
        return base / ("runs" if not (self.overrides or self.online) else f"runs_{name}")


def _e(pool, teacher, methods, seeds, threshold, what, overrides=(), online=False, reference="hybrid", label=None):
    return Experiment(pool, teacher, tuple(methods), seeds, threshold, what, tuple(overrides), online, reference,
                      label)


# a pool of our own in the pool format, made by launch/make_pendulum_pool.py under <out>/pools/
PENDULUM = ("pool.path={pools}/pendulum", "pool.label=pendulum")


SCALES: dict[str, dict[str, Experiment]] = {
    "smoke": {  # the test suite's end-to-end check of this script (with tiny --override settings)
        "h1_cartpole": _e("cartpole", "oracle", ["hybrid", "pebble_uniform"], 2, 0.9, "smoke test"),
    },
    "quick": {
        "h1_cartpole": _e("cartpole", "oracle", H1, 10, 0.9, "H1: queries until rho > 0.9"),
        "h1_door_open": _e("door_open", "oracle", H1, 10, 0.9, "H1 on MetaWorld door-open"),
        "h1_door_open_fine": _e("door_open", "oracle", H1, 10, 0.9, "H1 on door-open, rho every 2 queries", FINE),
        "h2_cartpole": _e("cartpole", "oracle", H2, 10, 0.9, "H2: R_aug and its breakdown"),
        "h2_door_open": _e("door_open", "oracle", H2, 10, 0.9, "H2: R_aug and its breakdown"),
        "h3_cartpole": _e("cartpole", "oracle", H3, 20, 0.85, "H3: share of runs with rho > 0.85 in 100 queries"),
        "noise_mistake": _e("cartpole", "mistake", H1, 5, 0.9, "B-Pref mistake teacher (eps 0.1)"),
        "noise_stoc": _e("cartpole", "stoc", H1, 5, 0.9, "B-Pref stoc teacher"),
        "ablations_cartpole": _e("cartpole", "oracle", ABLATIONS, 3, 0.9, "every method and ablation"),
        "sweep_beta_cartpole": _e("cartpole", "oracle", ["hybrid"], 3, 0.9, "hybrid's UCB/LCB width beta",
                                  ("method.beta=2,3,4",)),
        # reliability: the other B-Pref teachers, and the thesis's mitigations of closure spreading mistakes
        "noise_mistake_03": _e("cartpole", "mistake", H1, 3, 0.9, "B-Pref mistake teacher, eps 0.3",
                               ("+teacher.eps_mistake=0.3",)),
        "noise_skip": _e("cartpole", "skip", H1, 1, 0.9, "B-Pref skip teacher"),
        "noise_equal": _e("cartpole", "equal", H1, 1, 0.9, "B-Pref equal teacher"),
        "noise_myopic": _e("cartpole", "myopic", H1, 1, 0.9, "B-Pref myopic teacher"),
        "mitigation_mistake": _e("cartpole", "mistake", ["hybrid"], 3, 0.9,
                                 "closure mitigations under the mistake teacher",
                                 ("graph=hard,soft,depth2,ratings", "+teacher.eps_mistake=0.1,0.3")),
        "reask_mistake": _e("cartpole", "mistake", ["pebble_uniform"], 3, 0.9,
                            "re-asking contradicted answers (PEBBLE, where contradictions occur)",
                            ("graph=hard,reask", "+teacher.eps_mistake=0.3")),
        "online_cartpole": _e("cartpole", "oracle", H1, 1, 0.9, "SAC from preferences, CartPole, 15k frames, 1 seed",
                              online=True),
        "online_door_open_short": _e("door_open", "oracle", H1, 1, 0.9,
                                     "SAC from preferences, door-open, SHORTENED to 6k frames",
                                     ("total_frames=6000", "eval.every=1000"), online=True),
    },
    "feedback": {  # issue 13: feedback efficiency under the fair protocol, 10 seeds per method and pool
        **{f"feedback_{pool}": _e(pool, "oracle", FEEDBACK, 10, 0.9, f"feedback efficiency, {pool}",
                                  reference="pebble_uniform")
           for pool in ("cartpole", "door_open", "drawer_open", "button_press")},
        "feedback_pendulum": _e("path", "oracle", FEEDBACK, 10, 0.9,
                                "feedback efficiency, a Pendulum swing-up pool of our own (pool=path)", PENDULUM,
                                reference="pebble_uniform", label="pendulum"),
        "ties_first_cartpole": _e("cartpole", "oracle", TIES, 10, 0.9,
                                  "B-Pref's tie rule: an exact tie is answered 'seg_0 wins'", ("teacher.ties=first",),
                                  reference="pebble_uniform"),
        "online_cartpole": _e("cartpole", "oracle", ["ranked_insertion", "hybrid", "pebble_uniform"], 5, 0.9,
                              "SAC from preferences, CartPole (preset cartpole_online)", ("preset=cartpole_online",),
                              online=True, reference="pebble_uniform"),
    },
    "full": {
        "h1_cartpole": _e("cartpole", "oracle", H1, 20, 0.9, "H1: queries until rho > 0.9"),
        "h1_door_open": _e("door_open", "oracle", H1, 20, 0.9, "H1 on MetaWorld door-open"),
        "h1_door_open_fine": _e("door_open", "oracle", H1, 20, 0.9, "H1 on door-open, rho every 2 queries", FINE),
        "h1_drawer_open": _e("drawer_open", "oracle", H1, 20, 0.9, "H1 on MetaWorld drawer-open"),
        "h1_button_press": _e("button_press", "oracle", H1, 20, 0.9, "H1 on MetaWorld button-press"),
        "h2_cartpole": _e("cartpole", "oracle", H2, 20, 0.9, "H2: R_aug and its breakdown"),
        "h2_door_open": _e("door_open", "oracle", H2, 20, 0.9, "H2: R_aug and its breakdown"),
        "h3_cartpole": _e("cartpole", "oracle", H3, 20, 0.85, "H3: share of runs with rho > 0.85 in 100 queries"),
        "noise_mistake": _e("cartpole", "mistake", H1, 20, 0.9, "B-Pref mistake teacher (eps 0.1)"),
        "noise_stoc": _e("cartpole", "stoc", H1, 20, 0.9, "B-Pref stoc teacher"),
        "noise_mistake_door_open": _e("door_open", "mistake", H1, 20, 0.9, "mistake teacher on door-open"),
        "ablations_cartpole": _e("cartpole", "oracle", ABLATIONS, 20, 0.9, "every method and ablation"),
        "ablations_door_open": _e("door_open", "oracle", ABLATIONS, 20, 0.9, "every method and ablation"),
        "sweep_k_cartpole": _e("cartpole", "oracle", ["hybrid"], 20, 0.9, "ensemble size K",
                               ("method.num_members=3,5,7",)),
        "sweep_beta_cartpole": _e("cartpole", "oracle", ["hybrid"], 20, 0.9, "UCB/LCB width beta",
                                  ("method.beta=2,3,4",)),
        "sweep_m_cartpole": _e("cartpole", "oracle", ["hybrid"], 20, 0.9, "candidates per round M",
                               ("num_candidates=20,50,100",)),
        "online_cartpole": _e("cartpole", "oracle", H1, 10, 0.9, "SAC from preferences, CartPole", online=True),
        "online_door_open": _e("door_open", "oracle", H1, 10, 0.9, "PEBBLE-scale SAC, door-open, 10K queries",
                               ("preset=pebble_button_press_10k", "env=door_open"), online=True),
    },
}
FULL_OVERRIDES = ["reward_model.max_steps=300"]  # the full scale trains each update to convergence


def multirun_command(runs_dir: Path, exp: Experiment, seeds: list[int], extra: list[str],
                     launcher: list[str] = ()) -> list[str]:
    sweep = [f"teacher={exp.teacher}", f"method={','.join(exp.methods)}", f"seed={','.join(map(str, seeds))}",
             f"hydra.sweep.dir={runs_dir}"]
    if exp.online:  # the reward-benchmark --override settings do not apply to SAC runs
        return [sys.executable, "-m", "pref_torchrl", "-m", f"env={exp.pool}", *sweep,
                "hydra.sweep.subdir=${method.name}/seed${seed}", "progress=false", "resume=true", *exp.overrides,
                *launcher]
    return [sys.executable, str(LAUNCH / "reward_benchmark.py"), "-m", f"pool={exp.pool}", *sweep,
            *(o.format(pools=runs_dir.parent / "pools") for o in exp.overrides), *extra, *launcher]


def run_experiment(runs_dir: Path, exp: Experiment, jobs: int, extra: list[str], dry_run: bool,
                   launcher: str | None = None, launcher_overrides: list[str] = ()) -> list[int]:
    if launcher:  # one multirun of every seed; the Hydra launcher runs the jobs (locally, or on Slurm)
        over = [f"hydra/launcher={launcher}", *([f"hydra.launcher.n_jobs={jobs}"] if launcher == "local" else []),
                *launcher_overrides]
        cmds = [multirun_command(runs_dir, exp, list(range(exp.seeds)), extra, over)]
    else:  # the seeds split over `jobs` processes, each a sequential multirun
        shards = [list(range(j, exp.seeds, jobs)) for j in range(min(jobs, exp.seeds))]
        cmds = [multirun_command(runs_dir, exp, seeds, extra) for seeds in shards]
    if dry_run:
        for c in cmds:
            print("python " + " ".join(map(str, c[1:])), flush=True)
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
                   help="launcher settings for every sweep, e.g. hydra.launcher.partition=gpu hydra.launcher.timeout_min=600")
    p.add_argument("--only", nargs="*", default=None, help="run only these experiments")
    p.add_argument("--skip-online", action="store_true", help="leave out the SAC (online) experiments")
    p.add_argument("--out", type=Path, default=ROOT / "results")
    p.add_argument("--override", nargs="*", default=[], metavar="KEY=VALUE",
                   help="Hydra overrides for every job, e.g. budget=200 reward_model.max_steps=100")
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
    extra = [*(FULL_OVERRIDES if args.scale == "full" else []), *args.override]
    failed = []
    pendulum = base / "pools" / "pendulum"
    if not args.skip_runs and not args.dry_run and any(PENDULUM[0] in experiments[n].overrides for n in names) \
            and not (pendulum / "pool.json").exists():
        subprocess.run([sys.executable, str(LAUNCH / "make_pendulum_pool.py"), "--out", str(pendulum)], check=True)
    for name in [] if args.skip_runs else names:
        start = time.time()
        exp = experiments[name]
        codes = run_experiment(exp.runs_dir(base, name), exp, args.jobs, extra, args.dry_run, args.launcher,
                               args.launcher_override)
        if any(codes):
            failed.append(name)  # Hydra multirun stops a shard at its first failure; the others go on
        print(f"[run_all] {name}: exit codes {codes}, {time.time() - start:.0f} s", flush=True)
    model_method = "ranked_insertion" if args.scale == "feedback" else "hybrid"
    model_run = [sys.executable, str(LAUNCH / "reward_benchmark.py"), "pool=cartpole", f"method={model_method}",
                 "seed=0", "save_model=true", f"hydra.run.dir={base / 'model_run'}", *extra]
    if args.dry_run:
        print("python " + " ".join(map(str, model_run[1:])))
        return 0
    if not args.skip_runs and subprocess.run(model_run, stdout=subprocess.DEVNULL).returncode:
        failed.append("model_run")  # the run behind figures 5 and 7
    for name in names:
        exp = experiments[name]
        pool = [] if exp.online else ["--pool", exp.label or exp.pool]  # online runs: one env per dir
        subprocess.run([sys.executable, str(LAUNCH / "aggregate.py"), str(exp.runs_dir(base, name)),
                        "--out", str(base / name), *pool, "--teacher", exp.teacher,
                        "--methods", ",".join(exp.methods), "--threshold", str(exp.threshold),
                        "--seeds", str(exp.seeds), "--reference", exp.reference,
                        "--title", exp.what], check=False)
    subprocess.run([sys.executable, str(LAUNCH / "report.py"), str(base)], check=False)
    if failed:
        print(f"[run_all] experiments with failed jobs: {failed} (see their Hydra logs under {base})")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
