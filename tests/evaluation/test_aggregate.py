"""pref_torchrl.evaluation.aggregate on synthetic run directories: tables, censoring, CIs, paired t-test, skips;
pref-torchrl-benchmark as a job (resume, refusing a different config); the report's tables
(report) regenerated from runs, and the tracked ones from the tracked runs."""
from __future__ import annotations

import csv
import json
import math
import re
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

import feedback_tables as tables
import report
from pref_torchrl.evaluation import aggregate
from scales import SCALES, Experiment

from conftest import BENCHMARK, run_all_main

ROOT = Path(__file__).parents[2]
LAUNCH = ROOT / "launch"


def _run(root: Path, method: str, seed: int, rhos: list[float], pool="cartpole", teacher="oracle", auto=0,
         transitive=0, contradictions=0):
    d = root / pool / teacher / method / f"seed{seed}"
    d.mkdir(parents=True)
    rows = [{"queries": 10 * (i + 1), "rho": r} for i, r in enumerate(rhos)]
    with open(d / "curve.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["queries", "rho"])
        w.writeheader()
        w.writerows(rows)
    human = 10 * len(rhos)
    (d / "summary.json").write_text(json.dumps({
        "method": method, "seed": seed, "pool_label": pool, "teacher": teacher, "final_rho": rhos[-1],
        "queries": human, "human": human, "auto": auto, "transitive": transitive, "equal": 0, "skipped": 0,
        "contradictions": contradictions, "r_aug": (human + auto + transitive) / human,
        "auto_precision": 1.0 if auto else float("nan")}))


def test_aggregate_tables_ci_and_paired_test(tmp_path):
    sweep = tmp_path / "sweep"
    for seed in range(4):
        _run(sweep, "hybrid", seed, [0.5, 0.92, 0.95], auto=30, transitive=15, contradictions=seed % 2)
        _run(sweep, "pebble_uniform", seed, [0.4, 0.6 + 0.01 * seed, 0.7 + 0.01 * seed])
        _run(sweep, "hybrid", seed, [0.1, 0.2, 0.3], teacher="mistake")  # another teacher: filtered out
    (sweep / "broken").mkdir()
    (sweep / "broken" / "summary.json").write_text("{")
    (sweep / "killed").mkdir()
    (sweep / "killed" / "curve.csv").write_text("queries,rho\n10,0.5\n")
    out = tmp_path / "out"
    assert aggregate.main([str(sweep), "--out", str(out), "--pool", "cartpole", "--teacher", "oracle",
                           "--methods", "hybrid,pebble_uniform"]) == 0
    rows = {r["method"]: r for r in csv.DictReader(open(out / "results.csv"))}
    assert list(rows) == ["hybrid", "pebble_uniform"]  # the order asked for
    h, p = rows["hybrid"], rows["pebble_uniform"]
    assert h["seeds"] == "4" and h["reached_0.9"] == "4/4" and p["reached_0.9"] == "0/4"
    assert float(h["queries_to_0.9_mean"]) == 20.0 and float(p["queries_to_0.9_mean"]) == 40.0  # censored at 30+10
    assert float(h["final_rho_mean"]) == pytest.approx(0.95)
    assert float(p["final_rho_mean"]) == pytest.approx(0.715)
    lo, hi = (float(x) for x in p["final_rho_ci95"].strip("[]").split(","))
    assert lo < 0.715 < hi
    assert float(h["r_aug_mean"]) == pytest.approx(2.5) and float(h["auto_per_human"]) == pytest.approx(1.0)
    assert float(h["transitive_per_human"]) == pytest.approx(0.5) and float(h["contradictions_mean"]) == 0.5
    assert float(p["p_final_rho_vs_hybrid"]) < 0.001
    per_run = list(csv.DictReader(open(out / "runs.csv")))
    assert len(per_run) == 8 and {r["teacher"] for r in per_run} == {"oracle"}
    assert (out / "rho_vs_queries.png").exists() and (out / "rho_vs_queries.pdf").exists()
    skipped = (out / "skipped.txt").read_text()
    assert "broken" in skipped and "killed: incomplete" in skipped


def test_aggregate_refuses_mixed_teachers_and_reports_no_runs(tmp_path):
    _run(tmp_path, "hybrid", 0, [0.5], teacher="oracle")
    _run(tmp_path, "hybrid", 0, [0.5], teacher="stoc")
    assert aggregate.main([str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    assert aggregate.main([str(tmp_path), "--out", str(tmp_path / "o"), "--pool", "door_open"]) == 1


def test_iqm_ci_beside_the_mean():
    rows = aggregate.summarize([{"method": "m", "seed": s, "final_rho": v, "curve": [{"queries": 10, "rho": v}],
                                 "r_aug": 1, "auto": 0, "human": 10, "transitive": 0, "contradictions": 0,
                                 "auto_precision": float("nan")}
                                for s, v in enumerate([0.1, 0.8, 0.82, 0.84, 0.86, 0.88, 0.9, 0.99])], 0.9, "m")
    assert rows[0]["final_rho_iqm"] == pytest.approx(np.mean([0.82, 0.84, 0.86, 0.88]))
    assert rows[0]["final_rho_mean"] == pytest.approx(0.77375)


def _bench(tmp_path, *overrides):
    cmd = [BENCHMARK, "-m", f"hydra.sweep.dir={tmp_path}/sweep",
           f"pool.cache_dir={tmp_path}/pools", "pool.episodes=6", "budget=10", "update_every=5", "update_at=null",
           "eval_size=20", "num_candidates=20", "reward_model.max_steps=5", "method.num_members=3", *overrides]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600)


def test_reward_benchmark_jobs_resume_and_refuse_other_settings(tmp_path, monkeypatch):
    out = _bench(tmp_path, "method=seqrank_root,hybrid", "seed=0", "method.beta=2,4")
    assert out.returncode == 0, out.stderr[-2000:]
    jobs = sorted((tmp_path / "sweep").rglob("summary.json"))
    assert len(jobs) == 4  # a hyperparameter sweep gets one directory per value
    job = next(p.parent for p in jobs if "seqrank_root" in str(p) and "method.beta=2," in str(p))
    assert job.parts[-5:-2] == ("cartpole", "oracle", "seqrank_root") and job.name == "seed0"
    summary = json.loads((job / "summary.json").read_text())
    assert summary["method"] == "seqrank_root" and summary["queries"] == 10 and summary["pool_label"] == "cartpole"
    assert summary["config"]["method"]["beta"] == 2.0
    curve = list(csv.DictReader(open(job / "curve.csv")))
    assert [int(r["queries"]) for r in curve] == [5, 10]
    assert [int(r["train_steps"]) for r in curve] == [5, 5]  # the fixed rule: max_steps per update, every update
    assert len(list((tmp_path / "pools").iterdir())) == 1  # the pool was made once, then cached
    again = _bench(tmp_path, "method=seqrank_root", "seed=0", "method.beta=2")
    assert again.returncode == 0 and "skipping" in again.stderr + again.stdout
    assert json.loads((job / "summary.json").read_text()) == summary
    # a bad setting: the launch script itself fails with the setting named on stderr
    bad = subprocess.run([BENCHMARK, f"hydra.run.dir={tmp_path}/bad",
                          "pool.name=atari"], capture_output=True, text=True, timeout=600)
    assert bad.returncode != 0 and "pool.name='atari' is not allowed" in bad.stderr
    # a directory reused by hand for other settings is refused, naming what differs (in this process, which saves
    # a launch: Hydra's main takes a composed config, run in the job's directory)
    from hydra import compose, initialize_config_dir

    from pref_torchrl.evaluation import main

    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base=None):
        cfg = compose("reward_benchmark", overrides=[
            f"pool.cache_dir={tmp_path}/pools", "pool.episodes=6", "budget=10", "update_every=5", "update_at=null",
            "eval_size=20", "num_candidates=10", "reward_model.max_steps=5", "method.num_members=3",
            "method=seqrank_root", "method.beta=2"])
    monkeypatch.chdir(job)
    with pytest.raises(ValueError, match=re.escape("other settings (num_candidates: 20 -> 10; finished -> this run)")):
        main(cfg)
    assert json.loads((job / "summary.json").read_text()) == summary  # the finished run is left as it was


@pytest.mark.slow
def test_run_all_smoke_scale_end_to_end(tmp_path):
    """Sweeps in two processes, the model run, the tables and every figure: the whole report pipeline."""
    out = subprocess.run([sys.executable, str(LAUNCH / "run_all.py"), "--scale", "smoke", "--jobs", "2",
                          "--out", str(tmp_path), "--override", f"pool.cache_dir={tmp_path}/pools", "pool.episodes=6",
                          "budget=10", "update_every=5", "update_at=null", "eval_size=20", "num_candidates=20",
                          "reward_model.max_steps=5"], capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    rows = list(csv.DictReader(open(tmp_path / "smoke" / "h1_cartpole" / "results.csv")))
    # --override settings name each job's directory, so the methods are tabled as variants ("hybrid[budget=10,...]")
    assert [aggregate.base_method(r["method"]) for r in rows] == ["hybrid", "pebble_uniform"]
    assert all(r["seeds"] == "2" for r in rows)
    figures = {p.name for p in (tmp_path / "smoke" / "figures").iterdir()}
    for stem in ("fig1_architecture", "fig2_learning_curves_cartpole", "fig3_augmentation_cartpole",
                 "fig4_ablations_cartpole", "fig5_decision_boundary", "fig6_calibration", "fig7_preference_graph"):
        assert {stem + ".pdf", stem + ".png"} <= figures, stem


def test_run_all_dry_run_lists_one_hydra_multirun_per_experiment_shard(tmp_path, capsys):
    code, stdout, stderr = run_all_main(["--scale", "quick", "--jobs", "2", "--dry-run", "--out", str(tmp_path)],
                                        capsys)
    assert code == 0, stderr
    cmds = [line for line in stdout.splitlines() if line.startswith(("python ", "pref-torchrl-benchmark "))]
    h3 = [c for c in cmds if "method=seqrank_root,proximity,no_ucb_lcb,hybrid" in c]
    assert len(h3) == 2 and "seed=0,2,4,6,8,10,12,14,16,18" in h3[0] and "seed=1,3,5" in h3[1]  # 20 seeds, 2 shards
    assert any("pool=door_open" in c and "update_every=2" in c and "runs_h1_door_open_fine" in c for c in cmds)
    assert any(c.startswith("python -m pref_torchrl -m env=cartpole") and "resume=true" in c for c in cmds)
    assert not list(tmp_path.iterdir())  # a dry run writes nothing
    code, _, stderr = run_all_main(["--only", "h4"], capsys)
    assert code != 0 and "unknown experiment(s) ['h4']" in stderr


def test_runs_repeated_across_machines_count_once_and_other_settings_are_not_mixed(tmp_path):
    a, b = tmp_path / "machine_a", tmp_path / "machine_b"
    for root in (a, b):
        _run(root, "hybrid", 0, [0.5, 0.7])
    _run(a, "hybrid", 1, [0.4, 0.6])
    _run(b, "hybrid", 1, [0.4, 0.9])
    for root, budget in ((a, 20), (b, 40)):  # seed 1 of machine B ran with another budget
        path = root / "cartpole" / "oracle" / "hybrid" / "seed1" / "summary.json"
        path.write_text(json.dumps({**json.loads(path.read_text()), "config": {"budget": budget}}))
    runs, skipped = aggregate.load_runs([a, b])
    # the same settings twice count once; other settings are kept, and never tabled together
    assert sorted((r["seed"], r["final_rho"]) for r in runs) == [(0, 0.7), (1, 0.6), (1, 0.9)]
    assert any("duplicate of" in s and "machine_b" in s and "seed0" in s for s in skipped)
    assert "budget" in aggregate.incomparable(runs)


def _configure(root: Path, method: str, seed: int, **config) -> None:
    path = root / "cartpole" / "oracle" / method / f"seed{seed}" / "summary.json"
    path.write_text(json.dumps({**json.loads(path.read_text()), "config": {"seed": seed, "method": {"name": method},
                                                                          **config}}))


def test_aggregate_never_compares_runs_of_other_budgets_and_names_the_setting(tmp_path, capsys):
    """Trust probe case 2: hybrid at budget 10 and PEBBLE at budget 20 in one sweep dir used to give a table
    (ratio 0.525, p-values: rho at 10 against rho at 20)."""
    sweep = tmp_path / "sweep"
    for seed in range(3):
        _run(sweep, "hybrid", seed, [0.5 + 0.1 * seed])  # one evaluation, at 10 queries
        _configure(sweep, "hybrid", seed, budget=10, teacher={"preset": "oracle"})
        _run(sweep, "pebble_uniform", seed, [0.4, 0.9 + 0.01 * seed])  # 10, 20 queries
        _configure(sweep, "pebble_uniform", seed, budget=20, teacher={"preset": "oracle"})
    out = tmp_path / "out"
    args = [str(sweep), "--out", str(out), "--pool", "cartpole", "--teacher", "oracle"]
    assert aggregate.main(args) == 2 and not out.exists()
    err = capsys.readouterr().err
    assert "runs differ in settings other than their method and seed (budget)" in err
    assert "budget=10: 3 runs (hybrid)" in err and "budget=20: 3 runs (pebble_uniform)" in err
    assert "--where budget=10" in err
    # one group at a time; the table says its budget
    assert aggregate.main([*args, "--where", "budget=20"]) == 0
    rows = list(csv.DictReader(open(out / "results.csv")))
    assert [(r["method"], r["budget"]) for r in rows] == [("pebble_uniform", "20")]
    assert "reached_0.9_by_10" in rows[0]
    assert aggregate.main([*args, "--where", "budget=30"]) == 1  # nothing left
    with pytest.raises(SystemExit):
        aggregate.main([*args, "--where", "budget"])
    assert "--where 'budget' is not KEY=VALUE" in capsys.readouterr().err
    # a row never mixes settings either: seed 2 of hybrid at another budget is refused, named
    _configure(sweep, "hybrid", 2, budget=20, teacher={"preset": "oracle"})
    assert aggregate.main([*args, "--methods", "hybrid", "--out", str(tmp_path / "o2")]) == 2
    assert "(budget)" in capsys.readouterr().err


def test_a_sweep_variant_differs_by_the_settings_its_name_gives():
    def run(method, **config):
        return {"method": method, "seed": 0, "config": config}

    soft = run("hybrid[+teacher.eps_mistake=0.1,graph=soft]", teacher={"eps_mistake": 0.1}, graph={"weight": 0.8})
    hard = run("hybrid[+teacher.eps_mistake=0.3,graph=hard]", teacher={"eps_mistake": 0.3}, graph={"weight": 1.0})
    assert aggregate.incomparable([soft, hard]) == []
    assert aggregate.incomparable([soft, {**hard, "config": {**hard["config"], "budget": 20}}]) == ["budget"]


def test_one_broken_run_is_listed_with_its_reason_and_the_others_are_kept(tmp_path):
    """Trust probe case 8: a summary with final_rho null, NaN or a string, or no human count, method or seed, a cut
    job_status.json and a curve cut at a line boundary each used to abort the aggregation or pass silently."""
    sweep = tmp_path / "sweep"
    for seed in range(2):
        _run(sweep, "hybrid", seed, [0.5, 0.9])
    broken = {"rho_null": {"final_rho": None}, "rho_nan": {"final_rho": float("nan")},
              "rho_text": {"final_rho": "0.9"}, "no_human": {"human": None}, "no_method": {"method": None},
              "no_seed": {"seed": None}}
    for i, (name, change) in enumerate(broken.items()):
        _run(sweep, name, 10 + i, [0.5, 0.9])
        path = sweep / "cartpole" / "oracle" / name / f"seed{10 + i}" / "summary.json"
        summary = {**json.loads(path.read_text()), **change}
        path.write_text(json.dumps({k: v for k, v in summary.items() if v is not None or k == "final_rho"}))
    _run(sweep, "cut_curve", 20, [0.5, 0.9, 0.95])
    curve = sweep / "cartpole" / "oracle" / "cut_curve" / "seed20" / "curve.csv"
    curve.write_text("".join(curve.read_text().splitlines(keepends=True)[:3]))  # header + 2 of 3 rows
    (sweep / "cut_status").mkdir()
    (sweep / "cut_status" / "job_status.json").write_text('{"status": "FAI')
    runs, skipped = aggregate.load_runs([sweep])
    assert sorted((r["method"], r["seed"]) for r in runs) == [("hybrid", 0), ("hybrid", 1)]
    text = "\n".join(skipped)
    for name, reason in (("rho_null", "final_rho=None is null"), ("rho_nan", "final_rho=nan is not a finite number"),
                         ("rho_text", "final_rho='0.9' is not a finite number"),
                         ("no_human", "lacks the count 'human'"),
                         ("no_method", "has no method"), ("no_seed", "has no integer seed"),
                         ("cut_curve", "curve.csv ends at 20 queries but summary.json counts 30")):
        assert any(name in line and "broken" in line and reason in line for line in skipped), (name, text)
    assert any("cut_status: job_status.json is unreadable" in line for line in skipped), text
    assert aggregate.main([str(sweep), "--out", str(tmp_path / "out"), "--pool", "cartpole"]) == 0
    assert [r["method"] for r in csv.DictReader(open(tmp_path / "out" / "results.csv"))] == ["hybrid"]


def test_run_all_seeds_shortcut_and_its_bad_value(tmp_path, capsys):
    code, stdout, stderr = run_all_main(["--scale", "feedback", "--seeds", "4", "--only", "feedback_drawer_open",
                                     "--dry-run", "--out", str(tmp_path)], capsys)
    assert code == 0, stderr
    cmds = [line for line in stdout.splitlines() if line.startswith("pref-torchrl-benchmark ") and "-m pool=" in line]
    assert len(cmds) == 2 and "seed=0,2 " in cmds[0] and "seed=1,3 " in cmds[1]  # 4 seeds, not the 10 configured
    code, _, stderr = run_all_main(["--seeds", "0", "--dry-run"], capsys)
    assert code != 0 and "--seeds must be >= 1, got 0" in stderr


def test_feedback_tables_print_the_readme_columns(tmp_path, capsys):
    sweep, base = tmp_path / "sweep", tmp_path / "feedback"
    for seed in range(3):
        _run(sweep, "ranked_insertion", seed, [0.92, 0.93, 0.95], transitive=40)
        _run(sweep, "pebble_uniform", seed, [0.4, 0.6 + 0.01 * seed, 0.91 + 0.01 * seed])
    assert aggregate.main([str(sweep), "--out", str(base / "feedback_cartpole"), "--pool", "cartpole",
                           "--teacher", "oracle", "--methods", "ranked_insertion,pebble_uniform",
                           "--reference", "pebble_uniform"]) == 0
    out = subprocess.run([sys.executable, str(LAUNCH / "feedback_tables.py"), str(base)], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[0] == "#### feedback_cartpole"
    # the columns name the budget the runs had (30 queries here), not a fixed 50 / 100
    header = "| method | seeds | 0.9 by 15 | 0.9 by 30 | median q to 0.9 | rho@25 | rho@50 | rho@30 |"
    assert lines[2].startswith(header)
    ranked = next(line for line in lines if line.startswith("| ranked_insertion"))
    cells = [c.strip() for c in ranked.strip("|").split("|")]
    # 3 seeds; 0.9 first at 10 queries (within half the budget of 30), against uniform's 30 (never by 15)
    assert cells[:5] == ["ranked_insertion", "3", "3/3", "3/3", "10"]
    assert cells[7] == "0.950" and cells[-1] == "0.33"
    uniform = next(line for line in lines if line.startswith("| pebble_uniform"))
    assert [c.strip() for c in uniform.strip("|").split("|")][2:5] == ["0/3", "3/3", "30"]
    with pytest.raises(SystemExit):
        tables.main([str(base), "--only", "ties_x"])
    err = capsys.readouterr().err.replace("\n", " ")
    assert "no results.csv" in err and "ties_x" in err
    with pytest.raises(SystemExit):  # a directory that is not there: one line, no FileNotFoundError traceback
        tables.main([str(base / "nonexist")])
    assert capsys.readouterr().err.splitlines()[-1] == (
        f"python launch/feedback_tables.py: error: {base / 'nonexist'}: no such directory (the feedback scale's "
        "output, e.g. results/feedback)")
    assert tables.tables_markdown(base, tables.experiments(base)) == out.stdout  # what report writes to tables.md


def test_report_regenerates_every_table_of_a_scale_from_its_runs(tmp_path, capsys):
    base = tmp_path / "smoke"
    for seed in range(2):
        _run(base / "runs", "hybrid", seed, [0.5, 0.92, 0.97])
        _run(base / "runs", "pebble_uniform", seed, [0.4, 0.6, 0.91 + 0.01 * seed])
    assert report.main([str(base), "--tables-only"]) == 0  # the scale is the directory's name
    assert not (base / "figures").exists()
    made = (base / "h1_cartpole" / "results.csv").read_bytes()
    assert [r["method"] for r in csv.DictReader(open(base / "h1_cartpole" / "results.csv"))] == ["hybrid",
                                                                                                 "pebble_uniform"]
    # the same as aggregating it by hand, with run_all's arguments
    (args,) = SCALES["smoke"]["h1_cartpole"].aggregate_args(base, "h1_cartpole")
    assert aggregate.main([*args[:2], str(tmp_path / "by_hand"), *args[3:]]) == 0
    assert (tmp_path / "by_hand" / "results.csv").read_bytes() == made
    # an experiment also tabled at a higher threshold, and tables.md for feedback_* tables
    exp = Experiment("cartpole", "oracle", ("hybrid", "pebble_uniform"), 2, 0.9, "fb", reference="pebble_uniform",
                     also_at=(0.95,))
    assert report.write_tables(base, {"feedback_x": exp}) == []
    at = list(csv.DictReader(open(base / "feedback_x_at_0.95" / "results.csv")))
    assert at[0]["reached_0.95"] == "2/2" and at[1]["reached_0.95"] == "0/2"
    assert (base / "feedback_x_at_0.95" / "results.md").read_text().startswith("fb, threshold 0.95 -- pool cartpole")
    headings = [line for line in (base / "tables.md").read_text().splitlines() if line.startswith("####")]
    assert headings == ["#### feedback_x", "#### feedback_x_at_0.95"]
    assert report.write_tables(base, {"feedback_y": Experiment("door_open", "oracle", ("hybrid",), 2, 0.9, "")}) \
        == ["feedback_y"]  # no door-open runs: named, not made from nothing
    capsys.readouterr()
    for bad, message in ((["--only", "h4"], "unknown experiment(s) ['h4'] for scale 'smoke'"),
                         (["--seeds", "0"], "--seeds must be >= 1, got 0"),
                         (["--tables-only", "--figures-only"], "not allowed with argument")):
        with pytest.raises(SystemExit):
            report.main([str(base), *bad])
        assert message in capsys.readouterr().err


def test_the_tracked_feedback_tables_are_what_the_tracked_runs_give(tmp_path, monkeypatch):
    """Every table of results/feedback (and the compact tables its README shows) regenerated from the tracked runs."""
    monkeypatch.chdir(ROOT)  # runs.csv names each run's directory as given: results/feedback/...
    base = Path("results/feedback")
    for name, exp in SCALES["feedback"].items():
        for args in exp.aggregate_args(base, name):
            table = Path(args[2]).name
            assert aggregate.main([*args[:2], str(tmp_path / table), *args[3:], "--no-figure"]) == 0
            for f in ("results.csv", "results.md", "runs.csv"):
                assert (tmp_path / table / f).read_bytes() == (base / table / f).read_bytes(), f"{table}/{f}"
    compact = tables.tables_markdown(tmp_path, tables.experiments(tmp_path))
    assert compact == (base / "tables.md").read_text()
    doc = (ROOT / "results" / "feedback" / "README.md").read_text()
    for name, table in re.findall(r"#### (\S+)\n\n((?:\|.*\n)+)", compact):
        if name.startswith("feedback_"):  # the tie-rule table is shown side by side with feedback_cartpole
            assert table in doc, f"results/feedback/README.md does not show {name} as results/feedback has it"


def test_launch_scripts_call_the_package():
    """launch/'s experiment scripts start from a checkout: each one's --help runs (the report, its compact
    tables, the label-structure inquiry, the Pendulum pool and the thesis's checkpoint figures)."""
    code = ("import os, runpy, sys\n"
            "sys.path.insert(0, os.path.dirname(sys.argv[1]))\n"  # as `python launch/x.py` puts launch/ first
            "for script in sys.argv[1:]:\n"
            "    sys.argv = [script, '--help']\n"
            "    try:\n"
            "        runpy.run_path(script, run_name='__main__')\n"
            "    except SystemExit as e:\n"
            "        assert e.code == 0, script\n")
    scripts = ["report", "feedback_tables", "label_structure", "make_pendulum_pool", "checkpoints"]
    out = subprocess.run([sys.executable, "-c", code, *(str(LAUNCH / f"{s}.py") for s in scripts)],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    for prog in ("python launch/report.py", "python launch/feedback_tables.py",
                 "python launch/label_structure.py", "make_pendulum_pool.py",
                 "python launch/checkpoints.py"):
        assert f"usage: {prog}" in out.stdout or f"usage: python -m {prog}" in out.stdout, prog


# ---------------------------------------------------------------------------------- trust probe round two
def _job(d: Path, method: str, seed: int, rhos: list[float], step: int = 10, **summary) -> Path:
    """A reward-benchmark job's files in ``d``: an evaluation every ``step`` queries, ``summary`` merged in."""
    d.mkdir(parents=True)
    with open(d / "curve.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["queries", "rho"])
        w.writeheader()
        w.writerows({"queries": step * (i + 1), "rho": r} for i, r in enumerate(rhos))
    human = step * len(rhos)
    (d / "summary.json").write_text(json.dumps({
        "method": method, "seed": seed, "pool_label": "cartpole", "teacher": "oracle", "final_rho": rhos[-1],
        "queries": human, "human": human, "auto": 0, "transitive": 0, "r_aug": 1.0, "auto_precision": None,
        "config": {"seed": seed, "method": {"name": method}, "budget": human, "teacher": {"preset": "oracle"}},
        **summary}))
    return d


def _online(d: Path, seed: int, frames: int, queries: int, total_frames=200, budget=4) -> Path:
    """An online run's files as the trainer writes them (summary.json with frames and config, history.csv)."""
    d.mkdir(parents=True)
    evals = [(f, round(queries * f / frames)) for f in range(100, frames + 1, 100)]
    (d / "history.csv").write_text("frames,queries,rho,true_return\n"
                                   + "".join(f"{f},{q},0.5,{10 + f / 100}\n" for f, q in evals))
    config = {"seed": seed, "method": {"name": "hybrid"}, "total_frames": total_frames, "feedback": {"budget": budget},
              "teacher": {"preset": "oracle"}}
    (d / "summary.json").write_text(json.dumps({
        "env": "cartpole", "method": "hybrid", "teacher": "oracle", "seed": seed, "frames": frames,
        "queries": queries, "final_true_return": 12.0, "final_rho": 0.5, "human": queries, "auto": 0,
        "transitive": 0, "r_aug": 1.0, "contradictions": 0, "auto_precision": None, "config": config}))
    return d


def test_a_run_stopped_before_its_frames_is_listed_as_incomplete_never_tabled(tmp_path, caplog):
    """A stop_after_checkpoint run (frames 100 of 200, queries 2 of 4) was tabled in the full runs' row."""
    runs = tmp_path / "runs"
    for seed in (0, 1):
        _online(runs / "hybrid" / f"seed{seed}", seed, frames=200, queries=4)
    stopped = _online(runs / "hybrid" / "seed2", 2, frames=100, queries=2)
    # all frames run, the budget not reached (the sessions' spacing), or a bound asking nothing: complete runs
    _online(runs / "hybrid" / "seed3", 3, frames=200, queries=2)
    _online(runs / "hybrid" / "seed4", 4, frames=200, queries=0)
    # a benchmark job whose query rounds ran out before its budget: complete, named
    short = _job(tmp_path / "bench" / "hybrid" / "seed0", "hybrid", 0, [0.5, 0.6])
    summary = json.loads((short / "summary.json").read_text())
    (short / "summary.json").write_text(json.dumps({**summary, "config": {**summary["config"], "budget": 30}}))
    with caplog.at_level("WARNING", logger="pref_torchrl.evaluation.aggregate"):
        found, skipped = aggregate.load_runs([runs, tmp_path / "bench"])
    assert sorted((r["dir"].split("/")[-3], r["seed"]) for r in found) == [
        ("bench", 0), ("runs", 0), ("runs", 1), ("runs", 3), ("runs", 4)]
    assert skipped == [f"{stopped}: incomplete (frames 100 of total_frames=200, queries 2 of feedback.budget=4): "
                       "the run stopped before its end (stop_after_checkpoint); resume=true in its directory "
                       "finishes it"]
    assert caplog.messages == [f"{short}: asked 20 of its budget=30 queries (its query rounds ran out: the pairs "
                               "drawn were pseudo-labelled); tabled as it ran"]
    out = tmp_path / "out"
    assert aggregate.main([str(runs), "--out", str(out), "--no-figure"]) == 0
    (row,) = csv.DictReader(open(out / "results.csv"))
    assert row["seeds"] == "4"  # seeds 0, 1, 3, 4
    assert "seed2: incomplete (frames 100 of total_frames=200" in (out / "skipped.txt").read_text()


def test_runs_on_another_pool_never_share_a_row_or_a_comparison(tmp_path, capsys):
    """A 32-episode pool copied under the 64-episode name: its runs were tabled with the real 64-episode runs."""
    real = {"pool": "/root/.cache/pref_torchrl/pools/cartpole-e64-p3", "pool_returns_hist": [12.0, 30.0, 9.0]}
    moved = {**real, "pool": "/scratch/pools/cartpole-e64-p3"}  # another machine's pool.cache_dir: the same pool
    copied = {**real, "pool": "/tmp/pools/cartpole-e64-p3", "pool_returns_hist": [6.0, 15.0, 5.0]}
    sweep = tmp_path / "sweep"
    for seed in range(3):
        _job(sweep / "hybrid" / f"seed{seed}", "hybrid", seed, [0.5, 0.9 + 0.01 * seed], **(moved if seed else real))
        _job(sweep / "pebble_uniform" / f"seed{seed}", "pebble_uniform", seed, [0.4, 0.8 - 0.01 * seed], **real)
    out = tmp_path / "out"
    assert aggregate.main([str(sweep), "--out", str(out), "--no-figure"]) == 0  # one pool on two machines
    # seed 1 of hybrid on the copy: a row never mixes pools, named
    _job(tmp_path / "copy" / "hybrid" / "seed1", "hybrid", 1, [0.5, 0.95], **copied)
    runs, skipped = aggregate.load_runs([sweep, tmp_path / "copy"])
    assert not any("duplicate" in s for s in skipped) and len(runs) == 7  # another pool is no repeat
    assert aggregate.incomparable(runs) == ["pool"]
    capsys.readouterr()
    assert aggregate.main([str(sweep), str(tmp_path / "copy"), "--out", str(tmp_path / "o2"), "--no-figure"]) == 2
    err = capsys.readouterr().err
    assert "runs differ in settings other than their method and seed (pool), so they are not compared" in err
    assert "pool='cartpole-e64-p3 (true-return histogram 12 30 9)': 6 runs (hybrid, pebble_uniform)" in err
    assert "pool='cartpole-e64-p3 (true-return histogram 6 15 5)': 1 runs (hybrid)" in err
    # a whole method on the copy: two rows on two pools are not compared either
    (tmp_path / "copy" / "hybrid" / "seed1" / "summary.json").unlink()
    for seed in range(3):
        (sweep / "hybrid" / f"seed{seed}" / "summary.json").write_text(json.dumps(
            {**json.loads((sweep / "hybrid" / f"seed{seed}" / "summary.json").read_text()), **copied}))
    assert aggregate.main([str(sweep), "--out", str(tmp_path / "o3"), "--no-figure"]) == 2
    assert "(pool)" in capsys.readouterr().err


def test_a_variant_of_another_budget_is_not_compared_with_the_reference(tmp_path):
    """hybrid at budget=10 beside PEBBLE uniform at budget=20: the row was named hybrid[budget=10] but still had
    p-values and a queries ratio against the budget-20 reference."""
    sweep = tmp_path / "sweep"
    for seed in range(3):
        _job(sweep / "hybrid" / "budget=10" / f"seed{seed}", "hybrid", seed, [0.6 + 0.1 * seed])
        _job(sweep / "pebble_uniform" / f"seed{seed}", "pebble_uniform", seed, [0.4, 0.9 + 0.01 * seed])
        _job(sweep / "seqrank_root" / f"seed{seed}", "seqrank_root", seed, [0.5, 0.95 - 0.02 * seed])
    out = tmp_path / "out"
    assert aggregate.main([str(sweep), "--out", str(out), "--reference", "pebble_uniform", "--no-figure"]) == 0
    rows = {r["method"]: r for r in csv.DictReader(open(out / "results.csv"))}
    variant, same = rows["hybrid[budget=10]"], rows["seqrank_root"]
    for key in ("p_final_rho_vs_pebble_uniform", "p_queries_vs_pebble_uniform", "queries_ratio_vs_pebble_uniform"):
        assert variant[key] == "n/a", key
    assert variant["not_compared_vs_pebble_uniform"] == "other settings than pebble_uniform's: budget=10 (20)"
    # a row run under the reference's settings keeps its comparison
    a, b = [0.90, 0.91, 0.92], [0.95, 0.93, 0.91]
    assert float(same["p_final_rho_vs_pebble_uniform"]) == pytest.approx(stats.ttest_rel(a, b).pvalue)
    assert float(same["queries_ratio_vs_pebble_uniform"]) == 1.0 and same["not_compared_vs_pebble_uniform"] == ""
    compact = tables.table(out / "results.csv").splitlines()
    assert next(line for line in compact if line.startswith("| hybrid[budget=10]")).endswith("| n/a | n/a | n/a |")


def test_nan_evaluations_are_named_and_the_run_kept(tmp_path, caplog):
    """A curve with NaN rho values was tabled on its other evaluations without a word."""
    sweep = tmp_path / "sweep"
    for seed in range(2):
        _job(sweep / "hybrid" / f"seed{seed}", "hybrid", seed, [0.5, 0.6, 0.7, 0.8], auc=None)
    odd = _job(sweep / "hybrid" / "seed2", "hybrid", 2, [0.5, float("nan"), float("nan"), 0.9], auc=None)
    with caplog.at_level("WARNING", logger="pref_torchrl.evaluation.aggregate"):
        runs, skipped = aggregate.load_runs([sweep])
    assert skipped == [] and len(runs) == 3  # a collapsed model is no reason to leave its run out
    assert caplog.messages == [f"{odd}: rho is NaN at 2 of its 4 evaluations (queries 20, 30): undefined, as the "
                               "reward model's predictions (or the true returns) on the held-out set were all equal "
                               "there; the run is tabled on its other 2 evaluations"]
    run = next(r for r in runs if r["seed"] == 2)
    assert run["nan_rho_at"] == [20.0, 30.0]
    # its AUC over its defined evaluations: 0.5 from 10 to 40 queries, then 0.9 (which ends the budget)
    assert aggregate.run_auc(run, 40) == pytest.approx(30 * 0.5 / 40)


def test_small_budgets_table_without_warnings(tmp_path, capsys):
    """A budget below 10 (and below 25, 50) gave numpy's "Mean of empty slice" for rho at 10, 25, 50 queries."""
    sweep = tmp_path / "sweep"
    for seed in range(3):
        _job(sweep / "hybrid" / f"seed{seed}", "hybrid", seed, [0.5, 0.7 + 0.1 * seed], step=4, auc=0.4,
             final_rho_top=None)
        _job(sweep / "pebble_uniform" / f"seed{seed}", "pebble_uniform", seed, [0.4, 0.6], step=4, auc=0.3,
             final_rho_top=None)
    out = tmp_path / "out"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert aggregate.main([str(sweep), "--out", str(out), "--no-figure"]) == 0
    rows = list(csv.DictReader(open(out / "results.csv")))
    assert [(r["method"], r["budget"], r["rho_at_10"], r["rho_at_25"]) for r in rows] == [
        ("hybrid", "8", "nan", "nan"), ("pebble_uniform", "8", "nan", "nan")]
    # a directory that does not exist is named as given
    capsys.readouterr()
    assert aggregate.main([str(tmp_path / "nonexist"), "--out", str(out)]) == 1
    assert capsys.readouterr().err.splitlines()[0] == f"warning: skipped {tmp_path / 'nonexist'}: no such directory"


def test_a_reference_that_needs_no_query_has_no_queries_ratio():
    """An online bound reaches the threshold at 0 queries: the ratio to it is undefined (NaN), with no warning
    (it was numpy's 'invalid value encountered in divide' and inf or NaN as it fell)."""
    from pref_torchrl.evaluation.aggregate import summarize

    def runs(method, firsts):  # the queries at which each seed first reaches rho 0.95
        return [{"method": method, "seed": s, "final_rho": 0.9 + 0.01 * s + 0.001 * q, "r_aug": 1.0, "auto": 0,
                 "curve": [{"queries": q, "rho": 0.95}, {"queries": 20, "rho": 0.96}], "human": 20,
                 "transitive": 0, "contradictions": 0, "auto_precision": float("nan")} for s, q in enumerate(firsts)]

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rows = summarize(runs("bound", [0, 0, 0]) + runs("mine", [10, 12, 15]), 0.9, "bound")
        assert math.isnan(next(r for r in rows if r["method"] == "mine")["queries_ratio_vs_bound"])
        rows = summarize(runs("ref", [20, 20, 20]) + runs("mine", [10, 12, 15]), 0.9, "ref")
        assert next(r for r in rows if r["method"] == "mine")["queries_ratio_vs_ref"] == 0.6


def test_runs_csv_names_run_directories_portably(tmp_path, monkeypatch):
    """A run directory given as an absolute path below the working directory is written relative to it (tracked
    runs.csv files held /work/main/results/...: another clone rewrote them), and no tracked runs.csv names an
    absolute path."""
    monkeypatch.chdir(tmp_path)
    curve = [{"queries": 10, "rho": 0.5}]
    runs = [{"method": "m", "seed": 0, "final_rho": 0.5, "curve": curve, "dir": str(tmp_path / "runs" / "m" / "seed0")},
            {"method": "m", "seed": 1, "final_rho": 0.5, "curve": curve, "dir": "/elsewhere/m/seed1"}]
    aggregate.write_runs(runs, tmp_path, 0.9)
    dirs = [row["dir"] for row in csv.DictReader(open(tmp_path / "runs.csv"))]
    assert dirs == ["runs/m/seed0", "/elsewhere/m/seed1"]  # a directory outside it stays as it is
    tracked = sorted((ROOT / "results").rglob("runs.csv"))
    assert len(tracked) > 50
    absolute = [f"{f.relative_to(ROOT)}: {row['dir']}" for f in tracked for row in csv.DictReader(open(f))
                if row.get("dir", "").startswith("/")]
    assert absolute == []


def test_the_suite_report_does_not_count_pools_the_screen_left_out_as_failures(tmp_path, capsys):
    """Only the pools that pass the screen are run: one left out by it that has no runs is named, not a table
    'not written' (the documented report of results/suite exited 1 for them); one that was run is tabled."""
    from scales import _e

    base = tmp_path / "suite"
    (base / "runs" / "graded_b").mkdir(parents=True)  # screened out, but run: tabled as before
    row = {"segments": 300, "episodes": 60, "untrained_median": 0.1, "uniform_median": 0.9, "shared_steps": 0,
           "heldout_steps": 1, "window_shared_steps": 0, "window_heldout_steps": 1}
    (base / "screen_a.json").write_text(json.dumps({p: {"pool": p, **row, "passes": p == "graded_c"}
                                                    for p in ("graded_a", "graded_b", "graded_c")}))
    exps = {f"suite_{p}": _e(f"graded_{p}", "oracle", ["m"], 2, 0.9, p) for p in "abcd"}
    kept = report._without_screened_out(exps, base, [str(base / "screen_a.json")])
    assert sorted(kept) == ["suite_b", "suite_c", "suite_d"]  # d: in no screen, so its missing runs are an error
    assert capsys.readouterr().err == (f"not run, as the screen left their pools out ({base / 'screen_a.json'}): "
                                       "suite_a\n")
