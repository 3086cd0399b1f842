"""Methods composed from parts: conf/method/*.yaml build the same methods as the old name switch,
a user's own acquisition rule plugs in by its import path, and bad parts are named."""
from __future__ import annotations

import hashlib
import json
import random
import sys
import textwrap
from pathlib import Path

import pytest
import torch
import yaml
from hydra import compose, initialize_config_dir

from pref_torchrl.acquisition import (
    Acquisition,
    ActiveDethroning,
    ClosureGainPairs,
    DefenderChallengerAcquisition,
    InformedPairs,
    PairAcquisition,
    ProximityChallenger,
    RandomChallenger,
    RankedInsertion,
    SpreadPseudoLabels,
    ThresholdFilter,
    UCBLCBFilter,
)
from pref_torchrl.collectors import PreferenceCollector
from pref_torchrl.config import (
    METHODS,
    Method,
    build_method,
    check_benchmark_config,
    make_method,
    method_config,
    method_config_dir,
    parse_config,
)
from pref_torchrl.config.methods import BOUNDS
from pref_torchrl.graph import SourceWeights, make_defender
from pref_torchrl.metrics.ground_truth import GroundTruthEvaluator
from pref_torchrl.pools import make_navigation_pool, true_returns
from pref_torchrl.reward import ConfidentPairLabels, SelfFutureConsistency, TemporalCrop
from pref_torchrl.teachers import ScriptedTeacher

CONF = Path(__file__).parents[2] / "conf"
HYPER = ("beta", "epsilon", "reset_every", "gamma", "queries_per_round", "oversample")


def _reference(name, *, beta=3.0, epsilon=0.1, reset_every=50, reset_top_k=3, gamma=1.0, queries_per_round=1,
               oversample=10, seed=0) -> Method:
    """The name switch methods were built by before they were composed from YAML (kept as the reference)."""
    if name == "ranked_insertion":
        acq = RankedInsertion(UCBLCBFilter(beta=beta), candidate_rule="disagreement", epsilon=epsilon,
                              pivot="model", max_queries_per_target=3, seed=seed)
        return Method(name, acq, None, include_transitive=True)
    if name == "lire_insertion":
        return Method(name, RankedInsertion(None, candidate_rule="random", epsilon=0.0, seed=seed), None, True)
    if name == "closure_gain":
        return Method(name, ClosureGainPairs(None, seed=seed), None, include_transitive=True)
    if name in ("disagreement_closure", "disagreement_diverse"):
        acq = PairAcquisition("disagreement", num_queries=queries_per_round, oversample=oversample,
                              skip_compared=True, distinct_segments=name == "disagreement_diverse", seed=seed)
        return Method(name, acq, None, include_transitive=True)
    if name == "insertion_disagreement":
        acq = RankedInsertion(UCBLCBFilter(beta=beta), candidate_rule="disagreement", epsilon=epsilon,
                              pivot="disagreement", max_queries_per_target=3, seed=seed)
        return Method(name, acq, None, include_transitive=True)
    if name in ("bald_pairs", "epig_pairs"):
        extra = {"num_targets": 200, "distinct_segments": True} if name == "epig_pairs" else {}
        acq = PairAcquisition(name.removesuffix("_pairs"), num_queries=queries_per_round, oversample=oversample,
                              seed=seed, **extra)
        return Method(name, acq, None, include_transitive=False)
    if name in ("surf", "reed", "reed_surf", "informed_oracle"):  # PEBBLE disagreement's queries, other models
        acq = (InformedPairs(num_queries=queries_per_round, oversample=oversample, seed=seed)
               if name == "informed_oracle" else
               PairAcquisition("disagreement", num_queries=queries_per_round, oversample=oversample, seed=seed))
        surf = name in ("surf", "reed_surf")
        return Method(name, acq, None, include_transitive=False,
                      semi_supervised=ConfidentPairLabels(threshold=0.95, ratio=1, weight=1.0) if surf else None,
                      augmentation=TemporalCrop(window=5, crop_range=5) if surf else None,
                      representation=SelfFutureConsistency(optimizer="adam", seed=seed) if name.startswith("reed")
                      else None)
    if name in ("spread_pseudo_labels", "spread_surf", "reed_spread"):
        base = PairAcquisition("disagreement", num_queries=queries_per_round, oversample=oversample, seed=seed)
        acq = SpreadPseudoLabels(base, UCBLCBFilter(beta=beta), pairs_per_round=200, max_per_segment=3, seed=seed)
        surf = name == "spread_surf"
        return Method(name, acq, None, include_transitive=False, label_weights=SourceWeights(auto=0.5),
                      semi_supervised=ConfidentPairLabels() if surf else None,
                      augmentation=TemporalCrop() if surf else None,
                      representation=SelfFutureConsistency(optimizer="adam", seed=seed) if name == "reed_spread"
                      else None)
    if name.startswith("pebble_"):
        acq = PairAcquisition(name.removeprefix("pebble_"), num_queries=queries_per_round, oversample=oversample,
                              seed=seed)
        return Method(name, acq, None, include_transitive=False)

    def root():
        return make_defender("root", reset_every=reset_every, reset_top_k=reset_top_k, seed=seed)

    ucb = UCBLCBFilter(beta=beta, rule="paired" if name == "hybrid_paired" else "thesis")
    selector = ActiveDethroning(rule="paired" if name == "hybrid_paired" else "thesis")
    if name == "hybrid_sequential":  # the hybrid with SeqRank's sequential defender (reset kept)
        acq = DefenderChallengerAcquisition(ucb, selector, epsilon=epsilon, seed=seed)
        defender = make_defender("sequential", reset_every=reset_every, reset_top_k=reset_top_k, seed=seed)
        return Method(name, acq, defender, include_transitive=True)
    if name in ("hybrid", "hybrid_paired", "no_transitivity", "hybrid_balanced"):
        acq = DefenderChallengerAcquisition(ucb, selector, epsilon=epsilon, seed=seed)
        weights = SourceWeights(auto=0.5, human_share=0.5) if name == "hybrid_balanced" else None
        return Method(name, acq, root(), include_transitive=name != "no_transitivity", label_weights=weights)
    if name == "no_ucb_lcb":
        return Method(name, DefenderChallengerAcquisition(None, selector, epsilon=epsilon, seed=seed), root(), True)
    if name == "no_dethroning":
        return Method(name, DefenderChallengerAcquisition(ucb, RandomChallenger(), epsilon=0.0, seed=seed), root(),
                      True)
    if name == "threshold":
        acq = DefenderChallengerAcquisition(ThresholdFilter(gamma), RandomChallenger(), epsilon=0.0, seed=seed)
        return Method(name, acq, root(), True)
    if name == "proximity":
        return Method(name, DefenderChallengerAcquisition(None, ProximityChallenger(), epsilon=0.0, seed=seed),
                      root(), True)
    kind = "root" if name == "seqrank_root" else "sequential"
    acq = DefenderChallengerAcquisition(None, RandomChallenger(), epsilon=0.0, seed=seed)
    return Method(name, acq, make_defender(kind, seed=seed), True)


def _state(obj):
    """Everything a part is: its class and attributes, random generators by their state."""
    if isinstance(obj, torch.Generator):
        return ("Generator", obj.get_state().tolist())
    if isinstance(obj, random.Random):
        return ("Random", repr(obj.getstate()))
    if isinstance(obj, torch.Tensor):
        return ("Tensor", obj.tolist())
    if isinstance(obj, (list, tuple)):
        return [_state(v) for v in obj]
    if isinstance(obj, dict):
        return {k: _state(v) for k, v in obj.items()}
    if hasattr(obj, "__dict__"):
        return (type(obj).__qualname__, {k: _state(v) for k, v in vars(obj).items()})
    return obj


def _yaml_values(name):
    y = yaml.safe_load((CONF / "method" / f"{name}.yaml").read_text())
    return {k: y[k] for k in HYPER}


OVERRIDES = {"beta": 1.5, "epsilon": 0.3, "reset_every": 4, "gamma": 0.5, "queries_per_round": 3, "oversample": 4}


@pytest.mark.parametrize("name", METHODS)
def test_composed_method_is_the_old_one_part_for_part(name):
    """The YAML's parts are the classes and settings the old switch built, with the YAML's values
    (what the trainer and the benchmark passed it), for the defaults and for overridden values."""
    for over in ({}, OVERRIDES):
        ref = _reference(name, **{**_yaml_values(name), **over}, seed=5)
        got = make_method(name, **over, seed=5)
        assert (got.name, got.include_transitive) == (ref.name, ref.include_transitive)
        assert _state(got.acquisition) == _state(ref.acquisition), (name, over)
        assert _state(got.defender) == _state(ref.defender), (name, over)
        assert _state(got.label_weights) == _state(ref.label_weights), (name, over)
        for part in ("semi_supervised", "augmentation", "representation"):
            assert _state(getattr(got, part)) == _state(getattr(ref, part)), (name, part, over)
        assert isinstance(got.acquisition, Acquisition)


class _MemberReturns:
    """A stand-in ensemble: true returns plus member offsets that grow with the return, so the
    filters decide some pairs and leave others uncertain."""

    num_members = 3

    def segment_returns(self, segments):
        ret = true_returns(segments)
        return ret[None] * (1 + 0.05 * torch.arange(3.0)[:, None]) + 0.3 * torch.arange(3.0)[:, None]


def _choices(method, rounds=8):
    pool = make_navigation_pool(num_segments=60, horizon=4, seed=2)
    collector = PreferenceCollector(method, _MemberReturns(), ScriptedTeacher("oracle", seed=0), min_labels_for_auto=2)
    collector.ensemble_updates = 1  # as if trained: pseudo-labels allowed once 2 labels exist
    gen = torch.Generator().manual_seed(0)
    for _ in range(rounds):
        collector.round(pool[torch.randperm(60, generator=gen)[:12]], max_queries=3)
    edges = collector.graph.training_edges(include_transitive=True)
    return [edges[k].tolist() for k in ("seg_0", "seg_1", "label", "source")], collector.counts()


#: (human, auto, transitive labels, sha256 of the training edges) of :func:`_choices` for each method,
#: recorded with the name switch and the collector's per-family select calls they replace
#: (the stand-in ensemble is plain arithmetic on the true returns: no training, no platform drift)
RECORDED = {
    'hybrid': (7, 29, 9, '71b66bbe840dae25'),
    'hybrid_paired': (3, 36, 5, '2ce10018d26d55e0'),
    'seqrank_root': (8, 0, 2, '15f65a9455724bc0'),
    'seqrank_sequential': (8, 0, 6, 'b81cb663ec2f4f62'),
    'proximity': (8, 0, 10, 'f0aeb0d1fb27ca86'),
    'threshold': (6, 33, 48, '333f84de9a4aaad8'),
    'no_transitivity': (7, 29, 0, '71b66bbe840dae25'),
    'no_ucb_lcb': (8, 0, 3, '7706ab633cd2d56c'),
    'no_dethroning': (6, 32, 2, 'd8f8e8118ac18c7e'),
    'pebble_uniform': (22, 0, 0, '72072cd6af414492'),
    'pebble_disagreement': (14, 0, 0, '3e858f6cbbc35ec5'),
    'pebble_entropy': (12, 0, 0, '0088b3b51859c759'),
    'ranked_insertion': (8, 8, 26, 'f948aa128d947111'),
    'lire_insertion': (8, 0, 2, '5fe586f1c7f3f09c'),
    'closure_gain': (8, 0, 10, '20cd62ce8338fd1d'),
    'disagreement_closure': (24, 0, 7, 'faf0348517892965'),
    'disagreement_diverse': (24, 0, 5, 'db714059e04df3f2'),
    # the suite's leads, recorded when they were added (hybrid_balanced asks what the hybrid asks:
    # its label weights change only what the reward model trains on)
    'insertion_disagreement': (8, 8, 12, 'afef3e75723dcfd4'),
    'bald_pairs': (16, 0, 0, '056144ca35ebd1a0'),
    'epig_pairs': (23, 0, 0, '625f148e072e5114'),
    'hybrid_balanced': (7, 29, 9, '71b66bbe840dae25'),
    # the online scale's sequential defender (it moves on with every challenger; recorded when it was added)
    'hybrid_sequential': (8, 36, 56, '1f9fac0e16d5cf91'),
    # learning from unlabelled segments: SURF and REED ask what PEBBLE disagreement asks (their parts change
    # the reward model), so does the informed reference where the model orders every pair right (this stand-in
    # ensemble does); the spread pseudo-labels add UCB/LCB labels of random pairs (recorded when added)
    'surf': (14, 0, 0, '3e858f6cbbc35ec5'),
    'reed': (14, 0, 0, '3e858f6cbbc35ec5'),
    'spread_pseudo_labels': (14, 66, 0, '405577194995012b'),
    'reed_surf': (14, 0, 0, '3e858f6cbbc35ec5'),
    'spread_surf': (14, 66, 0, '405577194995012b'),
    'reed_spread': (14, 66, 0, '405577194995012b'),
    'informed_oracle': (14, 0, 0, '3e858f6cbbc35ec5'),
}


@pytest.mark.parametrize("name", METHODS)
def test_composed_method_makes_the_old_methods_choices(name):
    """Through the collector's one select(context) call, every method asks and pseudo-labels
    exactly what the old method did through its family's own call."""
    edges, counts = _choices(build_method({"name": name}, seed=1))
    digest = hashlib.sha256(json.dumps(edges).encode()).hexdigest()[:16]
    assert (counts["human"], counts["auto"], counts["transitive"], digest) == RECORDED[name]
    ref_edges, _ = _choices(_reference(name, **_yaml_values(name), seed=1))
    assert edges == ref_edges


def test_packaged_yaml_names_agree_and_hydra_composes_the_same_method():
    assert {p.stem for p in method_config_dir().glob("*.yaml")} == set(METHODS) | set(BOUNDS)
    for name in METHODS + BOUNDS:
        assert yaml.safe_load((method_config_dir() / f"{name}.yaml").read_text())["name"] == name
    with initialize_config_dir(config_dir=str(CONF), version_base=None):
        cfg = compose(config_name="config", overrides=["method=hybrid", "method.beta=2", "method.reset_every=7"])
    m = build_method(cfg.method, seed=4)  # a DictConfig, interpolations resolved against the method group
    assert m.acquisition.confidence_filter.beta == 2.0 and m.defender.reset_every == 7
    assert _state(m.acquisition) == _state(make_method("hybrid", beta=2.0, reset_every=7, seed=4).acquisition)
    c = parse_config(cfg)
    assert c.method["acquisition"]["confidence_filter"]["beta"] == 2.0 and "seed" not in json.dumps(c.method)


def test_a_name_only_group_is_filled_from_its_packaged_yaml():
    c = parse_config({"method": {"name": "pebble_uniform"}})
    assert c.method["queries_per_round"] == 10 and c.method["include_transitive"] is False
    assert c.method["acquisition"] == {"_target_": "pref_torchrl.acquisition.PairAcquisition", "mode": "uniform",
                                       "num_queries": 10, "oversample": 10}
    assert parse_config({}).method == method_config({"name": "hybrid"})
    b = check_benchmark_config({"method": {"name": "seqrank_root", "beta": 2.0}})
    assert b["method"]["beta"] == 2.0 and b["method"]["defender"]["_target_"] == "pref_torchrl.graph.RootPairwise"
    # nested overrides of a packaged method's parts
    m = make_method("hybrid", defender={"reset_top_k": 5})
    assert m.defender.reset_top_k == 5
    # the fingerprint (checkpoint resume) holds the parts and is the same for the same config
    f1, f2 = parse_config({"method": {"name": "hybrid"}}).fingerprint(), parse_config({}).fingerprint()
    assert json.dumps(f1) == json.dumps(f2) and f1["method"]["acquisition"]["selector"]["rule"] == "thesis"
    assert parse_config({"method": {"beta": 2}}).fingerprint() != f1


@pytest.mark.parametrize("method,message", [
    ({"name": "rlhf"}, "method.name='rlhf' is not allowed: one of ['hybrid'"),
    ({"name": "hybrid", "bta": 2}, "unknown setting(s) ['method.bta']"),
    ({"name": "mine", "acquisition": {"_target_": "no_such_pkg.Rule"}},
     "method.acquisition._target_='no_such_pkg.Rule' is not allowed: cannot import 'no_such_pkg.Rule'"),
    ({"name": "hybrid", "acquisition": {"selector": {"_target_": "pref_torchrl.acquisition.Nope"}}},
     "method.acquisition.selector._target_='pref_torchrl.acquisition.Nope' is not allowed: cannot import"),
    ({"name": "mine", "acquisition": {"_target_": "pref_torchrl.acquisition.PairAcquisition"},
      "defender": {"_target_": "pref_torchrl.graph.NoDefender"}},
     "method.defender._target_='pref_torchrl.graph.NoDefender'"),
    ({"name": "mine", "acquisition": {"_target_": "pref_torchrl.acquisition.UCBLCBFilter"}},
     "an acquisition needs select(context), state_dict() and load_state_dict(state)"),
    ({"name": "mine", "acquisition": {"_target_": "pref_torchrl.acquisition.PairAcquisition", "bogus": 1}},
     "method.acquisition: could not build 'pref_torchrl.acquisition.PairAcquisition': TypeError"),
    ({"name": "threshold", "gamma": 0.0},
     "method.acquisition.confidence_filter: could not build 'pref_torchrl.acquisition.ThresholdFilter'"),
    ({"name": "hybrid", "include_transitive": "yes"}, "method.include_transitive='yes' is not allowed"),
    ({"name": "hybrid", "beta": -1}, "method.beta=-1 is not allowed: must be > 0"),
])
def test_bad_method_groups_are_named(method, message):
    for check in (lambda: parse_config({"method": method}), lambda: check_benchmark_config({"method": method}),
                  lambda: build_method(method, seed=0)):
        with pytest.raises(ValueError) as err:
            check()
        assert message in str(err.value)
    if method["name"] == "rlhf":
        with pytest.raises(ValueError, match="allowed"):
            make_method("rlhf")


USER_RULE = '''
"""A user's own acquisition rule, from outside pref_torchrl."""
import torch
from tensordict import TensorDict

from pref_torchrl.acquisition import QueryContext, Selection


def _pairs(a, b, label=None):
    data = {"seg_0": torch.tensor(a, dtype=torch.long), "seg_1": torch.tensor(b, dtype=torch.long)}
    if label is not None:
        data["label"] = torch.tensor(label, dtype=torch.float32)
    return TensorDict(data, batch_size=[len(a)])


class WidestGap:
    """Asks about the pair of candidates whose mean returns differ most; a coin decides ties."""

    def __init__(self, num_queries: int = 1, seed: int = 0):
        self.num_queries, self.seed, self.rounds = num_queries, seed, 0

    def select(self, context: QueryContext) -> Selection:
        self.rounds += 1
        mu = context.candidate_returns.mean(0)
        order = torch.argsort(mu)
        ids = context.candidate_ids
        lo, hi = order[: self.num_queries], order.flip(0)[: self.num_queries]
        return Selection(_pairs(ids[lo].tolist(), ids[hi].tolist()), _pairs([], [], []), None, {"rule": "widest"})

    def state_dict(self):
        return {"rounds": self.rounds}

    def load_state_dict(self, state):
        self.rounds = state["rounds"]
'''


def test_a_users_own_rule_plugs_in_by_its_import_path(tmp_path, monkeypatch):
    (tmp_path / "my_rules.py").write_text(textwrap.dedent(USER_RULE))
    monkeypatch.syspath_prepend(str(tmp_path))
    method = {"name": "mine", "include_transitive": False,
              "acquisition": {"_target_": "my_rules.WidestGap", "num_queries": "${..queries_per_round}"},
              "queries_per_round": 2}
    c = parse_config({"method": method})
    assert c.method["name"] == "mine" and c.method["acquisition"]["num_queries"] == 2 and c.method["num_members"] == 5
    assert check_benchmark_config({"method": method})["method"]["acquisition"]["_target_"] == "my_rules.WidestGap"
    m = build_method(c.method, seed=7)
    assert type(m.acquisition).__name__ == "WidestGap" and m.acquisition.seed == 7  # the run's seed, injected
    assert m.defender is None and isinstance(m.acquisition, Acquisition)

    pool = make_navigation_pool(num_segments=40, horizon=4, seed=0)
    collector = PreferenceCollector(m, _MemberReturns(), ScriptedTeacher("oracle"))
    stats = [collector.round(pool[i * 10:(i + 1) * 10], max_queries=2) for i in range(3)]
    assert [s["queries"] for s in stats] == [2, 2, 2] and stats[0]["rule"] == "widest"
    assert collector.counters.queries == 6 and m.acquisition.rounds == 3
    labels = collector.preferences()
    assert labels.batch_size[0] == 6 and GroundTruthEvaluator(collector.graph).label_errors(labels)["wrong_human"] == 0
    assert collector.state_dict()["acquisition"] == {"rounds": 3}
    sys.modules.pop("my_rules", None)


def test_a_target_that_is_not_a_class_is_refused_before_anything_runs(tmp_path):
    """Trust probe case 10: '+method.acquisition={_target_:shutil.copyfile,_args_:[...]}' copied the file, then
    failed the check. A target must be a class with its part's methods, checked before it is called."""
    from pathlib import Path

    from hydra import compose, initialize_config_dir

    src, dst = tmp_path / "secret.txt", tmp_path / "copied.txt"
    src.write_text("data")
    conf = str(Path(__file__).resolve().parents[2] / "conf")
    with initialize_config_dir(config_dir=conf, version_base=None):
        cfg = compose("config", overrides=[f"+method.acquisition={{_target_:shutil.copyfile,_args_:[{src},{dst}]}}"])
    bad = {"name": "mine", "acquisition": {"_target_": "shutil.copyfile", "_args_": [str(src), str(dst)]}}
    for check in (lambda: parse_config(cfg), lambda: parse_config({"method": bad}),
                  lambda: check_benchmark_config({"method": bad}), lambda: build_method(bad, seed=0)):
        with pytest.raises(ValueError, match=r"acquisition._target_='shutil.copyfile' is not allowed: must name a "
                                             r"class .* it names the function shutil.copyfile"):
            check()
        assert not dst.exists()
    # a nested part, and a class without its part's methods: refused unbuilt as well
    nested = {"name": "hybrid", "acquisition": {"confidence_filter": {"_target_": "os.remove", "_args_": [str(src)]}}}
    with pytest.raises(ValueError, match=r"confidence_filter._target_='os.remove' is not allowed: must name a class"):
        build_method(nested)
    assert src.exists()
    wrong = {"name": "hybrid", "acquisition": {"selector": {"_target_": "pref_torchrl.acquisition.UCBLCBFilter"}}}
    with pytest.raises(ValueError, match=r"a challenger selector needs select"):
        build_method(wrong)
