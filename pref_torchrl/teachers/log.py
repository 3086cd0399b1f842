"""The preference log: every teacher answer on disk before it is used, replayed after a crash.

A checkpoint is written every few queries; answers given after it would be lost with the
process (and a human would be asked again). :class:`LoggedTeacher` wraps any teacher and
appends each answer to a JSONL file, flushed and fsynced, before returning it. After a
restart it hands the logged answers back, in order, for the queries the resumed run asks
again (a seeded run asks the same ones), instead of asking the teacher.

One JSON object per line::

    {"q": 12, "seg_0": 4031, "seg_1": 977, "label": 0.0, "skipped": false, "time": 1765611234.5}

``q`` is the 1-based query number; ``label`` is ``P(seg_1 preferred)`` (0, 0.5 or 1; ``null``
when skipped).

A run's log has a companion, ``<stem>.settings.json``: the settings its answers were given under
(:meth:`PreferenceLog.write_settings`). A rerun in the same directory replays the log only if
its own settings are the same; a log made under other settings, or one that does not say, is
set aside (never deleted) and the teacher is asked afresh, so a new run's summary never holds
another run's answers.
"""
from __future__ import annotations

import json
import logging
import os
import time
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase

from ..graph.segment_store import segment_ids_of
from ..locks import FileLock, Locked
from ..run_settings import differences, with_added_settings

__all__ = ["PreferenceLog", "LoggedTeacher", "LogLocked", "check_record"]

logger = logging.getLogger(__name__)


_KEYS = ("q", "seg_0", "seg_1", "label", "skipped")


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def check_record(rec: Any, where: str) -> dict:
    """Checks one log record's keys and types; returns it.

    ``q``, ``seg_0``, ``seg_1``: integers (q >= 1); ``skipped``: a JSON boolean;
    ``label``: 0, 0.5 or 1, or ``null`` when skipped.

    Raises:
        ValueError: naming ``where`` and the offending key and value.
    """
    if not isinstance(rec, dict):
        raise ValueError(f"{where}: a record must be a JSON object, got {type(rec).__name__}")
    missing = set(_KEYS) - set(rec)
    if missing:
        raise ValueError(f"{where}: record lacks {sorted(missing)}")
    if not (_is_int(rec["q"]) and rec["q"] >= 1):
        raise ValueError(f"{where}: 'q'={rec['q']!r} is not allowed: must be an integer >= 1")
    for key in ("seg_0", "seg_1"):
        if not _is_int(rec[key]):
            raise ValueError(f"{where}: {key!r}={rec[key]!r} is not allowed: must be an integer segment id")
    if not isinstance(rec["skipped"], bool):
        raise ValueError(f"{where}: 'skipped'={rec['skipped']!r} is not allowed: must be true or false")
    label = rec["label"]
    if rec["skipped"]:
        if label is not None:
            raise ValueError(f"{where}: 'label'={label!r} is not allowed for a skipped query: must be null")
    elif isinstance(label, bool) or not isinstance(label, (int, float)) or float(label) not in (0.0, 0.5, 1.0):
        raise ValueError(f"{where}: 'label'={label!r} is not allowed: must be 0, 0.5 or 1 "
                         "(P(seg_1 preferred)), or null with skipped=true")
    return rec


class LogLocked(Locked):
    """Another live labeler writes the preference log."""


def _record_after_fragment(line: str) -> dict | None:
    """The whole record at the end of a line that starts with a cut fragment, if there is one."""
    start = line.rfind('{"q"')
    if start <= 0:
        return None
    try:
        return check_record(json.loads(line[start:]), "")
    except ValueError:
        return None


class PreferenceLog:
    """An append-only JSONL file of teacher answers (see the module docstring for the format).

    Args:
        path: the file (created on the first append).

    Examples:
        >>> import tempfile, pathlib
        >>> from pref_torchrl.teachers import PreferenceLog
        >>> log = PreferenceLog(pathlib.Path(tempfile.mkdtemp()) / "preferences.jsonl")
        >>> log.append([{"q": 1, "seg_0": 3, "seg_1": 5, "label": 1.0, "skipped": False}])
        >>> [(r["q"], r["label"]) for r in log.read()]
        [(1, 1.0)]
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)

    def lock(self) -> FileLock:
        """An exclusive lock on the log (``<log>.lock``) for a labeler's lifetime: a second labeler on the
        same log stops at once, naming the first, instead of recording other answers to the same queries.

        Raises:
            LogLocked: on entry, when another live process holds the log.
        """
        def busy(holder: dict) -> str:
            return (f"preference log {self.path} is being written by another labeler (pid {holder.get('pid', '?')} "
                    f"on {holder.get('host', '?')}, since {holder.get('started', '?')}); two labelers on one log "
                    "would record different answers to the same queries: use another --log, or close that one")

        return FileLock(self.path.with_name(self.path.name + ".lock"), busy, LogLocked)

    @property
    def settings_path(self) -> Path:
        """``<stem>.settings.json`` beside the log: the settings its answers were given under."""
        return self.path.with_name(f"{self.path.stem}.settings.json")

    def read_settings(self) -> dict | None:
        """The settings recorded beside the log, or None (none recorded, or the file is unreadable)."""
        try:
            data = json.loads(self.settings_path.read_text())
        except (OSError, ValueError):
            return None
        return data.get("settings") if isinstance(data, dict) and isinstance(data.get("settings"), dict) else None

    def write_settings(self, settings: dict) -> None:
        """Records ``settings`` beside the log (atomically: a temp file, fsynced, then renamed)."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.settings_path.with_name(self.settings_path.name + ".tmp")
        with open(tmp, "w") as f:
            f.write(json.dumps({"log": self.path.name, "settings": settings}, indent=1, sort_keys=True,
                               default=str))
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, self.settings_path)

    def read(self) -> list[dict]:
        """All complete records, checked; a last line cut short by a crash is dropped with a warning.

        A line that holds a cut fragment followed by a whole record (what an earlier version
        wrote when it appended after a crash-cut line) gives back the whole record, with a warning.

        Raises:
            ValueError: a record that is not JSON (other than a cut last line), lacks a key, or
                holds a value of the wrong type (the file, line and key are named).
        """
        if not self.path.exists():
            return []
        records = []
        lines = self.path.read_text().splitlines()
        for i, line in enumerate(lines):
            if not line.strip():
                continue
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                rec = _record_after_fragment(line)
                if rec is not None:
                    logger.warning("%s, line %d: a record followed a cut fragment on the same line; "
                                   "the record is kept, the fragment ignored", self.path, i + 1)
                elif i == len(lines) - 1:  # the write the crash interrupted
                    logger.warning("%s: dropping a truncated last line", self.path)
                    break
                else:
                    raise ValueError(f"{self.path}, line {i + 1}: not a JSON record: {line[:80]!r}") from None
            records.append(check_record(rec, f"{self.path}, line {i + 1}"))
        return records

    def append(self, records: list[dict]) -> None:
        """Appends records and forces them to disk (flush + fsync) before returning.

        A last line cut short by a crash or a full disk is first moved to a
        ``<stem>.fragment-N.txt`` file beside the log (nothing is deleted), so the new records
        start on a line of their own. If the write fails (a full disk), the log is cut back to
        what it held before and the error is raised: no half-written answer stays behind.
        """
        if not records:
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        text = "".join(json.dumps(rec, allow_nan=False) + "\n" for rec in records)
        with open(self.path, "a+b") as f:
            self._repair_cut_line(f)
            start = f.seek(0, os.SEEK_END)
            try:
                f.write(text.encode())
                f.flush()
                os.fsync(f.fileno())
            except OSError:
                try:  # take the partial write back so the next answer starts on a clean line
                    f.truncate(start)
                    os.fsync(f.fileno())
                except OSError:  # pragma: no cover - the next append repairs it
                    pass
                raise

    def _repair_cut_line(self, f) -> None:
        """Ends the file on a line boundary: a cut last line is moved aside (or closed, if it is whole)."""
        size = f.seek(0, os.SEEK_END)
        if size == 0:
            return
        f.seek(size - 1)
        if f.read(1) == b"\n":
            return
        # read back to the last newline: the tail after it is the cut line
        block = 4096
        pos = size
        tail = b""
        while pos > 0:
            step = min(block, pos)
            pos -= step
            f.seek(pos)
            chunk = f.read(step)
            nl = chunk.rfind(b"\n")
            if nl >= 0:
                tail = chunk[nl + 1:] + tail
                pos += nl + 1
                break
            tail = chunk + tail
        try:  # a whole record whose newline the crash cut: keep it (read() already counts it)
            check_record(json.loads(tail), "")
            f.seek(size)
            f.write(b"\n")
            f.flush()
            os.fsync(f.fileno())
            return
        except (ValueError, UnicodeDecodeError):
            pass
        n = 0
        while (aside := self.path.with_name(f"{self.path.stem}.fragment-{n}.txt")).exists():
            n += 1
        with open(aside, "wb") as g:  # on disk before the log lets go of it
            g.write(tail)
            g.flush()
            os.fsync(g.fileno())
        f.truncate(pos)
        f.flush()
        os.fsync(f.fileno())
        logger.warning("%s: a last line cut short (%d bytes) was moved to %s before appending", self.path,
                       len(tail), aside)

    def set_aside(self, keep: int, reason: str, *, with_settings: bool = False) -> Path | None:
        """Keeps the first ``keep`` records; moves the rest to a ``.stale-N.jsonl`` file beside it.

        Nothing is deleted: the moved answers stay on disk. The log is rewritten atomically.
        ``with_settings`` also moves the settings file beside the stale file
        (``.stale-N.settings.json``): the whole log was given under those settings.
        """
        records = self.read()
        if len(records) <= keep:
            return None
        n = 0
        while (stale := self.path.with_name(f"{self.path.stem}.stale-{n}.jsonl")).exists():
            n += 1
        stale.write_text("".join(json.dumps(r) + "\n" for r in records[keep:]))
        if with_settings and self.settings_path.exists():
            os.replace(self.settings_path, stale.with_name(f"{stale.stem}.settings.json"))
        tmp = self.path.with_name(self.path.name + ".tmp")
        tmp.write_text("".join(json.dumps(r) + "\n" for r in records[:keep]))
        os.replace(tmp, self.path)
        logger.warning("%s: %d answers moved to %s (%s)", self.path, len(records) - keep, stale, reason)
        return stale


class LoggedTeacher:
    """Wraps a teacher: answers are logged before they are returned, and replayed after a restart.

    On :meth:`load_state_dict` (a resume) the answers logged after the checkpoint's query
    count become a replay queue. Each later query whose pair matches the head of the queue
    gets the logged answer without asking the teacher; a teacher that defines
    ``replayed(seg_0, seg_1)`` (scripted teachers do) is told, so its random stream stays
    where an uninterrupted run would have it. A teacher with ``logs_itself`` (the human
    labeler, which writes each answer before the browser hears it was saved) is not logged
    twice. A query that does not match (the resumed run
    took another path) ends the replay: the unused answers are set aside in a stale file
    and the teacher is asked.

    Given ``settings`` (what the run's answers depend on: the teacher, the seed, the method,
    the pool...), a log is replayed only if it was written under the same settings
    (:meth:`PreferenceLog.read_settings`); one written under others, or one that does not say
    which, is set aside whole, with a warning naming the differing keys, and the teacher is
    asked afresh. A replayed answer a scripted teacher would now give differently is counted
    (:attr:`replay_mismatches`) and logged as a warning naming the query.

    Args:
        teacher: the teacher to ask (any :class:`~pref_torchrl.teachers.Teacher`).
        log (PreferenceLog | str | Path): where answers go.
        resume (bool): replay the log from its start (a run that restarts without a
            checkpoint); otherwise a non-empty log is set aside and a fresh one begun.
        settings (dict | None): the settings the answers are given under (plain JSON values),
            recorded beside the log and compared on a resume; None: not checked.

    Attributes:
        num_replayed (int): answers taken from the log instead of the teacher.
        replay_mismatches (int): replayed answers the wrapped teacher would now give differently.
        set_aside_logs (list[Path]): the stale files this teacher moved logged answers to (a log of other
            settings, or the rest of one after the resumed run asked another query).

    Examples:
        >>> import tempfile, pathlib, torch
        >>> from tensordict import TensorDict
        >>> from pref_torchrl.teachers import LoggedTeacher, ScriptedTeacher
        >>> def segs(ids, r):  # one-step segments with ids and true rewards
        ...     return TensorDict({"segment_id": torch.tensor(ids)[:, None],
        ...                        ("next", "reward"): torch.tensor(r)[:, None, None]}, [len(ids), 1])
        >>> path = pathlib.Path(tempfile.mkdtemp()) / "preferences.jsonl"
        >>> teacher = LoggedTeacher(ScriptedTeacher("oracle"), path)
        >>> teacher(segs([1, 2], [0.0, 5.0]), segs([3, 4], [1.0, 2.0]))["label"].tolist()
        [1.0, 0.0]
        >>> again = LoggedTeacher(ScriptedTeacher("oracle"), path, resume=True)   # after a crash
        >>> again(segs([1], [0.0]), segs([3], [1.0]))["label"].tolist(), again.num_replayed
        ([1.0], 1)
    """

    def __init__(self, teacher: Any, log: PreferenceLog | str | Path, *, resume: bool = False,
                 settings: dict | None = None) -> None:
        self.teacher = teacher
        self.log = log if isinstance(log, PreferenceLog) else PreferenceLog(log)
        self.answered = 0
        self.num_replayed = 0
        self.replay_mismatches = 0  # replayed answers a scripted teacher would now give differently
        self.set_aside_logs: list[Path] = []
        # compared as JSON holds them (tuples as lists), as the settings file is read back
        self.settings = None if settings is None else json.loads(json.dumps(settings, default=str))
        self._queue: list[dict] = []
        records = self.log.read()
        if records and resume and self.settings is not None:
            self._check_settings(len(records))
            records = self.log.read()
        if resume:
            self._queue = records
        elif records:
            self._set_aside(0, "a new run started in this directory")
        if self.settings is not None:
            self.log.write_settings(self.settings)

    def _check_settings(self, n: int) -> None:
        """Sets the whole log aside unless it was written under this run's settings."""
        saved = self.log.read_settings()
        if saved is None:
            why = (f"it does not record the settings its {n} answers were given under (no readable "
                   f"{self.log.settings_path.name}: a log of an earlier version, or one copied in)")
        else:
            diff = differences(with_added_settings(saved), with_added_settings(self.settings))
            if not diff:
                return
            why = f"its {n} answers were given under other settings ({'; '.join(diff)})"
        self._set_aside(0, f"not replayed: {why}; the teacher is asked afresh (teacher=replay "
                           "teacher.path=<the stale file> answers from them)")

    def _set_aside(self, keep: int, reason: str) -> None:
        stale = self.log.set_aside(keep, reason, with_settings=keep == 0)
        if stale is not None:
            self.set_aside_logs.append(stale)

    def __getattr__(self, name: str) -> Any:  # set_return_scale, config, ... of the wrapped teacher
        if name == "teacher":
            raise AttributeError(name)
        return getattr(self.teacher, name)

    @property
    def pending(self) -> int:
        """Logged answers still waiting to be replayed."""
        return len(self._queue)

    def __call__(self, seg_0: TensorDictBase, seg_1: TensorDictBase) -> TensorDict:
        ids_0 = segment_ids_of(seg_0).tolist()
        ids_1 = segment_ids_of(seg_1).tolist()
        n = len(ids_0)
        k = 0
        while k < n and k < len(self._queue):
            rec = self._queue[k]
            if (rec["q"], rec["seg_0"], rec["seg_1"]) != (self.answered + k + 1, ids_0[k], ids_1[k]):
                break
            k += 1
        labels = torch.full((n,), float("nan"))
        skipped = torch.zeros(n, dtype=torch.bool)
        if k:
            replay, self._queue = self._queue[:k], self._queue[k:]
            for i, rec in enumerate(replay):
                skipped[i] = bool(rec["skipped"])
                labels[i] = float("nan") if rec["skipped"] else float(rec["label"])
            if hasattr(self.teacher, "replayed"):
                now = self.teacher.replayed(seg_0[:k], seg_1[:k])
                same = torch.isclose(now["label"], labels[:k], equal_nan=True) & (now["skipped"] == skipped[:k])
                for i in (~same).nonzero().flatten().tolist():
                    logger.warning("%s, query %d (segments %d vs %d): the logged answer %s is not what the teacher "
                                   "answers now (%s); the logged one is used. Was the log made by another teacher "
                                   "or under other settings?", self.log.path, self.answered + i + 1, ids_0[i], ids_1[i],
                                   _answer(labels[i], skipped[i]), _answer(now["label"][i], now["skipped"][i]))
                self.replay_mismatches += int((~same).sum())
            self.num_replayed += k
        if k < n and self._queue:
            # the resumed run asks something else: the rest of the log answers other questions
            self._set_aside(self.answered + k, f"query {self.answered + k + 1} differs from the logged one")
            self._queue = []
        if k < n:
            if hasattr(self.teacher, "first_query"):  # a teacher that numbers its own log records
                self.teacher.first_query = self.answered + k + 1
            fresh = self.teacher(seg_0[k:], seg_1[k:])
            labels[k:] = fresh["label"].float()
            skipped[k:] = fresh["skipped"].bool()
            if not getattr(self.teacher, "logs_itself", False):  # the human labeler wrote each before acknowledging it
                now = time.time()
                self.log.append([
                    {"q": self.answered + i + 1, "seg_0": ids_0[i], "seg_1": ids_1[i],
                     "label": None if bool(skipped[i]) else float(labels[i]), "skipped": bool(skipped[i]),
                     "time": round(now, 3)}
                    for i in range(k, n)
                ])
        self.answered += n
        return TensorDict({"label": labels, "skipped": skipped}, batch_size=[n])

    def state_dict(self) -> dict:
        inner = self.teacher.state_dict() if hasattr(self.teacher, "state_dict") else None
        return {"teacher": inner, "answered": self.answered, "num_replayed": self.num_replayed,
                "replay_mismatches": self.replay_mismatches}

    def load_state_dict(self, state: dict) -> None:
        """Restores a checkpoint; the answers logged after it become the replay queue."""
        if state.get("teacher") is not None and hasattr(self.teacher, "load_state_dict"):
            self.teacher.load_state_dict(state["teacher"])
        self.answered = int(state["answered"])
        self.num_replayed = int(state.get("num_replayed", 0))
        self.replay_mismatches = int(state.get("replay_mismatches", 0))
        records = self.log.read()
        logged = [r["q"] for r in records[: self.answered]]
        if logged != list(range(1, min(len(records), self.answered) + 1)):
            raise ValueError(f"{self.log.path}: the records before query {self.answered} are not numbered 1.."
                             f"{self.answered}; this log does not belong to the checkpoint")
        if len(records) < self.answered:
            logger.warning("%s holds %d answers but the checkpoint counts %d: the log was truncated or replaced",
                           self.log.path, len(records), self.answered)
        self._queue = records[self.answered:]
        if self._queue:
            logger.info("replaying %d answers logged after the checkpoint", len(self._queue))


def _answer(label: Any, skipped: Any) -> str:
    """An answer as a person would read it: ``skipped``, ``equal``, ``seg_0`` or ``seg_1`` (preferred)."""
    if bool(skipped):
        return "skipped"
    value = float(label)
    return {0.0: "seg_0", 0.5: "equal", 1.0: "seg_1"}.get(value, f"label {value:g}")
