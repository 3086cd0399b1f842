"""The online table (pref_torchrl.benchmark.online): its numbers, its errors, and the tracked table in the docs."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from pref_torchrl.benchmark.online import load_online_runs, main, online_table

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
    with pytest.raises(ValueError, match="holds no evaluation"):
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
    """Issue 20, case 3: one method and seed under two teachers used to replace each other silently, and a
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
    assert table in (REPO / "docs" / "feedback_efficiency.md").read_text()


def test_scores_are_normalized_between_the_bounds_seed_by_seed(tmp_path):
    from pref_torchrl.benchmark.online import run_scores, scores_table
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
    from pref_torchrl.benchmark.online import load_online_runs as load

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
    from pref_torchrl.benchmark.online import scores_table

    write_online_run(tmp_path / "a", "true_reward", 0, [100])
    with pytest.raises(ValueError, match=r"no runs of the bound 'no_feedback'"):
        scores_table(tmp_path / "a")
    write_online_run(tmp_path / "a", "no_feedback", 0, [0])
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
    from pref_torchrl.benchmark.experiments import ONLINE_METHODS
    from pref_torchrl.benchmark.online import scores_table

    table = scores_table(REPO / "results" / "online" / "runs_online_cartpole", ONLINE_METHODS)
    assert table in (REPO / "docs" / "online.md").read_text()


def test_each_row_is_paired_with_the_nearest_settings_that_hold_its_method(tmp_path):
    """QPA's options at budget 20 pair with budget 20 without them, budget 20 with the task's own runs."""
    from pref_torchrl.benchmark.online import scores_table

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

    from pref_torchrl.benchmark import online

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
    from pref_torchrl.benchmark.online import evaluations_table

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
