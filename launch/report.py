"""The report of a ``run_all`` results directory: its experiment tables, regenerated from the runs, and its figures.

    python launch/report.py results/feedback                 # every table of the scale, tables.md, the figures
    python launch/report.py results/feedback --tables-only   # the tables alone (no pools or model needed)
    python launch/report.py results/quick --figures-only     # the figures alone (the tables as measured stay)

**Runs.** The runs of a scale are tracked as one record, ``<dir>/runs.jsonl.gz``
(:mod:`pref_torchrl.evaluation.records`): the report first writes back the runs of the record that are not on
disk, byte for byte, and, after the tables, records the runs on disk (new runs included).

**Tables.** For each experiment of the scale the directory is named after (``results/feedback``
-> ``run_all --scale feedback``, :data:`scales.SCALES`; ``--scale``
names another), ``pref-torchrl-aggregate`` rewrites ``<dir>/<experiment>/`` (``results.csv``,
``results.md``, ``runs.csv``, ``rho_vs_queries.png`` and an untracked ``.pdf``) from the runs below ``<dir>`` alone, and
``<dir>/<experiment>_at_<t>/`` for an experiment also tabled at a higher threshold ``t``; the
compact tables of results/feedback/README.md (``python launch/feedback_tables.py``) go to ``<dir>/tables.md``.
Pass the directory as a relative path from the checkout's top (``results/feedback``): each run's
directory is written into ``runs.csv`` as given.

**Figures.** ``<dir>/figures/fig{0..8}_*.pdf`` (vector) and ``.png``:

0. each pool's true-return histogram with its stratified held-out set;
1. the component graph, drawn from the library's classes;
2. rho vs queries (mean, 95% band, line at 0.9) for each H1 experiment of the scale named by
   the directory (``results/quick`` -> run_all's quick scale; any other: one per pool found);
3. the augmentation breakdown (H2): labels per human label by source, with auto-label precision
   (and ``fig3b``: R_aug after every query round);
4. ablation bars: final rho per method (mean with 95% t-CI and IQM with 95% bootstrap CI);
5. the CartPole decision boundary of the model run (``<dir>/model_run/model.pt``, written by
   ``pref-torchrl-benchmark save_model=true``), queried pairs marked;
6. the calibration scatter of checkpoint 1 (uncertainty vs held-out pair error, regression line);
7. the model run's preference graph, edges coloured by source;
8. the closure mitigations under the mistake teacher (``runs_mitigation_mistake``): final rho
   (``fig8a``) and wrong transitive labels per wrong answer (``fig8b``) per graph setting.

A figure whose runs are missing is skipped with a message, never drawn from nothing.
Matplotlib is imported when the first figure is drawn.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import feedback_tables as tables
from pref_torchrl.evaluation import aggregate, records
from pref_torchrl.evaluation.aggregate import base_method, load_runs, select_runs
from scales import SCALES, Experiment

__all__ = ["H2_METHODS", "draw_figures", "load_model_run", "main", "write_tables"]

H2_METHODS = ["seqrank_root", "no_ucb_lcb", "proximity", "threshold", "hybrid", "hybrid_paired"]  # those there are


def load_model_run(path: Path):
    """The reward ensemble and preference graph of a model run's ``model.pt`` (``save_model=true``)."""
    from pref_torchrl.graph import PreferenceGraph
    from pref_torchrl.reward import RewardEnsemble
    from pref_torchrl.trainers.checkpoint import load_checkpoint

    try:  # loaded without running code from the file (weights_only)
        state = load_checkpoint(path)
    except ValueError as err:
        raise ValueError(f"{err}\n(a model.pt written before checkpoint version 2: rerun the model run with "
                         "skip_done=false, or run_all after deleting its summary.json)") from None
    graph = PreferenceGraph()
    graph.load_state_dict(state["graph"])
    ensemble = RewardEnsemble(**state["ensemble_args"])
    ensemble.load_state_dict(state["ensemble"])
    return ensemble, graph


def write_tables(results: Path, experiments: dict[str, Experiment], seeds: int | None = None) -> list[str]:
    """Aggregates each experiment's tables into ``results`` and writes ``tables.md``; the tables not written.

    Each table is one ``pref-torchrl-aggregate`` call (its table and warnings go to stdout/stderr).
    """
    failed = []
    for name, exp in experiments.items():
        for args in exp.aggregate_args(results, name, seeds):
            if aggregate.main(args):
                failed.append(Path(args[2]).name)
    names = tables.experiments(results) if results.is_dir() else []
    if names:
        (results / "tables.md").write_text(tables.tables_markdown(results, names))
    return failed


def _without_screened_out(experiments: dict[str, Experiment], results: Path,
                          screens: list[str]) -> dict[str, Experiment]:
    """``experiments`` less those of pools the screen left out that were never run, which are named on stderr:
    the suite runs only the pools that pass the screen, so their having no runs is the protocol, not a failure
    (a screened-out pool that was run is tabled as before)."""
    from pref_torchrl.evaluation.screen import read_screen

    screened_out = set()
    for path in screens:
        try:
            screened_out |= {row["pool"] for row in read_screen(Path(path)).values() if row["passes"] is False}
        except (OSError, ValueError):  # the suite's own call names a missing or broken screen
            continue
    not_run = [n for n, e in experiments.items() if e.pool in screened_out and not (e.runs_dir(results, n)
                                                                                   / (e.label or e.pool)).exists()]
    if not_run:
        print(f"not run, as the screen left their pools out ({', '.join(screens)}): {', '.join(not_run)}",
              file=sys.stderr)
    return {n: e for n, e in experiments.items() if n not in not_run}


def _has_runs(runs: Path, method: str) -> bool:
    """Whether ``runs`` holds a run of ``method`` (``<runs>/<method>/seed<k>/summary.json``, as run_all lays it)."""
    return any((runs / method).glob("seed*/summary.json"))


def write_online_tables(results: Path, experiments: dict[str, Experiment], scale: dict[str, Experiment],
                        figures: bool = True, tables: bool = True, out: Path | None = None) -> list[str]:
    """Per online task (``online_<task>`` and its variants ``online_<task>_<variant>``, whose runs sit
    in their own directories): ``<task>/online.md`` (the raw returns of the task's main runs),
    ``<task>/scores.md`` (every run of the task normalized between the bounds), ``<task>/evaluations.md``
    (every evaluation's raw score, seed by seed) and, with ``figures``,
    ``<out>/online_<task>`` (the normalized learning curves; ``out`` defaults to ``results/figures``), for
    the tasks of ``experiments`` (the variants are found in ``scale``, the scale's experiments); returns
    the tables (or figures) not written.

    A task's three tables are written together or not at all: where one is refused (bounds run under other
    settings than the rows, a margin that does not separate them: :func:`~pref_torchrl.evaluation.online.run_scores`),
    none of them is written, and the reason goes to stderr; the files of an earlier report stay as they were.
    A method of the task's experiments that has no run yet is left out of its tables, named on stderr and in
    a line below the tables' first."""
    from pref_torchrl.evaluation import online

    failed = []
    mains = {e.pool: n for n, e in scale.items() if e.online and not any(
        n.startswith(other + "_") for other in scale if other != n and scale[other].pool == e.pool)}
    for task in sorted({exp.pool for exp in experiments.values() if exp.online}):
        main_name = mains.get(task, f"online_{task}")
        exps = {n: e for n, e in scale.items() if e.online and e.pool == task}
        # (an experiment that adds seeds to another's runs shares its directory: each directory once)
        dirs = list(dict.fromkeys(e.runs_dir(results, n) for n, e in exps.items() if e.runs_dir(results, n).is_dir()))
        if main_name not in exps or not dirs:
            failed.append(f"{task}/scores.md")
            continue
        listed = list(dict.fromkeys(m for e in exps.values() for m in e.methods))
        # the methods with runs (the tables refuse a method asked for without any): those not run yet are named
        methods = [m for m in listed if any(_has_runs(d, m) for d in dirs)]
        not_run = [m for m in listed if m not in methods]
        note = f"\nNo runs yet of {', '.join(not_run)} (methods of the task's experiments): left out." \
            if not_run else ""
        if not_run and tables:
            print(f"online tables of {task}: no runs of method(s) {not_run} under {', '.join(map(str, dirs))}: "
                  "left out", file=sys.stderr)
        tables_dir = results / task
        if tables:
            try:
                main_runs = exps[main_name].runs_dir(results, main_name)
                done = [m for m in exps[main_name].methods if _has_runs(main_runs, m)]
                if not done:
                    raise FileNotFoundError(f"no run of {main_name}'s methods under {main_runs}")
                reference = exps[main_name].reference if exps[main_name].reference in done else done[0]
                runs_of = ", ".join(d.name for d in dirs)
                # every table made before any is written: a refused one leaves none of this report's
                texts = {"online.md": online.online_table(main_runs, done, reference=reference) + "\n",
                         "scores.md": f"{exps[main_name].what}: normalized scores, runs of {runs_of}{note}\n\n"
                                      + online.scores_table(dirs, methods) + "\n",
                         "evaluations.md": f"{exps[main_name].what}: every evaluation, runs of {runs_of}{note}\n\n"
                                           + online.evaluations_table(dirs, methods) + "\n"}
                tables_dir.mkdir(parents=True, exist_ok=True)
                for name, text in texts.items():
                    (tables_dir / name).write_text(text)
            except (FileNotFoundError, ValueError) as err:
                print(f"online tables of {task} not written (online.md, scores.md, evaluations.md): {err}",
                      file=sys.stderr)
                failed.append(f"{task}/scores.md")
        if figures:
            try:
                online.plot_online_curves(dirs, (out or results / "figures") / f"online_{task}", methods,
                                          title=f"{task}: normalized score (mean over seeds, +- s.e.)")
            except (FileNotFoundError, ValueError) as err:
                print(f"online figure of {task} not drawn: {err}", file=sys.stderr)
                failed.append(f"figures/online_{task}")
    return failed


def _fig2_suffix(name: str, exp: Experiment) -> str:
    """Figure 2's file suffix: an H1 experiment's pool (``h1_door_open``: ``door_open``), a suite
    experiment's pool label, with the variant of an experiment with its own settings (``_b200``)."""
    if not name.startswith("suite_"):
        return name.removeprefix("h1_")
    return exp.pool + (f"_{name.rsplit('_', 1)[-1]}" if exp.overrides else "")


def draw_figures(results: Path, out: Path, scale: str | None = None) -> tuple[list[Path], list[str]]:
    """Draws the report's figures into ``out``; the files written, and a line per figure skipped.

    ``scale`` (default: the directory's name) picks the H1 experiments of figure 2.
    """
    from pref_torchrl import viz

    runs, _ = load_runs([results / "runs"])
    # the suite's per-pool experiments all sit in runs/: read each directory once (it was read once a pool)
    read = {results / "runs": runs}
    made, missing = [], []

    def save(fig, name):
        made.extend(viz.save_figure(fig, out / name))

    save(viz.plot_architecture(), "fig1_architecture")
    experiments = SCALES.get(scale or results.name, {})
    # figure 2: a scale's H1 experiments; the suite's per-pool experiments (their references), drawn
    # where the pool has runs; else H1's methods on each pool that has runs
    h1 = {n: e for n, e in experiments.items() if n.startswith("h1_")}
    if not h1 and (scale or results.name) == "suite":
        labelled = {r.get("pool_label") for r in runs}
        h1 = {n: e for n, e in experiments.items() if e.pool in labelled}
    h1 = h1 or {
        f"h1_{pool}": Experiment(pool, "oracle", ("hybrid", "pebble_uniform", "seqrank_root"), 0, 0.9, "H1")
        for pool in sorted({r.get("pool_label") for r in runs})}
    for name, exp in h1.items():
        where = exp.runs_dir(results, name)
        if where not in read:
            read[where] = load_runs([where])[0]
        sel = select_runs(read[where], exp.pool, exp.teacher, list(exp.methods))
        if sel:
            save(viz.plot_learning_curves(sel, exp.threshold, list(exp.methods), title=f"{exp.what}, {exp.teacher}"),
                 f"fig2_learning_curves_{_fig2_suffix(name, exp)}")
        else:
            missing.append(f"fig2 ({name}): no runs")
    for pool in ("cartpole", "door_open"):
        sel = select_runs(runs, pool, "oracle", H2_METHODS)
        if sel:
            save(viz.plot_augmentation_breakdown(sel, H2_METHODS, title=f"H2: augmentation, {pool}"),
                 f"fig3_augmentation_{pool}")
            save(viz.plot_learning_curves(sel, None, H2_METHODS, title=f"H2: R_aug per query round, {pool}",
                                          key="r_aug", ylabel="R_aug = (human + auto + transitive) / human"),
                 f"fig3b_r_aug_vs_queries_{pool}")
        else:
            missing.append(f"fig3 ({pool}): no runs")
    sel = select_runs(runs, "cartpole", "oracle", None)
    if sel:
        # base names: a sweep's variants ("hybrid[budget=10]") are drawn under their method
        order = sorted({base_method(r["method"]) for r in sel}, key=lambda m: (m != "hybrid", m))
        save(viz.plot_ablation_bars(sel, "final_rho", order, title="final rho after 100 queries, CartPole"),
             "fig4_ablations_cartpole")
    else:
        missing.append("fig4: no CartPole runs")
    model = results / "model_run" / "model.pt"
    if model.exists():
        ensemble, graph = load_model_run(model)
        save(viz.plot_decision_boundary(ensemble, graph, title="hybrid, CartPole, seed 0: ensemble std"),
             "fig5_decision_boundary")
        data = graph.store.data
        true = dict(zip(graph.store.ids().tolist(), data.get(("next", "reward")).sum((1, 2)).tolist(), strict=True))
        save(viz.plot_preference_graph(graph, true, title="preference graph, hybrid, CartPole, seed 0"),
             "fig7_preference_graph")
    else:
        missing.append(f"fig5, fig7: {model} missing (run pref-torchrl-benchmark save_model=true)")
    mitigation = select_runs(load_runs([results / "runs_mitigation_mistake"])[0], "cartpole", "mistake", None)
    if mitigation:
        for r in mitigation:  # "hybrid[+teacher.eps_mistake=0.3,graph=soft]" -> "eps 0.3, soft"
            parts = dict(kv.split("=") for kv in r["method"].split("[", 1)[-1].rstrip("]").split(",") if "=" in kv)
            r["method"] = f"eps {parts.get('+teacher.eps_mistake', '0.1')}, {parts.get('graph', 'hard')}"
        order = sorted({r["method"] for r in mitigation})
        title = "hybrid, mistake teacher: final rho by graph setting"
        save(viz.plot_ablation_bars(mitigation, "final_rho", order, reference=None, title=title),
             "fig8a_mitigation_rho")
        save(viz.plot_ablation_bars(mitigation, "spread", order, reference=None,
                                    title="wrong transitive labels per wrong direct label"), "fig8b_mitigation_spread")
    else:
        missing.append("fig8: no runs_mitigation_mistake runs")
    from pref_torchrl.validation import calibration_check

    cal = calibration_check(seed=0, return_data=True)
    save(viz.plot_calibration(cal["uncertainty"], cal["pair_error"],
                              title=f"checkpoint 1: calibration (r = {cal['pair_r']:.3f})"), "fig6_calibration")
    from pref_torchrl.pools.format import load_pool
    from pref_torchrl.pools.splits import split_pool, true_returns

    for label in sorted({r.get("pool_label") for r in runs}):
        first = next(r for r in runs if r.get("pool_label") == label)
        if not Path(first["pool"]).exists():
            missing.append(f"fig0 ({label}): pool {first['pool']} not on this machine")
            continue
        pool = load_pool(first["pool"])
        cfg = first.get("config") or {}
        split = cfg.get("eval_split", "window")  # runs made before the episode split held out windows
        eval_idx = split_pool(pool, eval_size=cfg.get("eval_size", 100), eval_bins=cfg.get("eval_bins", 10), seed=0,
                              split=split).eval
        save(viz.plot_return_histograms(true_returns(pool), eval_idx,
                                        title=f"{label}: segment returns ({split} split of seed 0)"),
             f"fig0_returns_{label}")
    return made, missing


def main(argv: list[str] | None = None) -> int:
    """``python launch/report.py``: 0 when every table was written (figures may be skipped), 1 otherwise."""
    p = argparse.ArgumentParser(prog="python launch/report.py", description=__doc__.splitlines()[0])
    p.add_argument("results", type=Path, help="a run_all results directory, e.g. results/feedback")
    p.add_argument("--out", type=Path, default=None, help="where the figures go (default: <results>/figures)")
    p.add_argument("--scale", default=None, choices=sorted(SCALES),
                   help="the run_all scale whose experiments are tabled (default: the directory's name)")
    p.add_argument("--only", nargs="*", default=None, help="table only these experiments")
    p.add_argument("--seeds", type=int, default=None, help="table seeds 0..N-1 (default: each experiment's own)")
    what = p.add_mutually_exclusive_group()
    what.add_argument("--tables-only", action="store_true", help="regenerate the tables, draw no figure")
    what.add_argument("--figures-only", action="store_true", help="draw the figures, leave the tables as they are")
    args = p.parse_args(argv)
    if args.seeds is not None and args.seeds < 1:
        p.error(f"--seeds must be >= 1, got {args.seeds}")
    scale = args.scale or args.results.name
    experiments = SCALES.get(scale, {})
    unknown = sorted(set(args.only or []) - set(experiments))
    if unknown:
        p.error(f"unknown experiment(s) {unknown} for scale {scale!r}; allowed: {sorted(experiments)}")
    failed = []
    online_scale = scale.startswith("online")
    # the tracked runs are one record file (<results>/runs.jsonl.gz): its runs not on disk are written back first
    records.unpack_runs(args.results)
    if not args.figures_only:
        if not experiments:
            print(f"no run_all scale named {scale!r} (pass --scale): no table regenerated", file=sys.stderr)
        chosen = {n: e for n, e in experiments.items() if args.only is None or n in args.only}
        screens = sorted(str(f) for f in args.results.glob("screen*.json")) or [str(args.results / "screen.json")]
        if scale == "suite":  # only the pools that pass the screen are run: the others have no tables to write
            chosen = _without_screened_out(chosen, args.results, screens)
        failed = write_tables(args.results, chosen, args.seeds)
        if scale == "suite":  # the table across the screened pools and the performance profiles
            from pref_torchrl.evaluation import suite
            from scales import LEAD_SEEDS, LEADS, STABILITY, SUITE_LEADS, SUITE_METHODS

            if suite.main([str(args.results / "runs"), "--screen", *screens, "--methods",
                           ",".join([*SUITE_METHODS, *SUITE_LEADS]), "--out", str(args.results / "suite"),
                           *(["--seeds", str(args.seeds)] if args.seeds is not None else [])]):
                failed.append("suite")
            # the lead screen: the pools every lead ran (seeds 0..LEAD_SEEDS-1), against PEBBLE disagreement
            if suite.main([str(args.results / "runs"), "--screen", *screens, "--methods",
                           ",".join([*LEADS, *SUITE_METHODS]), "--baselines", "pebble_disagreement",
                           "--seeds", str(LEAD_SEEDS), "--out", str(args.results / "leads"),
                           "--title", "the lead screen"]):
                failed.append("leads")
            # the stability lead: PEBBLE disagreement under each setting of STABILITY, on the lead pools
            stability = sorted(args.results.glob("runs_stability_*"))
            if stability:
                variants = ["pebble_disagreement", *(f"pebble_disagreement[{o}]" for o in STABILITY.values())]
                if suite.main([str(args.results / "runs"), *map(str, stability), "--screen", *screens, "--methods",
                               ",".join(variants), "--baselines", "pebble_disagreement", "--seeds", str(LEAD_SEEDS),
                               "--out", str(args.results / "stability"), "--title", "the stability lead"]):
                    failed.append("stability")
        if online_scale:  # each task's raw table and normalized scores
            failed += write_online_tables(args.results, chosen, experiments, figures=False)
    if not args.tables_only and online_scale:  # an online scale's figures: its tasks' learning curves
        chosen = {n: e for n, e in experiments.items() if args.only is None or n in args.only}
        write_online_tables(args.results, chosen, experiments, tables=False, out=args.out)
        print("\n".join(str(p) for p in sorted((args.out or args.results / "figures").glob("online_*"))))
    elif not args.tables_only:
        made, missing = draw_figures(args.results, args.out or args.results / "figures", scale)
        for m in missing:
            print(f"skipped {m}", file=sys.stderr)
        print("\n".join(str(p) for p in made))  # the CLI's own output
    if not args.figures_only:  # the record, from the runs on disk (those just restored and any new ones)
        records.pack_runs(args.results)
    if failed:
        print(f"tables not written (no runs, runs mixing pools, teachers or settings, or bounds that do not fit "
              f"the runs: the reasons above): {failed}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
