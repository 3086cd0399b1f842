"""Wrong labels in a training set, judged by the true returns (numpy only)."""
from __future__ import annotations

from collections.abc import Mapping

import numpy as np

__all__ = ["label_coverage", "label_errors"]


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


def label_coverage(seg_0, seg_1, weight=None) -> dict:
    """How widely a training set's labels spread over the segments.

    The closure of a star (one defender against many challengers) makes many labels that all
    name the defender: the labels are right, yet the reward model learns about few segments.

    Args:
        seg_0, seg_1: the segment ids of each label.
        weight: per-label weights (default 1): the shares below are of the total weight.

    Returns:
        ``labelled_segments``: distinct segments named by a label; ``top_segment_share``: the
        share of the labels' weight that names the most-named segment; ``top5_segment_share``:
        that names one of the five most-named.

    Examples:
        >>> from pref_torchrl.metrics import label_coverage
        >>> c = label_coverage([1, 1, 1, 2], [2, 3, 4, 3])
        >>> c["labelled_segments"], c["top_segment_share"]
        (4, 0.75)
    """
    a = np.asarray(seg_0, dtype=np.int64).reshape(-1)
    b = np.asarray(seg_1, dtype=np.int64).reshape(-1)
    w = np.ones(a.size) if weight is None else np.asarray(weight, dtype=np.float64).reshape(-1)
    if not a.size == b.size == w.size:
        raise ValueError(f"seg_0, seg_1 and weight differ in length: {[a.size, b.size, w.size]}")
    if not a.size:
        return {"labelled_segments": 0, "top_segment_share": float("nan"), "top5_segment_share": float("nan")}
    ids, inverse = np.unique(np.concatenate([a, b]), return_inverse=True)
    mass = np.bincount(inverse, weights=np.concatenate([w, w]), minlength=ids.size)  # weight naming each segment
    top5 = ids[np.argsort(-mass, kind="stable")[:5]]
    total = w.sum()
    names_top5 = np.isin(a, top5) | np.isin(b, top5)
    return {"labelled_segments": int(ids.size), "top_segment_share": float(mass.max() / total),
            "top5_segment_share": float(w[names_top5].sum() / total)}
