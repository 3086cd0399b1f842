"""Every benchmark runs end to end at a tiny size and prints its ratio (no timing is asserted)."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).parents[1] / "benchmarks"

CASES = {
    "bench_closure.py": (["--sizes", "60", "--max-recompute", "60"], "x"),
    "bench_ensemble_training.py": (["--segments", "20", "--direct", "30", "--horizon", "5", "--batch", "16"], "ratio:"),
    "bench_relabel.py": (["--transitions", "3000", "--chunk", "1000"], "of the plain forward's rate"),
    "bench_knn_entropy.py": (["--batch", "32", "--reference", "500", "--chunks", "8", "--reps", "1"], "x"),
    "bench_trainer_overhead.py": (["--updates", "2", "--blocks", "1"], "x the plain loop"),
    "bench_vector_envs.py": (["--env", "cartpole", "--num-envs", "1", "2", "--batches", "1", "--blocks", "1",
                              "--updates", "2"], "x num_envs=1"),
    "bench_query_round.py": (["--rounds", "3", "--transitions", "5000", "--candidates", "10"], "share"),
    "bench_online_loop.py": (["--frames", "2200", "--budget", "2", "--updates", "2", "--blocks", "1"],
                             "ratio: update"),
    "bench_reward_update.py": (["--segments", "20", "--direct", "30", "--steps", "2"], "x the baseline"),
    "bench_model_side.py": (["--episodes", "3", "--labels", "20", "--repeats", "1"], "ratio to plain"),
}


# each is a fresh process (7-20 s on 2 cores): the closure's by default, every one with -m slow
@pytest.mark.parametrize("script", [s if s == "bench_closure.py" else pytest.param(s, marks=pytest.mark.slow)
                                    for s in sorted(CASES)])
def test_benchmark_runs_and_prints_its_ratio(script):
    args, marker = CASES[script]
    out = subprocess.run([sys.executable, str(BENCH / script), *args], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    assert marker in out.stdout, out.stdout


def test_every_benchmark_has_a_case():
    assert {p.name for p in BENCH.glob("bench_*.py")} == set(CASES)


def test_the_online_loop_benchmark_refuses_cuda_without_a_gpu_before_any_run(monkeypatch, capsys):
    """Run in-process with CUDA reported absent (on a GPU machine too): refused before the whole-loop run."""
    import torch

    sys.path.insert(0, str(BENCH))
    try:
        import bench_online_loop
    finally:
        sys.path.remove(str(BENCH))
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    monkeypatch.setattr(bench_online_loop, "whole_loop", lambda *a, **k: pytest.fail("ran before refusing"))
    with pytest.raises(SystemExit, match=r"--device cuda: no CUDA device here"):
        bench_online_loop.main(["--device", "cuda"])
