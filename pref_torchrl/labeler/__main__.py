"""Label a saved segment pool in the browser: ``python -m pref_torchrl.labeler --pool DIR``.

    python -m pref_torchrl.labeler --pool ~/.cache/pref_torchrl/pools/cartpole-e60-h200-l50-s10-b40 --budget 30
    # then open http://127.0.0.1:8765/ ; answers go to preferences.jsonl (--log), fsynced one by one

With a --host other than loopback (0.0.0.0: every interface) any machine on the network can
reach the labeler: it warns, and the page opens only at the printed URL, which carries the token.

Pairs of distinct segments are drawn at random from the pool (seeded by ``--seed``, never the
same pair twice). Run the same command again after closing the tab or a crash and it resumes at
the next unanswered pair: the log's pairs must be the ones this seed draws, else it stops and
says so. The log is a human preference dataset: ``teacher=replay teacher.path=...`` answers
from it, and ``PreferenceLog(path).read()`` reads it.
"""
from __future__ import annotations

import argparse
import logging
import random
import sys
from collections import Counter
from pathlib import Path


def pairs_for(num_segments: int, budget: int, seed: int) -> list[tuple[int, int]]:
    """``budget`` distinct unordered pairs of pool rows, in a seeded random order and side."""
    if num_segments < 2:
        raise ValueError(f"a pool of {num_segments} segments has no pairs")
    total = num_segments * (num_segments - 1) // 2
    if budget > total:
        raise ValueError(f"--budget {budget} exceeds the {total} distinct pairs of {num_segments} segments")
    rng, seen, out = random.Random(seed), set(), []
    while len(out) < budget:
        a, b = rng.sample(range(num_segments), 2)
        if (min(a, b), max(a, b)) not in seen:
            seen.add((min(a, b), max(a, b)))
            out.append((a, b))
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--pool", type=Path, required=True, help="a pool directory (pool.json + data), see load_pool")
    p.add_argument("--budget", type=int, default=20, help="pairs to label")
    p.add_argument("--log", type=Path, default=Path("preferences.jsonl"), help="the preference log to write")
    p.add_argument("--media", type=Path, default=None, help="rendered segments (default: <log dir>/media)")
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--port", type=int, default=8765, help="0: any free port")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    if args.budget < 1:
        p.error(f"--budget must be >= 1, got {args.budget}")
    if not 0 <= args.port <= 65535:
        p.error(f"--port must be in [0, 65535], got {args.port}")
    from .server import check_port

    try:
        check_port(args.host, args.port, "--port N")  # a busy port is named now, not as a traceback later
    except ValueError as err:
        p.error(str(err))

    from ..pools.format import load_pool
    from ..teachers import LogLocked, PreferenceLog

    try:
        pool = load_pool(args.pool, env="cartpole")
    except ValueError as err:
        p.error(f"--pool {args.pool}: {err}; only CartPole pools can be labelled here (a MetaWorld pool does not "
                f"record the scenes its segments are drawn from; teacher=human in a run does)")
    obs_shape = tuple(pool.get("observation").shape)
    if len(obs_shape) != 3 or obs_shape[-1] != 4:  # frames are drawn from each step's CartPole state
        p.error(f"--pool {args.pool}: its observations are {list(obs_shape)}, but the labeler draws each frame from "
                "a CartPole state of 4 numbers (x, x_dot, theta, theta_dot): a CartPole pool's observation is "
                "[N, H, 4] (docs/pools.md)")
    pairs = pairs_for(pool.batch_size[0], args.budget, args.seed)
    seg_id = pool.get("segment_id")[:, 0].tolist()
    log = PreferenceLog(args.log)
    try:  # held until the end: a second labeler on this log stops here, naming this one
        with log.lock():
            return _label(p, args, pool, pairs, seg_id, log)
    except LogLocked as err:
        p.error(str(err))


def _label(p, args, pool, pairs, seg_id, log) -> int:
    from . import CHOICES, HumanTeacher, SegmentRenderer

    done = log.read()
    for rec, (a, b) in zip(done, pairs, strict=False):  # the log may hold fewer answers than pairs
        if (rec["seg_0"], rec["seg_1"]) != (seg_id[a], seg_id[b]):
            p.error(f"{args.log} answers other pairs than --pool/--seed draw (query {rec['q']}: "
                    f"{rec['seg_0']} vs {rec['seg_1']}); use another --log or the seed it was made with")
    if len(done) >= args.budget:
        print(f"{args.log}: all {args.budget} pairs are answered")
        return 0
    renderer = SegmentRenderer("cartpole", args.media or args.log.resolve().parent / "media")
    teacher = HumanTeacher(log, renderer, host=args.host, port=args.port, budget=args.budget, lock_log=False)
    # shown beside each query: the answers so far, by kind (counted here, not re-read from the log at every poll)
    tally = Counter({k: 0 for k in CHOICES})
    tally.update(r["choice"] for r in done)
    choice_of = {answer: name for name, answer in CHOICES.items()}  # (label, skipped) -> the button
    teacher.attach(lambda: dict(tally))
    teacher.start()
    print(f"labeling {args.budget - len(done)} pairs of {args.pool} at {teacher.url} (answers: {args.log})", flush=True)
    try:
        for q in range(len(done) + 1, args.budget + 1):
            a, b = pairs[q - 1]
            teacher.first_query = q
            out = teacher(pool[a:a + 1], pool[b:b + 1])
            skipped = bool(out["skipped"][0])
            tally[choice_of[(None if skipped else float(out["label"][0]), skipped)]] += 1
    finally:
        teacher.close()
    print(f"done: {args.budget} answers in {args.log}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
