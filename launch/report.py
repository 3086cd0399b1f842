"""Draws the report's figures from a ``run_all`` results directory.

    python launch/report.py results/quick

Writes ``<dir>/figures/fig{0..7}_*.pdf`` (vector) and ``.png``:

0. each pool's true-return histogram with its stratified held-out set;
1. the component graph, drawn from the library's classes;
2. rho vs queries (mean, 95% band, line at 0.9) for each H1 experiment of the scale named by
   the directory (``results/quick`` -> run_all's quick scale; any other: one per pool found);
3. the augmentation breakdown (H2): labels per human label by source, with auto-label precision
   (and ``fig3b``: R_aug after every query round);
4. ablation bars: final rho per method (mean with 95% t-CI and IQM with 95% bootstrap CI);
5. the CartPole decision boundary of the model run (``<dir>/model_run/model.pt``, written by
   ``reward_benchmark.py save_model=true``), queried pairs marked;
6. the calibration scatter of checkpoint 1 (uncertainty vs held-out pair error, regression line);
7. the model run's preference graph, edges coloured by source;
8. the closure mitigations under the mistake teacher (``runs_mitigation_mistake``): final rho
   (``fig8a``) and wrong transitive labels per wrong answer (``fig8b``) per graph setting.

A figure whose runs are missing is skipped with a message, never drawn from nothing.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from aggregate import load_runs, select_runs  # launch/ is a folder of scripts, not a package
from run_all import SCALES, Experiment

from pref_torchrl import viz

H2_METHODS = ["seqrank_root", "no_ucb_lcb", "proximity", "threshold", "hybrid", "hybrid_paired"]  # those there are


def load_model_run(path: Path):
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


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("results", type=Path, help="a run_all results directory, e.g. results/quick")
    p.add_argument("--out", type=Path, default=None, help="default: <results>/figures")
    args = p.parse_args(argv)
    out = args.out or args.results / "figures"
    runs, _ = load_runs([args.results / "runs"])
    made, missing = [], []

    def save(fig, name):
        made.extend(viz.save_figure(fig, out / name))

    save(viz.plot_architecture(), "fig1_architecture")
    experiments = SCALES.get(args.results.name, {})
    h1 = {n: e for n, e in experiments.items() if n.startswith("h1_")} or {
        f"h1_{pool}": Experiment(pool, "oracle", ("hybrid", "pebble_uniform", "seqrank_root"), 0, 0.9, "H1")
        for pool in sorted({r.get("pool_label") for r in runs})}
    for name, exp in h1.items():
        sel = select_runs(load_runs([exp.runs_dir(args.results, name)])[0], exp.pool, exp.teacher, list(exp.methods))
        if sel:
            save(viz.plot_learning_curves(sel, exp.threshold, list(exp.methods), title=f"{exp.what}, {exp.teacher}"),
                 f"fig2_learning_curves_{name.removeprefix('h1_')}")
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
        order = sorted({r["method"] for r in sel}, key=lambda m: (m != "hybrid", m))
        save(viz.plot_ablation_bars(sel, "final_rho", order, title="final rho after 100 queries, CartPole"),
             "fig4_ablations_cartpole")
    else:
        missing.append("fig4: no CartPole runs")
    model = args.results / "model_run" / "model.pt"
    if model.exists():
        ensemble, graph = load_model_run(model)
        save(viz.plot_decision_boundary(ensemble, graph, title="hybrid, CartPole, seed 0: ensemble std"),
             "fig5_decision_boundary")
        data = graph.store.data
        true = dict(zip(graph.store.ids().tolist(), data.get(("next", "reward")).sum((1, 2)).tolist()))
        save(viz.plot_preference_graph(graph, true, title="preference graph, hybrid, CartPole, seed 0"),
             "fig7_preference_graph")
    else:
        missing.append(f"fig5, fig7: {model} missing (run reward_benchmark.py save_model=true)")
    mitigation = select_runs(load_runs([args.results / "runs_mitigation_mistake"])[0], "cartpole", "mistake", None)
    if mitigation:
        for r in mitigation:  # "hybrid[+teacher.eps_mistake=0.3,graph=soft]" -> "eps 0.3, soft"
            parts = dict(kv.split("=") for kv in r["method"].split("[", 1)[-1].rstrip("]").split(",") if "=" in kv)
            r["method"] = f"eps {parts.get('+teacher.eps_mistake', '0.1')}, {parts.get('graph', 'hard')}"
        order = sorted({r["method"] for r in mitigation})
        save(viz.plot_ablation_bars(mitigation, "final_rho", order, reference=None,
                                    title="hybrid, mistake teacher: final rho by graph setting"), "fig8a_mitigation_rho")
        save(viz.plot_ablation_bars(mitigation, "spread", order, reference=None,
                                    title="wrong transitive labels per wrong direct label"), "fig8b_mitigation_spread")
    else:
        missing.append("fig8: no runs_mitigation_mistake runs")
    from pref_torchrl.validation import calibration_check

    cal = calibration_check(seed=0, return_data=True)
    save(viz.plot_calibration(cal["uncertainty"], cal["pair_error"],
                              title=f"checkpoint 1: calibration (r = {cal['pair_r']:.3f})"), "fig6_calibration")
    from pref_torchrl.envs.pools import load_pool, stratified_split, true_returns

    for label in sorted({r.get("pool_label") for r in runs}):
        first = next(r for r in runs if r.get("pool_label") == label)
        if not Path(first["pool"]).exists():
            missing.append(f"fig0 ({label}): pool {first['pool']} not on this machine")
            continue
        returns = true_returns(load_pool(first["pool"]))
        cfg = first.get("config") or {}
        _, eval_idx = stratified_split(returns, cfg.get("eval_size", 100), cfg.get("eval_bins", 10), seed=0)
        save(viz.plot_return_histograms(returns, eval_idx, title=f"{label}: segment returns (split of seed 0)"),
             f"fig0_returns_{label}")
    for m in missing:
        print(f"skipped {m}", file=sys.stderr)
    print("\n".join(str(p) for p in made))
    return 0


if __name__ == "__main__":
    sys.exit(main())
