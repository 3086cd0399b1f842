"""SURF's parts: temporal crops, confident pseudo-labels of unlabelled pairs, and the trainer that uses them."""
from __future__ import annotations

import math

import pytest
import torch
from tensordict import TensorDict

from pref_torchrl.reward import ConfidentPairLabels, EnsembleTrainer, RewardEnsemble, TemporalCrop, UnlabelledSegments


def _segments(n: int, h: int, seed: int = 0, offset: int = 0) -> TensorDict:
    g = torch.Generator().manual_seed(seed)
    obs = torch.randn(n, h, 2, generator=g)
    return TensorDict({"observation": obs, "action": torch.zeros(n, h, 1),
                       "segment_id": (torch.arange(n) + offset)[:, None].expand(n, h),
                       ("next", "reward"): obs[..., :1]}, [n, h])


def test_crop_windows_have_surfs_lengths_and_lie_inside_the_segment():
    crop = TemporalCrop(window=5, crop_range=5)
    assert crop.lengths(50) == (35, 45)  # SURF's S - 2w - c .. S - 2w + c of an S-step segment
    m0, m1 = crop(4, 300, 50, torch.Generator().manual_seed(0))
    lengths = m0.sum(-1)
    assert torch.equal(lengths, m1.sum(-1))  # the two windows of a pair: one length
    assert set(lengths.unique().tolist()) == set(range(35, 46))
    # contiguous windows: one rise and one fall at most along the steps
    assert ((m0[..., 1:] - m0[..., :-1]).abs().sum(-1) <= 2).all()
    assert not torch.equal(m0.argmax(-1), m1.argmax(-1))  # independent starts
    with pytest.raises(ValueError, match="needs horizon > 2 \\* window \\+ crop_range"):
        crop.lengths(15)


def test_confident_pseudo_labels_and_their_loss_by_hand():
    labels = ConfidentPairLabels(threshold=0.95, ratio=2, weight=0.5)
    r0 = torch.tensor([[0.0, 0.0, 0.0, 1.0]])
    r1 = torch.tensor([[5.0, -4.0, 1.0, 1.0]])
    label, sure = labels.pseudo_labels(r0, r1)
    assert label.tolist() == [[1.0, 0.0, 1.0, 0.0]]
    assert sure.tolist() == [[True, True, False, False]]  # sigmoid(5) = 0.993, sigmoid(4) = 0.982, sigmoid(1) = 0.73
    # weight x mean over the batch (the unconfident count as zeros): 0.5 x (log(1 + e^-5) + log(1 + e^-4)) / 4
    expected = 0.5 * (math.log1p(math.exp(-5)) + math.log1p(math.exp(-4))) / 4
    assert labels.loss(r0, r1, label, sure).item() == pytest.approx(expected, rel=1e-5)
    for bad in ({"threshold": 0.5}, {"ratio": 0}, {"weight": 0.0}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            ConfidentPairLabels(**bad)


def test_masked_returns_are_the_masked_sums_of_every_members_step_rewards():
    segments = _segments(12, 8)
    ens = RewardEnsemble(2, 1, num_members=3, num_cells=[16], seed=0)
    trainer = EnsembleTrainer(ens, seed=0)
    rows, row_index = trainer._distinct_rows(ens.features_of(segments))
    segs = torch.randint(0, 12, (3, 10), generator=torch.Generator().manual_seed(1))
    masks = torch.rand(3, 10, 8, generator=torch.Generator().manual_seed(2))
    with torch.no_grad():
        got = trainer._member_returns(rows, row_index, segs, masks)
        steps = ens.member_rewards(segments)  # [K, N, H]
        want = torch.stack([(steps[k, segs[k]] * masks[k]).sum(-1) for k in range(3)])
        plain = trainer._member_returns(rows, row_index, segs)
    assert torch.allclose(got, want, atol=1e-5)
    assert torch.allclose(plain, torch.stack([steps[k, segs[k]].sum(-1) for k in range(3)]), atol=1e-5)


def test_the_trainer_learns_from_unlabelled_pairs_only_when_asked():
    labelled, unlabelled = _segments(10, 20, seed=0), _segments(60, 20, seed=1, offset=100)
    true = labelled.get(("next", "reward")).sum((-1, -2))
    i, j = torch.triu_indices(10, 10, 1)
    prefs = TensorDict({"seg_0": i, "seg_1": j, "label": (true[j] > true[i]).float()}, [i.numel()])

    def trained(**parts):
        ens = RewardEnsemble(2, 1, num_members=3, num_cells=[16], seed=0)
        trainer = EnsembleTrainer(ens, lr=1e-2, max_steps=30, seed=0, **parts)
        trainer.add_unlabelled(unlabelled)
        return ens, trainer, trainer.train(prefs, labelled)

    _, plain, plain_result = trained()
    assert not plain.wants_unlabelled and math.isnan(plain_result.confident_share)
    ens, surf, result = trained(semi_supervised=ConfidentPairLabels(threshold=0.9),
                                augmentation=TemporalCrop(window=2, crop_range=2))
    assert surf.wants_unlabelled and len(surf.unlabelled) == 60
    assert 0.0 < result.confident_share <= 1.0
    assert surf.rows_forwarded > plain.rows_forwarded  # the unlabelled pairs' steps were scored too
    # what it learnt from 45 labels ranks the 60 unlabelled segments (their reward is the same function)
    from pref_torchrl.metrics import spearman_rho
    with torch.no_grad():
        rho = spearman_rho(ens.segment_stats(unlabelled)[0], unlabelled.get(("next", "reward")).sum((-1, -2)))
    assert rho > 0.8


def test_unlabelled_segments_keep_distinct_ids_and_the_newest():
    store = UnlabelledSegments(capacity=5, keys=("observation", "action"))
    store.add(_segments(3, 4))
    store.add(_segments(4, 4, offset=2))  # ids 2..5: 2 is held already
    assert store.data.get("segment_id")[:, 0].tolist() == [1, 2, 3, 4, 5]
    assert "next" not in store.data.keys()  # only what the reward model reads
    twice = UnlabelledSegments(capacity=10, keys=("observation",))
    twice.add(torch.cat([_segments(3, 4, offset=7), _segments(3, 4, offset=7)], 0))  # a draw holding each twice
    assert twice.data.get("segment_id")[:, 0].tolist() == [7, 8, 9]


def test_a_crop_longer_than_the_segments_is_refused_before_any_update(tmp_path):
    from pref_torchrl.config import parse_config
    from pref_torchrl.trainers.pbrl import make_reward_model

    from conftest import train_cfg

    c = parse_config(train_cfg(tmp_path, method={"name": "surf"}, feedback={"segment_length": 15}))
    with pytest.raises(ValueError, match="leaves no step of 15-step segments"):
        make_reward_model(c, {"observation_dim": 4, "action_dim": 2, "num_actions": 2}, torch.device("cpu"))
