"""The online table (pref_torchrl.evaluation.online): its numbers, its errors, and the tracked table in the docs."""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from pref_torchrl.evaluation.online import load_online_runs, main, online_table

from conftest import write_online_run

REPO = Path(__file__).resolve().parents[2]
ONLINE_RUNS = REPO / "results" / "feedback" / "runs_online_cartpole"


def _write_run(runs: Path, method: str, seed: int, final: float, evals: list[float], **summary) -> None:
    run = runs / method / f"seed{seed}"
    run.mkdir(parents=True)
    base = {"method": method, "seed": seed, "final_true_return": final, "final_rho": 0.8, "human": 30, "equal": 70,
            "auto": 5, "transitive": 10,
            "wall_time_s": 300.0}
    (run / "summary.json").write_text(json.dumps({**base, **summary}))
    # a row without an evaluation (empty true_return) is not an evaluation
    rows = ["frames,rho,true_return", "500,0.1,", *(f"{1000 * (i + 1)},0.5,{v}" for i, v in enumerate(evals))]
    (run / "history.csv").write_text("\n".join(rows) + "\n")


def test_the_table_holds_per_seed_returns_means_and_paired_p_values(tmp_path):
    finals = {"mine": [50, 120, 200], "pebble_uniform": [40, 100, 150]}
    evals = {("mine", 0): [1, 2, 3, 4], ("mine", 1): [0, 10, 20, 30], ("mine", 2): [5, 5, 5, 5],
             ("pebble_uniform", 0): [1, 1, 1, 1], ("pebble_uniform", 1): [2, 2, 2, 8],
             ("pebble_uniform", 2): [3, 3, 3, 3]}
    for method, values in finals.items():
        for seed, final in enumerate(values):
            _write_run(tmp_path, method, seed, final, evals[method, seed], human=20 + seed, equal=80 - seed,
                       wall_time_s=60.0 * (seed + 1))
    lines = online_table(tmp_path, ["mine", "pebble_uniform"]).splitlines()
    assert lines[0].startswith("| method | seeds | final true return per seed |")
    mine = [c.strip() for c in lines[2].strip("|").split("|")]
    last3 = np.mean([np.mean([2, 3, 4]), np.mean([10, 20, 30]), 5.0])
    p_final = stats.ttest_rel([50, 120, 200], [40, 100, 150]).pvalue
    p_last = stats.ttest_rel([3, 20, 5], [1, 4, 3]).pvalue
    assert mine == ["mine", "0-2", "50 / 120 / 200", "123", f"{last3:.1f}", "0.800", "21 / 79", "15", "2.0 min",
                    f"{p_final:.2g}", f"{p_last:.2g}"]
    reference = [c.strip() for c in lines[3].strip("|").split("|")]
    assert reference[0] == "pebble_uniform" and reference[-2:] == ["", ""]  # no test against itself


def test_only_the_seeds_both_methods_have_are_paired(tmp_path):
    for seed, final in enumerate([10, 30, 20]):
        _write_run(tmp_path, "mine", seed, final, [final])
    for seed, final in enumerate([5, 28]):  # the reference lacks seed 2
        _write_run(tmp_path, "ref", seed, final, [final])
    row = online_table(tmp_path, ["mine"], reference="ref").splitlines()[2]
    assert row.split("|")[-3].strip() == f"{stats.ttest_rel([10, 30], [5, 28]).pvalue:.2g}"
    assert "| 0-2 | 10 / 30 / 20 |" in row and "| 20 |" in row  # the mean keeps every seed of the method


def test_missing_runs_and_methods_are_named(tmp_path, capsys):
    with pytest.raises(FileNotFoundError, match="no complete run"):
        load_online_runs(tmp_path)
    _write_run(tmp_path, "mine", 0, 1, [1])
    with pytest.raises(ValueError, match=r"method\(s\) \['pebble_uniform'\]; found \['mine'\]"):
        online_table(tmp_path)
    with pytest.raises(SystemExit):
        main([str(tmp_path), "--methods", "mine,nope", "--reference", "mine"])
    assert "['nope']" in capsys.readouterr().err
    (tmp_path / "mine" / "seed0" / "history.csv").write_text("frames,rho,true_return\n1000,0.5,\n")
    with pytest.raises(FileNotFoundError, match=r"no complete run .*; left out: .*mine/seed0: holds no evaluation"):
        load_online_runs(tmp_path)


def test_out_writes_the_table(tmp_path):
    for method in ("mine", "pebble_uniform"):
        _write_run(tmp_path / "runs", method, 0, 7, [7])
    assert main([str(tmp_path / "runs"), "--out", str(tmp_path / "t" / "online.md")]) == 0
    assert (tmp_path / "t" / "online.md").read_text() == online_table(tmp_path / "runs") + "\n"
    assert online_table(tmp_path / "runs").splitlines()[2].endswith("| n/a | n/a |")  # one pair: no test
    for method in ("mine", "pebble_uniform"):
        _write_run(tmp_path / "runs", method, 1, 9, [9])
    mine = online_table(tmp_path / "runs").splitlines()[2]
    assert mine.endswith("| 1 | 1 |")  # equal seed by seed: no difference to test


def test_runs_under_two_teachers_get_rows_of_their_own_and_no_pair_is_na(tmp_path):
    """Trust probe case 3: one method and seed under two teachers used to replace each other silently, and a
    method that shares no seed with the reference got p = 1."""
    for seed in (0, 1):
        _write_run(tmp_path, "mine", seed, 100 + seed, [1, 2], teacher="oracle")
        _write_run(tmp_path / "other", "mine", seed, 5 + seed, [1, 2], teacher="mistake")
    for seed in (2, 3):
        _write_run(tmp_path, "pebble_uniform", seed, 50, [1, 2], teacher="oracle")
    import shutil

    shutil.copytree(tmp_path / "other" / "mine", tmp_path / "mine_mistake")  # one sweep directory
    shutil.rmtree(tmp_path / "other")
    rows = {r.split("|")[1].strip(): [c.strip() for c in r.strip("|").split("|")]
            for r in online_table(tmp_path).splitlines()[2:]}
    assert set(rows) == {"mine (teacher.preset='mistake')", "mine (teacher.preset='oracle')",
                         "pebble_uniform (teacher.preset='oracle')"}
    assert rows["mine (teacher.preset='oracle')"][2] == "100 / 101"  # neither replaced the other
    assert rows["mine (teacher.preset='mistake')"][2] == "5 / 6"
    assert rows["mine (teacher.preset='oracle')"][-2:] == ["n/a", "n/a"]  # no seed shared with the reference
    assert rows["mine (teacher.preset='mistake')"][-2:] == ["n/a", "n/a"]  # no reference under that teacher


def test_the_docs_online_table_is_the_one_the_tracked_runs_give():
    table = online_table(ONLINE_RUNS, ["ranked_insertion", "hybrid", "pebble_uniform"])
    assert table in (REPO / "results" / "feedback" / "README.md").read_text()


def test_scores_are_normalized_between_the_bounds_seed_by_seed(tmp_path):
    from pref_torchrl.evaluation.online import run_scores, scores_table
    from pref_torchrl.metrics.across_tasks import iqm_with_ci

    for seed, (up, low) in enumerate([(200, 10), (190, 20), (210, 0)]):  # bounds' means: 200 and 10
        write_online_run(tmp_path, "true_reward", seed, [50, up, up, up])
        write_online_run(tmp_path, "no_feedback", seed, [9, low, low, low])
    # last three evaluations 105, 200, 181 -> 0.5, 1.0, 0.9
    write_online_run(tmp_path, "mine", 0, [0, 105, 105, 105], [10, 20, 30, 40])
    write_online_run(tmp_path, "mine", 1, [0, 200, 200, 200], [10, 20, 30, 40])
    write_online_run(tmp_path, "mine", 2, [0, 181, 181, 181], [10, 20, 30, 40])
    for seed, last in enumerate([48, 67, 86]):  # 0.2, 0.3, 0.4
        write_online_run(tmp_path, "pebble_uniform", seed, [0, last, last, last], [10, 20, 30, 40])
    from pref_torchrl.evaluation.online import load_online_runs as load

    scores, bounds = run_scores(load(tmp_path))
    assert (bounds["upper"], bounds["lower"], bounds["margin"]) == (200, 10, 190)
    assert scores["mine"] == pytest.approx({0: 0.5, 1: 1.0, 2: 0.9})
    assert scores["true_reward"] == pytest.approx({0: 1.0, 1: 180 / 190, 2: 1.0526315789})
    text = scores_table(tmp_path, ["mine", "pebble_uniform", "true_reward"], baselines=("pebble_uniform",))
    lines = text.splitlines()
    welch = stats.ttest_ind([200, 190, 210], [10, 20, 0], equal_var=False).pvalue
    assert lines[0] == (f"Bounds: true_reward 200 (sd 8.16, 3 seeds), no_feedback 10 (sd 8.16, 3 seeds); margin 190 "
                        f"(Welch p {welch:.2g}). Score: the mean of the last 3 evaluations.")
    mine = [c.strip() for c in lines[4].strip("|").split("|")]
    iqm, lo, hi = iqm_with_ci({"task": [0.5, 1.0, 0.9]})
    p = stats.ttest_rel([0.5, 1.0, 0.9], [0.2, 0.3, 0.4]).pvalue
    # the AUC: the mean normalized score over the four evaluations (the first at raw 0: -10/190)
    auc = [np.mean([-10 / 190, v, v, v]) for v in (0.5, 1.0, 0.9)]
    auc_ref = [np.mean([-10 / 190, v, v, v]) for v in (0.2, 0.3, 0.4)]
    p_auc = stats.ttest_rel(auc, auc_ref).pvalue
    # seeds 1 and 2 reach 0.9 at their second evaluation (20 queries asked by then); seed 0 never does
    assert mine == ["mine", "0-2", "0.50 / 1.00 / 0.90", f"{iqm:.2f} [{lo:.2f}, {hi:.2f}]", "0.80", "2/3", "20",
                    "162", "40", f"{np.mean(auc):.2f}", f"{p:.2g} / {p_auc:.2g}"]
    assert lines[5].split("|")[-2].strip() == ""  # the baseline's own row: no test
    # a baseline the task did not run gets no (empty) column
    assert scores_table(tmp_path, ["mine"], baselines=("pebble_uniform", "pebble_disagreement")).splitlines()[2] == \
        text.splitlines()[2]
    assert "p vs pebble_disagreement" not in scores_table(tmp_path, baselines=("pebble_uniform", "pebble_disagreement"))


def test_scores_need_both_bounds_and_normalize_every_settings_group_by_them(tmp_path):
    from pref_torchrl.evaluation.online import scores_table

    for seed in (0, 1):
        write_online_run(tmp_path / "a", "true_reward", seed, [100])
    with pytest.raises(ValueError, match=r"no runs of the bound 'no_feedback'"):
        scores_table(tmp_path / "a")
    for seed in (0, 1):
        write_online_run(tmp_path / "a", "no_feedback", seed, [0])
    write_online_run(tmp_path / "a", "mine", 0, [40], config={"feedback": {"recent_episodes": None}})
    write_online_run(tmp_path / "b", "mine", 0, [70], config={"feedback": {"recent_episodes": 10}})
    rows = {r.split("|")[1].strip(): r for r in scores_table([tmp_path / "a", tmp_path / "b"], ["mine"],
                                                             baselines=()).splitlines()[4:]}
    assert set(rows) == {"mine (feedback.recent_episodes=None)", "mine (feedback.recent_episodes=10)"}
    assert "| 0.40 |" in rows["mine (feedback.recent_episodes=None)"]
    assert "| 0.70 |" in rows["mine (feedback.recent_episodes=10)"]
    write_online_run(tmp_path / "c", "no_feedback", 0, [200])
    with pytest.raises(ValueError, match="the bounds do not bound"):
        scores_table([tmp_path / "a" / "true_reward", tmp_path / "c"])


def test_the_docs_online_scores_are_the_ones_the_tracked_runs_give():
    from pref_torchrl.evaluation.online import scores_table
    from scales import ONLINE_METHODS

    table = scores_table(REPO / "results" / "online" / "runs_online_cartpole", ONLINE_METHODS)
    assert table in (REPO / "results" / "online" / "README.md").read_text()


def test_each_row_is_paired_with_the_nearest_settings_that_hold_its_method(tmp_path):
    """QPA's options at budget 20 pair with budget 20 without them, budget 20 with the task's own runs."""
    from pref_torchrl.evaluation.online import scores_table

    def config(budget, recent):
        return {"feedback": {"budget": budget, "recent_episodes": recent}}

    values = {(100, None): {"mine": [90, 80, 95], "pebble_uniform": [85, 70, 99]},
              (20, None): {"mine": [60, 75, 50], "pebble_uniform": [40, 72, 20]},
              (20, 10): {"mine": [70, 71, 80]}}
    for seed in range(3):
        write_online_run(tmp_path / "main", "true_reward", seed, [100], config=config(100, None))
        write_online_run(tmp_path / "main", "no_feedback", seed, [0], config=config(100, None))
    for (budget, recent), methods in values.items():
        for method, finals in methods.items():
            for seed, final in enumerate(finals):
                write_online_run(tmp_path / f"b{budget}_{recent}", method, seed, [final],
                                 config=config(budget, recent))
    table = scores_table(sorted(tmp_path.iterdir()), ["mine", "pebble_uniform"], baselines=("pebble_uniform",))
    assert "| p vs the same method in the nearest settings (score / AUC) |" in table
    cells = {r.split("|")[1].strip(): [c.strip() for c in r.strip().strip("|").split("|")]
             for r in table.splitlines()[4:]}

    def p(a, b):
        return f"{stats.ttest_rel(np.divide(a, 100), np.divide(b, 100)).pvalue:.2g}"

    qpa = cells["mine (feedback.budget=20, feedback.recent_episodes=10)"]
    b20 = cells["mine (feedback.budget=20, feedback.recent_episodes=None)"]
    main_row = cells["mine (feedback.budget=100, feedback.recent_episodes=None)"]
    # QPA at 20: against uniform at 20 (one setting away, not the task's uniform two away) and mine at 20
    assert qpa[-2].split(" / ")[0] == p([70, 71, 80], [40, 72, 20])
    assert qpa[-1].split(" / ")[0] == p([70, 71, 80], [60, 75, 50])
    assert b20[-1].split(" / ")[0] == p([60, 75, 50], [90, 80, 95])  # budget 20 against the task's own runs
    assert main_row[-1] == ""  # the bounds' settings are the reference, not paired with themselves
    assert cells["pebble_uniform (feedback.budget=20, feedback.recent_episodes=None)"][-2] == ""


def test_the_online_figure_colours_by_method_styles_by_settings_and_labels_only_what_differs(tmp_path, monkeypatch):
    import matplotlib.pyplot as plt

    from pref_torchrl.evaluation import online

    for seed in range(2):
        for method, evals in (("true_reward", [100, 100]), ("no_feedback", [0, 0]), ("mine", [20, 50])):
            write_online_run(tmp_path / "main", method, seed, evals,
                             config={"feedback": {"budget": 100, "recent_episodes": None}})
        write_online_run(tmp_path / "b20", "mine", seed, [10, 30],
                         config={"feedback": {"budget": 20, "recent_episodes": None}})
    figures = []
    monkeypatch.setattr(plt, "close", lambda fig=None: figures.append(fig))  # keep the figure to read it
    paths = online.plot_online_curves([tmp_path / "main", tmp_path / "b20"], tmp_path / "fig", ["mine", "true_reward"])
    assert [p.suffix for p in paths] == [".pdf", ".png"] and all(p.stat().st_size > 0 for p in paths)
    fig = next(f for f in figures if f is not None)
    lines = {line.get_label(): line for line in fig.axes[1].get_lines() if not line.get_label().startswith("_")}
    assert set(lines) == {"mine, 2 seeds", "mine (feedback.budget=20), 2 seeds", "true_reward, 2 seeds"}
    assert lines["mine, 2 seeds"].get_color() == lines["mine (feedback.budget=20), 2 seeds"].get_color()
    assert lines["mine, 2 seeds"].get_linestyle() == "-"
    assert lines["mine (feedback.budget=20), 2 seeds"].get_linestyle() != "-"
    assert lines["true_reward, 2 seeds"].get_linestyle() == "--"
    # normalized between the bounds' scores (100 and 0): mine's last evaluation 50, budget 20's 30
    assert lines["mine, 2 seeds"].get_ydata()[-1] == pytest.approx(0.5)
    assert lines["mine (feedback.budget=20), 2 seeds"].get_ydata()[-1] == pytest.approx(0.3)


def test_evaluations_table_gives_every_evaluation_seed_by_seed(tmp_path):
    from pref_torchrl.evaluation.online import evaluations_table

    write_online_run(tmp_path, "true_reward", 0, [50, 200, 200])
    write_online_run(tmp_path, "true_reward", 1, [40, 190, 210])
    write_online_run(tmp_path, "mine", 1, [0, 105.5, 181])  # seed 0 of mine never finished: an empty cell
    lines = evaluations_table(tmp_path, ["true_reward", "mine"]).splitlines()
    assert lines[0] == "Score at each evaluation, at 1,000, 2,000, 3,000 frames (the first complete run's schedule)."
    assert lines[2:] == ["| method | seed 0 | seed 1 |", "| --- | --- | --- |",
                         "| true_reward | 50, 200, 200 | 40, 190, 210 |", "| mine |  | 0, 106, 181 |"]
    out = tmp_path / "evaluations.md"
    assert main([str(tmp_path), "--evaluations", "--out", str(out)]) in (0, None)
    assert "| mine |  | 0, 106, 181 |" in out.read_text()


# ------------------------------------------------------------------ the bounds must be those of the rows


def _bounds(runs: Path, config: dict, upper=(180, 178, 182), lower=(10, 12, 8)) -> None:
    """Three seeds of each bound under ``config`` (their last three evaluations all at the given score)."""
    for seed, (up, low) in enumerate(zip(upper, lower, strict=True)):
        write_online_run(runs, "true_reward", seed, [0, up, up, up], config=config)
        write_online_run(runs, "no_feedback", seed, [0, low, low, low], config=config)


def _mine(runs: Path, config: dict, score=100, method="mine") -> None:
    for seed in range(3):
        write_online_run(runs, method, seed, [0, score, score, score], [10, 20, 30, 40], config=config)


def test_a_bound_run_under_other_frames_never_normalizes_the_rows(tmp_path):
    """A true_reward run at total_frames=5000 used to normalize methods run at 15000 (0.9 instead of 0.53)."""
    from pref_torchrl.evaluation.online import scores_table

    long, short = {"total_frames": 15000}, {"total_frames": 5000}
    _bounds(tmp_path / "short", short, upper=(110, 108, 112))
    shutil.rmtree(tmp_path / "short" / "no_feedback")
    _bounds(tmp_path / "long", long)
    shutil.rmtree(tmp_path / "long" / "true_reward")  # the methods' own upper bound is missing
    _mine(tmp_path / "long", long)
    with pytest.raises(ValueError, match=r"no settings hold both bounds 'true_reward' and 'no_feedback' among the "
                                         r"runs under .*: .* differ in total_frames \(total_frames=5000: "
                                         r"true_reward.*; total_frames=15000: .*mine"):
        scores_table([tmp_path / "short", tmp_path / "long"])
    _bounds(tmp_path / "again", long)  # the bounds of the methods' settings: (100 - 10) / (180 - 10)
    shutil.rmtree(tmp_path / "again" / "no_feedback")
    text = scores_table([tmp_path / "short", tmp_path / "long", tmp_path / "again"], ["mine", "true_reward"])
    rows = {r.split("|")[1].strip(): r for r in text.splitlines() if r.startswith("| ")}
    assert "| 0.53 / 0.53 / 0.53 |" in rows["mine (total_frames=15000)"]
    assert "true_reward (total_frames=5000)" not in rows
    assert text.endswith("Left out:\n- true_reward (total_frames=5000) (3 runs): no bounds were run under its "
                         "settings: total_frames=5000 (the bounds': 15000)")


def test_bounds_of_another_env_are_refused(tmp_path):
    """Pendulum's bounds used to normalize CartPole's methods (1.19)."""
    from pref_torchrl.evaluation.online import scores_table

    _bounds(tmp_path / "pendulum", {"env": {"name": "pendulum"}})
    _mine(tmp_path / "cartpole", {"env": {"name": "cartpole"}})
    text = scores_table([tmp_path / "pendulum", tmp_path / "cartpole"])
    assert "| mine" not in text
    assert text.endswith("Left out:\n- mine (env.name='cartpole') (3 runs): no bounds were run under its settings: "
                         "env.name='cartpole' (the bounds': 'pendulum')")
    _bounds(tmp_path / "cartpole", {"env": {"name": "cartpole"}})
    with pytest.raises(ValueError, match=r"hold the bounds 'true_reward' and 'no_feedback' under 2 settings "
                                         r"\(env.name='pendulum': .*; env.name='cartpole': .*\): one scores table "
                                         r"normalizes by one pair of bounds"):
        scores_table([tmp_path / "pendulum", tmp_path / "cartpole"])
    # runs that record no config: the summary's env tells them apart
    for seed in range(3):
        write_online_run(tmp_path / "old", "true_reward", seed, [0, 100 + seed], env="pendulum", config=None)
        write_online_run(tmp_path / "old", "no_feedback", seed, [0, seed], env="pendulum", config=None)
        write_online_run(tmp_path / "old", "mine", seed, [0, 50], env="cartpole", config=None)
    assert scores_table(tmp_path / "old").endswith("- mine (3 runs): no bounds were run under its settings: "
                                                   "env.name='cartpole' (the bounds': 'pendulum')")


def test_only_the_settings_of_the_query_loop_may_differ_between_the_bounds_and_a_row(tmp_path):
    """Bounds evaluated on 1 episode used to normalize methods evaluated on 5; the query loop's settings may differ."""
    from pref_torchrl.evaluation.online import QUERY_LOOP_SETTINGS, bound_settings, scores_table

    base = {"total_frames": 15000, "eval": {"episodes": 5}, "reward_model": {"lr": 0.001, "num_cells": [64, 64]},
            "agent": {"lr": 0.0003, "recent_share": 0.0}, "feedback": {"budget": 100, "recent_episodes": None},
            "teacher": {"preset": "oracle"}, "graph": {"max_depth": None}, "checkpoint_every_queries": 10}
    _bounds(tmp_path / "bounds", base)
    query_loop = {"qpa": {"agent": {"lr": 0.0003, "recent_share": 0.5},
                          "feedback": {"budget": 20, "recent_episodes": 10}},
                  "mistake": {"teacher": {"preset": "mistake", "eps_mistake": 0.1}, "graph": {"max_depth": 2},
                              "reward_model": {"lr": 0.01, "weight_decay": 0.1, "num_cells": [64, 64]},
                              "checkpoint_every_queries": 5}}
    not_query_loop = {"episodes": {"eval": {"episodes": 1}},
                      "cells": {"reward_model": {"lr": 0.001, "num_cells": [256, 256]}},
                      "agent": {"agent": {"lr": 0.001, "recent_share": 0.0}}, "relabel": {"relabel": "lazy"}}
    for name, change in {**query_loop, **not_query_loop}.items():
        _mine(tmp_path / name, {**base, **change}, method=f"mine_{name}")
    text = scores_table(sorted(tmp_path.iterdir()), baselines=())
    tabled = {r.split("|")[1].strip().split(" (")[0] for r in text.splitlines()[4:] if r.startswith("| ")}
    assert tabled == {"true_reward", "no_feedback", "mine_qpa", "mine_mistake"}
    left = text.split("Left out:\n")[1].splitlines()
    assert len(left) == 4 and all("no bounds were run under its settings" in line for line in left)
    assert any(line.startswith("- mine_episodes (") and "eval.episodes=1 (the bounds': 5)" in line for line in left)
    assert any("reward_model.num_cells=[256, 256] (the bounds': [64, 64])" in line for line in left)
    assert any("relabel='lazy' (the bounds': '(unset)')" in line for line in left)
    assert "| 0.53 / 0.53 / 0.53 |" in next(r for r in text.splitlines() if r.startswith("| mine_qpa"))
    assert QUERY_LOOP_SETTINGS == ("feedback", "teacher", "graph", "reward_model.lr", "reward_model.batch_size",
                                   "reward_model.max_steps", "reward_model.target_accuracy",
                                   "reward_model.weight_decay", "agent.recent_share", "checkpoint_every_queries")
    assert not any(k.startswith(("feedback.", "teacher.", "graph.")) for k in bound_settings({"config": base}))


@pytest.mark.parametrize("upper, lower, match", [
    ((30, 12, 14), (11, 9, 25), r"the bounds do not separate: true_reward 18.6667 \(seeds 0-2: 30, 12, 14\) and "
                                r"no_feedback 15 \(seeds 0-2: 11, 9, 25\), runs under .*; margin 3.67, Welch p 0.66 >= "
                                r"0.05: a normalized score would divide by noise"),
    ((10.001, 10.0011, 10.0009), (10.0, 10.0001, 9.9999),
     r"the bounds' margin is tiny: true_reward 10.001 \(seeds 0-2: 10.001, 10.0011, 10.0009\) and no_feedback 10 "
     r"\(seeds 0-2: 10, 10.0001, 9.9999\), runs under .*; margin 0.001 \(Welch p 0.00026\) is below 1% of their scale "
     r"max\(\|upper\|, \|lower\|\) = 10"),
    ((100,), (0,), r"the bounds' margin cannot be tested with fewer than two seeds of each bound \(true_reward 100 "
                   r"\(seed 0: 100\) and no_feedback 0 \(seed 0: 0\)"),
])
def test_a_margin_that_is_noise_or_next_to_nothing_is_refused_not_divided_by(tmp_path, upper, lower, match):
    """A margin of 0.001 used to give scores of 100000."""
    from pref_torchrl.evaluation.online import scores_table

    _bounds(tmp_path, {}, upper, lower)
    write_online_run(tmp_path, "mine", 0, [0, 110, 110, 110])
    with pytest.raises(ValueError, match=match):
        scores_table(tmp_path)
    with pytest.raises(SystemExit) as exit_:
        main([str(tmp_path), "--scores"])
    assert exit_.value.code == 2


def test_a_run_without_an_evaluation_is_listed_and_the_others_tabled(tmp_path):
    """One history without true_return used to abort every online table."""
    from pref_torchrl.evaluation.online import evaluations_table, scores_table

    _bounds(tmp_path, {})
    _mine(tmp_path, {})
    (tmp_path / "mine" / "seed1" / "history.csv").write_text("frames,queries,rho\n1000,40,0.5\n")
    why = f"- {tmp_path / 'mine' / 'seed1'}: holds no evaluation (column true_return of history.csv)"
    for text in (online_table(tmp_path, reference="true_reward"), scores_table(tmp_path), evaluations_table(tmp_path)):
        assert text.endswith(f"\n\nLeft out:\n{why}")
    assert "| mine | 0, 2 |" in online_table(tmp_path, reference="true_reward")


def test_every_table_refuses_a_method_without_runs(tmp_path, capsys):
    """``--scores --methods ...,bald_pairs`` used to leave out a method without runs without a word."""
    _bounds(tmp_path, {})
    _mine(tmp_path, {})
    for what in (["--scores"], ["--evaluations"], []):
        with pytest.raises(SystemExit) as exit_:
            main([str(tmp_path), *what, "--methods", "mine,bald_pairs", "--reference", "mine"])
        assert exit_.value.code == 2
        assert (f"pref-torchrl-online: error: no runs under {tmp_path} for method(s) "
                "['bald_pairs']; found ['mine', 'no_feedback', 'true_reward']") in capsys.readouterr().err
    # directories that are not there are named as they were given (it printed [PosixPath('nonexist'), ...])
    with pytest.raises(SystemExit) as exit_:
        main([str(tmp_path / "nonexist"), str(tmp_path / "nonexist2")])
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and "PosixPath" not in err
    assert f"under {tmp_path / 'nonexist'}, {tmp_path / 'nonexist2'}; left out: {tmp_path / 'nonexist'}: no such " \
           "directory" in err


def test_the_report_writes_no_online_table_of_a_task_whose_bounds_are_not_the_rows(tmp_path, capsys):
    """The report used to write scores.md with a true_reward run at 5000 frames as the bound of runs at 15000,
    while it refused the rho table of the same runs."""
    import report

    results = tmp_path / "online"
    runs = results / "runs_online_cartpole"
    _bounds(runs, {"total_frames": 15000})
    shutil.rmtree(runs / "true_reward")
    _bounds(tmp_path / "short", {"total_frames": 5000}, upper=(110, 108, 112))
    shutil.copytree(tmp_path / "short" / "true_reward", runs / "true_reward")
    _mine(runs, {"total_frames": 15000}, method="pebble_disagreement")
    assert report.main([str(results), "--tables-only"]) == 1
    err = capsys.readouterr().err
    assert not (results / "cartpole").exists()  # none of the task's three tables
    assert ("online tables of cartpole not written (online.md, scores.md, evaluations.md): no settings hold both "
            "bounds 'true_reward' and 'no_feedback'") in err
    assert "differ in total_frames (" in err and "total_frames=5000: true_reward (total_frames=5000)" in err
    assert "tables not written (no runs, runs mixing pools, teachers or settings, or bounds that do not fit the " \
           "runs: the reasons above): [" in err
    # the methods of the task without runs are named, on stderr and in the tables, once the task's bounds are right
    shutil.rmtree(runs / "true_reward")
    _bounds(tmp_path / "long", {"total_frames": 15000})
    shutil.copytree(tmp_path / "long" / "true_reward", runs / "true_reward")
    report.main([str(results), "--tables-only"])
    assert "online tables of cartpole: no runs of method(s) ['pebble_uniform', 'bald_pairs', 'hybrid', " \
           "'hybrid_sequential']" in capsys.readouterr().err
    scores = (results / "cartpole" / "scores.md").read_text().splitlines()
    assert scores[1] == ("No runs yet of pebble_uniform, bald_pairs, hybrid, hybrid_sequential (methods of the task's "
                         "experiments): left out.")
    assert "| 0.53 / 0.53 / 0.53 |" in next(r for r in scores if r.startswith("| pebble_disagreement"))


def test_an_evaluation_whose_rho_is_nan_still_scores_the_policy(tmp_path):
    """A NaN reward rho (the ensemble's predictions all equal) says nothing of the policy's return: such
    evaluations count in the scores (load_runs' rho curve leaves their rows out; the scores read every row)."""
    from pref_torchrl.evaluation.online import load_online_runs, run_scores

    _bounds(tmp_path, {})
    _mine(tmp_path, {})
    history = tmp_path / "mine" / "seed0" / "history.csv"
    rows = history.read_text().splitlines()
    assert rows[-2:] == ["3000,30,0.5,100", "4000,40,0.5,100"]
    rows[-2:] = ["3000,30,nan,180", "4000,40,nan,180"]  # the last two evaluations at the upper bound
    history.write_text("\n".join(rows) + "\n")
    scores, bounds = run_scores(load_online_runs(tmp_path))
    last_three = (100 + 180 + 180) / 3  # it was (0 + 100) / 2 = 50: the NaN rows' returns were dropped
    assert bounds["upper"] == 180 and bounds["lower"] == 10
    assert scores["mine"][0] == pytest.approx((last_three - 10) / 170)
    assert scores["mine"][1] == pytest.approx((100 - 10) / 170)
