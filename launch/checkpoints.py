"""Prints the thesis's checkpoint 1-4 figures (the same setups the tests assert on).

    .venv/bin/python launch/checkpoints.py
"""
from __future__ import annotations

import math
import random

import torch

from pref_torchrl.acquisition import CHALLENGER_WINS, UNCERTAIN, ActiveDethroning, UCBLCBFilter, win_probability
from pref_torchrl.envs import make_pair_dataset
from pref_torchrl.graph import PreferenceGraph
from pref_torchrl.metrics import auto_label_precision, pearson_r
from pref_torchrl.reward import EnsembleTrainer, RewardEnsemble


def checkpoint1(seed: int) -> tuple[float, float]:
    segs, pairs = make_pair_dataset(num_pairs=1000, horizon=5, seed=seed)
    train, test = pairs[:800], pairs[800:]
    ens = RewardEnsemble(2, 1, num_members=5, seed=seed)
    EnsembleTrainer(ens, lr=1e-3, max_steps=150, seed=seed).train(train, segs)
    with torch.no_grad():
        r = ens.segment_returns(segs)
    r0, r1 = r[:, test["seg_0"]], r[:, test["seg_1"]]
    s_delta = torch.sqrt(r0.var(0) + r1.var(0))
    p_win = 0.5 * (1 + torch.erf((r1.mean(0) - r0.mean(0)) / s_delta / math.sqrt(2)))
    pair_err = (torch.sigmoid(r1 - r0).mean(0) - test["label"]).abs()
    # the thesis's literal per-segment version: s(sigma) vs |a * mu + b - R_true| (affine fit on train)
    mu, s = r.mean(0), r.std(0)
    true = torch.cat([pairs["return_0"], pairs["return_1"]])[torch.argsort(torch.cat([pairs["seg_0"], pairs["seg_1"]]))]
    tr = torch.cat([train["seg_0"], train["seg_1"]])
    te = torch.cat([test["seg_0"], test["seg_1"]])
    coef = torch.linalg.lstsq(torch.stack([mu[tr], torch.ones(len(tr))], 1), true[tr, None]).solution.squeeze()
    seg_err = (coef[0] * mu + coef[1] - true).abs()
    return pearson_r(p_win * (1 - p_win), pair_err), pearson_r(s[te], seg_err[te])


def checkpoint2() -> float:
    rng = random.Random(0)
    order = list(range(60))
    rng.shuffle(order)
    rank = {v: i for i, v in enumerate(order)}
    g = PreferenceGraph()
    while g.counts()["human"] < 100:
        a, b = rng.sample(range(60), 2)
        g.add_edge(*((a, b) if rank[a] < rank[b] else (b, a)))
    return g.num_edges() / g.counts()["human"]


def checkpoint3(seed: int, rule: str) -> tuple[float, int]:
    segs, pairs = make_pair_dataset(num_pairs=500, horizon=5, seed=seed)
    ens = RewardEnsemble(2, 1, num_members=5, seed=seed)
    EnsembleTrainer(ens, lr=1e-3, max_steps=150, seed=seed).train(pairs[:100], segs)
    held = pairs[100:]
    with torch.no_grad():
        r = ens.segment_returns(segs)
    d = UCBLCBFilter(beta=3.0, rule=rule).decide_pairs(r[:, held["seg_0"]], r[:, held["seg_1"]])
    decided = d != UNCERTAIN
    return auto_label_precision((d[decided] == CHALLENGER_WINS).float(), held["label"][decided])


def checkpoint4() -> tuple[float, float]:
    target = torch.linspace(0.005, 0.995, 100)
    mu = torch.erfinv(2 * target - 1) * math.sqrt(2) * math.sqrt(2)
    base = torch.randn(5, 100, generator=torch.Generator().manual_seed(0))
    cands = mu + (base - base.mean(0)) / base.std(0)
    d = torch.randn(5, generator=torch.Generator().manual_seed(1))
    defender = (d - d.mean()) / d.std()
    p = win_probability(defender, cands)
    top = torch.topk(ActiveDethroning().scores(defender, cands), 10).indices
    return float(p[top].min()), float(p[top].max())


if __name__ == "__main__":
    for seed in (0, 1):
        pair_r, seg_r = checkpoint1(seed)
        print(f"checkpoint 1 (seed {seed}): r(P(win)(1-P(win)), pair error) = {pair_r:.3f}; "
              f"per-segment r(s, |affine(mu) - R|) = {seg_r:.3f}")
    print(f"checkpoint 2: closure edges / direct edges after 100 insertions = {checkpoint2():.2f}")
    for seed in (0, 1, 2):
        for rule in ("thesis", "paired"):
            prec, n = checkpoint3(seed, rule)
            print(f"checkpoint 3 (seed {seed}, {rule} rule, beta 3): precision {prec:.3f} on {n} of 400 held-out pairs")
    lo, hi = checkpoint4()
    print(f"checkpoint 4: top-10 dethroning picks have P(win) in [{lo:.3f}, {hi:.3f}]")
