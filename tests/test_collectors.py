"""PreferenceCollector and BufferSegmentSampler."""
from __future__ import annotations

import copy

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

from pref_torchrl.collectors import BufferSegmentSampler, PreferenceCollector
from pref_torchrl.envs import make_navigation_pool
from pref_torchrl.reward import EnsembleTrainer, RewardEnsemble
from pref_torchrl.teachers import ScriptedTeacher
from pref_torchrl.trainers import make_method


def _transitions(start: int, n: int, episode_len: int = 20) -> TensorDict:
    ids = torch.arange(start, start + n)
    return TensorDict({"observation": ids.float().unsqueeze(-1), "step_id": ids,
                       ("collector", "traj_ids"): ids // episode_len}, [n])


def test_buffer_segments_stay_inside_trajectories_and_keep_stable_ids():
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(100))
    rb.extend(_transitions(0, 100))
    sampler = BufferSegmentSampler(rb.storage, segment_length=5, num_segments=30)
    segs = sampler.sample()
    steps = segs["step_id"]
    assert (steps[:, 1:] - steps[:, :-1] == 1).all()  # consecutive steps
    assert (steps[:, 0] // 20 == steps[:, -1] // 20).all()  # one trajectory each
    assert torch.equal(segs["segment_id"][:, 0], steps[:, 0])
    rb.extend(_transitions(100, 60))  # the ring overwrites the oldest 60 steps
    later = sampler.sample()["segment_id"][:, 0]
    assert (later >= 60).all()  # overwritten data never comes back under an old id
    with pytest.raises(ValueError, match="segment_length"):
        BufferSegmentSampler(rb.storage, segment_length=0)


def test_collector_counts_add_up_and_auto_labels_wait_for_training():
    pool = make_navigation_pool(num_segments=120, horizon=6, seed=0)
    ens = RewardEnsemble(2, 2, num_members=5, num_cells=[32], seed=0)
    collector = PreferenceCollector(make_method("hybrid", epsilon=0.0), ens, ScriptedTeacher("oracle"),
                                    min_labels_for_auto=4)
    # PEBBLE's early stop, as when this was first measured: trained to convergence on a few
    # labels the ensemble grows overconfident and its pseudo-labels less precise (checkpoint 3)
    trainer = EnsembleTrainer(ens, lr=3e-3, max_steps=100, target_accuracy=0.97, seed=0)
    gen = torch.Generator().manual_seed(0)
    autos = []
    for r in range(30):
        stats = collector.round(pool[torch.randperm(120, generator=gen)[:20]], max_queries=1)
        autos.append(stats["auto"])
        if r % 3 == 2:
            collector.before_update()
            trainer.train(collector.preferences(), collector.graph.store.data)
            collector.after_update()
    assert sum(autos[:3]) == 0  # no pseudo-labels before the first update
    assert sum(autos) > 0
    c = collector.counts()
    assert c["queries"] == collector.counters.queries <= 30
    # every answer and pseudo-label ends up in exactly one bucket
    attempts = c["queries"] + collector.counters.auto_checked
    assert attempts == c["human"] + c["auto"] + c["equal"] + c["duplicates"] + c["contradictions"] + c["skipped"]
    assert c["auto_precision"] > 0.9
    assert c["r_aug"] == pytest.approx((c["human"] + c["auto"] + c["transitive"]) / c["human"])


def test_collector_state_dict_resumes_identically():
    pool = make_navigation_pool(num_segments=100, horizon=5, seed=1)

    def build():
        ens = RewardEnsemble(2, 2, num_members=3, num_cells=[16], seed=0)
        return ens, PreferenceCollector(make_method("hybrid", seed=0), ens, ScriptedTeacher("stoc", seed=0))

    ens_a, a = build()
    for r in range(6):
        a.round(pool[r * 10:(r + 1) * 10 + 10], max_queries=1)
    saved, ens_state = copy.deepcopy(a.state_dict()), copy.deepcopy(ens_a.state_dict())
    for r in range(6, 8):
        a.round(pool[r * 10:(r + 1) * 10 + 10], max_queries=1)
    ens_b, b = build()
    ens_b.load_state_dict(ens_state)
    b.load_state_dict(saved)
    for r in range(6, 8):
        b.round(pool[r * 10:(r + 1) * 10 + 10], max_queries=1)
    assert set(a.graph.closure_edges()) == set(b.graph.closure_edges())
    assert a.counts() == pytest.approx(b.counts(), nan_ok=True)


def test_collector_bad_input():
    ens = RewardEnsemble(2, 2, num_members=2, num_cells=[8])
    with pytest.raises(ValueError, match="calibration"):
        PreferenceCollector(make_method("hybrid"), ens, ScriptedTeacher(), calibration="isotonic")
    with pytest.raises(ValueError, match="UCB/LCB"):
        PreferenceCollector(make_method("pebble_uniform"), ens, ScriptedTeacher(), calibration="temperature")
    c = PreferenceCollector(make_method("hybrid"), ens, ScriptedTeacher())
    with pytest.raises(ValueError, match="max_queries"):
        c.round(make_navigation_pool(num_segments=10, horizon=3), max_queries=0)
