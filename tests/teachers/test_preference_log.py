"""PreferenceLog and LoggedTeacher: a crash-cut or disk-full write loses no acknowledged answer, and every record
is type-checked."""
from __future__ import annotations

import errno
import json
import logging
import os

import pytest
import torch
from tensordict import TensorDict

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


def test_replay_gives_each_query_of_a_pair_asked_twice_its_own_answer_in_order(tmp_path):
    """Trust probe case 5: a pair asked twice (graph=reask, a repeated PEBBLE pair, a person who changed
    their mind) is answered first with the first answer, then with the second, not twice with the last."""
    from pref_torchrl.teachers import ReplayTeacher

    path = tmp_path / "preferences.jsonl"
    PreferenceLog(path).append([
        {"q": 1, "seg_0": 3, "seg_1": 5, "label": 1.0, "skipped": False},   # 5 is better
        {"q": 2, "seg_0": 7, "seg_1": 8, "label": None, "skipped": True},
        {"q": 3, "seg_0": 5, "seg_1": 3, "label": 1.0, "skipped": False},   # asked again, swapped: now 3 is better
        {"q": 4, "seg_0": 7, "seg_1": 8, "label": 0.5, "skipped": False},   # skipped first, then "equal"
    ])

    def ids(values):
        return TensorDict({"segment_id": torch.tensor(values)[:, None]}, [len(values), 1])

    teacher = ReplayTeacher(path)
    first = teacher(ids([3, 7]), ids([5, 8]))
    assert first["label"][0].item() == 1.0 and first["skipped"].tolist() == [False, True]
    second = teacher(ids([3, 8]), ids([5, 7]))  # the same pairs, in the run's order and sides
    assert second["label"].tolist() == [0.0, 0.5] and not second["skipped"].any()
    with pytest.raises(KeyError, match=r"no answer for segments \(3, 5\): the log answers it 2 time\(s\) and this run "
                                       r"asks it again"):
        teacher(ids([3]), ids([5]))
    skip = ReplayTeacher(path, missing="skip")
    skip(ids([3, 3]), ids([5, 5]))
    assert skip(ids([5]), ids([3]))["skipped"].tolist() == [True] and skip.missed == 1
