"""PlainEnvLoop: make_env's episodes without a TensorDict per step are env.rollout's, to the bit."""
from __future__ import annotations

import pytest
import torch
from torchrl.envs import StepCounter, TransformedEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type

from pref_torchrl.envs import env_dims, make_env, make_parallel_env
from pref_torchrl.envs.plain_loop import PlainEnvLoop
from pref_torchrl.pools import rollout_segments
from pref_torchrl.trainers.agent import AgentConfig, make_agent
from pref_torchrl.trainers.pbrl import evaluate_policy
from pref_torchrl.trainers.plain_sac import PlainActor

ENVS = [{"name": "cartpole", "horizon": 20}, {"name": "cartpole", "horizon": 20, "continuous": True},
        {"name": "pendulum", "horizon": 20},
        pytest.param({"name": "metaworld", "task": "drawer-close", "max_episode_steps": 20}, id="metaworld")]


def _policies(env):
    torch.manual_seed(0)
    actor = make_agent(AgentConfig(hidden=(16,)), env.action_spec, env_dims(env))
    return {"random": None, "actor": actor, "plain_actor": PlainActor(actor)}


def _both(cfg, run):
    """``run(env, loop)`` on two fresh envs of ``cfg`` (MetaWorld's task draw is the env's own, so the two ways
    each get a new env), with the same seeds: (TorchRL's result, ours, generator states after each)."""
    out = []
    for plain in (False, True):
        env = make_env(cfg, seed=0)
        env.set_seed(3)
        torch.manual_seed(4)
        out.append((run(env, PlainEnvLoop(env) if plain else None), torch.rand(1)))
    return out


@pytest.mark.parametrize("kind", [ExplorationType.RANDOM, ExplorationType.DETERMINISTIC], ids=["random", "mode"])
@pytest.mark.parametrize("cfg", ENVS, ids=lambda c: f"{c['name']}{'_cont' if c.get('continuous') else ''}")
def test_the_plain_loops_episodes_are_env_rollouts(cfg, kind):
    for name in ("random", "actor", "plain_actor"):
        for stop in (True, False):
            def run(env, loop, name=name, stop=stop):
                policy = _policies(env)[name]
                torch.manual_seed(4)
                with set_exploration_type(kind), torch.no_grad():
                    # two rollouts in a row: the second starts where the first left the env (the resets count)
                    return [(loop.rollout if loop else env.rollout)(25, policy, break_when_any_done=stop)
                            for _ in range(2)]

            (theirs, after_theirs), (ours, after_ours) = _both(cfg, run)
            for a, b in zip(theirs, ours, strict=True):
                keys = set(b.keys(True, True))
                assert {"observation", "action", ("next", "reward"), ("next", "done")} <= keys
                assert keys <= set(a.keys(True, True)) and b.batch_size == a.batch_size
                for key in keys:
                    assert torch.equal(a[key], b[key]) and a[key].dtype == b[key].dtype, (name, key)
            assert torch.equal(after_theirs, after_ours), name


def test_an_episode_that_ends_early_is_reset_and_stepping_goes_on():
    """Gymnasium's CartPole terminates when the pole falls: without break_when_any_done the loop resets there."""
    import gymnasium
    from torchrl.envs import DoubleToFloat, GymWrapper, InitTracker, RewardSum

    from pref_torchrl.transforms import FiniteCheck

    outs = []
    for plain in (False, True):
        env = TransformedEnv(GymWrapper(gymnasium.make("CartPole-v1")))  # make_env's transforms, in its order
        for t in (InitTracker(), StepCounter(), DoubleToFloat(), RewardSum(), FiniteCheck()):
            env.append_transform(t)
        env.set_seed(0)
        torch.manual_seed(1)
        outs.append(PlainEnvLoop(env).rollout(80, None, False) if plain else env.rollout(80, None,
                                                                                         break_when_any_done=False))
    theirs, ours = outs
    assert int(theirs["next", "done"].sum()) >= 2  # random CartPole falls within ~20 steps
    for key in ours.keys(True, True):
        assert torch.equal(theirs[key], ours[key]), key


def test_the_evaluation_and_the_segments_are_the_same_either_way(monkeypatch):
    cfg = {"name": "pendulum", "horizon": 30}
    results = []
    for plain in (False, True):
        monkeypatch.setattr(PlainEnvLoop, "supports", classmethod(lambda cls, env, plain=plain: plain))
        env = make_env(cfg, seed=0)
        actor = _policies(env)["plain_actor"]
        returns = evaluate_policy(env, actor, episodes=3, max_steps=30, seed=5)
        env.set_seed(1)
        torch.manual_seed(2)
        segments = rollout_segments(env, [actor, actor], max_steps=30, segment_length=10, stride=5)
        results.append((returns, segments))
    (r_theirs, s_theirs), (r_ours, s_ours) = results
    assert r_theirs == r_ours and len(r_ours[0]) == 3
    assert set(s_ours.keys(True, True)) == set(s_theirs.keys(True, True))
    assert all(torch.equal(s_ours[k], s_theirs[k]) for k in s_theirs.keys(True, True))


def test_an_env_it_does_not_step_is_named_and_falls_back_to_torchrl():
    env = make_env({"name": "cartpole", "horizon": 10})
    assert PlainEnvLoop.supports(env)
    capped = make_env({"name": "cartpole", "horizon": 10})
    capped.transform[1].max_steps = 5
    with pytest.raises(ValueError, match=r"a StepCounter with max_steps"):
        PlainEnvLoop(capped)
    from torchrl.envs import DoubleToFloat, GymEnv

    one_transform = TransformedEnv(GymEnv("Pendulum-v1"), DoubleToFloat())  # graded Pendulum pools' env
    assert not PlainEnvLoop.supports(one_transform)
    with pytest.raises(ValueError, match=r"transforms \['DoubleToFloat'\]"):
        PlainEnvLoop(one_transform)
    bare = env.base_env
    assert not PlainEnvLoop.supports(bare)
    with pytest.raises(ValueError, match=r"type GymWrapper \(a TransformedEnv over a GymWrapper is stepped\)"):
        PlainEnvLoop(bare)
    assert not PlainEnvLoop.supports(make_parallel_env({"name": "cartpole", "horizon": 10}, 2))
    # evaluate_policy still runs them, as TorchRL rolls them out
    assert len(evaluate_policy(capped, None, episodes=2, max_steps=10, seed=0)[0]) == 2


def test_a_nan_observation_is_stopped_where_it_enters():
    env = make_env({"name": "pendulum", "horizon": 10})
    loop = PlainEnvLoop(env)
    original = loop.gym.step

    def broken(action):
        obs, *rest = original(action)
        return (obs * float("nan"), *rest)

    loop.gym.step = broken
    with pytest.raises(ValueError, match=r"FiniteCheck: the env returned NaN or inf in 'observation' at env frame"):
        loop.rollout(5)


@pytest.mark.parametrize("cfg", ENVS, ids=lambda c: f"{c['name']}{'_cont' if c.get('continuous') else ''}")
def test_make_envs_step_is_transformed_envs_in_a_collector(cfg):
    """PlainStepEnv (what make_env returns) against a TransformedEnv of the same parts: the same collected
    batches, random frames and the actor's alike, each reset seeded as the trainer seeds it."""
    from torchrl.collectors import Collector

    from pref_torchrl.envs.plain_loop import PlainStepEnv

    batches = []
    for plain in (False, True):
        env = make_env(cfg, seed=0)
        assert type(env) is PlainStepEnv
        if not plain:
            env.__class__ = TransformedEnv  # TransformedEnv's own step on the same parts
        policy = _policies(env)["plain_actor"]
        collector = Collector(env, policy, frames_per_batch=20, total_frames=80, init_random_frames=30,
                              reset_at_each_iter=True)
        collector.set_seed(5)
        torch.manual_seed(1)
        out = []
        for batch in collector:
            out.append(batch.clone())
            collector.set_seed(5 + len(out))
        collector.shutdown()
        batches.append(out)
    for theirs, ours in zip(*batches, strict=True):
        assert set(ours.keys(True, True)) == set(theirs.keys(True, True))
        for key in theirs.keys(True, True):
            assert torch.equal(ours[key], theirs[key]) and ours[key].dtype == theirs[key].dtype, key


def test_an_appended_transform_runs_transformed_envs_own_step():
    from torchrl.envs import RewardScaling

    rollouts = []
    for scaled in (False, True):
        env = make_env({"name": "pendulum", "horizon": 10})
        env.rollout(2)  # the plain step ran first, then a transform is appended
        if scaled:
            env.append_transform(RewardScaling(loc=0.0, scale=2.0))
        env.set_seed(0)
        torch.manual_seed(0)
        rollouts.append(env.rollout(5))
    assert env.__dict__["_plain_loop"] is False  # the appended transform is not one it computes
    plain, scaled = rollouts
    assert torch.equal(scaled["next", "reward"], 2 * plain["next", "reward"])
    assert torch.equal(scaled["next", "observation"], plain["next", "observation"])
