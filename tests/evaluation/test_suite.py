"""The benchmark suite: a leak-free held-out set, graded pools, the screen, the metrics that do not saturate, and the
statistics across pools (checked against worked examples)."""
from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
import pytest
import torch

CONF = Path(__file__).resolve().parents[2] / "conf"


@pytest.fixture(scope="module")
def graded_cartpole():
    from pref_torchrl.pools import make_graded_pool

    return make_graded_pool("cartpole", episodes=24, horizon=80, segment_length=20, stride=5)


# ------------------------------------------------------------------------------------------ the split
def test_no_held_out_step_is_ever_a_candidate(graded_cartpole):
    from pref_torchrl.pools import pool_episodes, split_pool

    pool = graded_cartpole
    episodes = pool_episodes(pool)
    for seed in range(5):
        s = split_pool(pool, eval_size=40, eval_bins=5, seed=seed, split="episode")
        assert s.split == "episode" and s.eval.numel() == 40
        assert not set(episodes[s.eval].tolist()) & set(episodes[s.train].tolist())
        assert s.shared_steps == 0 and s.heldout_steps > 0
        # the held-out episodes' other windows are not candidates either
        held_episodes = set(episodes[s.eval].tolist())
        assert all(e not in held_episodes for e in episodes[s.train].tolist())
    window = split_pool(pool, eval_size=40, eval_bins=5, seed=0, split="window")
    assert window.split == "window" and window.shared_steps > window.heldout_steps // 2  # the old leak, measured


def test_the_candidates_a_run_asks_about_never_come_from_held_out_episodes(graded_cartpole):
    from pref_torchrl.config import make_method, make_teacher
    from pref_torchrl.pools import pool_episodes, split_pool
    from pref_torchrl.reward import EnsembleTrainer, RewardEnsemble
    from pref_torchrl.trainers import run_reward_learning

    pool = graded_cartpole
    asked = []

    class Recording:
        def __init__(self, inner):
            self.inner = inner

        def __call__(self, seg_0, seg_1, *args, **kwargs):
            asked.extend(seg_0.get("segment_id")[:, 0].tolist() + seg_1.get("segment_id")[:, 0].tolist())
            return self.inner(seg_0, seg_1, *args, **kwargs)

        def __getattr__(self, name):
            return getattr(self.inner, name)

    ensemble = RewardEnsemble(4, 2, num_members=3, num_actions=2, num_cells=[16], seed=0)
    teacher = Recording(make_teacher({"preset": "oracle"}))
    logs = run_reward_learning(pool, make_method("pebble_uniform"), ensemble,
                               EnsembleTrainer(ensemble, max_steps=5, seed=0), teacher,
                               budget=12, num_candidates=10, update_every=4, eval_size=40, eval_bins=5, seed=0,
                               eval_split="episode")
    assert logs and asked
    held = split_pool(pool, eval_size=40, eval_bins=5, seed=0, split="episode")
    episodes = pool_episodes(pool)
    ids = pool.get("segment_id")[:, 0]
    held_episodes = set(episodes[held.eval].tolist())
    episode_of = dict(zip(ids.tolist(), episodes.tolist(), strict=True))
    assert not {episode_of[i] for i in asked} & held_episodes
    assert all(r.rho_top == r.rho_top for r in logs)  # top-half rho is measured at every update


def test_a_pool_without_episodes_falls_back_to_the_window_split_and_says_so(caplog):
    from pref_torchrl.pools import make_navigation_pool, split_pool

    pool = make_navigation_pool(num_segments=60, horizon=5).exclude("episode")
    with caplog.at_level(logging.WARNING):
        s = split_pool(pool, eval_size=20, split="episode", name="mine")
    assert (s.split, s.requested) == ("window", "episode")
    assert "pool mine records no episodes" in caplog.text and "window split" in caplog.text
    assert s.summary()["split"] == "window" and s.summary()["split_requested"] == "episode"


def test_episode_split_spreads_the_held_out_episodes_over_skill():
    from pref_torchrl.pools import episode_split

    episodes = torch.arange(30).repeat_interleave(10)
    returns = episodes.float() * 10 + torch.rand(300, generator=torch.Generator().manual_seed(0))
    train, ev = episode_split(returns, episodes, eval_size=60)
    held = sorted(set(episodes[ev].tolist()))
    # one episode from each block of three by mean return: the held-out episodes span the range
    assert len(held) == 10 and all(3 * b <= e < 3 * b + 3 for b, e in enumerate(held))
    with pytest.raises(ValueError, match="the 8 held-out episodes hold 80 segments, fewer than eval_size=120"):
        episode_split(returns[:150], episodes[:150], eval_size=120)


def test_the_job_records_the_split_and_the_metrics_that_do_not_saturate(tmp_path, monkeypatch):
    from hydra import compose, initialize_config_dir

    from pref_torchrl.evaluation import main
    from pref_torchrl.metrics import normalized_auc

    def job(where, *overrides):
        where.mkdir()
        monkeypatch.chdir(where)
        with initialize_config_dir(config_dir=str(CONF), version_base=None):
            cfg = compose("reward_benchmark", overrides=["pool=navigation", "budget=10", "method=pebble_uniform",
                                                          "reward_model.max_steps=10", *overrides])
        main(cfg)
        return json.loads((where / "summary.json").read_text())

    episode = job(tmp_path / "episode")
    assert (episode["split"], episode["shared_steps"]) == ("episode", 0)
    assert episode["config"]["eval_split"] == "episode"
    import csv

    curve = list(csv.DictReader(open(tmp_path / "episode" / "curve.csv")))
    q, rho = [float(r["queries"]) for r in curve], [float(r["rho"]) for r in curve]
    assert episode["auc"] == pytest.approx(normalized_auc(q, rho, 10))
    assert "queries_to_0.95" in episode and "final_rho_top" in episode and "rho_top" in curve[0]
    window = job(tmp_path / "window", "eval_split=window")
    # navigation walks never share steps: the window split of this pool leaks nothing either, and says so
    assert (window["split"], window["shared_steps"]) == ("window", 0)


def test_bad_split_and_behaviour_settings_are_refused():
    from pref_torchrl.config import BenchmarkConfig

    with pytest.raises(ValueError, match=r"eval_split='pool' is not allowed: one of \['episode', 'window'\]"):
        BenchmarkConfig.from_dict({"eval_split": "pool"})
    with pytest.raises(ValueError, match=r"pool.behaviour='expert' is not allowed: one of \['noise_ladder', 'graded"):
        BenchmarkConfig.from_dict({"pool": {"name": "cartpole", "behaviour": "expert"}})
    with pytest.raises(ValueError, match=r"pool.min_return_quantile=1 is not allowed: a number in \[0, 1\)"):
        BenchmarkConfig.from_dict({"pool": {"name": "cartpole", "min_return_quantile": 1}})


def test_runs_before_the_episode_split_are_not_resumed_under_it():
    from pref_torchrl.evaluation.job import job_settings

    old = job_settings({"budget": 10, "method": {"name": "hybrid"}, "teacher": {"preset": "oracle"}})
    new = job_settings({"budget": 10, "method": {"name": "hybrid"}, "teacher": {"preset": "oracle"},
                        "eval_split": "episode"})
    assert old["eval_split"] == "window" and new["eval_split"] == "episode"


# ------------------------------------- graded pools in the benchmark (the pools themselves: tests/pools/test_graded.py)
def test_pool_kinds_is_checked_and_names_its_cache(tmp_path):
    from hydra import compose, initialize_config_dir

    from pref_torchrl.config import check_benchmark_config
    from pref_torchrl.pools import get_pool

    with initialize_config_dir(config_dir=str(CONF), version_base=None):
        bad = compose("reward_benchmark", overrides=["pool=graded_door_open_offset", "pool.kinds=[offset,drift]"])
        with pytest.raises(ValueError, match="pool.kinds has 'drift'"):
            check_benchmark_config(bad)
        ladderless = compose("reward_benchmark", overrides=["pool=cartpole", "+pool.kinds=[offset]"])
        with pytest.raises(ValueError, match=r"pool.kinds=\['offset'\] is not allowed: .*pool.behaviour=graded"):
            check_benchmark_config(ladderless)  # a noise-ladder pool has no kinds: refused, not ignored
        cfg = compose("reward_benchmark", overrides=["pool=graded_cartpole", "+pool.kinds=[offset]",
                                                     "pool.episodes=4", "pool.horizon=20", "pool.segment_length=10",
                                                     "pool.stride=10", f"pool.cache_dir={tmp_path}"])
    _, source = get_pool(check_benchmark_config(cfg)["pool"])
    assert Path(source).name.startswith("cartpole-graded-koffset-e4-h20-l10-s10-")


def test_every_suite_pool_config_is_a_graded_pool_the_benchmark_accepts():
    from hydra import compose, initialize_config_dir

    from pref_torchrl.config import check_benchmark_config
    from scales import SCALES, SUITE_POOLS

    assert len(SUITE_POOLS) >= 8 and {"graded_cartpole", "graded_pendulum"} <= set(SUITE_POOLS)
    with initialize_config_dir(config_dir=str(CONF), version_base=None):
        for name in SUITE_POOLS:
            cfg = compose("reward_benchmark", overrides=[f"pool={name}"])
            check_benchmark_config(cfg)
            assert cfg.pool.behaviour == "graded" and cfg.pool.label == name and cfg.eval_split == "episode"
    assert {e.pool for e in SCALES["suite"].values()} == set(SUITE_POOLS)


# ------------------------------------------------------------------------------------------ the metrics
def test_normalized_auc_against_a_worked_example():
    from pref_torchrl.metrics import normalized_auc

    # rho 0 before the first update; 0.5 over [10, 50), 0.9 over [50, 100), 1.0 at 100
    assert normalized_auc([10, 50, 100], [0.5, 0.9, 1.0], 100) == pytest.approx(0.65)
    assert normalized_auc([2, 4], [1.0, 1.0], 4) == pytest.approx(0.5)
    assert normalized_auc([50, 200], [0.8, 0.9], 100) == pytest.approx(0.4)  # points past the budget do not count
    with pytest.raises(ValueError, match="must not decrease"):
        normalized_auc([10, 5], [0.1, 0.2], 10)


def test_top_half_rho_ranks_only_the_better_half():
    from pref_torchrl.trainers.reward_only import top_half_rho

    true = torch.arange(20.0)
    predicted = torch.where(true < 10, -true, true)  # the bottom half reversed, the top half right
    assert top_half_rho(predicted, true, midpoint=9.5) == pytest.approx(1.0)
    assert top_half_rho(-predicted, true, midpoint=9.5) == pytest.approx(-1.0)
    assert np.isnan(top_half_rho(predicted, true, midpoint=18.5))  # one segment above: undefined


def test_cross_pool_statistics_against_a_worked_example():
    from pref_torchrl.metrics.across_tasks import iqm_with_ci, performance_profile, probability_of_improvement

    scores = {"a": [0, 1, 2, 3], "b": [4, 5, 6, 7]}
    point, lo, hi = iqm_with_ci(scores)
    assert point == pytest.approx(3.5)  # the mean of 2, 3, 4, 5: the middle half of all eight runs
    assert lo < 3.5 < hi
    # a stratified bootstrap keeps four runs of each pool in every resample: the IQM can never reach
    # the extremes a plain bootstrap of the eight pooled runs reaches
    assert lo >= 2.0 and hi <= 5.0
    x = {"a": [1, 2], "b": [5, 5]}
    y = {"a": [0, 3], "b": [5, 4]}
    # a: 1>0, 1<3, 2>0, 2<3 -> 1/2;  b: 5=5 (1/2), 5>4, 5=5 (1/2), 5>4 -> 3/4;  mean 5/8
    assert probability_of_improvement(x, y)[0] == pytest.approx(0.625)
    assert probability_of_improvement(y, x)[0] == pytest.approx(0.375)
    share, low, high = performance_profile(scores, [2.5, 4.5, 10])
    # tau 2.5: a 1/4, b 4/4 -> 5/8; tau 4.5: a 0, b 3/4 -> 3/8; tau 10: none
    assert share.tolist() == pytest.approx([0.625, 0.375, 0.0])
    assert np.all(low <= share) and np.all(share <= high)
    same = {"a": [0.5, 0.5], "b": [0.5, 0.5]}
    assert probability_of_improvement(same, same) == (0.5, 0.5, 0.5)
    with pytest.raises(ValueError, match="score different tasks"):
        probability_of_improvement({"a": [1]}, {"b": [1]})
    with pytest.raises(ValueError, match="task 'a' holds NaN"):
        iqm_with_ci({"a": [float("nan")]})


def test_the_paired_iqm_difference_against_a_brute_force_bootstrap():
    """Seeds resampled within each pool, the same draw for both methods; checked against a plain loop."""
    from scipy import stats

    from pref_torchrl.metrics.across_tasks import iqm_difference_with_ci

    rng = np.random.default_rng(4)
    y = {f"p{i}": rng.random(6) for i in range(3)}
    x = {p: v + rng.normal(0.05, 0.02, 6) for p, v in y.items()}  # better on most seeds by about 0.05
    point, lo, hi = iqm_difference_with_ci(x, y, num_resamples=500, seed=7)
    draw = np.random.default_rng(7)
    idx = {p: draw.integers(0, 6, (500, 6)) for p in sorted(x)}
    diffs = [stats.trim_mean(np.concatenate([x[p][idx[p][r]] for p in sorted(x)]), 0.25)
             - stats.trim_mean(np.concatenate([y[p][idx[p][r]] for p in sorted(x)]), 0.25) for r in range(500)]
    assert (lo, hi) == pytest.approx((np.quantile(diffs, 0.025), np.quantile(diffs, 0.975)))
    assert 0 < lo < point < hi
    # unpaired, the pools' spread would swamp a 0.05 gain; paired, the interval is narrow
    assert hi - lo < 0.1
    with pytest.raises(ValueError, match="pair them"):
        iqm_difference_with_ci({"a": [1, 2]}, {"a": [1]})
    with pytest.raises(ValueError, match="score different tasks"):
        iqm_difference_with_ci({"a": [1]}, {"b": [1]})


def test_the_stratified_interval_is_scipys_bootstrap_with_one_sample_per_pool():
    """The interval is scipy's own resampling (no hand-written loop): the same call gives the same interval."""
    from scipy import stats

    from pref_torchrl.metrics.across_tasks import iqm_with_ci

    rng = np.random.default_rng(1)
    scores = {f"p{i}": rng.random(10) for i in range(4)}
    _, lo, hi = iqm_with_ci(scores, seed=3)
    def pooled_iqm(*xs, axis):
        return stats.trim_mean(np.concatenate(np.broadcast_arrays(*xs), -1), 0.25, axis=-1)

    res = stats.bootstrap(list(scores.values()), pooled_iqm,
                          n_resamples=2000, method="percentile", vectorized=True, axis=-1,
                          random_state=np.random.default_rng(3))
    assert (lo, hi) == pytest.approx((res.confidence_interval.low, res.confidence_interval.high))


# ------------------------------------------------------------------------------------------ the commands
def test_the_screen_prints_each_pools_figures(tmp_path, capsys):
    from pref_torchrl.evaluation import screen

    out = tmp_path / "screen.json"
    assert screen.main(["navigation", "--seeds", "2", "--queries", "4", "--ceiling-seeds", "1",
                        "--ceiling-steps", "20", "--out", str(out),
                        "--override", "eval_size=20", "num_candidates=10", "reward_model.max_steps=5"]) == 0
    printed = capsys.readouterr().out
    assert "untrained median abs rho (<= 0.5)" in printed and "uniform median rho@10 (<= 0.8)" in printed
    row = json.loads(out.read_text())["navigation"]
    assert len(row["untrained_abs_rho"]) == 2 and len(row["uniform_rho"]) == 2 and len(row["ceiling"]) == 1
    assert row["untrained_median"] == pytest.approx(float(np.median(row["untrained_abs_rho"])))
    assert row["passes"] is (row["untrained_median"] <= 0.5 and row["uniform_median"] <= 0.8)
    assert row["split"] == "episode" and row["shared_steps"] == 0
    line = next(ln for ln in printed.splitlines() if ln.startswith("| navigation |"))
    assert f"{row['untrained_median']:.3f}" in line and f"{row['uniform_median']:.3f}" in line
    row["shared_steps"] = row["heldout_steps"] = -1  # counted by an earlier version: --splits-only recounts them
    out.write_text(json.dumps({"navigation": row}))
    assert screen.main(["--splits-only", str(out), "--override", "eval_size=20", "num_candidates=10"]) == 0
    recounted = json.loads(out.read_text())["navigation"]
    assert recounted["shared_steps"] == 0 and recounted["heldout_steps"] > 0
    assert recounted["untrained_abs_rho"] == row["untrained_abs_rho"]  # nothing else is touched
    assert screen.main(["navigation", "--ceiling-only", str(out), "--ceiling-seeds", "2", "--ceiling-steps", "10",
                        "--override", "eval_size=20", "num_candidates=10"]) == 0
    again = json.loads(out.read_text())["navigation"]
    assert len(again["ceiling"]) == 2 and again["ceiling_mean"] == pytest.approx(np.mean(again["ceiling"]))
    assert again["ceiling_rule"] == screen.CEILING_RULE
    assert again["uniform_rho"] == row["uniform_rho"]
    capsys.readouterr()
    with pytest.raises(SystemExit):
        screen.main(["no_such_pool"])
    assert "unknown pool config(s) ['no_such_pool']" in capsys.readouterr().err


def _fake_run(root, pool, method, seed, rhos, budget=20, settings=None, source=None, hist=None):
    """A finished run's directory; ``settings``: dotted config keys set on top (``{"reward_model.lr": 0.01}``),
    ``source`` and ``hist``: the pool a run records (``summary.pool``, ``summary.pool_returns_hist``)."""
    d = root / pool / "oracle" / method / f"seed{seed}"
    d.mkdir(parents=True)
    queries = [5, 10, 20]
    with open(d / "curve.csv", "w") as f:
        f.write("queries,rho\n" + "".join(f"{q},{r}\n" for q, r in zip(queries, rhos, strict=True)))
    from pref_torchrl.metrics import normalized_auc

    summary = {"method": method, "seed": seed, "teacher": "oracle", "pool_label": pool, "final_rho": rhos[-1],
               "queries": 20, "human": 20, "auto": 0, "transitive": 0, "auc": normalized_auc(queries, rhos, budget),
               "config": {"budget": budget, "teacher": {"preset": "oracle"}, "eval_split": "episode",
                          "method": {"name": method}, "seed": seed}}
    for key, value in (settings or {}).items():
        *groups, leaf = key.split(".")
        node = summary["config"]
        for g in groups:
            node = node.setdefault(g, {})
        node[leaf] = value
    if source is not None:
        summary["pool"] = source
    if hist is not None:
        summary["pool_returns_hist"] = hist
    (d / "summary.json").write_text(json.dumps(summary))


def test_the_suite_table_over_screened_pools(tmp_path, capsys):
    from pref_torchrl.evaluation import suite
    from pref_torchrl.metrics.across_tasks import iqm_difference_with_ci, iqm_with_ci, probability_of_improvement

    runs = tmp_path / "runs"
    for pool in ("p1", "p2", "easy1"):
        for seed in range(3):
            _fake_run(runs, pool, "good", seed, [0.5 + 0.1 * seed, 0.9, 0.95])
            _fake_run(runs, pool, "bad", seed, [0.1 * seed, 0.3, 0.6] if seed else [0.4, 0.7, 0.6])
    screen = {p: {"pool": p, "passes": p != "easy1", "ceiling_mean": 0.95} for p in ("p1", "p2", "easy1")}
    (tmp_path / "screen.json").write_text(json.dumps(screen))
    out = tmp_path / "suite"
    assert suite.main([str(runs), "--screen", str(tmp_path / "screen.json"), "--methods", "good,bad",
                       "--baselines", "bad", "--out", str(out)]) == 0
    table = (out / "suite.md").read_text()
    assert "suite pools (p1, p2)" in table and "easy1" not in table
    assert "easy pools (easy1)" in (out / "easy.md").read_text()
    good = {p: [(5 * (0.5 + 0.1 * s) + 10 * 0.9 + 0 * 0.95) / 20 for s in range(3)] for p in ("p1", "p2")}
    bad = {p: [(5 * 0.1 * s + 10 * 0.3) / 20 if s else (5 * 0.4 + 10 * 0.7) / 20 for s in range(3)]
           for p in ("p1", "p2")}
    row = next(r for r in __import__("csv").DictReader(open(out / "suite.csv")) if r["method"] == "good")
    point, lo, hi = iqm_with_ci(good)
    assert row["auc_iqm"] == f"{point:.3f} [{lo:.3f}, {hi:.3f}]"
    assert row["p_improvement_vs_bad"].startswith(f"{probability_of_improvement(good, bad)[0]:.3f}")
    assert row["p_improvement_vs_bad"].startswith("1.000")
    assert row["share_of_ceiling_iqm"].startswith(f"{0.95 / 0.95:.3f}")
    assert float(row["queries_to_0.9_median_over_pools"]) == 20  # rho 0.9 is not above 0.9: reached at 20
    # the goal's columns and stability: good reaches 0.9 at 20, bad never (budget + 2 = 22); bad's seed 0
    # falls from its best, 0.7, to 0.6 (0.1 > 0.05) on both suite pools
    assert float(row["queries_ratio_to_0.9_vs_bad_median_over_pools"]) == round(20 / 22, 3)
    assert row["falls_after_best_over_0.05"] == "0/6"
    diff = iqm_difference_with_ci(good, bad)
    assert row["auc_iqm_diff_vs_bad"] == f"{diff[0]:.3f} [{diff[1]:.3f}, {diff[2]:.3f}]" and diff[1] > 0
    bad_row = next(r for r in __import__("csv").DictReader(open(out / "suite.csv")) if r["method"] == "bad")
    assert bad_row["falls_after_best_over_0.05"] == "2/6"
    assert (out / "performance_profile_suite.png").exists() and (out / "performance_profile_suite.pdf").exists()
    assert suite.main([str(runs), "--screen", str(tmp_path / "missing.json"), "--methods", "good",
                       "--out", str(out)]) == 1


def test_the_screen_shows_a_saved_screen(tmp_path, capsys):
    from pref_torchrl.evaluation import screen

    row = {"pool": "p", "segments": 10, "episodes": 4, "untrained_median": 0.3, "uniform_median": 0.85,
           "ceiling_mean": 0.97, "shared_steps": 0, "heldout_steps": 40, "window_shared_steps": 30,
           "window_heldout_steps": 40, "passes": False}
    (tmp_path / "s.json").write_text(json.dumps({"p": row}))
    assert screen.main(["--show", str(tmp_path / "s.json")]) == 0
    # a ceiling measured under an earlier rule (or before the rule was recorded) is marked as such
    assert "| p | 10 | 4 | 0.300 | 0.850 | 0.970 (earlier rule) | 0/40 | 30/40 | easy |" in capsys.readouterr().out
    (tmp_path / "s.json").write_text(json.dumps({"p": {**row, "ceiling_rule": screen.CEILING_RULE}}))
    assert screen.main(["--show", str(tmp_path / "s.json")]) == 0
    assert "| p | 10 | 4 | 0.300 | 0.850 | 0.970 | 0/40 | 30/40 | easy |" in capsys.readouterr().out


def test_the_suite_report_draws_each_pools_curves_of_the_methods_it_ran(tmp_path, monkeypatch):
    from pref_torchrl import viz
    from report import draw_figures
    from scales import SCALES, SUITE_LEADS, SUITE_METHODS

    drawn = {}  # figure title -> (methods asked for, methods drawn)
    original = viz.plot_learning_curves

    def record(runs, threshold=0.9, order=None, **kw):
        if kw.get("key", "rho") == "rho":
            drawn[kw.get("title", "")] = (list(order), sorted({r["method"] for r in runs}))
        return original(runs, threshold, order, **kw)

    monkeypatch.setattr(viz, "plot_learning_curves", record)
    made, _ = draw_figures(Path(__file__).parents[2] / "results" / "suite", tmp_path)
    # the tracked suite runs: every pool's figure 2 draws the methods it was run with (not H1's methods):
    # the references and the best two leads
    methods = [*SUITE_METHODS, *SUITE_LEADS]
    assert drawn["the suite, graded_cartpole (episode split), oracle"] == (methods, sorted(methods))
    assert (tmp_path / "fig2_learning_curves_graded_cartpole.png") in made
    by_title = {f"{e.what}, {e.teacher}": e for e in SCALES["suite"].values()}
    suite = {t: v for t, v in drawn.items() if t.startswith("the suite, ")}
    assert len(suite) >= 8
    for title, (order, drawn_methods) in suite.items():
        # a run with its own settings is named by them ("hybrid[budget=200]") and drawn under its method
        exp = by_title[title]
        assert order == list(exp.methods) and {m.split("[")[0] for m in drawn_methods} == set(exp.methods)


# ------------------------------------------------------------------------------------------ what the suite refuses
def _suite(tmp_path, runs, screen, *args):
    """``pref-torchrl-suite`` over ``runs`` and the screen rows ``screen`` (a dict, or the text of the file)."""
    from pref_torchrl.evaluation import suite

    path = tmp_path / "screen.json"
    path.write_text(screen if isinstance(screen, str) else json.dumps(screen))
    return suite.main([str(runs), "--screen", str(path), "--out", str(tmp_path / "out"), *args])


def _screened(*pools, passes=True, ceiling=0.95, **row):
    return {p: {"pool": p, "passes": passes, "ceiling_mean": ceiling, **row} for p in pools}


RHOS = ([0.5, 0.8, 0.9], [0.4, 0.7, 0.8])  # one method's curve, the other's


@pytest.mark.parametrize("key, usual, other, expected", [
    ("budget", 20, 200, "budget=20 on p1, p2; budget=200 on p3 (a, b)"),
    ("reward_model.lr", 0.001, 0.01, "reward_model.lr=0.001 on p1, p2; reward_model.lr=0.01 on p3 (a, b)"),
    ("teacher.eps_mistake", None, 0.1, 'teacher.eps_mistake="(unset)" on p1, p2; teacher.eps_mistake=0.1 on p3 (a, b)'),
])
def test_the_suite_refuses_pools_run_under_other_settings(tmp_path, capsys, key, usual, other, expected):
    """Budget-20 runs of two pools beside budget-200 runs of a third, or another learning rate or teacher
    on one pool, are not one table (within each pool the runs agree)."""
    runs = tmp_path / "runs"
    for pool in ("p1", "p2", "p3"):
        value = other if pool == "p3" else usual
        for i, method in enumerate("ab"):
            for seed in range(3):
                _fake_run(runs, pool, method, seed, RHOS[i], budget=value if key == "budget" else 20,
                          settings={} if key == "budget" or value is None else {key: value})
    assert _suite(tmp_path, runs, _screened("p1", "p2", "p3"), "--methods", "a,b", "--baselines", "b") == 2
    assert capsys.readouterr().err.splitlines()[-1] == (
        "pref-torchrl-suite: suite table: the pools were run under other settings (only a pool's own, pool.*, may "
        f"differ between pools): {expected}; table each group of pools apart")
    assert not (tmp_path / "out" / "suite.md").exists()


def test_pools_may_differ_in_their_own_settings(tmp_path, capsys):
    runs = tmp_path / "runs"
    for pool, episodes in (("p1", 64), ("p2", 128)):
        for i, method in enumerate("ab"):
            for seed in range(3):
                _fake_run(runs, pool, method, seed, RHOS[i], settings={"pool.episodes": episodes, "pool.label": pool})
    assert _suite(tmp_path, runs, _screened("p1", "p2"), "--methods", "a,b", "--baselines", "b") == 0
    assert "suite pools (p1, p2)" in (tmp_path / "out" / "suite.md").read_text()


def _pool_runs(runs, pool="p1", episodes=64, source="/cache/cartpole-graded-e64-p3", methods="ab", hist=None):
    for i, method in enumerate(methods):
        for seed in range(3):
            _fake_run(runs, pool, method, seed, RHOS[i], source=source, hist=hist,
                      settings={"pool.name": "cartpole", "pool.episodes": episodes, "pool.label": pool,
                                "eval_size": 100})


def _measured(pool="p1", episodes=64, source="/elsewhere/cartpole-graded-e64-p3", eval_size=100, **extra):
    """What pref-torchrl-screen records of its figures (pref_torchrl.evaluation.screen.measured_settings)."""
    config = {"pool.name": "cartpole", "pool.episodes": episodes, "pool.label": pool, "eval_size": eval_size,
              "eval_split": "episode", "budget": 10, "teacher.preset": "oracle"}
    return {"overrides": [], "source": source, "config": config, **extra}


def test_the_suite_refuses_a_screen_row_measured_on_another_pool(tmp_path, capsys):
    runs = tmp_path / "runs"
    _pool_runs(runs)
    args = ("--methods", "a,b", "--baselines", "b")
    same = {"screen_settings": _measured(seeds=10, queries=10),
            "ceiling_settings": _measured(ceiling_seeds=3, ceiling_steps=2000)}
    # the screen's cache sat elsewhere: the pool is the same (its source is compared by name)
    assert _suite(tmp_path, runs, _screened("p1", **same), *args) == 0
    assert "warning" not in capsys.readouterr().err
    fewer = {**same, "screen_settings": _measured(episodes=32, source="/c/cartpole-graded-e32-p3", seeds=10,
                                                   queries=10)}
    assert _suite(tmp_path, runs, _screened("p1", **fewer), *args) == 2
    assert capsys.readouterr().err.splitlines()[-1] == (
        f"pref-torchrl-suite: suite table: the screen row of pool p1 ({tmp_path / 'screen.json'}) was measured on "
        "another pool or split than its runs: pool.episodes=32 in the screen's verdict, 64 in runs of a; source "
        "cartpole-graded-e32-p3 in the screen's verdict, cartpole-graded-e64-p3 in runs of a; screen it again with "
        "the runs' settings (pref-torchrl-screen --override)")
    smaller = {**same, "ceiling_settings": _measured(eval_size=50, ceiling_seeds=3, ceiling_steps=2000)}
    assert _suite(tmp_path, runs, _screened("p1", **smaller), *args) == 2
    assert "eval_size=50 in the screen's ceiling, 100 in runs of a;" in capsys.readouterr().err


def test_a_screen_row_of_another_pool_under_the_same_name_is_refused(tmp_path, capsys):
    runs = tmp_path / "runs"
    _pool_runs(runs, hist=[3.0, 0.0, 5.0])
    args = ("--methods", "a,b", "--baselines", "b")
    row = {"screen_settings": _measured(pool_returns_hist=[3.0, 0.0, 5.0]),
           "ceiling_settings": _measured(pool_returns_hist=[3.0, 0.0, 5.0])}
    assert _suite(tmp_path, runs, _screened("p1", **row), *args) == 0
    copied = {**row, "ceiling_settings": _measured(pool_returns_hist=[4.0, 1.0, 3.0])}  # a pool copied under its name
    assert _suite(tmp_path, runs, _screened("p1", **copied), *args) == 2
    assert capsys.readouterr().err.splitlines()[-1].endswith(
        "than its runs: true-return histogram 4 1 3 in the screen's ceiling, 3 0 5 in runs of a; screen it again "
        "with the runs' settings (pref-torchrl-screen --override)")


def test_an_earlier_screen_row_is_read_unchecked_but_for_its_source(tmp_path, capsys):
    runs = tmp_path / "runs"
    _pool_runs(runs)
    args = ("--methods", "a,b", "--baselines", "b")
    assert _suite(tmp_path, runs, _screened("p1", source="/c/cartpole-graded-e64-p3"), *args) == 0
    assert capsys.readouterr().err.splitlines() == [
        f"warning: the screen row of pool p1 ({tmp_path / 'screen.json'}) records no settings of its verdict or "
        "ceiling (an earlier screen): unchecked against the runs but for its pool's source"]
    assert _suite(tmp_path, runs, _screened("p1", source="/c/cartpole-graded-e32-p3"), *args) == 2
    assert ("pool or split than its runs: source cartpole-graded-e32-p3 in the screen's verdict, "
            "cartpole-graded-e64-p3 in runs of a; source cartpole-graded-e32-p3 in the screen's ceiling"
            in capsys.readouterr().err)


def test_the_suite_says_what_it_leaves_out(tmp_path, capsys):
    runs = tmp_path / "runs"
    for pool in ("p1", "p2", "p3", "unscreened", "easy1"):
        for i, method in enumerate("abc"):
            if (pool, method) in {("p2", "b"), ("p1", "c"), ("p2", "c"), ("p3", "c")}:
                continue  # p2 lacks b; c ran the easy pools only
            for seed in range(2):
                _fake_run(runs, pool, method, seed, RHOS[i % 2])
    screen = {**_screened("p1", "p2", "p3"), **_screened("easy1", passes=False)}
    assert _suite(tmp_path, runs, screen, "--methods", "a,b,c", "--baselines", "b,c") == 0
    err = capsys.readouterr().err
    notes = ["left out: 6 runs of pool unscreened, which no --screen file lists",
             "left out: method(s) c, with no runs of the suite pools",
             "left out: pool(s) p2, for every method: no runs of b there",
             "no comparison with baseline(s) c: no runs of the suite pools"]
    assert [ln for ln in err.splitlines() if not ln.startswith("warning")] == [notes[0]] + [f"suite: {n}"
                                                                                          for n in notes[1:]]
    table = (tmp_path / "out" / "suite.md").read_text()
    assert "suite pools (p1, p3)" in table and table.endswith("\n\n" + "".join(f"- {n}\n" for n in notes))
    rows = list(__import__("csv").DictReader(open(tmp_path / "out" / "suite.csv")))
    assert [r["method"] for r in rows] == ["a", "b"] and rows[0]["pools"] == "2"
    easy = (tmp_path / "out" / "easy.md").read_text()
    assert "easy pools (easy1)" in easy and easy.endswith("\n\n- " + notes[0] + "\n")


def test_the_suite_refuses_a_method_or_baseline_without_runs(tmp_path, capsys):
    runs = tmp_path / "runs"
    _pool_runs(runs)
    screen = _screened("p1")
    assert _suite(tmp_path, runs, screen, "--methods", "a,b,z", "--baselines", "b") == 2
    assert capsys.readouterr().err.splitlines()[-1] == (
        f"pref-torchrl-suite: no runs of z (teacher oracle) below {runs}; runs found of ['a', 'b']")
    assert _suite(tmp_path, runs, screen, "--methods", "a,b,z", "--baselines", "z", "--seeds", "2") == 2
    assert capsys.readouterr().err.splitlines()[-1] == (
        f"pref-torchrl-suite: no runs of z (a baseline) (teacher oracle, seeds < 2) below {runs}; runs found of "
        "['a', 'b']")
    assert _suite(tmp_path, runs, screen, "--methods", "a,b") == 2  # the default baselines
    assert capsys.readouterr().err.splitlines()[-1] == (
        "pref-torchrl-suite: baseline(s) pebble_uniform, pebble_disagreement (--baselines) not in --methods a,b: "
        "list each baseline among the methods, or pass --baselines")


def test_the_suite_pools_unequal_seed_counts_as_they_are(tmp_path, capsys):
    from scipy import stats

    from pref_torchrl.metrics import normalized_auc

    runs = tmp_path / "runs"
    curves = {}
    for pool, seeds in (("p1", 5), ("p2", 10)):
        for i, method in enumerate("ab"):
            for seed in range(seeds):
                rhos = [0.3 + 0.1 * i, 0.5 + 0.02 * seed, 0.6 + 0.03 * seed - 0.1 * i]
                _fake_run(runs, pool, method, seed, rhos)
                curves.setdefault(method, []).append(normalized_auc([5, 10, 20], rhos, 20))
    assert _suite(tmp_path, runs, _screened("p1", "p2"), "--methods", "a,b", "--baselines", "b") == 0
    rows = {r["method"]: r for r in __import__("csv").DictReader(open(tmp_path / "out" / "suite.csv"))}
    assert rows["a"]["runs"] == "15" and rows["b"]["runs"] == "15"
    # the IQM of the 15 runs as they are, not of p1's five broadcast to ten
    point, lo, hi = (float(v) for v in rows["a"]["auc_iqm"].replace("[", "").replace("]", "").replace(",", "")
                     .split())
    assert point == pytest.approx(stats.trim_mean(curves["a"], 0.25), abs=5e-4) and lo <= point <= hi
    one = tmp_path / "one"
    aucs = []
    for pool, seeds in (("p1", 1), ("p2", 10)):
        for method in "ab":
            for seed in range(seeds):
                rhos = [0.3, 0.5 + 0.02 * seed + 0.3 * (pool == "p1"), 0.6]
                _fake_run(one, pool, method, seed, rhos)
                aucs += [normalized_auc([5, 10, 20], rhos, 20)] if method == "a" else []
    assert _suite(tmp_path, one, _screened("p1", "p2"), "--methods", "a,b", "--baselines", "b") == 0
    note = ("one seed of pool(s) p1 per method: the same in every bootstrap resample, so its seed-to-seed spread is "
            "not in the intervals")
    assert f"suite: {note}" in capsys.readouterr().err.splitlines()
    assert (tmp_path / "out" / "suite.md").read_text().endswith(f"\n\n- {note}\n")
    row = next(__import__("csv").DictReader(open(tmp_path / "out" / "suite.csv")))
    # the 11 runs as they are (p1's single run is not repeated ten times)
    assert row["runs"] == "11" and row["auc_iqm"].startswith(f"{stats.trim_mean(aucs, 0.25):.3f} [")
    other = tmp_path / "other"
    for i, method in enumerate("ab"):
        for seed in (range(3) if method == "a" else range(1, 4)):
            _fake_run(other, "p1", method, seed, RHOS[i])
    assert _suite(tmp_path, other, _screened("p1"), "--methods", "a,b", "--baselines", "b") == 2
    assert capsys.readouterr().err.splitlines()[-1] == (
        "pref-torchrl-suite: suite table: pool p1: the methods ran different seeds ({'a': [0, 1, 2], 'b': [1, 2, "
        "3]}); run the same seeds of each")


def test_a_cut_screen_json_is_one_line_naming_it(tmp_path, capsys):
    from pref_torchrl.evaluation import screen

    runs = tmp_path / "runs"
    _pool_runs(runs)
    cut = '{"p1": {"pool": "p1", "pa'
    assert _suite(tmp_path, runs, cut, "--methods", "a,b", "--baselines", "b") == 2
    err = capsys.readouterr().err
    assert err == (f"pref-torchrl-suite: {tmp_path / 'screen.json'}: not a screen JSON (cut short or not JSON: "
                   "Unterminated string starting at: line 1 column 23 (char 22))\n")
    assert screen.main(["--show", str(tmp_path / "screen.json")]) == 2
    assert capsys.readouterr().err == err.replace("pref-torchrl-suite", "pref-torchrl-screen")
    (tmp_path / "screen.json").write_text(json.dumps({"p1": {"pool": "p1"}}))
    assert screen.main(["--show", str(tmp_path / "screen.json")]) == 2
    assert capsys.readouterr().err == (
        f"pref-torchrl-screen: {tmp_path / 'screen.json'}: the row of 'p1' lacks ['segments', 'episodes', "
        "'untrained_median', 'uniform_median', 'shared_steps', 'heldout_steps', 'window_shared_steps', "
        "'window_heldout_steps', 'passes']\n")
    assert _suite(tmp_path, runs, json.dumps({"p1": {"pool": "p1", "passes": "yes"}}), "--methods", "a,b",
                  "--baselines", "b") == 2
    assert capsys.readouterr().err == (f"pref-torchrl-suite: {tmp_path / 'screen.json'}: the row of 'p1' has "
                                       "passes='yes', not true or false\n")
    assert screen.main(["--show", str(tmp_path / "nonexist.json")]) == 2  # a file that is not there: one line
    assert capsys.readouterr().err == (f"pref-torchrl-screen: {tmp_path / 'nonexist.json'}: cannot be read ([Errno 2] "
                                       f"No such file or directory: '{tmp_path / 'nonexist.json'}')\n")


def test_a_ceiling_below_what_the_methods_reach_is_named(tmp_path, capsys):
    runs = tmp_path / "runs"
    for pool in ("p1", "p2"):
        for i, method in enumerate("ab"):
            for seed in range(3):
                _fake_run(runs, pool, method, seed, [0.5, 0.8, [0.9, 0.85, 0.95][seed] - 0.1 * i])
    screen = {**_screened("p1", ceiling=0.87), **_screened("p2", ceiling=0.99)}
    assert _suite(tmp_path, runs, screen, "--methods", "a,b", "--baselines", "b") == 0
    note = ("p1: its ceiling, 0.870, is below what the methods reach (median final rho 0.900, a; best run 0.950, a "
            "seed 2): its shares of the ceiling exceed 1")
    assert f"suite: {note}" in capsys.readouterr().err.splitlines()
    assert (tmp_path / "out" / "suite.md").read_text().endswith(f"\n\n- {note}\n")
