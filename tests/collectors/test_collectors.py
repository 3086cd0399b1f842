"""PreferenceCollector, the query-and-update step, BufferSegmentSampler and StepIds."""
from __future__ import annotations

import copy

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

from pref_torchrl.collectors import BufferSegmentSampler, PreferenceCollector, StepIds, query_and_update
from pref_torchrl.config import make_method
from pref_torchrl.metrics.ground_truth import GroundTruthEvaluator
from pref_torchrl.pools import make_navigation_pool
from pref_torchrl.reward import EnsembleTrainer, RewardEnsemble, TrainResult
from pref_torchrl.teachers import ScriptedTeacher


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
    truth = GroundTruthEvaluator(collector.graph)
    watching = truth.watch(collector)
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
    attempts = c["queries"] + truth.checked
    assert truth.checked == sum(autos)  # the evaluator saw every pseudo-label the rounds made
    assert attempts == c["human"] + c["auto"] + c["equal"] + c["duplicates"] + c["contradictions"] + c["skipped"]
    assert truth.auto_precision > 0.9 and "auto_precision" not in c  # the collector never reads the true reward
    assert c["r_aug"] == pytest.approx((c["human"] + c["auto"] + c["transitive"]) / c["human"])
    watching.remove()  # no longer watching: later pseudo-labels are not counted
    checked = truth.checked
    made = sum(collector.round(pool[torch.randperm(120, generator=gen)[:20]], max_queries=1)["auto"]
               for _ in range(5))
    assert made > 0 and truth.checked == checked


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


def test_step_ids_number_frames_across_batches_and_resume_exactly():
    ids = StepIds()
    a = ids(TensorDict({"observation": torch.zeros(2, 3, 1)}, [2, 3]))  # [num_envs, T]
    assert torch.equal(a["step_id"], torch.arange(6).reshape(2, 3))
    assert torch.equal(a.reshape(-1)["step_id"], torch.arange(6))  # env 0's frames first, as reshape(-1) lists them
    source = TensorDict({"observation": torch.zeros(4, 1)}, [4])
    b = ids(source)
    assert torch.equal(b["step_id"], torch.arange(6, 10)) and "step_id" not in source.keys()  # input untouched
    resumed = StepIds()
    resumed.load_state_dict(ids.state_dict())
    assert torch.equal(resumed(source)["step_id"], ids(source)["step_id"]) and resumed.next_id == 14
    custom = StepIds(out_key=("meta", "frame"), start=100)
    assert custom(source)["meta", "frame"].tolist() == [100, 101, 102, 103]
    with pytest.raises(ValueError, match="start must be >= 0"):
        StepIds(start=-1)


def _step_setup(seed: int = 0, teacher=None):
    torch.manual_seed(seed)  # the ensemble's template MLP draws from the global generator
    pool = make_navigation_pool(num_segments=80, horizon=5, seed=seed)
    ens = RewardEnsemble(2, 2, num_members=3, num_cells=[16], seed=seed)
    collector = PreferenceCollector(make_method("hybrid", seed=seed), ens, teacher or ScriptedTeacher("oracle"),
                                    min_labels_for_auto=2)
    gen = torch.Generator().manual_seed(seed)

    def draw():
        return pool[torch.randperm(80, generator=gen)[:10]]

    return ens, collector, EnsembleTrainer(ens, max_steps=5, seed=seed), draw


def test_query_and_update_is_the_rounds_then_one_update():
    ens, collector, trainer, draw = _step_setup()
    results = [query_and_update(collector, draw, trainer, max_queries=3) for _ in range(3)]
    assert [r.queries for r in results] == [3, 3, 3] and collector.counters.queries == 9
    assert collector.ensemble_updates == 3 and all(isinstance(r.train, TrainResult) and r.updated for r in results)
    assert sum(r.rounds for r in results) == collector.counters.rounds
    assert results[-1].preferences.batch_size[0] == collector.preferences().batch_size[0]
    # the same as the hand-written loop it replaces: rounds until the queries are asked, then the update
    ens_b, b, trainer_b, draw_b = _step_setup()
    for _ in range(3):
        asked = 0
        while asked < 3:
            asked += b.round(draw_b(), max_queries=3 - asked)["queries"]
        b.before_update()
        trainer_b.train(b.preferences(), b.graph.store.data)
        b.after_update()
    assert collector.graph.direct_edges() == b.graph.direct_edges()
    assert collector.counts() == pytest.approx(b.counts(), nan_ok=True)
    for k, v in ens.state_dict().items():
        assert torch.equal(v, ens_b.state_dict()[k]), k
    with pytest.raises(ValueError, match="max_queries must be >= 1"):
        query_and_update(collector, draw, trainer, max_queries=0)
    with pytest.raises(ValueError, match="max_rounds must be >= 1"):
        query_and_update(collector, draw, trainer, max_queries=1, max_rounds=0)


def test_query_and_update_without_a_training_label_or_short_of_queries_does_not_update():
    skipper = ScriptedTeacher("oracle", eps_skip=1.0)
    skipper.set_return_scale(1e6, 1, 1)  # every pair is "both poor": skipped
    _, collector, trainer, draw = _step_setup(teacher=skipper)
    result = query_and_update(collector, draw, trainer, max_queries=2)  # would raise in trainer.train
    assert result.queries == 2 and collector.counters.skipped == 2
    assert not result.updated and result.preferences is None and collector.ensemble_updates == 0
    # the rounds run out before the queries are asked: update anyway, or (update_when_short=False) not
    _, collector, trainer, draw = _step_setup()
    short = query_and_update(collector, draw, trainer, max_queries=5, max_rounds=2, update_when_short=False)
    assert short.rounds == 2 and short.queries == 2 and not short.updated and collector.ensemble_updates == 0
    anyway = query_and_update(collector, draw, trainer, max_queries=5, max_rounds=1)
    assert anyway.queries == 1 and anyway.updated and collector.ensemble_updates == 1


def test_a_draw_that_holds_a_segment_twice_never_pairs_it_with_itself():
    """Online: a replay-buffer draw holds a segment twice about 4 times in 10 (slices are drawn with
    replacement); PEBBLE's uniform pairs of two positions then paired it with itself, and the graph refused
    the answer, failing the run (online Pendulum, pebble_uniform seed 1). The pair is dropped; the others
    are asked."""
    pool = make_navigation_pool(num_segments=6, horizon=5, seed=0)
    draw = pool[torch.tensor([0, 1, 2, 2, 3, 4])]  # segment 2 at positions 2 and 3
    twice = int(draw["segment_id"][2, 0])
    collector = PreferenceCollector(make_method("pebble_uniform", queries_per_round=15), RewardEnsemble(
        2, 2, num_members=2, num_cells=[8], seed=0), ScriptedTeacher("oracle"))
    # 15 uniform pairs of 6 positions: pairing positions 2 and 3 is all but sure (seed 0 draws it)
    stats = collector.round(draw, max_queries=15)
    edges = collector.graph.direct_edges()
    assert stats["queries"] < 15 and all(a != b for a, b, *_ in edges)  # the self-pairs dropped, not asked
    assert any(twice in (a, b) for a, b, *_ in edges)  # the segment itself is still asked about
