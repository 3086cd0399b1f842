"""A person as a teacher: each query shown in the local web labeler, answered in the browser.

It lives beside the labeler it drives (the server, the renderer), not in :mod:`pref_torchrl.teachers`: the
teachers sit below the labeler (its server writes :class:`~pref_torchrl.teachers.PreferenceLog`), and the
config layer's :func:`~pref_torchrl.config.make_teacher` builds it for ``teacher=human``.
"""
from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase

from ..graph.segment_store import segment_ids_of
from ..teachers.log import PreferenceLog
from .server import LabelServer

__all__ = ["HumanTeacher"]

logger = logging.getLogger(__name__)


class HumanTeacher:
    """Asks a person through :class:`~pref_torchrl.labeler.LabelServer`, one pair at a time.

    Behind the same interface as :class:`~pref_torchrl.teachers.ScriptedTeacher`: a call with
    ``[B, H]`` segment batches returns ``label`` / ``skipped`` for each pair, blocking until the
    person has answered all ``B``. Each answer is written to the preference log by the server
    before the browser hears "saved" (``logs_itself``: a wrapping
    :class:`~pref_torchrl.teachers.LoggedTeacher` does not write it again, and after a restart
    replays it instead of asking).

    Args:
        log (PreferenceLog | str | Path): the run's preference log.
        renderer: a :class:`~pref_torchrl.labeler.SegmentRenderer` (segments to GIFs, cached).
        host (str): interface of the labeler (``127.0.0.1``: this machine only; any other host is
            reachable from the network: a warning, and the page opens only at the token URL).
        port (int): its port (0: any free one; see :attr:`url`).
        budget (int | None): shown as progress.
        timeout (float | None): seconds to wait for each answer (None: for ever).
        lock_log (bool): hold the log's lock (:meth:`~pref_torchrl.teachers.PreferenceLog.lock`) while the
            labeler runs, so a second labeler on the same log stops at once (False: the caller holds it).

    Examples:
        >>> import tempfile, pathlib
        >>> from pref_torchrl.labeler import HumanTeacher, SegmentRenderer
        >>> d = pathlib.Path(tempfile.mkdtemp())
        >>> teacher = HumanTeacher(d / "preferences.jsonl", SegmentRenderer("cartpole", d / "media"), port=0)
        >>> teacher.first_query   # the next query's number in the log
        1
    """

    logs_itself = True

    def __init__(self, log: PreferenceLog | str | Path, renderer: Any, *, host: str = "127.0.0.1", port: int = 8765,
                 budget: int | None = None, timeout: float | None = None, lock_log: bool = True) -> None:
        self.server = LabelServer(log, host=host, port=port, budget=budget)
        self.renderer = renderer
        self.timeout = timeout
        self.first_query = 1  # LoggedTeacher sets it before each call (replayed answers count too)
        self._running = False
        self._lock = self.server.log.lock() if lock_log else None

    @property
    def url(self) -> str:
        return self.server.url

    def attach(self, status: Callable[[], dict]) -> None:
        """Shows these counters beside each query (the trainer passes the collector's counts)."""
        self.server.status = status

    def set_return_scale(self, *args: Any) -> None:
        """A person needs no return scale (scripted teachers' skip/equal thresholds)."""

    def start(self) -> HumanTeacher:
        if not self._running:
            if self._lock is not None:
                self._lock.acquire()  # LogLocked: another labeler writes this log
            self.server.answered = self.first_query - 1  # a resumed run's replayed answers count as answered
            try:
                self.server.start()
            except BaseException:
                if self._lock is not None:
                    self._lock.release()
                raise
            self._running = True
        return self

    def close(self) -> None:
        if self._running:
            self.server.stop()
            if self._lock is not None:
                self._lock.release()
            self._running = False

    def __call__(self, seg_0: TensorDictBase, seg_1: TensorDictBase) -> TensorDict:
        self.start()
        ids_0, ids_1 = segment_ids_of(seg_0).tolist(), segment_ids_of(seg_1).tolist()
        n = len(ids_0)
        labels = torch.full((n,), float("nan"))
        skipped = torch.zeros(n, dtype=torch.bool)
        for i in range(n):
            q = self.first_query + i
            media = self.renderer.path(seg_0[i]), self.renderer.path(seg_1[i])  # rendered before it is shown
            rec = self.server.ask(q, ids_0[i], ids_1[i], *media, timeout=self.timeout)
            skipped[i] = bool(rec["skipped"])
            if not rec["skipped"]:
                labels[i] = float(rec["label"])
            logger.info("query %d: segment %d vs %d -> %s", q, ids_0[i], ids_1[i], rec["choice"])
        self.first_query += n
        return TensorDict({"label": labels, "skipped": skipped}, batch_size=[n])

    def state_dict(self) -> dict:
        return {"first_query": self.first_query}

    def load_state_dict(self, state: dict) -> None:
        self.first_query = int(state.get("first_query", 1))
