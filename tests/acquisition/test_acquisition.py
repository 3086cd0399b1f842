"""Acquisition: UCB/LCB rule (checkpoint 3), Active Dethroning (checkpoint 4), baselines, calibration."""
from __future__ import annotations

import math

import pytest
import torch

from pref_torchrl.acquisition import (
    CHALLENGER_WINS,
    DEFENDER_WINS,
    UNCERTAIN,
    ActiveDethroning,
    AdaptiveBeta,
    DefenderChallengerAcquisition,
    PairAcquisition,
    ProximityChallenger,
    QueryContext,
    RandomChallenger,
    TemperatureScaling,
    ThresholdFilter,
    UCBLCBFilter,
    win_probability,
)
from pref_torchrl.metrics import expected_calibration_error
from pref_torchrl.validation import dethroning_check, ucb_lcb_check


def _returns_with(mu, s, k=5):
    """Per-member returns [K, M] whose mean and sample std are exactly mu and s."""
    mu, s = torch.as_tensor(mu, dtype=torch.float64), torch.as_tensor(s, dtype=torch.float64)
    base = torch.randn(k, mu.numel(), generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    base = (base - base.mean(0)) / base.std(0)
    return (mu + s * base).float()


def test_ucb_lcb_thesis_rule_is_interval_disjointness():
    d = _returns_with([10.0], [1.0])[:, 0]
    mu = torch.tensor([3.0, 3.5, 10.0, 16.5, 17.0])
    c = _returns_with(mu, torch.ones(5))
    # beta=3: intervals [7, 13] vs [mu-3, mu+3]: decided iff |mu - 10| > 6
    assert UCBLCBFilter(beta=3.0).decide(d, c).tolist() == [DEFENDER_WINS, DEFENDER_WINS, UNCERTAIN,
                                                             CHALLENGER_WINS, CHALLENGER_WINS]
    assert UCBLCBFilter(beta=2.0).decide(d, c).tolist()[1] == DEFENDER_WINS
    assert UCBLCBFilter(beta=3.4).decide(d, c).tolist() == [DEFENDER_WINS, UNCERTAIN, UNCERTAIN, UNCERTAIN,
                                                             CHALLENGER_WINS]


def test_paired_rule_cancels_member_offsets():
    """Members that disagree by a constant offset agree on every comparison."""
    offset = torch.tensor([-5.0, -2.0, 0.0, 2.0, 5.0]).unsqueeze(1)
    d = (offset + 10.0)[:, 0]
    c = offset + torch.tensor([9.0, 11.0])  # true gaps of 1: tiny vs the offsets
    assert UCBLCBFilter(beta=3.0, rule="thesis").decide(d, c).tolist() == [UNCERTAIN, UNCERTAIN]
    assert UCBLCBFilter(beta=3.0, rule="paired").decide(d, c).tolist() == [DEFENDER_WINS, CHALLENGER_WINS]


def test_checkpoint3_ucb_lcb_auto_labels_are_correct():
    """Thesis checkpoint 3: 500 pairs with known truth, ensemble trained on a subset (100):
    auto-label precision > 95% on the 400 held-out pairs, with a non-zero number of them."""
    for seed in (0, 1):
        precision, n_auto = ucb_lcb_check(seed, beta=3.0, rule="thesis")
        assert n_auto >= 50, n_auto  # zero auto-labels would be a fail, not a pass
        assert precision > 0.95, (precision, n_auto)
        # narrower beta labels more pairs; the paired rule (offsets cancel) more still
        assert ucb_lcb_check(seed, beta=2.0)[1] > n_auto
        assert ucb_lcb_check(seed, rule="paired")[1] > n_auto


def test_win_probability_is_phi_of_mu_delta_over_s_delta():
    target = torch.linspace(0.005, 0.995, 100)
    z = torch.erfinv(2 * target - 1) * math.sqrt(2)  # Phi^-1
    defender = _returns_with([0.0], [1.0])[:, 0]
    cands = _returns_with(z * math.sqrt(2), torch.ones(100))  # s_Delta = sqrt(1 + 1)
    torch.testing.assert_close(win_probability(defender, cands), target, atol=1e-4, rtol=0)
    best = ActiveDethroning().select(defender, cands, generator=None)
    assert abs(target[best].item() - 0.5) < 0.01


def test_checkpoint4_dethroning_selects_coin_flips_library_check():
    p = dethroning_check(num_candidates=100, top=10)
    assert ((p - 0.5).abs() <= 0.1).all(), p


def test_acquisition_round_auto_labels_dethrones_and_queries():
    defender = _returns_with([10.0], [0.5])[:, 0]
    # vs 10: 0 loses, 10.5 uncertain, 30 dethrones; vs 30: 29.8 uncertain, 45 dethrones
    cands = _returns_with(torch.tensor([0.0, 10.5, 30.0, 29.8, 45.0]), torch.tensor([0.5, 0.5, 0.5, 4.0, 0.5]))
    acq = DefenderChallengerAcquisition(UCBLCBFilter(beta=3.0), ActiveDethroning(), epsilon=0.0)
    sel = acq.select(QueryContext(torch.tensor([1, 2, 3, 4, 5]), cands, defender_id=100, defender_returns=defender))
    got = list(zip(sel.auto["seg_0"].tolist(), sel.auto["seg_1"].tolist(), sel.auto["label"].tolist(), strict=True))
    assert got == [(100, 1, 0.0), (100, 3, 1.0), (3, 5, 1.0)]
    assert sel.defender == 5 and sel.info["dethroned"] == 2 and sel.info["n_uncertain"] == 2
    # the uncertain candidates (ids 2 and 4) meet the final defender; 29.8 is the closer call
    assert sel.queries["seg_0"].tolist() == [5] and sel.queries["seg_1"].tolist() == [4]
    no_auto = acq.select(QueryContext(torch.tensor([1, 2, 3, 4, 5]), cands, defender_id=100, defender_returns=defender,
                                      allow_auto=False))
    assert no_auto.auto.batch_size[0] == 0 and no_auto.queries.batch_size[0] == 1
    assert no_auto.queries["seg_1"].tolist() == [2]  # 10.5 vs 10: the coin flip


def test_epsilon_bypass_rate_and_initial_defender():
    defender = _returns_with([0.0], [0.1])[:, 0]
    cands = _returns_with(torch.tensor([50.0, -50.0, 0.1]), torch.full((3,), 0.1))
    acq = DefenderChallengerAcquisition(UCBLCBFilter(), ActiveDethroning(), epsilon=0.1, seed=0)
    ctx = QueryContext(torch.tensor([1, 2, 3]), cands, defender_id=9, defender_returns=defender)
    bypass = sum(acq.select(ctx).info["bypass"] for _ in range(2000))
    assert 150 < bypass < 250
    first = DefenderChallengerAcquisition(None, RandomChallenger(), epsilon=0.0, seed=1).select(
        QueryContext(torch.tensor([7, 8, 9]), cands))
    assert first.info["initial_defender"] in (7, 8, 9)
    assert first.queries["seg_0"].tolist() == [first.info["initial_defender"]]
    assert first.queries["seg_1"].item() != first.info["initial_defender"]
    with pytest.raises(ValueError, match="epsilon"):
        DefenderChallengerAcquisition(epsilon=1.5)


def test_random_and_proximity_challengers():
    gen = torch.Generator().manual_seed(0)
    picks = torch.tensor([RandomChallenger().select(None, torch.zeros(2, 4), gen) for _ in range(400)])
    assert set(picks.tolist()) == {0, 1, 2, 3}
    feats = torch.tensor([[0.0, 1.0], [1.0, 0.1], [1.0, 1.0]])
    assert ProximityChallenger().select(None, torch.zeros(2, 3), None, candidate_features=feats,
                                        defender_features=torch.tensor([1.0, 0.0])) == 1
    with pytest.raises(ValueError, match="features"):
        ProximityChallenger().select(None, torch.zeros(2, 3), None)


def test_threshold_filter_ignores_uncertainty():
    d = _returns_with([0.0], [10.0])[:, 0]
    c = _returns_with(torch.tensor([2.0]), torch.tensor([10.0]))
    assert ThresholdFilter(gamma=1.0).decide(d, c).tolist() == [CHALLENGER_WINS]
    assert UCBLCBFilter(beta=3.0).decide(d, c).tolist() == [UNCERTAIN]


def test_pebble_pair_selection_ranks_by_score():
    g = torch.Generator().manual_seed(0)
    returns = torch.randn(3, 30, generator=g) * torch.linspace(0.1, 5, 30)
    for mode in ("disagreement", "entropy"):
        acq = PairAcquisition(mode, num_queries=5, oversample=10, uniform_first=False, seed=0)
        sel = acq.select(QueryContext(torch.arange(100, 130), returns))
        q0, q1 = sel.queries["seg_0"] - 100, sel.queries["seg_1"] - 100
        chosen = PairAcquisition.scores(mode, returns[:, q0], returns[:, q1])
        ref = PairAcquisition("uniform", num_queries=5, oversample=10, seed=0)
        pool = ref._random_pairs(30, 50)
        all_scores = PairAcquisition.scores(mode, returns[:, pool[0]], returns[:, pool[1]])
        assert chosen.min() >= torch.quantile(all_scores, 0.8) - 1e-6  # top 5 of 50
        assert (q0 != q1).all()
    first = PairAcquisition("entropy", num_queries=3, seed=0).select(QueryContext(torch.arange(10), returns[:, :10]))
    assert first.info["mode"] == "uniform"  # B-Pref: the first batch is uniform
    with pytest.raises(ValueError, match="mode"):
        PairAcquisition("kcenter")
    with pytest.raises(ValueError, match="candidate_returns"):
        PairAcquisition("disagreement", uniform_first=False).select(QueryContext(torch.arange(10), None))


def test_entropy_score_matches_bpref_definition():
    r0, r1 = torch.tensor([[0.0], [1.0]]), torch.tensor([[0.0], [0.0]])
    p = torch.sigmoid(torch.tensor([0.0, -1.0]))
    h = -(p * p.log() + (1 - p) * (1 - p).log())
    torch.testing.assert_close(PairAcquisition.scores("entropy", r0, r1), h.mean().reshape(1))


def test_temperature_scaling_fixes_overconfidence():
    g = torch.Generator().manual_seed(1)
    delta = torch.randn(3000, generator=g) * 2
    mu = delta + torch.randn(3000, generator=g)
    s = torch.full((3000,), 0.3)
    y = (delta > 0).float()
    ts = TemperatureScaling()
    before = expected_calibration_error(ts.probability(mu, s), y)
    t = ts.fit(mu, s, y)
    after = expected_calibration_error(ts.probability(mu, s), y)
    assert t > 1.5 and after < before / 2, (t, before, after)
    with pytest.raises(ValueError, match="s_delta"):
        ts.fit(mu, torch.zeros(3000), y)


def test_adaptive_beta_anneals_monotonically():
    sched = AdaptiveBeta(start=4.0, end=2.0, ece_high=0.2, ece_low=0.0)
    betas = [sched.update(e) for e in (0.3, 0.2, 0.1, 0.15, 0.0, 0.3)]
    assert betas == [4.0, 4.0, 3.0, 3.0, 2.0, 2.0]
    with pytest.raises(ValueError, match="start"):
        AdaptiveBeta(start=1.0, end=2.0)


@pytest.mark.parametrize("kwargs,key", [({"beta": 0.0}, "beta"), ({"beta": -1.0}, "beta"),
                                        ({"rule": "bayes"}, "rule"), ({"std_scale": 0.0}, "std_scale")])
def test_ucb_lcb_bad_input(kwargs, key):
    with pytest.raises(ValueError, match=key):
        UCBLCBFilter(**kwargs)


def test_ucb_lcb_rejects_nan_returns():
    with pytest.raises(ValueError, match="NaN"):
        UCBLCBFilter().decide(torch.tensor([float("nan"), 0.0]), torch.zeros(2, 3))
    with pytest.raises(ValueError, match="K=2"):
        UCBLCBFilter().decide(torch.zeros(1), torch.zeros(1, 3))


def test_disagreement_over_open_pairs_never_asks_what_the_closure_already_orders():
    from pref_torchrl.graph import PreferenceGraph

    # 0 > 1 > 2 > 3 answered: the closure orders all six pairs of {0, 1, 2, 3}; 4 is tied with 5
    graph = PreferenceGraph()
    for w, loser in ((0, 1), (1, 2), (2, 3)):
        graph.add_edge(w, loser)
    graph.add_equal(4, 5)
    ids = torch.arange(8)
    # the members disagree about segments 0-3 only: the pairs among them, which the closure orders,
    # are the ones PEBBLE disagreement ranks first
    returns = torch.zeros(5, 8)
    returns[:, :4] = 2 * torch.randn(5, 4, generator=torch.Generator().manual_seed(0))
    ordered = {frozenset(p) for p in ((0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3), (4, 5))}
    plain = PairAcquisition("disagreement", num_queries=5, oversample=10, uniform_first=False, seed=0)
    asked = plain.select(QueryContext(ids, returns, graph=graph)).queries
    pairs = {frozenset((int(a), int(b))) for a, b in zip(asked["seg_0"], asked["seg_1"], strict=True)}
    assert pairs & ordered  # PEBBLE's free pairs: asks again what the closure already answers
    for seed in range(5):
        acq = PairAcquisition("disagreement", num_queries=5, oversample=10, uniform_first=False,
                              skip_compared=True, seed=seed)
        asked = acq.select(QueryContext(ids, returns, graph=graph)).queries
        pairs = [frozenset((int(a), int(b))) for a, b in zip(asked["seg_0"], asked["seg_1"], strict=True)]
        assert len(pairs) == 5 == len(set(pairs)) and not set(pairs) & ordered
    # every pair answered: nothing open is left, and the round asks nothing rather than repeat a question
    full = PreferenceGraph()
    for w, loser in ((0, 1), (1, 2)):
        full.add_edge(w, loser)
    acq = PairAcquisition("uniform", num_queries=2, skip_compared=True, seed=0)
    assert acq.select(QueryContext(torch.arange(3), None, graph=full)).queries.batch_size == torch.Size([0])


def test_distinct_segments_keeps_the_best_pairs_that_share_no_segment():
    # member returns disagree most about segment 0: plain disagreement asks about it in most pairs
    returns = torch.zeros(5, 12)
    returns[:, 0] = torch.tensor([-6.0, -3.0, 0.0, 3.0, 6.0])
    returns[:, 1:6] = torch.randn(5, 5, generator=torch.Generator().manual_seed(1))
    plain = PairAcquisition("disagreement", num_queries=4, oversample=10, uniform_first=False, seed=0)
    asked = plain.select(QueryContext(torch.arange(12), returns)).queries
    assert (torch.cat([asked["seg_0"], asked["seg_1"]]) == 0).sum() >= 2
    for seed in range(5):
        acq = PairAcquisition("disagreement", num_queries=4, oversample=10, uniform_first=False,
                              distinct_segments=True, seed=seed)
        asked = acq.select(QueryContext(torch.arange(12), returns)).queries
        segs = torch.cat([asked["seg_0"], asked["seg_1"]]).tolist()
        assert len(segs) == 8 == len(set(segs))  # 4 pairs, no segment twice
        # the same seed draws the same 40 pairs: the first kept is plain disagreement's best
        same = PairAcquisition("disagreement", num_queries=4, oversample=10, uniform_first=False, seed=seed)
        best = same.select(QueryContext(torch.arange(12), returns)).queries
        # (as unordered pairs: the score is symmetric, so (a, b) and (b, a) drawn both tie)
        assert {int(asked["seg_0"][0]), int(asked["seg_1"][0])} == {int(best["seg_0"][0]), int(best["seg_1"][0])}


def test_bald_is_what_the_members_disagree_about_not_what_each_finds_a_coin_toss():
    # pair 0: every member says 0.5 (a coin toss, nothing to learn about the reward); pair 1: the
    # members are sure and disagree (half say 0.98, half 0.02); pair 2: they agree and are sure
    r0 = torch.zeros(4, 3)
    r1 = torch.tensor([[0.0, 4.0, 4.0], [0.0, 4.0, 4.0], [0.0, -4.0, 4.0], [0.0, -4.0, 4.0]])
    bald = PairAcquisition.scores("bald", r0, r1)
    entropy = PairAcquisition.scores("entropy", r0, r1)
    assert bald[0] == pytest.approx(0.0, abs=1e-6) and entropy[0] == pytest.approx(math.log(2), abs=1e-6)
    p = torch.sigmoid(torch.tensor(4.0)).item()
    h = -(p * math.log(p) + (1 - p) * math.log(1 - p))
    assert bald[1].item() == pytest.approx(math.log(2) - h, abs=1e-5)  # H(0.5) - H(0.98)
    assert bald[2].item() == pytest.approx(0.0, abs=1e-6)
    assert int(torch.argmax(bald)) == 1 and int(torch.argmax(entropy)) == 0


def test_epig_scores_what_an_answer_tells_about_the_targets():
    # members 0-1 think segment A (returns 4) beats B; members 2-3 the reverse. A candidate pair
    # whose answer splits the members the same way as the target pair predicts it fully; one the
    # members agree on, or that splits them otherwise (independent of the target), tells nothing
    k_split = torch.tensor([4.0, 4.0, -4.0, -4.0])
    other = torch.tensor([4.0, -4.0, 4.0, -4.0])
    r0 = torch.zeros(4, 3)
    r1 = torch.stack([k_split, torch.full((4,), 4.0), other], dim=1)
    target_0, target_1 = torch.zeros(4, 1), k_split[:, None]
    epig = PairAcquisition.scores("epig", r0, r1, target_0, target_1)
    bald_target = PairAcquisition.scores("bald", target_0, target_1)[0]
    # by hand: members give P = q or 1 - q; the answers are independent given the member, so
    # p(y = y_t) = q^2 + (1 - q)^2 and I = sum_{a,b} p(a, b) log(p(a, b) / (1/2 * 1/2))
    q = torch.sigmoid(torch.tensor(4.0)).item()
    same, diff = (q * q + (1 - q) ** 2) / 2, q * (1 - q)
    expected = 2 * same * math.log(same / 0.25) + 2 * diff * math.log(diff / 0.25)
    assert epig[0].item() == pytest.approx(expected, rel=1e-4)
    assert epig[0] <= bald_target + 1e-6  # what y tells about y_t is at most what it tells about the reward
    assert epig[1].item() == pytest.approx(0.0, abs=1e-5) and epig[2].item() == pytest.approx(0.0, abs=1e-4)
    with pytest.raises(ValueError, match="epig"):
        PairAcquisition.scores("epig", r0, r1)


def test_epig_mode_asks_the_pair_that_predicts_the_pool():
    # 12 candidates; the members rank segments 1-11 alike and disagree only about where segment 0
    # falls: a pair without segment 0 has a known answer (it tells nothing), a pair with it predicts
    # the target pairs that name 0. The round's pairs share no segment (distinct_segments).
    g = torch.Generator().manual_seed(0)
    returns = torch.randn(1, 12, generator=g).repeat(5, 1)
    returns[:, 0] += torch.tensor([-6.0, -3.0, 0.0, 3.0, 6.0])
    acq = PairAcquisition("epig", num_queries=3, oversample=20, uniform_first=False, distinct_segments=True, seed=0)
    sel = acq.select(QueryContext(torch.arange(12), returns))
    segs = torch.cat([sel.queries["seg_0"], sel.queries["seg_1"]]).tolist()
    assert 0 in segs and len(segs) == len(set(segs)) == 6
    with pytest.raises(ValueError, match="num_targets"):
        PairAcquisition("epig", num_targets=0)
