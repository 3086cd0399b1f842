"""Bradley-Terry loss and EnsembleTrainer: unique-segment batching, exact step counts, early stop, checkpoint 1."""
from __future__ import annotations

import math

import pytest
import torch
from tensordict import TensorDict

from pref_torchrl.reward import EnsembleTrainer, RewardEnsemble, bradley_terry_loss, check_preferences
from pref_torchrl.validation import calibration_check

from conftest import make_segments


def _prefs(seg_0, seg_1, label, weight=None):
    d = {"seg_0": torch.as_tensor(seg_0), "seg_1": torch.as_tensor(seg_1), "label": torch.as_tensor(label).float()}
    if weight is not None:
        d["weight"] = torch.as_tensor(weight).float()
    return TensorDict(d, batch_size=[len(seg_0)])


def test_bt_loss_matches_formula_and_soft_labels():
    r0 = torch.tensor([[1.0, 0.0, 2.0], [0.5, 0.5, -1.0]])
    r1 = torch.tensor([[0.0, 3.0, 2.0], [1.5, 0.5, 1.0]])
    y = torch.tensor([0.0, 1.0, 0.5])
    w = torch.tensor([1.0, 2.0, 1.0])
    p1 = torch.sigmoid(r1 - r0)
    ce = -(y * p1.log() + (1 - y) * (1 - p1).log())
    expected = ((ce * w).sum(-1) / w.sum()).sum()
    torch.testing.assert_close(bradley_terry_loss(r0, r1, y, w), expected)
    # the "equal" label is minimised at R(seg_0) == R(seg_1)
    x = torch.tensor([0.3], requires_grad=True)
    bradley_terry_loss(torch.zeros(1), x, torch.tensor([0.5])).backward()
    assert x.grad.item() > 0
    x.grad = None
    bradley_terry_loss(torch.zeros(1), x, torch.tensor([1.0])).backward()
    assert x.grad.item() < 0  # seg_1 preferred: descending the loss raises R(seg_1)


def test_unique_segment_batching_equals_naive_per_member_loss_and_grads():
    segs = make_segments(8, horizon=4)
    # segment 7 repeats segment 6's last three steps (windows cut from one episode share steps),
    # so distinct rows are fewer than 8 x 4
    for key in ("observation", "action"):
        segs[key][7, :3] = segs[key][6, 1:]
    ens = RewardEnsemble(3, 2, num_members=3, num_cells=[16], seed=0)
    trainer = EnsembleTrainer(ens, seed=0)
    feats = ens.features(segs["observation"], segs["action"])
    rows, row_index = trainer._distinct_rows(feats)
    assert rows.shape[0] == 8 * 4 - 3
    torch.testing.assert_close(rows[row_index], feats)
    segs_idx = torch.tensor([[0, 1, 1, 2, 3, 3], [4, 4, 4, 5, 6, 7], [7, 0, 2, 2, 2, 1]])  # [K, 2b], repeats
    fast = trainer._member_returns(rows, row_index, segs_idx)
    fast.sum().backward()
    g_fast = [p.grad.clone() for p in ens.member_parameters()]
    ens.zero_grad()
    for p in ens.member_parameters():
        p.grad = None
    full = ens.member_rewards_from_features(feats).sum(-1)  # [K, N]: every member sees every segment
    naive = torch.stack([full[k, segs_idx[k]] for k in range(3)])
    torch.testing.assert_close(fast, naive)
    naive.sum().backward()
    for a, p in zip(g_fast, ens.member_parameters(), strict=True):
        torch.testing.assert_close(a, p.grad)
    # each member forwards the distinct rows of its own segments: member 1 has 6 and 7, 3 rows shared
    assert trainer.rows_forwarded == 16 + 13 + 16


def test_an_update_takes_exactly_max_steps_whatever_the_labels():
    """The fixed rule: an easy, already-fitted label set trains as long as a hard one."""
    segs = make_segments(30, horizon=5, seed=0)
    true = segs["next", "reward"].sum((-1, -2))
    i, j = torch.randint(0, 30, (2, 200), generator=torch.Generator().manual_seed(0))
    keep = i != j
    prefs = _prefs(i[keep], j[keep], (true[j[keep]] > true[i[keep]]).float())
    ens = RewardEnsemble(3, 2, num_members=3, num_cells=[32], seed=0)
    trainer = EnsembleTrainer(ens, lr=1e-2, max_steps=100, batch_size=64, seed=0)
    first = trainer.train(prefs, segs)
    again = trainer.train(prefs, segs)  # now fitted: PEBBLE's rule would stop after one epoch
    assert (first.steps, again.steps, first.stopped_early, again.stopped_early) == (100, 100, False, False)
    assert again.accuracy > 0.9 and trainer.total_steps == 200


def test_members_see_their_own_shuffles():
    ens = RewardEnsemble(3, 2, num_members=4, num_cells=[8], seed=0)
    t = EnsembleTrainer(ens, seed=0)
    order = t._epoch_order(50)
    assert all(sorted(o.tolist()) == list(range(50)) for o in order)
    assert not torch.equal(order[0], order[1])
    boot = EnsembleTrainer(ens, seed=0, bootstrap=True)._epoch_order(50)
    assert any(len(set(o.tolist())) < 50 for o in boot)  # drawn with replacement


def _ranked_problem(n=30, pairs=300, seed=0):
    segs = make_segments(n, horizon=5, seed=seed)
    true = segs["next", "reward"].sum((-1, -2))
    g = torch.Generator().manual_seed(seed)
    i, j = torch.randint(0, n, (2, pairs), generator=g)
    keep = i != j
    i, j = i[keep], j[keep]
    return segs, _prefs(i, j, (true[j] > true[i]).float()), true


def test_early_stop_on_train_accuracy_and_max_steps_cap():
    segs, prefs, _ = _ranked_problem()
    ens = RewardEnsemble(3, 2, num_members=3, num_cells=[64], seed=0)
    result = EnsembleTrainer(ens, lr=3e-3, max_steps=2000, target_accuracy=0.97, seed=0).train(prefs, segs)
    assert result.stopped_early and result.accuracy > 0.97 and result.steps < 2000
    ens2 = RewardEnsemble(3, 2, num_members=3, num_cells=[64], seed=0)
    capped = EnsembleTrainer(ens2, lr=3e-3, max_steps=7, target_accuracy=0.97, seed=0).train(prefs, segs)
    assert capped.steps == 7 and not capped.stopped_early
    with torch.no_grad():
        r = ens.segment_returns(segs)
    acc = ((r[:, prefs["seg_1"]] > r[:, prefs["seg_0"]]).float() == prefs["label"]).float().mean(1)
    assert (acc > 0.9).all()  # every member learned, not just the mean


def test_weights_change_what_is_learned():
    """Two contradictory labels on one pair: the heavier one wins."""
    segs = make_segments(2, horizon=3)
    ens = RewardEnsemble(3, 2, num_members=2, num_cells=[16], seed=0)
    prefs = _prefs([0, 0], [1, 1], [1.0, 0.0], weight=[5.0, 1.0])
    EnsembleTrainer(ens, lr=1e-2, max_steps=200, target_accuracy=None).train(prefs, segs)
    with torch.no_grad():
        r = ens.segment_returns(segs)
    p1 = torch.sigmoid(r[:, 1] - r[:, 0])
    torch.testing.assert_close(p1, torch.full_like(p1, 5 / 6), atol=0.03, rtol=0)


def test_trainer_bad_input():
    segs = make_segments(4)
    ens = RewardEnsemble(3, 2, num_members=2, num_cells=[8], seed=0)
    t = EnsembleTrainer(ens)
    for bad in (1.3, -0.2, float("nan")):  # a label is a probability (soft labels from ratings are fine)
        with pytest.raises(ValueError, match=r"label must be in \[0, 1\]"):
            t.train(_prefs([0], [1], [bad]), segs)
    with pytest.raises(ValueError, match="empty"):
        t.train(_prefs([], [], []), segs)
    with pytest.raises(KeyError, match="42"):
        t.train(_prefs([0], [42], [1.0]), segs)
    with pytest.raises(ValueError, match="itself"):
        t.train(_prefs([2], [2], [1.0]), segs)
    with pytest.raises(ValueError, match="weight"):
        t.train(_prefs([0], [1], [1.0], weight=[-1.0]), segs)
    with pytest.raises(KeyError, match="label"):
        check_preferences(TensorDict({"seg_0": torch.tensor([0]), "seg_1": torch.tensor([1])}, [1]))
    bad = segs.clone()
    bad["observation"][0, 0, 0] = float("nan")
    with pytest.raises(ValueError, match="NaN"):
        t.train(_prefs([0], [1], [1.0]), bad)
    for kwargs, key in [({"lr": 0}, "lr"), ({"batch_size": 0}, "batch_size"), ({"max_steps": 0}, "max_steps"),
                        ({"target_accuracy": 1.5}, "target_accuracy")]:
        with pytest.raises(ValueError, match=key):
            EnsembleTrainer(ens, **kwargs)


def test_diverged_ensemble_stops_with_a_clear_message():
    segs, prefs, _ = _ranked_problem(n=6, pairs=20)
    ens = RewardEnsemble(3, 2, num_members=2, num_cells=[8], seed=0)
    with torch.no_grad():
        next(iter(ens.member_parameters())).fill_(float("nan"))
    with pytest.raises(ValueError, match="diverged"):
        EnsembleTrainer(ens).train(prefs, segs)


def test_checkpoint1_uncertainty_tracks_prediction_error():
    """Thesis checkpoint 1: 1000 synthetic pairs, 80/20 split; Pearson(uncertainty, error) > 0.5.

    Uncertainty of a held-out comparison is P(win)(1 - P(win)) (eq. 3.12-3.15, the quantity
    the acquisition acts on); the error is |mean_k P_k(seg_1 > seg_0) - y|. The per-segment
    version anti-correlates here (tanh saturation; see docs/checkpoints.md) and is reported, not asserted.
    """
    results = [calibration_check(seed) for seed in (0, 1)]
    assert all(r["pair_r"] > 0.5 for r in results), results
    assert all(math.isfinite(r["segment_r"]) for r in results)


def test_a_saturated_ensemble_is_named_with_its_learning_rate(caplog):
    """Trust probe case 11 (docs/reliability.md): reward_model.lr=1e3 gave a constant held-out rho and no word."""
    import logging

    segs = make_segments(30, horizon=5, obs_dim=3, act_dim=2, seed=1)
    true = segs.get(("next", "reward")).sum((1, 2))
    i, j = torch.randint(0, 30, (2, 200), generator=torch.Generator().manual_seed(0))
    keep = i != j
    prefs = _prefs(i[keep], j[keep], (true[j[keep]] > true[i[keep]]).float())
    results = {}
    for lr in (1e-2, 1e3):
        ens = RewardEnsemble(3, 2, num_members=3, num_cells=[32, 32], seed=0)
        caplog.clear()
        with caplog.at_level(logging.WARNING, logger="pref_torchrl.reward.trainer"):
            trainer = EnsembleTrainer(ens, lr=lr, max_steps=40, seed=0)
            results[lr] = [trainer.train(prefs, segs) for _ in range(2)]
        warnings = [r.getMessage() for r in caplog.records if "saturated" in r.getMessage()]
        if lr == 1e3:
            assert len(warnings) == 1 and "learning rate 1000 is likely too large (reward_model.lr" in warnings[0]
            assert trainer.saturated_updates == 2  # counted every time, said once
        else:
            assert warnings == [] and trainer.saturated_updates == 0
    assert all(r.saturation > 0.9 for r in results[1e3]) and all(r.saturation < 0.1 for r in results[1e-2])
