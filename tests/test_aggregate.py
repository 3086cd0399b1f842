"""launch/aggregate.py on synthetic run directories: tables, censoring, paired t-test, skips."""
from __future__ import annotations

import csv
import importlib.util
import json
from pathlib import Path


spec = importlib.util.spec_from_file_location("aggregate", Path(__file__).parents[1] / "launch" / "aggregate.py")
aggregate = importlib.util.module_from_spec(spec)
spec.loader.exec_module(aggregate)


def _run(root: Path, method: str, seed: int, rhos: list[float]):
    d = root / f"{method}_{seed}"
    d.mkdir(parents=True)
    rows = [{"queries": 10 * (i + 1), "rho": r} for i, r in enumerate(rhos)]
    with open(d / "curve.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["queries", "rho"])
        w.writeheader()
        w.writerows(rows)
    (d / "summary.json").write_text(json.dumps({"method": method, "seed": seed, "final_rho": rhos[-1],
                                                "r_aug": 2.0, "auto_precision": 1.0}))


def test_aggregate_tables_and_paired_test(tmp_path):
    for seed in range(4):
        _run(tmp_path / "sweep", "hybrid", seed, [0.5, 0.92, 0.95])
        _run(tmp_path / "sweep", "pebble_uniform", seed, [0.4, 0.6 + 0.01 * seed, 0.7 + 0.01 * seed])
    (tmp_path / "sweep" / "broken").mkdir()
    (tmp_path / "sweep" / "broken" / "summary.json").write_text("{")
    assert aggregate.main([str(tmp_path / "sweep"), "--out", str(tmp_path / "out")]) == 0
    rows = {r["method"]: r for r in csv.DictReader(open(tmp_path / "out" / "results.csv"))}
    assert rows["hybrid"]["reached_0.9"] == "4" and rows["pebble_uniform"]["reached_0.9"] == "0"
    assert float(rows["hybrid"]["queries_to_0.9_mean (censored at 40)"]) == 20.0
    assert float(rows["pebble_uniform"]["queries_to_0.9_mean (censored at 40)"]) == 40.0
    assert float(rows["pebble_uniform"]["t_test_final_rho_vs_hybrid (p)"]) < 0.001
    assert (tmp_path / "out" / "rho_vs_queries.png").exists()
    assert "broken" in (tmp_path / "out" / "skipped.txt").read_text()


def test_reward_benchmark_job_writes_curve_and_summary(tmp_path):
    import subprocess
    import sys

    script = Path(__file__).parents[1] / "launch" / "reward_benchmark.py"
    out = subprocess.run([sys.executable, str(script), f"hydra.run.dir={tmp_path}/job", "pool.name=navigation",
                          "pool.segment_length=10", "budget=10", "update_every=5", "eval_size=40",
                          "reward_model.max_steps=20", "method.num_members=3", "method=seqrank_root"],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    summary = json.loads((tmp_path / "job" / "summary.json").read_text())
    assert summary["method"] == "seqrank_root" and summary["queries"] == 10
    rows = list(csv.DictReader(open(tmp_path / "job" / "curve.csv")))
    assert [int(r["queries"]) for r in rows] == [5, 10]
    bad = subprocess.run([sys.executable, str(script), f"hydra.run.dir={tmp_path}/bad", "pool.name=atari"],
                         capture_output=True, text=True, timeout=600)
    assert bad.returncode != 0 and "pool.name='atari' is not allowed" in bad.stderr
