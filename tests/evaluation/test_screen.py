"""The screen records what each row was measured under, and the suite checks it against the runs it tables."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

CONF = Path(__file__).resolve().parents[2] / "conf"
TINY = ["eval_size=20", "num_candidates=10", "reward_model.max_steps=5"]


@pytest.fixture(scope="module")
def screened(tmp_path_factory):
    """A navigation screen row measured under TINY, and a benchmark job of the same settings."""
    import os

    from hydra import compose, initialize_config_dir

    from pref_torchrl.evaluation import main, screen

    root = tmp_path_factory.mktemp("screened")
    assert screen.main(["navigation", "--seeds", "1", "--queries", "4", "--ceiling-seeds", "1", "--ceiling-steps",
                        "10", "--out", str(root / "screen.json"), "--override", *TINY]) == 0
    job = root / "runs" / "navigation" / "oracle" / "pebble_uniform" / "seed0"
    job.mkdir(parents=True)
    here = os.getcwd()
    os.chdir(job)
    try:
        with initialize_config_dir(config_dir=str(CONF), version_base=None):
            main(compose("reward_benchmark", overrides=["pool=navigation", "budget=4", "method=pebble_uniform",
                                                        *TINY]))
    finally:
        os.chdir(here)
    return root


def test_a_screen_row_records_its_settings_and_the_pools(screened):
    from pref_torchrl.evaluation.aggregate import load_runs
    from pref_torchrl.run_settings import comparison_settings

    row = json.loads((screened / "screen.json").read_text())["navigation"]
    verdict, ceiling = row["screen_settings"], row["ceiling_settings"]
    assert (verdict["overrides"], verdict["seeds"], verdict["queries"], verdict["source"]) == (TINY, 1, 4,
                                                                                             "navigation")
    assert (ceiling["overrides"], ceiling["ceiling_seeds"], ceiling["ceiling_steps"]) == (TINY, 1, 10)
    (run,), _ = load_runs([screened / "runs"])
    # what a run records as its pool
    assert (run["pool"], run["pool_returns_hist"]) == (verdict["source"], verdict["pool_returns_hist"])
    assert ceiling["pool_returns_hist"] == run["pool_returns_hist"]
    settings = comparison_settings(run)
    for key in ("pool.name", "pool.segment_length", "eval_size", "num_candidates", "eval_split", "reward_model.lr"):
        assert verdict["config"][key] == settings[key] == ceiling["config"][key], key
    assert verdict["config"]["eval_size"] == 20 and verdict["config"]["budget"] == 4


def test_the_suite_takes_a_screen_of_the_runs_settings_and_refuses_another(screened, tmp_path, capsys):
    from pref_torchrl.evaluation import screen, suite

    args = [str(screened / "runs"), "--methods", "pebble_uniform", "--baselines", "pebble_uniform", "--out",
            str(tmp_path / "out"), "--screen"]
    assert suite.main([*args, str(screened / "screen.json")]) == 0
    assert "warning" not in capsys.readouterr().err
    # the same pool screened on a smaller held-out set (another --override): its ceiling is not this one's
    other = tmp_path / "other.json"
    assert screen.main(["navigation", "--seeds", "1", "--queries", "4", "--ceiling-seeds", "1", "--ceiling-steps",
                        "10", "--out", str(other), "--override", "eval_size=10", *TINY[1:]]) == 0
    capsys.readouterr()
    part = "suite" if json.loads(other.read_text())["navigation"]["passes"] else "easy"  # its own verdict
    assert suite.main([*args, str(other)]) == 2
    assert capsys.readouterr().err.splitlines()[-1] == (
        f"pref-torchrl-suite: {part} table: the screen row of pool navigation ({other}) was measured on another pool "
        "or split than its runs: eval_size=10 in the screen's verdict, 20 in runs of pebble_uniform; eval_size=10 "
        "in the screen's ceiling, 20 in runs of pebble_uniform; screen it again with the runs' settings "
        "(pref-torchrl-screen --override)")
    # --ceiling-only measures the ceiling again under the runs' settings: its record follows, the verdict's stays
    assert screen.main(["--ceiling-only", str(other), "--ceiling-seeds", "1", "--ceiling-steps", "10",
                        "--override", *TINY]) == 0
    row = json.loads(other.read_text())["navigation"]
    assert row["ceiling_settings"]["config"]["eval_size"] == 20 and row["screen_settings"]["config"]["eval_size"] == 10
    capsys.readouterr()
    assert suite.main([*args, str(other)]) == 2
    assert "eval_size=10 in the screen's verdict, 20 in runs of pebble_uniform; screen it" in capsys.readouterr().err
