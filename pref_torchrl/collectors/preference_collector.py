"""PreferenceCollector: candidate segments -> acquisition -> teacher -> preference graph.

One query round of the thesis's Algorithm 3 (steps 1-4), for any method: the candidates
come from a replay buffer (:class:`BufferSegmentSampler`) during RL, or from a fixed pool
in the reward-only benchmark. The collector owns the graph, drives the defender strategy,
asks the teacher and keeps the counters the metrics need. It never reads the true reward:
auto-label precision and wrong-label counts are evaluation
(:class:`~pref_torchrl.metrics.ground_truth.GroundTruthEvaluator`, which watches the
pseudo-labels through :meth:`PreferenceCollector.register_auto_label_hook`).
"""
from __future__ import annotations

import dataclasses
import logging
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import asdict, dataclass

import torch
from tensordict import TensorDictBase
from torch.utils.hooks import RemovableHandle

from ..acquisition import (
    AdaptiveBeta,
    QueryContext,
    Selection,
    TemperatureScaling,
    UCBLCBFilter,
    delta_stats,
    segment_features,
)
from ..graph import AddOutcome, PreferenceGraph, segment_ids_of
from ..metrics import augmentation_ratio, expected_calibration_error
from ..reward import RewardEnsemble
from ..teachers import Teacher

__all__ = ["PreferenceCollector", "CollectorCounters", "CALIBRATIONS"]

logger = logging.getLogger(__name__)

#: the thesis's calibration mitigations (section 3.5.3) the collector can apply
CALIBRATIONS = ("none", "temperature", "adaptive_beta")


@dataclass
class CollectorCounters:
    """Running counts of a collector (what the metrics and the log lines read)."""

    rounds: int = 0
    queries: int = 0  # teacher queries asked (a skipped one costs one)
    skipped: int = 0
    equal: int = 0
    stale_defenders: int = 0
    reasked: int = 0  # contradicted answers asked again (each costs a query)
    reask_changed: int = 0  # ... where the second answer agreed with the closure


def _without_self_pairs(sel: Selection) -> Selection:
    """``sel`` without pairs of a segment and itself (asked or pseudo-labelled).

    A replay buffer's candidate draw may hold one segment twice (slices are drawn with replacement:
    about 4 draws in 10 of 50 segments from a 3,000-step buffer), and a rule that pairs two
    candidate *positions* (PEBBLE's uniform pairs) can then pair a segment with itself, which the
    graph refuses. Such a pair carries no preference, so it is dropped here, for every rule; the
    session's next round asks what it did not.
    """
    same_q = sel.queries["seg_0"] == sel.queries["seg_1"]
    same_a = sel.auto["seg_0"] == sel.auto["seg_1"]
    if not (same_q.any() or same_a.any()):
        return sel
    logger.warning("dropped %d pair(s) of a segment with itself (segment ids %s): the round's candidates held "
                   "one segment twice", int(same_q.sum() + same_a.sum()),
                   sorted(set(sel.queries["seg_0"][same_q].tolist() + sel.auto["seg_0"][same_a].tolist())))
    return dataclasses.replace(sel, queries=sel.queries[~same_q], auto=sel.auto[~same_a])


def _true_returns(candidates: TensorDictBase) -> torch.Tensor | None:
    """The candidates' true returns (sum of ``("next", "reward")``), or ``None`` where they carry none."""
    reward = candidates.get(("next", "reward"), None)
    if reward is None:
        return None
    return (reward.squeeze(-1) if reward.ndim == candidates.batch_dims + 1 else reward).sum(-1)


class PreferenceCollector:
    """Runs query rounds for one method and turns answers into preference-graph labels.

    Args:
        method: a :class:`~pref_torchrl.config.methods.Method` (acquisition, defender,
            whether transitive labels are trained on).
        ensemble (RewardEnsemble): scores the candidates.
        teacher (Teacher): answers queries.
        graph (PreferenceGraph | None): the label store (a new one by default).
        min_labels_for_auto (int): human labels the graph must hold before pseudo-labels
            are allowed (a barely trained ensemble is confidently wrong: its members share
            the same few labels).
        calibration (str): ``"none"``, ``"temperature"`` or ``"adaptive_beta"`` (thesis
            3.5.3), fitted prequentially in :meth:`before_update`.
        reask_contradictions (bool): ask the teacher again about a pair whose answer
            contradicted the closure (thesis 3.5.2), while the round's query allowance
            lasts; the second answer is added if it agrees with the graph.

    Examples:
        >>> import torch
        >>> from pref_torchrl.collectors import PreferenceCollector
        >>> from pref_torchrl.pools import make_navigation_pool
        >>> from pref_torchrl.reward import RewardEnsemble
        >>> from pref_torchrl.teachers import ScriptedTeacher
        >>> from pref_torchrl.config import make_method
        >>> pool = make_navigation_pool(num_segments=30, horizon=5)
        >>> ens = RewardEnsemble(2, 2, num_members=3, num_cells=[16], seed=0)
        >>> collector = PreferenceCollector(make_method("hybrid"), ens, ScriptedTeacher("oracle"))
        >>> stats = collector.round(pool[:10], max_queries=1)
        >>> stats["queries"], collector.counters.queries, len(collector.graph)
        (1, 1, 2)
        >>> collector.preferences()["label"].shape
        torch.Size([1])
    """

    def __init__(
        self,
        method,
        ensemble: RewardEnsemble,
        teacher: Teacher,
        *,
        graph: PreferenceGraph | None = None,
        min_labels_for_auto: int = 10,
        calibration: str = "none",
        reask_contradictions: bool = False,
    ) -> None:
        if min_labels_for_auto < 0:
            raise ValueError(f"min_labels_for_auto must be >= 0, got {min_labels_for_auto}")
        if calibration not in CALIBRATIONS:
            raise ValueError(f"calibration must be one of {CALIBRATIONS}, got {calibration!r}")
        self.filter = getattr(method.acquisition, "confidence_filter", None)
        if calibration != "none" and not isinstance(self.filter, UCBLCBFilter):
            raise ValueError(f"calibration={calibration!r} needs a UCB/LCB method; {method.name!r} has none")
        self.method = method
        self.ensemble = ensemble
        self.teacher = teacher
        self.graph = graph if graph is not None else PreferenceGraph()
        self.min_labels_for_auto = int(min_labels_for_auto)
        self.calibration = calibration
        self.reask_contradictions = bool(reask_contradictions)
        self.counters = CollectorCounters()
        self.ensemble_updates = 0
        self._window: list[tuple[int, int, float]] = []  # human labels since the last update
        self._calib: list[torch.Tensor] = []  # rows (mu_delta, s_delta, label)
        self._schedule = AdaptiveBeta() if calibration == "adaptive_beta" else None
        if self._schedule is not None:
            self.filter.beta = self._schedule.beta
        self.ece = float("nan")
        self._auto_label_hooks: OrderedDict[int, Callable] = OrderedDict()

    def register_auto_label_hook(self, hook: Callable[[PreferenceCollector, TensorDictBase], None]) -> RemovableHandle:
        """Calls ``hook(collector, labels)`` with each round's pseudo-labels ``[A]`` (``seg_0``,
        ``seg_1``, ``label``) once they are in the graph (whatever the graph made of them: a
        contradiction or a duplicate is passed too). Returns a handle; ``handle.remove()``
        unregisters the hook. Used by
        :class:`~pref_torchrl.metrics.ground_truth.GroundTruthEvaluator`."""
        handle = RemovableHandle(self._auto_label_hooks)
        self._auto_label_hooks[handle.id] = hook
        return handle

    # ------------------------------------------------------------------ one round
    def round(self, candidates: TensorDictBase, max_queries: int) -> dict:
        """One query round over ``candidates [M, H]`` (with ``segment_id``); asks at most ``max_queries``.

        Returns the round's counts: ``queries``, ``auto``, ``skipped``, ``contradictions``.
        """
        if max_queries < 1:
            raise ValueError(f"max_queries must be >= 1, got {max_queries}")
        acq, defender, graph = self.method.acquisition, self.method.defender, self.graph
        ids = segment_ids_of(candidates)
        contradictions_before = len(graph.contradictions)
        d_id = defender.select(graph) if defender is not None else None
        if d_id is not None:
            # a pair the graph already orders (directly or by closure) or holds as "equal" would waste a query
            fresh = [j for j, c in enumerate(ids.tolist()) if c != d_id and not graph.compared(d_id, c)]
            if len(fresh) >= 1:
                candidates, ids = candidates[torch.tensor(fresh)], ids[torch.tensor(fresh)]
            else:  # the graph already ranks the defender against the whole draw: start a new chain
                defender.set_defender(None)
                d_id = None
                self.counters.stale_defenders += 1
        allow_auto = self.ensemble_updates > 0 and graph.counts()["human"] >= self.min_labels_for_auto
        with torch.no_grad():
            sel = acq.select(self._context(candidates, ids, d_id, allow_auto))
        sel = _without_self_pairs(sel)

        used = set(sel.queries["seg_0"].tolist() + sel.queries["seg_1"].tolist()
                   + sel.auto["seg_0"].tolist() + sel.auto["seg_1"].tolist() + list(sel.nodes))
        rows = [i for i, sid in enumerate(ids.tolist()) if sid in used]
        if rows:
            graph.add_segments(candidates[torch.tensor(rows)])

        n_auto = sel.auto.batch_size[0]
        if n_auto:
            for s0, s1, lab in zip(sel.auto["seg_0"].tolist(), sel.auto["seg_1"].tolist(),
                                   sel.auto["label"].tolist(), strict=True):
                graph.add_preference(s0, s1, lab, source="auto")
            for hook in list(self._auto_label_hooks.values()):
                hook(self, sel.auto)
        if defender is not None:
            defender.set_defender(sel.defender)

        asked = skipped = 0
        if sel.queries.batch_size[0]:
            q = sel.queries[:max_queries]
            spare = max_queries - q.batch_size[0]  # queries left for re-asking contradicted answers
            answer = self.teacher(graph.store.get(q["seg_0"]), graph.store.get(q["seg_1"]))
            for s0, s1, lab, skip in zip(q["seg_0"].tolist(), q["seg_1"].tolist(),
                                         answer["label"].tolist(), answer["skipped"].tolist(), strict=True):
                asked += 1
                if skip:
                    skipped += 1
                    if defender is not None and defender.defender in (s0, s1):
                        # "both segments are poor": a champion the teacher will not rank would
                        # be skipped against every look-alike challenger; start a new chain
                        defender.set_defender(None)
                    continue
                outcome = graph.add_preference(s0, s1, lab, source="human")
                if outcome is AddOutcome.CONTRADICTION and self.reask_contradictions and spare > 0:
                    spare -= 1
                    asked += 1
                    self.counters.reasked += 1
                    again = self.teacher(graph.store.get([s0]), graph.store.get([s1]))
                    if bool(again["skipped"][0]):
                        skipped += 1
                        continue
                    lab = float(again["label"][0])
                    outcome = graph.add_preference(s0, s1, lab, source="human")
                    self.counters.reask_changed += int(outcome is not AddOutcome.CONTRADICTION)
                if lab == 0.5:
                    self.counters.equal += 1
                else:
                    self._window.append((s0, s1, lab))
                if defender is not None:
                    defender.observe(graph, s0, s1, lab)
        self.counters.rounds += 1
        self.counters.queries += asked
        self.counters.skipped += skipped
        return {"queries": asked, "auto": n_auto, "skipped": skipped,
                "contradictions": len(graph.contradictions) - contradictions_before, **sel.info}

    def _context(self, candidates: TensorDictBase, ids: torch.Tensor, d_id: int | None,
                 allow_auto: bool) -> QueryContext:
        """What the acquisition reads this round: one context for every rule (no dispatch on its type)."""
        graph, ensemble = self.graph, self.ensemble
        d_seg = graph.store.get([d_id]) if d_id is not None else None

        def returns_of(seg_ids):
            return ensemble.segment_returns(graph.store.get(torch.as_tensor(seg_ids, dtype=torch.long)))

        return QueryContext(
            ids, ensemble.segment_returns(candidates), graph=graph, defender_id=d_id,
            defender_returns=ensemble.segment_returns(d_seg)[:, 0] if d_seg is not None else None,
            returns_of=returns_of, allow_auto=allow_auto, compared=graph.compared,
            # features only for a rule that reads them (proximity): computed on first use
            candidate_features=lambda: segment_features(candidates.get("observation")),
            defender_features=lambda: segment_features(d_seg.get("observation"))[0] if d_seg is not None else None,
            true_returns=lambda: _true_returns(candidates))

    # ------------------------------------------------------------------ labels out
    def preferences(self) -> TensorDictBase:
        """The training preference batch (closure included when the method uses it), weighted
        by the method's ``label_weights`` when it has them."""
        edges = self.graph.training_edges(include_transitive=self.method.include_transitive)
        weights = getattr(self.method, "label_weights", None)
        return edges if weights is None else weights(edges)

    def counts(self) -> dict:
        """Label counts by source, queries, augmentation ratio and calibration."""
        counts = self.graph.counts()
        if not self.method.include_transitive:
            counts["transitive"] = 0
        elif self.graph.max_depth is not None:  # what is trained on, not the whole closure
            counts["transitive"] = self.graph.num_inferred()
        r_aug, parts = augmentation_ratio(counts)
        return {**counts, "queries": self.counters.queries, "skipped": self.counters.skipped,
                "reasked": self.counters.reasked,
                "r_aug": r_aug, "r_aug_auto": parts["auto"], "r_aug_transitive": parts["transitive"],
                "stale_defenders": self.counters.stale_defenders,
                "beta": getattr(self.filter, "beta", float("nan")),
                "std_scale": getattr(self.filter, "std_scale", 1.0), "ece": self.ece}

    # ------------------------------------------------------------------ calibration
    def before_update(self) -> None:
        """Call before each ensemble update: scores the new human labels with the current
        ensemble (which has not trained on them: a prequential check) and refits the
        calibration mitigation."""
        window, self._window = self._window, []
        if not window or self.ensemble_updates == 0:
            return
        seg_0 = torch.tensor([w[0] for w in window])
        seg_1 = torch.tensor([w[1] for w in window])
        with torch.no_grad():
            r0 = self.ensemble.segment_returns(self.graph.store.get(seg_0))
            r1 = self.ensemble.segment_returns(self.graph.store.get(seg_1))
        mu, s = delta_stats(r0, r1, getattr(self.filter, "rule", "thesis"))
        self._calib.append(torch.stack([mu, s.clamp_min(1e-6), torch.tensor([w[2] for w in window])], 1))
        rows = torch.cat(self._calib)
        scaler = TemperatureScaling()
        scaler.temperature = getattr(self.filter, "std_scale", 1.0)
        self.ece = expected_calibration_error(scaler.probability(rows[:, 0], rows[:, 1]), rows[:, 2])
        if self.calibration == "temperature" and rows.shape[0] >= 10:
            t = scaler.fit(rows[:, 0], rows[:, 1], rows[:, 2])
            self.filter.std_scale = t
            selector = getattr(self.method.acquisition, "selector", None)  # graph-wide rules have none
            if hasattr(selector, "std_scale"):
                selector.std_scale = t
        elif self.calibration == "adaptive_beta":
            self.filter.beta = self._schedule.update(self.ece)

    def after_update(self) -> None:
        """Call after each ensemble update."""
        self.ensemble_updates += 1

    # ------------------------------------------------------------------ checkpoint
    def state_dict(self) -> dict:
        acq, defender = self.method.acquisition, self.method.defender
        return {
            "graph": self.graph.state_dict(),
            "acquisition": acq.state_dict(),
            "defender": None if defender is None else defender.state_dict(),
            "counters": asdict(self.counters),
            "ensemble_updates": self.ensemble_updates,
            "window": list(self._window),
            "calib": [c.clone() for c in self._calib],
            "filter": {"beta": getattr(self.filter, "beta", None), "std_scale": getattr(self.filter, "std_scale",
                                                                                        None)},
            "selector_std_scale": getattr(getattr(acq, "selector", None), "std_scale", None),
            "schedule_beta": None if self._schedule is None else self._schedule.beta,
            "ece": self.ece,
            "teacher": self.teacher.state_dict() if hasattr(self.teacher, "state_dict") else None,
        }

    def load_state_dict(self, state: dict) -> None:
        acq, defender = self.method.acquisition, self.method.defender
        self.graph.load_state_dict(state["graph"])
        acq.load_state_dict(state["acquisition"])
        if defender is not None:
            defender.load_state_dict(state["defender"])
        self.counters = CollectorCounters(**state["counters"])
        self.ensemble_updates = state["ensemble_updates"]
        self._window = [tuple(w) for w in state["window"]]
        self._calib = list(state["calib"])
        if self.filter is not None:
            for key, value in state["filter"].items():
                if value is not None:
                    setattr(self.filter, key, value)
        if state["selector_std_scale"] is not None:
            acq.selector.std_scale = state["selector_std_scale"]
        if self._schedule is not None:
            self._schedule.beta = state["schedule_beta"]
        self.ece = state["ece"]
        if state["teacher"] is not None and hasattr(self.teacher, "load_state_dict"):
            self.teacher.load_state_dict(state["teacher"])
