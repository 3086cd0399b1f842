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
"""
from __future__ import annotations

import logging
from dataclasses import dataclass
from enum import Enum
from typing import Iterator

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase

from .segment_store import SegmentStore, segment_ids_of

__all__ = ["PreferenceGraph", "EdgeSource", "AddOutcome", "Contradiction", "SOURCE_CODES"]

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
    """A rejected label: ``winner > loser`` was claimed while the closure holds ``loser > winner``."""

    winner: int
    loser: int
    source: EdgeSource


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
    """

    def __init__(self, transitive_weight: float = 1.0) -> None:
        if not 0.0 < transitive_weight <= 1.0:
            raise ValueError(f"transitive_weight must be in (0, 1], got {transitive_weight}")
        self.transitive_weight = float(transitive_weight)
        self.store = SegmentStore()
        self._node_of: dict[int, int] = {}
        self._segment_of: list[int] = []
        self._desc: list[int] = []  # bit j set: node i beats node j (closure)
        self._anc: list[int] = []  # bit j set: node j beats node i (closure)
        self._direct: dict[tuple[int, int], tuple[EdgeSource, float]] = {}
        self._equal: dict[tuple[int, int], tuple[EdgeSource, float]] = {}
        self.contradictions: list[Contradiction] = []
        self.n_duplicates = 0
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

    def add_equal(self, seg_0: int, seg_1: int, source: str | EdgeSource = EdgeSource.HUMAN, weight: float = 1.0) -> AddOutcome:
        """Stores an "equally preferable" answer (soft label 0.5, outside the closure)."""
        src = _source(source)
        if int(seg_0) == int(seg_1):
            raise ValueError(f"a segment cannot be compared with itself (segment_id={seg_0})")
        a, b = self.add_node(seg_0), self.add_node(seg_1)
        key = (min(a, b), max(a, b))
        if key in self._equal:
            self.n_duplicates += 1
            return AddOutcome.DUPLICATE
        self._equal[key] = (src, float(weight))
        return AddOutcome.EQUAL

    def add_edge(self, winner: int, loser: int, source: str | EdgeSource = EdgeSource.HUMAN, weight: float = 1.0) -> AddOutcome:
        """Adds ``winner > loser`` and its transitive consequences, unless it contradicts them."""
        src = _source(source)
        if src is EdgeSource.TRANSITIVE:
            raise ValueError("transitive labels are derived by the graph; add human or auto labels")
        if not weight > 0:
            raise ValueError(f"weight must be > 0, got {weight}")
        if int(winner) == int(loser):
            raise ValueError(f"a segment cannot be preferred to itself (segment_id={winner})")
        u, v = self.add_node(winner), self.add_node(loser)
        if (self._desc[v] >> u) & 1:
            self.contradictions.append(Contradiction(int(winner), int(loser), src))
            logger.debug("contradiction: %s > %s rejected (closure holds the opposite)", winner, loser)
            return AddOutcome.CONTRADICTION
        if (u, v) in self._direct:
            self.n_duplicates += 1
            return AddOutcome.DUPLICATE
        implied = bool((self._desc[u] >> v) & 1)
        self._direct[(u, v)] = (src, float(weight))
        if implied:
            return AddOutcome.UPGRADED
        above = self._anc[u] | (1 << u)
        below = self._desc[v] | (1 << v)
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
        n = len(self._segment_of)
        nbytes = max(1, (n + 7) // 8)
        for a in range(n):
            mask = self._desc[a]
            if not mask:
                yield a, np.empty(0, dtype=np.int64)
                continue
            bits = np.unpackbits(np.frombuffer(mask.to_bytes(nbytes, "little"), dtype=np.uint8), bitorder="little")
            yield a, np.flatnonzero(bits[:n])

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
            "transitive": self._n_closure - len(self._direct),
            "equal": len(self._equal),
            "contradictions": len(self.contradictions),
            "duplicates": self.n_duplicates,
        }

    def num_edges(self) -> int:
        """Number of ordered pairs in the closure (direct + transitive)."""
        return self._n_closure

    def training_edges(self, include_transitive: bool = True, include_equal: bool = True) -> TensorDict:
        """The training label set as a preference batch ``[B]``.

        Keys: ``seg_0``, ``seg_1`` (segment ids), ``label`` (``0.`` = seg_0 preferred,
        ``0.5`` = equal), ``source`` (int code, see ``SOURCE_CODES``) and ``weight``.
        Ordered pairs are exported winner-first; the Bradley-Terry loss is symmetric in the
        order.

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
        if include_transitive:
            direct_by_node: dict[int, list[tuple[int, EdgeSource, float]]] = {}
            for (u, v), (s, w) in self._direct.items():
                direct_by_node.setdefault(u, []).append((v, s, w))
            for a, losers in self._closure_pairs_by_node():
                if not losers.size:
                    continue
                src = np.full(losers.size, SOURCE_CODES[EdgeSource.TRANSITIVE], dtype=np.int64)
                w = np.full(losers.size, self.transitive_weight, dtype=np.float32)
                # losers is sorted: locate this node's direct labels in it (O(direct edges))
                for b, s, wt in direct_by_node.get(a, ()):
                    j = int(np.searchsorted(losers, b))
                    src[j], w[j] = SOURCE_CODES[s], wt
                seg_0.append(np.full(losers.size, ids[a]))
                seg_1.append(ids[losers])
                source.append(src)
                weight.append(w)
                label.append(np.zeros(losers.size, dtype=np.float32))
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
            for w, l, s, wt in self.direct_edges():
                g.add_edge(w, l, source=s.value, weight=wt)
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
    def state_dict(self) -> dict:
        return {
            "transitive_weight": self.transitive_weight,
            "segment_of": list(self._segment_of),
            "direct": [(u, v, s.value, w) for (u, v), (s, w) in self._direct.items()],
            "equal": [(a, b, s.value, w) for (a, b), (s, w) in self._equal.items()],
            "contradictions": [(c.winner, c.loser, c.source.value) for c in self.contradictions],
            "n_duplicates": self.n_duplicates,
            "store": self.store.state_dict(),
        }

    def load_state_dict(self, state: dict) -> None:
        """Rebuilds the graph (and its closure) from :meth:`state_dict`."""
        self.__init__(transitive_weight=state["transitive_weight"])
        self.store.load_state_dict(state["store"])
        for sid in state["segment_of"]:
            self.add_node(sid)
        for u, v, s, w in state["direct"]:
            self.add_edge(self._segment_of[u], self._segment_of[v], source=s, weight=w)
        for a, b, s, w in state["equal"]:
            self.add_equal(self._segment_of[a], self._segment_of[b], source=s, weight=w)
        self.contradictions = [Contradiction(w, l, EdgeSource(s)) for w, l, s in state["contradictions"]]
        self.n_duplicates = state["n_duplicates"]
