"""Prints the thesis's checkpoint 1-4 figures (the setups the tests assert on).

    .venv/bin/python launch/checkpoints.py
"""
from __future__ import annotations

from pref_torchrl.validation import augmentation_check, calibration_check, dethroning_check, ucb_lcb_check

if __name__ == "__main__":
    for seed in (0, 1):
        c = calibration_check(seed)
        print(f"checkpoint 1 (seed {seed}): r(P(win)(1-P(win)), pair error) = {c['pair_r']:.3f}; "
              f"per-segment r(s, |affine(mu) - R|) = {c['segment_r']:.3f}")
    print(f"checkpoint 2: closure edges / direct edges after 100 insertions = {augmentation_check()[-1]:.2f}")
    for seed in (0, 1, 2):
        for rule in ("thesis", "paired"):
            precision, count = ucb_lcb_check(seed, rule=rule)
            print(f"checkpoint 3 (seed {seed}, {rule} rule, beta 3): precision {precision:.3f} "
                  f"on {count} of 400 held-out pairs")
    p = dethroning_check()
    print(f"checkpoint 4: top-10 dethroning picks have P(win) in [{p.min():.3f}, {p.max():.3f}]")
