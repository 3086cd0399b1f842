"""A saved preference log as a teacher: rerun an experiment without asking anyone again."""
from __future__ import annotations

from collections import deque
from pathlib import Path

import torch
from tensordict import TensorDict, TensorDictBase

from ..graph.segment_store import segment_ids_of
from .log import PreferenceLog

__all__ = ["ReplayTeacher"]


class ReplayTeacher:
    """Answers each pair as the log answered it (by segment ids, in either order).

    A run with the same seed and settings asks the same pairs, so it is answered exactly as the
    person answered before. A pair asked more than once (``graph=reask``, a repeated PEBBLE pair,
    a person who changed their mind) gets the log's answers to it in the order they were given:
    the first asking the first answer, the second the second. A pair the log never saw, or asked
    more often than the log answers it, is an error naming it (``missing="error"``) or a skipped
    query (``missing="skip"``).

    Args:
        path: a preference log (``preferences.jsonl`` of a run, or of the standalone labeler).
        missing (str): ``"error"`` or ``"skip"``.

    Examples:
        >>> import tempfile, pathlib, torch
        >>> from tensordict import TensorDict
        >>> from pref_torchrl.teachers import PreferenceLog, ReplayTeacher
        >>> path = pathlib.Path(tempfile.mkdtemp()) / "preferences.jsonl"
        >>> PreferenceLog(path).append([{"q": 1, "seg_0": 3, "seg_1": 5, "label": 1.0, "skipped": False}])
        >>> segs = lambda ids: TensorDict({"segment_id": torch.tensor(ids)[:, None]}, [len(ids), 1])
        >>> ReplayTeacher(path)(segs([5]), segs([3]))["label"].tolist()   # the same pair, swapped
        [0.0]
        >>> PreferenceLog(path).append([{"q": 2, "seg_0": 3, "seg_1": 5, "label": 0.0, "skipped": False}])
        >>> teacher = ReplayTeacher(path)   # asked twice: the first answer, then the second
        >>> teacher(segs([3, 3]), segs([5, 5]))["label"].tolist()
        [1.0, 0.0]
    """

    MISSING = ("error", "skip")  #: what to do with a pair the log never saw

    def __init__(self, path: str | Path, missing: str = "error") -> None:
        if missing not in self.MISSING:
            raise ValueError(f"missing={missing!r} is not allowed: one of {list(self.MISSING)}")
        self.path = Path(path)
        if not self.path.is_file():
            raise FileNotFoundError(f"teacher.path={str(path)!r}: no such preference log")
        self.missing = missing
        # per unordered pair (smaller id first), its answers in log order, as P(larger id preferred)
        self.answers: dict[tuple[int, int], deque[float | None]] = {}
        for rec in PreferenceLog(self.path).read():
            a, b = int(rec["seg_0"]), int(rec["seg_1"])
            label = None if rec["skipped"] else float(rec["label"])
            if label is not None and a > b:
                label = 1.0 - label
            self.answers.setdefault((min(a, b), max(a, b)), deque()).append(label)
        self.asked: dict[tuple[int, int], int] = {}  # how often each pair was asked so far
        self.missed = 0

    def set_return_scale(self, *args) -> None:
        """Not needed: the answers are given."""

    def __call__(self, seg_0: TensorDictBase, seg_1: TensorDictBase) -> TensorDict:
        ids_0, ids_1 = segment_ids_of(seg_0).tolist(), segment_ids_of(seg_1).tolist()
        n = len(ids_0)
        labels = torch.full((n,), float("nan"))
        skipped = torch.zeros(n, dtype=torch.bool)
        for i, (a, b) in enumerate(zip(ids_0, ids_1, strict=True)):
            key = (min(a, b), max(a, b))
            self.asked[key] = self.asked.get(key, 0) + 1
            queue = self.answers.get(key)
            if not queue:
                given = self.asked[key] - 1
                if self.missing == "error":
                    why = (f"the log answers it {given} time(s) and this run asks it again" if given else
                           "the run asks another pair than the logged ones (other seed or settings?)")
                    raise KeyError(f"{self.path} has no answer for segments {(a, b)}: {why}; teacher.missing=skip "
                                   "skips such pairs")
                self.missed += 1
                skipped[i] = True
                continue
            label = queue.popleft()
            if label is None:
                skipped[i] = True
            else:
                labels[i] = 1.0 - label if a > b else label
        return TensorDict({"label": labels, "skipped": skipped}, batch_size=[n])
