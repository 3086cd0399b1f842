"""PreferenceLog and LoggedTeacher: a crash-cut or disk-full write loses no acknowledged answer, and every record
is type-checked."""
from __future__ import annotations

import errno
import json
import logging
import os

import pytest

from pref_torchrl.teachers import LoggedTeacher, PreferenceLog, ScriptedTeacher

from conftest import make_segments


def _rec(q, label=1.0, skipped=False):
    return {"q": q, "seg_0": 10 * q, "seg_1": 10 * q + 1, "label": None if skipped else label, "skipped": skipped}


def test_an_answer_after_a_crash_cut_line_reads_back(tmp_path):
    """Case 1: the answer appended after a cut last line is kept, and so is every later one."""
    log = PreferenceLog(tmp_path / "preferences.jsonl")
    log.append([_rec(1), _rec(2)])
    with open(log.path, "a") as f:  # the crash: half of record 3 reached the disk
        f.write(json.dumps(_rec(3))[:17])
    assert [r["q"] for r in log.read()] == [1, 2]  # the cut line is dropped on read
    log.append([_rec(3)])  # asked again after the restart, acknowledged as saved
    log.append([_rec(4, 0.0)])
    assert [r["q"] for r in log.read()] == [1, 2, 3, 4]
    aside = list(tmp_path.glob("preferences.fragment-*.txt"))
    assert len(aside) == 1 and aside[0].read_text() == json.dumps(_rec(3))[:17]  # set aside, not deleted


def test_a_whole_record_whose_newline_was_cut_is_kept(tmp_path):
    """Case 1: a complete record without its newline stays a record of its own."""
    log = PreferenceLog(tmp_path / "preferences.jsonl")
    log.path.write_text(json.dumps(_rec(1)) + "\n" + json.dumps(_rec(2)))
    log.append([_rec(3)])
    assert [r["q"] for r in log.read()] == [1, 2, 3]
    assert not list(tmp_path.glob("*.fragment-*"))


def test_a_disk_full_error_leaves_no_half_written_answer(tmp_path, monkeypatch):
    """Case 1: a write that fails (ENOSPC at fsync) is taken back; the next answer reads back."""
    log = PreferenceLog(tmp_path / "preferences.jsonl")
    log.append([_rec(1)])
    real_fsync, calls = os.fsync, []

    def full_disk(fd):
        calls.append(fd)
        if len(calls) == 1:
            raise OSError(errno.ENOSPC, "No space left on device")
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", full_disk)
    with pytest.raises(OSError, match="No space left"):
        log.append([_rec(2)])
    monkeypatch.setattr(os, "fsync", real_fsync)
    assert log.path.read_text() == json.dumps(_rec(1)) + "\n"
    log.append([_rec(2)])
    assert [r["q"] for r in log.read()] == [1, 2]


def test_a_log_damaged_by_the_old_append_gives_its_records_back(tmp_path, caplog):
    """Case 1: a fragment glued to the next record (what the old append wrote) no longer blocks the log."""
    path = tmp_path / "preferences.jsonl"
    path.write_text(json.dumps(_rec(1)) + "\n" + json.dumps(_rec(2))[:20] + json.dumps(_rec(2)) + "\n"
                    + json.dumps(_rec(3)) + "\n")
    with caplog.at_level(logging.WARNING):
        assert [r["q"] for r in PreferenceLog(path).read()] == [1, 2, 3]
    assert "cut fragment" in caplog.text


def test_resume_after_a_cut_line_replays_every_acknowledged_answer(tmp_path):
    """Case 1 end to end: crash-cut line, more answers, a second restart: the teacher replays all of them."""
    path = tmp_path / "preferences.jsonl"
    s0, s1 = make_segments(4, 5, seed=0), make_segments(4, 5, seed=1)
    first = LoggedTeacher(ScriptedTeacher("oracle"), path)
    first(s0[:2], s1[:2])
    with open(path, "a") as f:
        f.write('{"q": 3, "seg_0": ')
    second = LoggedTeacher(ScriptedTeacher("oracle"), path, resume=True)
    second(s0, s1)  # replays 2, asks 2 more
    third = LoggedTeacher(ScriptedTeacher("oracle"), path, resume=True)
    assert third.pending == 4
    out = third(s0, s1)
    assert third.num_replayed == 4 and out["label"].tolist() == second.teacher(s0, s1)["label"].tolist()


@pytest.mark.parametrize("field, value, message", [
    ("skipped", "false", "'skipped'='false' is not allowed: must be true or false"),
    ("skipped", 0, "'skipped'=0 is not allowed: must be true or false"),
    ("label", 7, "'label'=7 is not allowed: must be 0, 0.5 or 1"),
    ("label", "1", "'label'='1' is not allowed"),
    ("q", 0, "'q'=0 is not allowed: must be an integer >= 1"),
    ("seg_0", 1.5, "'seg_0'=1.5 is not allowed: must be an integer segment id"),
])
def test_a_log_record_of_the_wrong_type_is_refused_naming_the_line(tmp_path, field, value, message):
    """Case 5 / 12: `"skipped": "false"` no longer counts as a skip, a label of 7 no longer passes."""
    path = tmp_path / "preferences.jsonl"
    bad = {**_rec(2), field: value}
    path.write_text(json.dumps(_rec(1)) + "\n" + json.dumps(bad) + "\n")
    with pytest.raises(ValueError, match=rf"preferences.jsonl, line 2: {message}".replace("(", r"\(").replace(")",
                                                                                                              r"\)")):
        PreferenceLog(path).read()
