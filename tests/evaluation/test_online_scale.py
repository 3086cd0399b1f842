"""The online scales: the run_all commands, the report's online tables, the GPU table at a tiny size."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import report
from scales import ONLINE_METHODS, QPA, SCALES, Experiment

from conftest import run_all_main, write_online_run

LAUNCH = Path(__file__).resolve().parents[2] / "launch"


def test_the_online_scale_runs_every_task_between_its_bounds(tmp_path, capsys):
    code, out, _ = run_all_main(["--scale", "online", "--jobs", "2", "--dry-run", "--out", str(tmp_path),
                          "--online-override", "device=cpu"], capsys)
    cmds = [line for line in out.splitlines() if line.startswith("python ")]
    # cartpole, pendulum, each with QPA's options, cartpole's seeds 5-9, pendulum at budget 20 and its seeds 5-9,
    # MetaWorld drawer-close, and the sequential defender on the three tasks; two shards each
    assert code == 0 and len(cmds) == 22
    assert sum("preset=drawer_close_online" in c for c in cmds) == 4
    # the sequential defender joins each task's own runs (Pendulum's at budget 20), all seeds of the task's table
    sequential = [c for c in cmds if "method=hybrid_sequential " in c]
    assert len(sequential) == 6
    assert sum("runs_online_drawer_close " in c + " " and "seed=0,2,4 " in c for c in sequential) == 1
    assert sum("runs_online_pendulum_b20 " in c and c.endswith("feedback.budget=20 device=cpu")
               and "seed=1,3,5,7,9 " in c for c in sequential) == 1
    main = [c for c in cmds if "runs_online_pendulum " in c + " "]
    assert len(main) == 2 and all(f"method={','.join(ONLINE_METHODS)}" in c and "preset=pendulum_online" in c
                                  and c.endswith("device=cpu") for c in main)
    assert ONLINE_METHODS[:2] == ["true_reward", "no_feedback"]  # the bounds of every table
    qpa = [c for c in cmds if "runs_online_cartpole_qpa" in c]
    assert all(" ".join(QPA) in c for c in qpa) and "model_run" not in out  # no reward-benchmark run
    # Pendulum's QPA runs at its small budget (at 100 every learner ends at 0.99)
    pendulum_qpa = [c for c in cmds if "runs_online_pendulum_qpa" in c]
    assert len(pendulum_qpa) == 2 and all(c.endswith(f"{' '.join(QPA)} feedback.budget=20 device=cpu")
                                          for c in pendulum_qpa)
    assert not any("feedback.budget" in c for c in qpa)
    # seeds 5-9 of the methods whose p-values decide join the main runs, seed by seed (whole pairs)
    more = [c for c in cmds if ("seed=5,7,9 " in c or "seed=6,8 " in c) and "runs_online_cartpole " in c + " "]
    assert len(more) == 2
    assert "seed=5,7,9 method=pebble_uniform,pebble_disagreement,hybrid " in more[0]
    assert "seed=6,8 method=pebble_uniform,pebble_disagreement,hybrid " in more[1]
    # the small budget: the learners only (the bounds ask no query: the task's own are its bounds), own directory
    small = [c for c in cmds if "runs_online_pendulum_b20 " in c]
    assert len(small) == 6 and all(c.endswith("preset=pendulum_online feedback.budget=20 device=cpu") for c in small)
    assert sum("method=pebble_uniform,pebble_disagreement,hybrid,bald_pairs seed=0,2,4 " in c for c in small) == 1
    # its seeds 5-9: the hybrid and both PEBBLE baselines, seed by seed, into the same directory
    assert sum("seed=5,7,9 method=pebble_uniform,pebble_disagreement,hybrid " in c for c in small) == 1
    assert sum("seed=6,8 method=pebble_uniform,pebble_disagreement,hybrid " in c for c in small) == 1
    gpu = SCALES["online_gpu"]["online_button_press_1m"]
    assert "device=cuda" in gpu.overrides and "preset=pebble_button_press_10k" in gpu.overrides


def test_the_report_tables_each_online_task_with_its_variants(tmp_path, capsys):
    results = tmp_path / "online"
    for seed in (0, 1):
        write_online_run(results / "runs_online_cartpole", "true_reward", seed, [200])
        write_online_run(results / "runs_online_cartpole", "no_feedback", seed, [0])
        write_online_run(results / "runs_online_cartpole", "pebble_disagreement", seed, [100 + seed])
        write_online_run(results / "runs_online_cartpole_qpa", "pebble_disagreement", seed, [150],
                         config={"feedback": {"recent_episodes": 10}})
    assert report.main([str(results), "--tables-only"]) == 1  # pendulum has no runs: named, the rest written
    assert "pendulum/scores.md" in capsys.readouterr().err
    scores = (results / "cartpole" / "scores.md").read_text()
    # online_cartpole_seeds10's runs share online_cartpole's directory: read once
    assert "runs of runs_online_cartpole, runs_online_cartpole_qpa\n" in scores
    assert "| pebble_disagreement (feedback.recent_episodes=10) | 0-1 | 0.75 / 0.75 |" in scores
    assert "| pebble_disagreement (feedback.recent_episodes=None) | 0-1 | 0.50 / 0.51 |" in scores
    # QPA's runs against the same method without the options (paired by seed): diffs 0.25 and 0.245
    assert "p vs the same method in the nearest settings (score / AUC) |" in scores
    qpa_row = next(line for line in scores.splitlines() if "recent_episodes=10" in line)
    assert qpa_row.endswith("| 0.0064 / 0.0064 |"), qpa_row
    assert "| true_reward" in (results / "cartpole" / "online.md").read_text()
    assert report.main([str(results), "--figures-only"]) == 0
    # the online scale's figures are its tasks' learning curves (pendulum has no runs: none), nothing else
    assert {p.name for p in (results / "figures").iterdir()} == {"online_cartpole.png", "online_cartpole.pdf"}


def test_an_experiment_adds_seeds_to_another_experiments_runs(tmp_path):
    more = SCALES["online"]["online_cartpole_seeds10"]
    main = SCALES["online"]["online_cartpole"]
    assert more.seed_list() == [5, 6, 7, 8, 9] and main.seed_list() == [0, 1, 2, 3, 4]
    assert more.runs_dir(tmp_path, "online_cartpole_seeds10") == main.runs_dir(tmp_path, "online_cartpole")
    assert set(more.methods) < set(main.methods) and more.overrides == main.overrides  # the same runs, more seeds
    alone = Experiment("cartpole", "oracle", ("hybrid",), 3, 0.9, "x", online=True)
    assert alone.seed_list() == [0, 1, 2] and alone.runs_dir(tmp_path, "x") == tmp_path / "runs_x"


@pytest.mark.slow
def test_the_gpu_table_is_one_command_that_runs_at_a_tiny_size_on_the_cpu(tmp_path):
    tiny = ["device=cpu", "env.max_episode_steps=50", "total_frames=400", "random_steps=100", "warmup_steps=100",
            "buffer_size=1000", "feedback.query_every=100", "feedback.budget=4", "feedback.queries_per_session=2",
            "feedback.segment_length=10", "feedback.num_candidates=6", "method.queries_per_round=2",
            "eval.every=200", "eval.episodes=1", "eval.heldout_segments=10", "entropy.reference_size=100",
            "agent.hidden=[8]", "agent.batch_size=16", "agent.utd_ratio=0.1", "reward_model.num_cells=[8]",
            "reward_model.max_steps=3", "reward_model.batch_size=16"]
    out = subprocess.run([sys.executable, str(LAUNCH / "run_all.py"), "--scale", "online_gpu", "--jobs", "1",
                          "--seeds", "1", "--out", str(tmp_path), "--online-override", *tiny],
                         capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    runs = tmp_path / "online_gpu" / "runs_online_button_press_1m"
    for method in ("true_reward", "no_feedback", "pebble_disagreement", "bald_pairs"):
        summary = json.loads((runs / method / "seed0" / "summary.json").read_text())
        assert summary["frames"] == 400
        assert summary["queries"] == (0 if method in ("true_reward", "no_feedback") else 4)
    from pref_torchrl.evaluation.online import online_table

    assert "| bald_pairs |" in online_table(runs, reference="pebble_disagreement")  # the raw table, on its own
    # 400 frames succeed at nothing, so the bounds do not bound: the report says so instead of dividing by 0, and
    # writes none of the task's three tables (one set of runs, all of its tables or none)
    assert ("online tables of button_press not written (online.md, scores.md, evaluations.md): the bounds do not "
            "bound") in out.stdout + out.stderr
    assert not (tmp_path / "online_gpu" / "button_press" / "online.md").exists()
