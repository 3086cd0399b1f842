"""The suite's graded pools (:mod:`pref_torchrl.pools.graded`): the expert degraded by each kind at each level,
the offset kind's misperceived world, and the pools' episodes and spread of returns."""
from __future__ import annotations

import pytest
import torch


def test_graded_behaviour_degrades_the_expert_as_its_kind_says():
    from tensordict import TensorDict

    from pref_torchrl.pools import graded_controller, graded_ladder

    def run(kind, level, steps=6):
        obs = iter(torch.arange(1.0, steps + 1).view(-1, 1))
        policy = graded_controller(lambda o: o / 10, kind, level, random_action=lambda: torch.full((1,), -1.0),
                                   hold_action=torch.zeros_like, horizon=steps,
                                   generator=torch.Generator().manual_seed(0))
        return [round(float(policy(TensorDict({"observation": next(obs)}))["action"]), 3) for _ in range(steps)]

    assert run("stop", 0.0) == [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]      # never stops
    assert run("stop", 1.0) == [0.1, 0.0, 0.0, 0.0, 0.0, 0.0]      # stops after 10% of the episode
    assert run("lag", 0.0) == [0.1, 0.1, 0.2, 0.3, 0.4, 0.5]       # one step late
    assert run("lag", 1.0)[:6] == [0.1] * 6                        # 12 steps late: still the first observation
    assert run("epsilon", 0.0) == [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
    assert run("epsilon", 1.0).count(-1.0) >= 3                    # random 90% of the time
    assert run("gaussian", 1.0) != run("gaussian", 0.0)
    assert [k for k, _ in graded_ladder(8)] == ["gaussian", "epsilon", "stop", "lag"] * 2
    with pytest.raises(ValueError, match=r"kind='drift' is not allowed"):
        graded_controller(lambda o: o, "drift", 0.5, random_action=None, hold_action=None, horizon=5,
                          generator=torch.Generator())


def test_offset_kind_acts_on_a_misperceived_world_and_kinds_choose_the_ladder():
    from tensordict import TensorDict

    from pref_torchrl.pools import graded_controller, graded_ladder

    def run(level, misperceive):
        policy = graded_controller(lambda o: o[:1] / 10, "offset", level, random_action=None, hold_action=None,
                                   horizon=3, generator=torch.Generator().manual_seed(0), misperceive=misperceive)
        return [round(float(policy(TensorDict({"observation": torch.ones(3)}))["action"]), 3) for _ in range(3)]

    def shifted(obs, shift):
        return obs + shift

    assert run(0.0, shifted) == [0.1] * 3                           # level 0: the world as it is
    shift = torch.randn(3, generator=torch.Generator().manual_seed(0))
    expected = round(float((1 + shift[0] / shift.norm()) / 10), 3)  # level 1: a unit shift, drawn once
    assert run(1.0, shifted) == [expected] * 3 and expected != 0.1
    with pytest.raises(ValueError, match="offset kind needs misperceive"):
        run(0.5, None)
    assert graded_ladder(6, kinds=("offset", "lag")) == [("offset", 0.0), ("lag", 0.0), ("offset", 0.5),
                                                        ("lag", 0.5), ("offset", 1.0), ("lag", 1.0)]
    with pytest.raises(ValueError, match=r"pool.kinds has 'drift'.*some of \['gaussian'"):
        graded_ladder(4, kinds=("lag", "drift"))


@pytest.mark.parametrize("env,task,horizon", [("cartpole", None, 200), ("pendulum", None, 100),
                                              ("metaworld", "door-open-v3", 100)])
def test_misperceived_experts_do_worse_the_larger_their_offset(env, task, horizon):
    from pref_torchrl.pools import make_graded_pool, true_returns

    # the offset ladder alone: 6 episodes at levels 0, 0.2, ... 1 (each from its own start state):
    # the three most misperceived do worse than the three least, in every env
    pool = make_graded_pool(env, task, episodes=6, horizon=horizon, segment_length=horizon, stride=horizon,
                            kinds=("offset",))
    r = true_returns(pool)
    assert float(r[:3].mean()) > float(r[3:].mean()), r.tolist()


@pytest.mark.parametrize("env,task", [("pendulum", None), ("metaworld", "sweep-into-v3")])
def test_graded_pools_record_episodes_and_spread_their_returns(env, task):
    from pref_torchrl.pools import make_graded_pool, pool_episodes, true_returns

    pool = make_graded_pool(env, task, episodes=8, horizon=30, segment_length=10, stride=10)
    assert pool.batch_size == torch.Size([8 * 3, 10])
    assert pool_episodes(pool).tolist() == [e for e in range(8) for _ in range(3)]
    r = true_returns(pool)
    assert float(r.std()) > 0
