"""Prints the thesis's checkpoint 1-4 figures (the setups the tests assert on).

    python launch/checkpoints.py     # launch/checkpoints.py from a checkout

The checks themselves are :mod:`pref_torchrl.validation`; :func:`lines` gives the printed lines.

Examples:
    >>> from checkpoints import lines
    >>> callable(lines)
    True
"""
from __future__ import annotations

from collections.abc import Iterator

__all__ = ["lines", "main"]


def lines() -> Iterator[str]:
    """One line per checkpoint figure (1: seeds 0-1, 2, 3: seeds 0-2 under both rules, 4), as computed."""
    from pref_torchrl.validation import augmentation_check, calibration_check, dethroning_check, ucb_lcb_check

    for seed in (0, 1):
        c = calibration_check(seed)
        yield (f"checkpoint 1 (seed {seed}): r(P(win)(1-P(win)), pair error) = {c['pair_r']:.3f}; "
               f"per-segment r(s, |affine(mu) - R|) = {c['segment_r']:.3f}")
    yield f"checkpoint 2: closure edges / direct edges after 100 insertions = {augmentation_check()[-1]:.2f}"
    for seed in (0, 1, 2):
        for rule in ("thesis", "paired"):
            precision, count = ucb_lcb_check(seed, rule=rule)
            yield (f"checkpoint 3 (seed {seed}, {rule} rule, beta 3): precision {precision:.3f} "
                   f"on {count} of 400 held-out pairs")
    p = dethroning_check()
    yield f"checkpoint 4: top-10 dethroning picks have P(win) in [{p.min():.3f}, {p.max():.3f}]"


def main(argv: list[str] | None = None) -> int:
    """Prints :func:`lines` as they are computed."""
    import argparse

    argparse.ArgumentParser(prog="python launch/checkpoints.py",
                            description=__doc__.splitlines()[0]).parse_args(argv)
    for line in lines():
        print(line, flush=True)  # the CLI's own output
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
