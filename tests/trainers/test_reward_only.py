"""The reward-only loop (run_reward_learning): the toy 2-D integration test, the update schedule, calibration,
bad input."""
from __future__ import annotations

import math

import pytest

from pref_torchrl.config import make_method
from pref_torchrl.pools import make_navigation_pool
from pref_torchrl.reward import EnsembleTrainer, RewardEnsemble
from pref_torchrl.teachers import ScriptedTeacher
from pref_torchrl.trainers import run_reward_learning


def test_toy_2d_reward_learned_from_fewer_than_50_queries():
    """Thesis integration test: reward = -||s - goal|| learned (rho > 0.9) from < 50 queries, by
    the hybrid as the thesis trains it (PEBBLE's stop at 97% train accuracy; trained exactly 200
    steps per update it ends at 0.868 here: results/feedback/README.md, the star), and by ranked
    insertion under the fair protocol (exactly 200 steps per update, 3 x 64 members)."""
    pool = make_navigation_pool(num_segments=300, horizon=10, seed=3)
    for name, target, cells in (("hybrid", 0.97, (256, 256, 256)), ("ranked_insertion", None, (64, 64, 64))):
        ens = RewardEnsemble(2, 2, num_members=5, num_cells=cells, seed=3)
        trainer = EnsembleTrainer(ens, max_steps=200, target_accuracy=target, seed=3)
        logs = run_reward_learning(pool, make_method(name, seed=3), ens, trainer, ScriptedTeacher("oracle", seed=3),
                                   budget=40, update_every=5, eval_size=80, seed=3)
        assert logs[-1].queries == 40
        assert logs[-1].rho > 0.9, (name, [round(r.rho, 3) for r in logs])
        if name == "hybrid":
            assert logs[-1].auto > 0 and logs[-1].auto_precision > 0.95
        else:
            assert {r.train_steps for r in logs} == {200}


def test_updates_happen_at_the_scheduled_query_counts_for_every_method():
    """update_at: every method is evaluated at the same query counts; a PEBBLE batch of 10
    queries is cut at the next update instead of running past it."""
    pool = make_navigation_pool(num_segments=120, horizon=5, seed=0)
    for name in ("pebble_uniform", "ranked_insertion", "hybrid"):
        ens = RewardEnsemble(2, 2, num_members=3, num_cells=[16], seed=0)
        logs = run_reward_learning(pool, make_method(name, queries_per_round=10, seed=0), ens,
                                   EnsembleTrainer(ens, max_steps=3, seed=0), ScriptedTeacher("oracle"),
                                   budget=20, update_at=[2, 4, 6, 10, 15, 30], eval_size=30, seed=0)
        assert [r.queries for r in logs] == [2, 4, 6, 10, 15, 20], name
    with pytest.raises(ValueError, match="update_at must hold query counts >= 1"):
        run_reward_learning(pool, make_method("hybrid"), ens, EnsembleTrainer(ens), ScriptedTeacher("oracle"),
                            budget=20, update_at=[0, 5])


@pytest.mark.parametrize("calibration", ["temperature", "adaptive_beta"])
def test_reward_loop_calibration_options(calibration):
    pool = make_navigation_pool(num_segments=200, horizon=8, seed=0)
    ens = RewardEnsemble(2, 2, num_members=5, num_cells=[64, 64], seed=0)
    method = make_method("hybrid", seed=0)
    logs = run_reward_learning(pool, method, ens, EnsembleTrainer(ens, max_steps=100, seed=0),
                               ScriptedTeacher("oracle", seed=0), budget=30, update_every=5, eval_size=60,
                               calibration=calibration, seed=0)
    assert len(logs) == 6 and all(math.isfinite(r.ece) for r in logs[1:])
    if calibration == "temperature":
        assert logs[-1].std_scale != 1.0 and method.acquisition.selector.std_scale == logs[-1].std_scale
    else:
        betas = [r.beta for r in logs]
        assert betas[0] == 4.0 and betas == sorted(betas, reverse=True) and betas[-1] >= 2.0


def test_temperature_calibration_runs_for_a_rule_without_a_challenger_selector():
    """Ranked insertion has a UCB/LCB filter but no selector: the fitted temperature goes to the filter only."""
    pool = make_navigation_pool(num_segments=200, horizon=8, seed=0)
    ens = RewardEnsemble(2, 2, num_members=5, num_cells=[64, 64], seed=0)
    method = make_method("ranked_insertion", seed=0)
    logs = run_reward_learning(pool, method, ens, EnsembleTrainer(ens, max_steps=100, seed=0),
                               ScriptedTeacher("oracle", seed=0), budget=30, update_every=5, eval_size=60,
                               calibration="temperature", seed=0)
    assert len(logs) == 6 and logs[-1].std_scale != 1.0
    assert method.acquisition.confidence_filter.std_scale == logs[-1].std_scale


def test_reward_loop_bad_input():
    pool = make_navigation_pool(num_segments=60, horizon=4)
    ens = RewardEnsemble(2, 2, num_members=2, num_cells=[8])
    args = (pool, make_method("hybrid"), ens, EnsembleTrainer(ens), ScriptedTeacher())
    with pytest.raises(ValueError, match="calibration"):
        run_reward_learning(*args, calibration="platt", eval_size=20, num_candidates=10)
    with pytest.raises(ValueError, match="budget"):
        run_reward_learning(*args, budget=0, eval_size=20)
    with pytest.raises(ValueError, match="num_candidates"):
        run_reward_learning(*args, num_candidates=50, eval_size=20)
    with pytest.raises(ValueError, match="UCB/LCB"):
        run_reward_learning(pool, make_method("seqrank_root"), ens, EnsembleTrainer(ens), ScriptedTeacher(),
                            calibration="temperature", eval_size=20, num_candidates=10)
    with pytest.raises(ValueError, match="allowed"):
        make_method("rlhf")
