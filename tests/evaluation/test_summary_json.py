"""summary.json is strict JSON: a metric that is not a finite number is written as null.

Python's json writes bare ``NaN`` / ``Infinity``, which other JSON readers (jq, JavaScript,
pandas with a strict parser) refuse. The benchmark, the trainer and pref-torchrl-aggregate agree
on null: aggregate reads it back as NaN where it computes.
"""
from __future__ import annotations

import json
import logging
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch

LAUNCH = Path(__file__).parents[2] / "launch"


def _strict_load(text: str):
    def refuse(name):
        raise ValueError(f"not strict JSON: {name}")

    return json.loads(text, parse_constant=refuse)


def test_strict_json_writes_null_for_every_non_finite_number():
    from pref_torchrl.metrics import strict_json

    text = strict_json({"nan": float("nan"), "inf": [float("inf"), -math.inf, 1.5], "np": np.float32("nan"),
                        "np_ok": np.float64(2.0), "tensor": torch.tensor(float("nan")), "int": np.int64(3),
                        "none": None, "flag": True, "nested": {"x": (float("nan"), 1)}}, indent=2)
    assert _strict_load(text) == {"nan": None, "inf": [None, None, 1.5], "np": None, "np_ok": 2.0, "tensor": None,
                                  "int": 3, "none": None, "flag": True, "nested": {"x": [None, 1]}}
    with pytest.raises(ValueError, match="not strict JSON"):
        _strict_load(json.dumps({"a": float("nan")}))  # what summary.json used to hold


def test_training_summary_json_holds_null_for_nan(tmp_path):
    """A run with no evaluation yet: final_rho, final_true_return and success are NaN."""
    from pref_torchrl.trainers.pbrl import _finish

    c = SimpleNamespace(env={"name": "cartpole"}, method={"name": "hybrid"}, teacher={"preset": "oracle"}, seed=0,
                        fingerprint=lambda: {"seed": 0})
    prefs = SimpleNamespace(counters=SimpleNamespace(queries=0), counts=lambda: {"human": 0, "r_aug": float("nan")},
                            teacher=object())
    truth = SimpleNamespace(auto_precision=float("nan"))  # no pseudo-label checked yet
    summary = _finish(c, tmp_path, prefs, truth, [], {"frames": 0}, 0.0)
    assert math.isnan(summary["final_rho"])  # the returned dict keeps its numbers
    written = _strict_load((tmp_path / "summary.json").read_text())
    assert written["final_rho"] is None and written["final_true_return"] is None and written["success"] is None
    assert written["r_aug"] is None and written["auto_precision"] is None and written["human"] == 0
    assert written["config"] == {"seed": 0}  # the settings, for the tables that compare runs


def test_benchmark_summary_json_is_strict_and_aggregate_reads_it(tmp_path, monkeypatch, caplog):
    from hydra import compose, initialize_config_dir

    from pref_torchrl.evaluation import main

    run = tmp_path / "sweep" / "job"
    run.mkdir(parents=True)
    with initialize_config_dir(config_dir=str(LAUNCH.parent / "conf"), version_base=None):
        cfg = compose("reward_benchmark", overrides=[
            "pool=navigation", "budget=4", "update_every=4", "update_at=null", "eval_size=20", "num_candidates=10",
            "reward_model.max_steps=5", "method.num_members=3"])
    monkeypatch.chdir(run)  # Hydra's job directory; its main runs a composed config in this process
    main(cfg)
    summary = _strict_load((run / "summary.json").read_text())
    # oracle answers: no wrong direct label (spread 0/0) and no pseudo-label to check
    assert summary["spread"] is None and summary["auto_precision"] is None
    assert summary["config"]["graph"]["max_depth"] is None  # null settings stay null
    with caplog.at_level(logging.INFO, logger="pref_torchrl.evaluation"):
        main(cfg)  # skip_done reads it back
    assert "already holds summary.json; skipping" in caplog.text

    from pref_torchrl.evaluation import aggregate

    runs, skipped = aggregate.load_runs([tmp_path / "sweep"])
    assert skipped == [] and len(runs) == 1
    assert math.isnan(runs[0]["spread"]) and math.isnan(runs[0]["auto_precision"])
    assert runs[0]["pool_label"] == "navigation" and runs[0]["config"]["graph"]["max_depth"] is None


def test_aggregate_reads_null_metrics_as_nan(tmp_path):
    from pref_torchrl.evaluation import aggregate

    for seed, r_aug in enumerate([None, 1.0, 1.0]):
        d = tmp_path / f"seed{seed}"
        d.mkdir()
        (d / "curve.csv").write_text("queries,rho\n10,0.3\n20,0.5\n")
        (d / "summary.json").write_text(json.dumps({
            "method": "hybrid", "seed": seed, "pool_label": "cartpole", "teacher": "oracle",
            "final_rho": 0.5 + 0.1 * seed,
            "queries": 20, "human": 20, "auto": 0, "transitive": 0, "equal": 0, "skipped": 0, "contradictions": 0,
            "r_aug": r_aug, "auto_precision": None, "spread": None, "queries_to_0.9": None}))
    runs, skipped = aggregate.load_runs([tmp_path])
    assert skipped == [] and len(runs) == 3
    row = aggregate.summarize(runs, 0.9, "hybrid")[0]
    assert row["final_rho_mean"] == pytest.approx(0.6)
    assert math.isnan(row["r_aug_mean"]) and math.isnan(row["auto_precision"])
    assert "spread_mean" not in row  # no run recorded a spread
