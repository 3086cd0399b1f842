"""Benchmark 1: incremental transitive closure vs recomputing it after each insertion.

    python benchmarks/bench_closure.py            # 100, 1,000, 3,000 and 10,000 nodes (~2 min)
    python benchmarks/bench_closure.py --sizes 100 1000

Two insertion sequences, each a chain of answers consistent with a hidden total order:

* ``root``: SeqRank root pairwise, every new segment compared with the current champion
  (n - 1 edges);
* ``random``: a random DAG, 2 edges per node between random pairs oriented by the order.

For each, ``PreferenceGraph.add_edge`` (the closure kept as ancestor / descendant bitsets)
against the thesis's snippet: ``networkx.DiGraph.add_edge`` then
``networkx.transitive_closure_dag`` after every insertion, both in this process. Up to 1,000
nodes every insertion is timed; at 3,000 the recompute is timed on the last 50 insertions
(the most expensive ones, so its per-insertion figure is an upper bound); above
``--max-recompute`` only the incremental side runs. Prints per-insertion times, the ratio, and
the graph's memory per node (tracemalloc, bitsets included) at each size.
"""
from __future__ import annotations

import argparse
import random
import time
import tracemalloc

import networkx as nx

from pref_torchrl.graph import PreferenceGraph


def insertions(kind: str, n: int, seed: int = 0) -> list[tuple[int, int]]:
    rng = random.Random(seed)
    order = list(range(n))
    rng.shuffle(order)
    rank = {v: i for i, v in enumerate(order)}  # higher rank = better segment
    if kind == "root":
        edges, champion = [], 0
        for s in range(1, n):
            winner, loser = (s, champion) if rank[s] > rank[champion] else (champion, s)
            edges.append((winner, loser))
            champion = winner
        return edges
    edges = set()
    while len(edges) < 2 * n:
        a, b = rng.sample(range(n), 2)
        edges.add((a, b) if rank[a] > rank[b] else (b, a))
    return list(edges)


def time_incremental(n: int, edges) -> tuple[float, float]:
    """Seconds per insertion, and bytes per node held once all edges are in."""
    tracemalloc.start()
    start = time.perf_counter()
    g = PreferenceGraph()
    for i in range(n):
        g.add_node(i)
    for w, lo in edges:
        g.add_edge(w, lo)
    elapsed = time.perf_counter() - start
    current = tracemalloc.get_traced_memory()[0]
    tracemalloc.stop()
    assert len(g.closure_edges()) > 0
    return elapsed / len(edges), current / n


def time_recompute(n: int, edges, sample: int | None) -> float:
    """Seconds per insertion of add_edge + a full closure recompute (over the last ``sample`` only)."""
    g = nx.DiGraph()
    g.add_nodes_from(range(n))
    timed = edges if sample is None else edges[-sample:]
    for w, lo in edges[: len(edges) - len(timed)]:
        g.add_edge(w, lo)  # build up without timing
    start = time.perf_counter()
    for w, lo in timed:
        g.add_edge(w, lo)
        nx.transitive_closure_dag(g)
    return (time.perf_counter() - start) / len(timed)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[100, 1000, 3000, 10000])
    p.add_argument("--max-recompute", type=int, default=3000,
                   help="largest size the recompute baseline runs at (its closure at 10,000 nodes holds tens of "
                        "millions of edges: gigabytes in networkx)")
    args = p.parse_args(argv)
    print(f"{'graph':>6} {'nodes':>6} {'edges':>6} {'incremental us/ins':>19} {'recompute ms/ins':>17} "
          f"{'ratio':>8} {'bytes/node':>11}")
    for kind in ("root", "random"):
        for n in args.sizes:
            edges = insertions(kind, n)
            inc, mem = time_incremental(n, edges)
            if n <= args.max_recompute:
                rec = time_recompute(n, edges, None if n <= 1000 else 50)
                cols = f"{rec * 1e3:>17.2f} {rec / inc:>7.0f}x"
                note = "" if n <= 1000 else " (recompute: the last 50 insertions)"
            else:
                cols, note = f"{'-':>17} {'-':>8}", ""
            print(f"{kind:>6} {n:>6} {len(edges):>6} {inc * 1e6:>19.1f} {cols} {mem:>11.0f}{note}", flush=True)


if __name__ == "__main__":
    main()
