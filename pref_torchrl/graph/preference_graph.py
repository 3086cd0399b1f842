"""SeqRank preference graph with an incrementally maintained transitive closure.

Nodes are segment ids; a directed edge ``w -> l`` means "w is preferred to l". Edges that
were given directly (by a teacher: ``human``, or by the acquisition's pseudo-labelling:
``auto``) carry their source and weight; every other pair in the transitive closure is a
``transitive`` label.

Why hand-written: ``networkx.transitive_closure`` recomputes the closure from scratch
(O(V * E) per insertion). Here each node keeps the bitsets of its ancestors and
descendants as Python ints, so inserting ``u -> v`` ORs ``desc(v) | {v}`` into every
ancestor of ``u`` and ``anc(u) | {u}`` into every descendant of ``v``:
O((|anc(u)| + |desc(v)|) * V / 64) word operations, and V^2 / 8 bytes per direction.

Ties: with ``equal_closure=True`` an "equal" answer joins the two segments' tie classes,
and the closure reasons over classes (a = b and b > c give a > c; a = b = c gives a = c), as
LiRE's ranked list does with its tie groups. That is exact for a teacher that answers
"equal" on exact ties; under a margin (B-Pref's ``eps_equal``) "equal" is not transitive
and the tie closure can be wrong, like the closure is under mistakes. Without it, an
"equal" answer is a 0.5 label outside the closure.

Noisy teachers: the closure spreads a wrong answer to every pair it orders. The graph offers
the thesis's mitigations (section 3.5.2) at export time, where they change the training set
but not which answers are accepted: contradiction detection (always on), soft transitivity
(``transitive_weight`` < 1), a cap on closure depth (``max_depth``) and a probabilistic
alternative to hard closure (``propagation="ratings"``: Bradley-Terry ratings fitted on the
direct answers, including the contradicted ones, give each inferred pair a soft label).
"""
from __future__ import annotations

import logging
from collections.abc import Iterator
from dataclasses import dataclass
from enum import Enum

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase

from .segment_store import SegmentStore, segment_ids_of

__all__ = ["PreferenceGraph", "EdgeSource", "AddOutcome", "Contradiction", "SOURCE_CODES", "PROPAGATIONS"]

#: how inferred pairs are labelled: hard closure labels, or soft Bradley-Terry rating labels
PROPAGATIONS = ("closure", "ratings")

logger = logging.getLogger(__name__)


class EdgeSource(str, Enum):
    """Where a label came from (stored as an int code in exported TensorDicts)."""

    HUMAN = "human"
    AUTO = "auto"
    TRANSITIVE = "transitive"


SOURCE_CODES = {EdgeSource.HUMAN: 0, EdgeSource.AUTO: 1, EdgeSource.TRANSITIVE: 2}
_SOURCE_OF_CODE = {v: k for k, v in SOURCE_CODES.items()}


class AddOutcome(str, Enum):
    ADDED = "added"  # a new direct edge (its transitive consequences were added too)
    UPGRADED = "upgraded"  # the pair was implied by transitivity; now it is a direct label
    DUPLICATE = "duplicate"  # the same direct label was already there
    CONTRADICTION = "contradiction"  # the closure already says the opposite: not added
    EQUAL = "equal"  # an "equal" answer, stored as a soft 0.5 label outside the DAG


@dataclass(frozen=True)
class Contradiction:
    """A rejected label: ``winner > loser`` was claimed while the closure holds ``loser > winner``
    (or, with the tie closure, that the two are equal). ``equal=True``: the rejected answer was
    "equal" while the closure orders the pair."""

    winner: int
    loser: int
    source: EdgeSource
    equal: bool = False


def _bits(mask: int) -> Iterator[int]:
    while mask:
        low = mask & -mask
        yield low.bit_length() - 1
        mask ^= low


def _source(source: str | EdgeSource) -> EdgeSource:
    try:
        return EdgeSource(source)
    except ValueError:
        raise ValueError(
            f"source must be one of {[s.value for s in EdgeSource if s is not EdgeSource.TRANSITIVE]}, "
            f"got {source!r}"
        ) from None


class PreferenceGraph:
    """Preference DAG over segments, with incremental transitive closure and a segment store.

    Label convention (as B-Pref and the thesis's oracle): for a pair ``(seg_0, seg_1)`` the
    label is the index of the preferred segment, i.e. ``P(seg_1 > seg_0)``: ``0`` means
    seg_0 wins, ``1`` means seg_1 wins, ``0.5`` means "equally preferable".

    An answer that contradicts the closure (it would close a cycle) is not added; it is
    recorded in :attr:`contradictions`. "Equal" answers are kept as soft labels beside the
    DAG (they do not take part in the closure).

    Args:
        transitive_weight (float): weight of transitive labels in :meth:`training_edges`
            (``1.0`` = hard transitivity; the thesis's soft transitivity uses ``0.8``).
        max_depth (int | None): export only inferred pairs joined by a path of at most this
            many direct edges (``2``: one intermediate segment); ``None`` exports the whole
            closure. Contradiction detection always uses the whole closure, so the graph
            stays acyclic either way.
        propagation (str): ``"closure"`` labels an inferred pair 0/1 like an answer;
            ``"ratings"`` labels it ``P(loser > winner)`` under Bradley-Terry ratings fitted
            (MAP, Gaussian prior) on the direct and contradicted answers, so a pair
            inferred through a weakly supported chain gets a label near 0.5.
        rating_prior (float): precision of the ratings' Gaussian prior (larger: softer
            labels).
        equal_closure (bool): "equal" answers join tie classes that the closure reasons over
            (see the module doc); the derived pairs are exported as transitive labels, 0.5
            within a class and 0/1 across classes.

    Examples:
        >>> from pref_torchrl.graph import PreferenceGraph
        >>> g = PreferenceGraph()
        >>> g.add_preference(1, 2, label=0.0)   # 1 > 2
        <AddOutcome.ADDED: 'added'>
        >>> g.add_preference(2, 3, label=0.0)   # 2 > 3, so 1 > 3 by transitivity
        <AddOutcome.ADDED: 'added'>
        >>> g.prefers(1, 3), g.counts()["transitive"]
        (True, 1)
        >>> g.add_preference(3, 1, label=0.0)   # contradicts 1 > 3: recorded, not added
        <AddOutcome.CONTRADICTION: 'contradiction'>
        >>> g.training_edges()["label"].tolist()
        [0.0, 0.0, 0.0]
        >>> t = PreferenceGraph(equal_closure=True)
        >>> _ = t.add_preference(1, 2, label=0.5)   # 1 = 2
        >>> _ = t.add_preference(2, 3, label=0.0)   # 2 > 3, so 1 > 3
        >>> t.prefers(1, 3), t.tied(1, 2), t.counts()["transitive"]
        (True, True, 1)
    """

    def __init__(
        self,
        transitive_weight: float = 1.0,
        max_depth: int | None = None,
        propagation: str = "closure",
        rating_prior: float = 1.0,
        equal_closure: bool = False,
    ) -> None:
        if not 0.0 < transitive_weight <= 1.0:
            raise ValueError(f"transitive_weight must be in (0, 1], got {transitive_weight}")
        if max_depth is not None and int(max_depth) < 1:
            raise ValueError(f"max_depth must be >= 1 (1: direct labels only) or None, got {max_depth}")
        if propagation not in PROPAGATIONS:
            raise ValueError(f"propagation must be one of {list(PROPAGATIONS)}, got {propagation!r}")
        if not rating_prior > 0:
            raise ValueError(f"rating_prior must be > 0, got {rating_prior}")
        self.transitive_weight = float(transitive_weight)
        self.max_depth = None if max_depth is None else int(max_depth)
        self.propagation = propagation
        self.rating_prior = float(rating_prior)
        self.equal_closure = bool(equal_closure)
        self.store = SegmentStore()
        self._node_of: dict[int, int] = {}
        self._segment_of: list[int] = []
        self._desc: list[int] = []  # bit j set: node i beats node j (closure)
        self._anc: list[int] = []  # bit j set: node j beats node i (closure)
        self._cls: list[int] = []  # bit j set: node j is tied with node i (its tie class, i included)
        self._n_tied = 0  # pairs inside tie classes (equal_closure only)
        self._direct: dict[tuple[int, int], tuple[EdgeSource, float]] = {}
        self._equal: dict[tuple[int, int], tuple[EdgeSource, float]] = {}
        self.contradictions: list[Contradiction] = []
        self.n_duplicates = 0
        self.duplicates_by_source = {EdgeSource.HUMAN.value: 0, EdgeSource.AUTO.value: 0}
        self._n_closure = 0

    # ------------------------------------------------------------------ nodes
    def __len__(self) -> int:
        return len(self._segment_of)

    @property
    def nodes(self) -> list[int]:
        """Segment ids, in insertion order."""
        return list(self._segment_of)

    def add_node(self, segment_id: int) -> int:
        """Adds a node without segment data (for graph-only use); returns its index."""
        segment_id = int(segment_id)
        node = self._node_of.get(segment_id)
        if node is None:
            node = len(self._segment_of)
            self._node_of[segment_id] = node
            self._segment_of.append(segment_id)
            self._desc.append(0)
            self._anc.append(0)
            self._cls.append(1 << node)
        return node

    def add_segments(self, segments: TensorDictBase) -> torch.Tensor:
        """Copies segments ``[B, H]`` into the graph's store and adds them as nodes.

        Returns their segment ids.
        """
        self.store.add(segments)
        ids = segment_ids_of(segments)
        for i in ids.tolist():
            self.add_node(i)
        return ids

    # ------------------------------------------------------------------ edges
    def prefers(self, winner: int, loser: int) -> bool:
        """True if ``winner > loser`` is in the closure (direct or transitive)."""
        a, b = self._node_of.get(int(winner)), self._node_of.get(int(loser))
        if a is None or b is None:
            return False
        return bool((self._desc[a] >> b) & 1)

    def tied(self, a: int, b: int) -> bool:
        """True if ``a`` and ``b`` were answered equal, directly or (``equal_closure``) through
        their tie class."""
        u, v = self._node_of.get(int(a)), self._node_of.get(int(b))
        if u is None or v is None or u == v:
            return False
        return bool((self._cls[u] >> v) & 1) or (min(u, v), max(u, v)) in self._equal

    def compared(self, a: int, b: int) -> bool:
        """True if the graph already has an answer for the pair: ordered (directly or by the
        closure) or answered "equal". Asking about such a pair again would waste a query."""
        return self.prefers(a, b) or self.prefers(b, a) or self.tied(a, b)

    def tie_class(self, segment_id: int) -> list[int]:
        """The segment ids tied with ``segment_id`` (itself included)."""
        node = self._node_of[int(segment_id)]
        return [self._segment_of[i] for i in _bits(self._cls[node])]

    def closure_counts(self, segment_ids) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per segment: how many segments beat it, how many it beats, and its tie-class size
        (unknown ids count 0, 0, 1)."""
        anc, desc, cls = [], [], []
        for sid in segment_ids:
            node = self._node_of.get(int(sid))
            if node is None:
                anc.append(0), desc.append(0), cls.append(1)
            else:
                anc.append(self._anc[node].bit_count()), desc.append(self._desc[node].bit_count())
                cls.append(self._cls[node].bit_count())
        return np.asarray(anc), np.asarray(desc), np.asarray(cls)

    def order_matrix(self, segment_ids) -> np.ndarray:
        """``M[i, j] = 1`` if segment i beats j in the closure, ``-1`` if j beats i, ``2`` if
        they are tied (or answered equal), else 0; unknown ids are unordered."""
        ids = [int(s) for s in segment_ids]
        n, size = len(ids), len(self._segment_of)
        col = np.full(size, -1, dtype=np.int64)
        nodes = [self._node_of.get(s) for s in ids]
        for j, node in enumerate(nodes):
            if node is not None:
                col[node] = j
        nbytes = max(1, (size + 7) // 8)
        out = np.zeros((n, n), dtype=np.int8)

        def unpack(mask: int) -> np.ndarray:
            bits = np.unpackbits(np.frombuffer(mask.to_bytes(nbytes, "little"), dtype=np.uint8), bitorder="little")
            hit = col[np.flatnonzero(bits[:size])]
            return hit[hit >= 0]

        for i, node in enumerate(nodes):
            if node is None:
                continue
            out[i, unpack(self._desc[node])] = 1
            out[i, unpack(self._anc[node])] = -1
            tied = unpack(self._cls[node] & ~(1 << node))
            out[i, tied] = 2
        for (a, b) in self._equal:  # direct "equal" answers (outside the closure without equal_closure)
            i, j = col[a], col[b]
            if i >= 0 and j >= 0:
                out[i, j] = out[j, i] = 2
        return out

    def add_preference(
        self,
        seg_0: int,
        seg_1: int,
        label: float,
        source: str | EdgeSource = EdgeSource.HUMAN,
        weight: float = 1.0,
    ) -> AddOutcome:
        """Adds one answer about the pair ``(seg_0, seg_1)``; ``label`` as in the class doc."""
        label = float(label)
        if label not in (0.0, 0.5, 1.0):
            raise ValueError(f"label must be one of 0 (seg_0 wins), 0.5 (equal), 1 (seg_1 wins); got {label}")
        if label == 0.5:
            return self.add_equal(seg_0, seg_1, source=source, weight=weight)
        winner, loser = (seg_0, seg_1) if label == 0.0 else (seg_1, seg_0)
        return self.add_edge(winner, loser, source=source, weight=weight)

    def add_equal(self, seg_0: int, seg_1: int, source: str | EdgeSource = EdgeSource.HUMAN,
                  weight: float = 1.0) -> AddOutcome:
        """Stores an "equally preferable" answer (soft label 0.5); with ``equal_closure`` it
        also joins the two tie classes, unless the closure orders the pair (a contradiction)."""
        src = _source(source)
        if int(seg_0) == int(seg_1):
            raise ValueError(f"a segment cannot be compared with itself (segment_id={seg_0})")
        a, b = self.add_node(seg_0), self.add_node(seg_1)
        key = (min(a, b), max(a, b))
        if key in self._equal:
            self.n_duplicates += 1
            self.duplicates_by_source[src.value] += 1
            return AddOutcome.DUPLICATE
        if self.equal_closure:
            if (self._desc[a] >> b) & 1 or (self._desc[b] >> a) & 1:
                winner, loser = (seg_0, seg_1) if (self._desc[a] >> b) & 1 else (seg_1, seg_0)
                self.contradictions.append(Contradiction(int(loser), int(winner), src, equal=True))
                return AddOutcome.CONTRADICTION
            if not (self._cls[a] >> b) & 1:
                self._merge_classes(a, b)
        self._equal[key] = (src, float(weight))
        return AddOutcome.EQUAL

    def _merge_classes(self, a: int, b: int) -> None:
        """Joins the tie classes of nodes ``a`` and ``b`` (not ordered by the closure)."""
        merged = self._cls[a] | self._cls[b]
        below = self._desc[a] | self._desc[b]
        above = self._anc[a] | self._anc[b]
        n_a, n_b = self._cls[a].bit_count(), self._cls[b].bit_count()
        self._n_tied += n_a * n_b
        desc, anc = self._desc, self._anc
        for m in _bits(merged):
            self._n_closure += (below & ~desc[m]).bit_count()
            self._cls[m], desc[m], anc[m] = merged, below, above
        for x in _bits(above):  # whatever beats one of them beats the whole class and what it beats
            new = (merged | below) & ~desc[x]
            if new:
                desc[x] |= new
                self._n_closure += new.bit_count()
        for y in _bits(below):
            anc[y] |= merged | above

    def add_edge(self, winner: int, loser: int, source: str | EdgeSource = EdgeSource.HUMAN,
                 weight: float = 1.0) -> AddOutcome:
        """Adds ``winner > loser`` and its transitive consequences, unless it contradicts them."""
        src = _source(source)
        if src is EdgeSource.TRANSITIVE:
            raise ValueError("transitive labels are derived by the graph; add human or auto labels")
        if not weight > 0:
            raise ValueError(f"weight must be > 0, got {weight}")
        if int(winner) == int(loser):
            raise ValueError(f"a segment cannot be preferred to itself (segment_id={winner})")
        u, v = self.add_node(winner), self.add_node(loser)
        if (self._desc[v] >> u) & 1 or (self._cls[v] >> u) & 1:
            self.contradictions.append(Contradiction(int(winner), int(loser), src))
            logger.debug("contradiction: %s > %s rejected (closure holds the opposite)", winner, loser)
            return AddOutcome.CONTRADICTION
        if (u, v) in self._direct:
            self.n_duplicates += 1
            self.duplicates_by_source[src.value] += 1
            return AddOutcome.DUPLICATE
        implied = bool((self._desc[u] >> v) & 1)
        self._direct[(u, v)] = (src, float(weight))
        if implied:
            return AddOutcome.UPGRADED
        above = self._anc[u] | self._cls[u]
        below = self._desc[v] | self._cls[v]
        desc, anc = self._desc, self._anc
        for a in _bits(above):
            new = below & ~desc[a]
            if new:
                desc[a] |= new
                self._n_closure += new.bit_count()
        for d in _bits(below):
            anc[d] |= above
        return AddOutcome.ADDED

    # ------------------------------------------------------------------ queries
    def closure_edges(self) -> list[tuple[int, int]]:
        """All ``(winner, loser)`` segment-id pairs of the closure."""
        ids = self._segment_of
        return [(ids[a], ids[b]) for a, losers in self._closure_pairs_by_node() for b in losers.tolist()]

    def _closure_pairs_by_node(self) -> Iterator[tuple[int, np.ndarray]]:
        yield from self._unpack(self._desc)

    def _unpack(self, masks: list[int]) -> Iterator[tuple[int, np.ndarray]]:
        n = len(self._segment_of)
        nbytes = max(1, (n + 7) // 8)
        for a, mask in enumerate(masks):
            if not mask:
                yield a, np.empty(0, dtype=np.int64)
                continue
            bits = np.unpackbits(np.frombuffer(mask.to_bytes(nbytes, "little"), dtype=np.uint8), bitorder="little")
            yield a, np.flatnonzero(bits[:n])

    def _reach_within(self, depth: int) -> list[int]:
        """Bitsets of the nodes each node beats through at most ``depth`` direct edges.

        A breadth-first expansion over bitsets (the closure's bitsets cannot say how long
        the shortest path is): O(depth * sum of frontier sizes * V / 64).
        """
        adj = [0] * len(self._segment_of)
        for u, v in self._direct:
            adj[u] |= 1 << v
        reach, frontier = list(adj), list(adj)
        for _ in range(depth - 1):
            grown = False
            for u, front in enumerate(frontier):
                step = 0
                for v in _bits(front):
                    step |= adj[v]
                step &= ~reach[u]
                frontier[u] = step
                if step:
                    reach[u] |= step
                    grown = True
            if not grown:
                break
        return reach

    def ratings(self) -> np.ndarray:
        """Bradley-Terry ratings per node (insertion order), MAP under a Gaussian prior.

        Fitted on the direct answers (human and auto, with their weights), the
        contradicted answers (which the DAG rejected but which are evidence all the same)
        and the "equal" answers (a 0.5 target). With the prior the ratings stay finite on a
        DAG, where the unregularised maximum likelihood diverges.
        """
        from scipy.optimize import minimize

        n = len(self._segment_of)
        if n == 0:
            return np.zeros(0)
        win, lose, w, target = [], [], [], []
        for (u, v), (_, wt) in self._direct.items():
            win.append(u), lose.append(v), w.append(wt), target.append(1.0)
        for c in self.contradictions:  # a rejected "equal" answer is evidence of a tie, not a win
            win.append(self._node_of[c.winner]), lose.append(self._node_of[c.loser]), w.append(1.0)
            target.append(0.5 if c.equal else 1.0)
        for (a, b), (_, wt) in self._equal.items():
            win.append(a), lose.append(b), w.append(wt), target.append(0.5)
        if not win:
            return np.zeros(n)
        win_i, lose_i = np.asarray(win), np.asarray(lose)
        w_a, t_a = np.asarray(w, dtype=np.float64), np.asarray(target)
        prior = self.rating_prior

        def nll(s: np.ndarray) -> tuple[float, np.ndarray]:
            d = s[win_i] - s[lose_i]  # log-odds that the recorded winner wins
            # BCE with target t on logit d: softplus(d) - t * d, written stably
            loss = np.sum(w_a * (np.logaddexp(0.0, d) - t_a * d)) + 0.5 * prior * s @ s
            g_d = w_a * (1.0 / (1.0 + np.exp(-d)) - t_a)
            grad = prior * s
            np.add.at(grad, win_i, g_d)
            np.add.at(grad, lose_i, -g_d)
            return float(loss), grad

        return minimize(nll, np.zeros(n), jac=True, method="L-BFGS-B").x

    def direct_edges(self) -> list[tuple[int, int, EdgeSource, float]]:
        """``(winner, loser, source, weight)`` for every directly given (non-transitive) label."""
        ids = self._segment_of
        return [(ids[u], ids[v], s, w) for (u, v), (s, w) in self._direct.items()]

    def equal_pairs(self) -> list[tuple[int, int, EdgeSource, float]]:
        ids = self._segment_of
        return [(ids[a], ids[b], s, w) for (a, b), (s, w) in self._equal.items()]

    def counts(self) -> dict[str, int]:
        """Label counts by source: human, auto, transitive, equal, contradictions, duplicates."""
        human = sum(1 for s, _ in self._direct.values() if s is EdgeSource.HUMAN)
        auto = len(self._direct) - human
        return {
            "human": human,
            "auto": auto,
            "transitive": self._n_closure - len(self._direct) + self.num_inferred_ties(),
            "equal": len(self._equal),
            "contradictions": len(self.contradictions),
            "duplicates": self.n_duplicates,
        }

    def num_inferred(self) -> int:
        """Inferred (transitive) pairs that :meth:`training_edges` exports: the closure's, or
        with ``max_depth`` only those within that many direct edges."""
        if self.max_depth is None:
            return self._n_closure - len(self._direct) + self.num_inferred_ties()
        if self.max_depth == 1:
            return 0
        return sum(m.bit_count() for m in self._reach_within(self.max_depth)) - len(self._direct)

    def num_inferred_ties(self) -> int:
        """Tied pairs the tie closure inferred (not answered "equal" directly)."""
        return self._n_tied - len(self._equal) if self.equal_closure else 0

    def _tied_inferred_pairs(self) -> list[tuple[int, int]]:
        """Node pairs ``(a, b)``, a < b, tied through their class but not answered "equal"."""
        pairs, seen = [], set()
        for _node, cls in enumerate(self._cls):
            if cls in seen or cls & (cls - 1) == 0:  # visited, or a class of one
                continue
            seen.add(cls)
            members = list(_bits(cls))
            pairs += [(a, b) for i, a in enumerate(members) for b in members[i + 1:] if (a, b) not in self._equal]
        return pairs

    def num_edges(self) -> int:
        """Number of ordered pairs in the closure (direct + transitive)."""
        return self._n_closure

    def training_edges(self, include_transitive: bool = True, include_equal: bool = True) -> TensorDict:
        """The training label set as a preference batch ``[B]``.

        Keys: ``seg_0``, ``seg_1`` (segment ids), ``label`` (``0.`` = seg_0 preferred,
        ``0.5`` = equal; with ``propagation="ratings"`` an inferred pair's label is the
        probability that seg_1 is preferred), ``source`` (int code, see ``SOURCE_CODES``)
        and ``weight``. Ordered pairs are exported winner-first; the Bradley-Terry loss is
        symmetric in the order. Inferred pairs are the closure's, or with ``max_depth`` those
        within that many direct edges.

        Args:
            include_transitive: export the closure's inferred pairs too (``False`` gives the
                "no transitivity" ablation's training set).
            include_equal: export "equal" answers as 0.5 labels.
        """
        seg_0: list[np.ndarray] = []
        seg_1: list[np.ndarray] = []
        source: list[np.ndarray] = []
        weight: list[np.ndarray] = []
        label: list[np.ndarray] = []
        ids = np.asarray(self._segment_of, dtype=np.int64)
        if include_transitive and self.max_depth != 1:
            direct_by_node: dict[int, list[tuple[int, EdgeSource, float]]] = {}
            for (u, v), (s, w) in self._direct.items():
                direct_by_node.setdefault(u, []).append((v, s, w))
            pairs = (self._closure_pairs_by_node() if self.max_depth is None
                     else self._unpack(self._reach_within(self.max_depth)))
            ratings = self.ratings() if self.propagation == "ratings" else None
            for a, losers in pairs:
                if not losers.size:
                    continue
                src = np.full(losers.size, SOURCE_CODES[EdgeSource.TRANSITIVE], dtype=np.int64)
                w = np.full(losers.size, self.transitive_weight, dtype=np.float32)
                if ratings is None:
                    lab = np.zeros(losers.size, dtype=np.float32)
                else:  # P(seg_1 = loser preferred) under the ratings
                    lab = (1.0 / (1.0 + np.exp(ratings[a] - ratings[losers]))).astype(np.float32)
                # losers is sorted: locate this node's direct labels in it (O(direct edges))
                for b, s, wt in direct_by_node.get(a, ()):
                    j = int(np.searchsorted(losers, b))
                    src[j], w[j], lab[j] = SOURCE_CODES[s], wt, 0.0
                seg_0.append(np.full(losers.size, ids[a]))
                seg_1.append(ids[losers])
                source.append(src)
                weight.append(w)
                label.append(lab)
        else:
            for (u, v), (s, w) in self._direct.items():
                seg_0.append(ids[[u]])
                seg_1.append(ids[[v]])
                source.append(np.array([SOURCE_CODES[s]]))
                weight.append(np.array([w], dtype=np.float32))
                label.append(np.zeros(1, dtype=np.float32))
        if include_equal:
            for (a, b), (s, w) in self._equal.items():
                seg_0.append(ids[[a]])
                seg_1.append(ids[[b]])
                source.append(np.array([SOURCE_CODES[s]]))
                weight.append(np.array([w], dtype=np.float32))
                label.append(np.full(1, 0.5, dtype=np.float32))
            tied = self._tied_inferred_pairs() if include_transitive and self.max_depth is None else []
            if tied:  # the tie closure's inferred "equal" pairs
                pair = np.asarray(tied, dtype=np.int64)
                seg_0.append(ids[pair[:, 0]])
                seg_1.append(ids[pair[:, 1]])
                source.append(np.full(len(tied), SOURCE_CODES[EdgeSource.TRANSITIVE], dtype=np.int64))
                weight.append(np.full(len(tied), self.transitive_weight, dtype=np.float32))
                label.append(np.full(len(tied), 0.5, dtype=np.float32))

        def cat(parts, dtype):
            return torch.as_tensor(np.concatenate(parts) if parts else np.empty(0), dtype=dtype)

        out = TensorDict(
            {
                "seg_0": cat(seg_0, torch.long),
                "seg_1": cat(seg_1, torch.long),
                "label": cat(label, torch.float32),
                "source": cat(source, torch.long),
                "weight": cat(weight, torch.float32),
            },
            batch_size=[],
        )
        out.batch_size = out["seg_0"].shape
        return out

    # ------------------------------------------------------------------ ranking
    def to_networkx(self, closure: bool = False):
        """A ``networkx.DiGraph`` of direct edges (or the closure), winner -> loser."""
        import networkx as nx

        g = nx.DiGraph()
        g.add_nodes_from(self._segment_of)
        if closure:
            g.add_edges_from(self.closure_edges())
        else:
            for w, lo, s, wt in self.direct_edges():
                g.add_edge(w, lo, source=s.value, weight=wt)
        return g

    def pagerank(self, alpha: float = 0.85) -> dict[int, float]:
        """PageRank of each segment on the loser -> winner graph (winners collect rank)."""
        import networkx as nx

        if not self._segment_of:
            return {}
        return nx.pagerank(self.to_networkx().reverse(copy=False), alpha=alpha)

    def top_k(self, k: int) -> list[int]:
        """The ``k`` best-ranked segment ids by PageRank (ties broken by insertion order)."""
        rank = self.pagerank()
        order = sorted(self._segment_of, key=lambda s: (-rank[s], self._node_of[s]))
        return order[:k]

    # ------------------------------------------------------------------ checkpoint
    def settings(self) -> dict:
        """The constructor arguments (how inferred pairs are exported)."""
        return {"transitive_weight": self.transitive_weight, "max_depth": self.max_depth,
                "propagation": self.propagation, "rating_prior": self.rating_prior,
                "equal_closure": self.equal_closure}

    def state_dict(self) -> dict:
        return {
            **self.settings(),
            "segment_of": list(self._segment_of),
            "direct": [(u, v, s.value, w) for (u, v), (s, w) in self._direct.items()],
            "equal": [(a, b, s.value, w) for (a, b), (s, w) in self._equal.items()],
            "contradictions": [(c.winner, c.loser, c.source.value, c.equal) for c in self.contradictions],
            "n_duplicates": self.n_duplicates,
            "duplicates_by_source": dict(self.duplicates_by_source),
            "store": self.store.state_dict(),
        }

    def load_state_dict(self, state: dict) -> None:
        """Rebuilds the graph (and its closure) from :meth:`state_dict`."""
        self.__init__(transitive_weight=state["transitive_weight"], max_depth=state["max_depth"],
                      propagation=state["propagation"], rating_prior=state["rating_prior"],
                      equal_closure=state["equal_closure"])
        self.store.load_state_dict(state["store"])
        for sid in state["segment_of"]:
            self.add_node(sid)
        for u, v, s, w in state["direct"]:
            self.add_edge(self._segment_of[u], self._segment_of[v], source=s, weight=w)
        for a, b, s, w in state["equal"]:
            self.add_equal(self._segment_of[a], self._segment_of[b], source=s, weight=w)
        self.contradictions = [Contradiction(c[0], c[1], EdgeSource(c[2]), *c[3:]) for c in state["contradictions"]]
        self.n_duplicates = state["n_duplicates"]
        self.duplicates_by_source = dict(state["duplicates_by_source"])
