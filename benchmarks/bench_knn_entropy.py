"""Benchmark 4: kNN state-entropy reward for 1,024 states against a 100k-state reference.

    python benchmarks/bench_knn_entropy.py        # ~1 min

PEBBLE's intrinsic reward needs each state's k-th nearest neighbour (k = 5) in a large
reference set. ``kth_neighbour_distance`` works through the queries in chunks, so it never
holds more than ``chunk x reference`` distances. Each setting runs in a fresh subprocess,
so the process's peak resident memory (``ru_maxrss``) can be read before and after: the
difference is the peak the computation added. The baseline is the plain
``torch.cdist(q, ref).topk(k)`` in float32, run in the same way. Inputs are MetaWorld-sized
(39-D states).
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

SNIPPET = """
import json, resource, time, torch
torch.manual_seed(0)
q, ref = torch.randn({n}, {d}), torch.randn({m}, {d})
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
start = time.perf_counter()
for _ in range({reps}):
    if {chunk} == 0:
        out = torch.cdist(q, ref).topk({k}, dim=1, largest=False).values[:, -1]
    else:
        from pref_torchrl.transforms.state_entropy import kth_neighbour_distance
        out = kth_neighbour_distance(q, ref, {k}, chunk_size={chunk})
elapsed = (time.perf_counter() - start) / {reps}
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({{"seconds": elapsed, "peak_added_mib": (peak - base) / 1024, "mean": float(out.mean())}}))
"""


def run(chunk: int, n: int, m: int, d: int, k: int, reps: int) -> dict:
    code = SNIPPET.format(n=n, m=m, d=d, k=k, chunk=chunk, reps=reps)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--batch", type=int, default=1024)
    p.add_argument("--reference", type=int, default=100_000)
    p.add_argument("--dim", type=int, default=39)
    p.add_argument("--k", type=int, default=5)
    p.add_argument("--reps", type=int, default=3)
    p.add_argument("--chunks", type=int, nargs="+", default=[1024, 256, 64])
    args = p.parse_args(argv)
    base = run(0, args.batch, args.reference, args.dim, args.k, args.reps)
    print(f"{args.batch} queries x {args.reference} reference states, {args.dim}-D, k={args.k}")
    print(f"{'method':>34} {'ms per batch':>13} {'time vs plain':>14} {'peak added MiB':>15}")
    print(f"{'plain cdist + topk (float32)':>34} {base['seconds'] * 1e3:>13.0f} {'1.00x':>14} "
          f"{base['peak_added_mib']:>15.0f}")
    for chunk in args.chunks:
        r = run(chunk, args.batch, args.reference, args.dim, args.k, args.reps)
        print(f"{f'kth_neighbour_distance chunk {chunk}':>34} {r['seconds'] * 1e3:>13.0f} "
              f"{r['seconds'] / base['seconds']:>13.2f}x {r['peak_added_mib']:>15.0f}", flush=True)


if __name__ == "__main__":
    start = time.perf_counter()
    main()
    print(f"({time.perf_counter() - start:.0f} s)")
