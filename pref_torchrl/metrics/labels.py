"""Wrong labels in a training set, judged by the true returns (numpy only)."""
from __future__ import annotations

from collections.abc import Mapping

import numpy as np

__all__ = ["label_errors"]


def label_errors(label, source, weight, return_0, return_1, source_codes: Mapping[str, int] | None = None) -> dict:
    """Wrong labels in a training set, by source, and how far the closure spread them.

    A label is wrong when it puts more than half its probability on the segment with the
    lower true return; pairs whose true returns tie are never wrong, and "equal" (0.5)
    labels are left out. ``wrong_*_mass`` sums ``weight * |label - truth|``, which counts a
    soft or down-weighted wrong label for less. ``spread`` is wrong transitive labels per
    wrong direct (human or auto) label: the thesis's worry that closure amplifies a mistake.

    Args:
        label: ``P(seg_1 preferred)`` per pair. source: int codes (see
            ``pref_torchrl.graph.SOURCE_CODES``). weight: per-pair weights.
        return_0, return_1: true returns of seg_0 and seg_1.
        source_codes: ``{"human": 0, "auto": 1, "transitive": 2}`` by default.

    Examples:
        >>> from pref_torchrl.metrics import label_errors
        >>> e = label_errors([0, 0, 0], [0, 0, 2], [1, 1, 0.8], [1.0, 2.0, 1.0], [2.0, 3.0, 3.0])
        >>> e["wrong_human"], e["wrong_transitive"], e["spread"], round(e["wrong_transitive_mass"], 2)
        (2, 1, 0.5, 0.8)
    """
    codes = dict(source_codes or {"human": 0, "auto": 1, "transitive": 2})
    lab = np.asarray(label, dtype=np.float64).reshape(-1)
    src = np.asarray(source).reshape(-1)
    w = np.asarray(weight, dtype=np.float64).reshape(-1)
    r0 = np.asarray(return_0, dtype=np.float64).reshape(-1)
    r1 = np.asarray(return_1, dtype=np.float64).reshape(-1)
    if not lab.size == src.size == w.size == r0.size == r1.size:
        raise ValueError(f"label, source, weight and returns differ in length: "
                         f"{[lab.size, src.size, w.size, r0.size, r1.size]}")
    decided = (r0 != r1) & (lab != 0.5)
    truth = (r1 > r0).astype(np.float64)
    miss = np.abs(lab - truth)
    wrong = decided & (miss > 0.5)
    out: dict = {}
    for name, code in codes.items():
        mine = src == code
        out[f"labels_{name}"] = int(mine.sum())
        out[f"wrong_{name}"] = int((wrong & mine).sum())
        out[f"wrong_{name}_mass"] = float((w * miss)[decided & mine].sum())
    direct_wrong = out.get("wrong_human", 0) + out.get("wrong_auto", 0)
    out["spread"] = out.get("wrong_transitive", 0) / direct_wrong if direct_wrong else float("nan")
    out["spread_mass"] = out.get("wrong_transitive_mass", 0.0) / direct_wrong if direct_wrong else float("nan")
    return out
