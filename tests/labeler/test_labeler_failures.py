"""The labeler when things go wrong (trust probe cases 4, 6 and 7): a pool that is not CartPole's refused
with the observation size it needs, a save that fails answered 500 with its reason (shown on the page,
whose buttons come back), a page of an earlier start told to reload, and one labeler per log."""
from __future__ import annotations

import errno
import logging
import socket

import pytest
import torch
from tensordict import TensorDict

from pref_torchrl.labeler import LabelServer, render_cartpole_frames
from pref_torchrl.teachers import PreferenceLog

from conftest import PendingLabeler, chromium, lock_holder


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _pool(tmp_path, obs_dim: int):
    """A pool saved as CartPole's, with observations of ``obs_dim`` numbers per step."""
    from pref_torchrl.pools import save_pool

    n, h = 8, 4
    pool = TensorDict({"observation": torch.randn(n, h, obs_dim), "action": torch.zeros(n, h, 2),
                       "next": {"reward": torch.rand(n, h, 1)},
                       "segment_id": torch.arange(n)[:, None].expand(n, h).clone()}, [n, h])
    save_pool(pool, tmp_path / f"pool{obs_dim}", env="cartpole")
    return tmp_path / f"pool{obs_dim}"


# ------------------------------------------------------------------ case 4: no pictures of nothing
def test_a_pool_that_is_not_cartpoles_state_is_refused_with_the_size_it_needs(tmp_path, capsys):
    from pref_torchrl.labeler.__main__ import main

    with pytest.raises(SystemExit) as exit_:
        main(["--pool", str(_pool(tmp_path, 2)), "--log", str(tmp_path / "p.jsonl"), "--port", "0"])
    assert exit_.value.code == 2
    err = capsys.readouterr().err.replace("\n", " ")
    assert "its observations are [8, 4, 2]" in err and "a CartPole state of 4 numbers" in err
    assert not (tmp_path / "p.jsonl").exists()
    with pytest.raises(ValueError, match=r"must be \[H, 4\] .* got shape \(4, 2\)"):
        render_cartpole_frames(torch.zeros(4, 2))  # [4, 2] used to be reshaped into 2 fake states


# ------------------------------------------------------------------ case 6: a save that fails
def _disk_full_once(monkeypatch):
    """The log's next append fails as on a full disk; the one after succeeds (the disk was freed)."""
    real = PreferenceLog.append
    calls = {"n": 0}

    def append(self, records):
        calls["n"] += 1
        if calls["n"] == 1:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(self, records)

    monkeypatch.setattr(PreferenceLog, "append", append)


def test_a_save_that_fails_is_answered_500_with_its_reason_and_the_query_stays_open(tmp_path, monkeypatch, caplog):
    asked = PendingLabeler(tmp_path)
    try:
        _disk_full_once(monkeypatch)
        with caplog.at_level(logging.ERROR, logger="pref_torchrl.labeler.server"):
            code, body = asked.post({"query": 1, "choice": "left"})
        assert code == 500 and "No space left on device" in body["error"] and "answer again" in body["error"]
        assert "could not be saved" in caplog.text and "No space left on device" in caplog.text  # the run's log
        assert asked.server._pending is not None and asked.asker.is_alive()  # noqa: SLF001  (still asked)
        assert not asked.log.read()
        code, body = asked.post({"query": 1, "choice": "right"})  # the disk was freed: answered again
        assert code == 200 and body["saved"]["choice"] == "right"
        asked.asker.join(10)
        assert asked.answers[0]["choice"] == "right" and [r["choice"] for r in asked.log.read()] == ["right"]
    finally:
        asked.close()


def test_a_page_of_an_earlier_start_is_told_to_reload(tmp_path):
    asked = PendingLabeler(tmp_path)
    try:
        earlier = LabelServer(tmp_path / "other.jsonl", port=0).token  # what a tab opened before a restart holds
        code, body = asked.post({"query": 1, "choice": "left"}, token=earlier)
        assert code == 403 and "Reload the page" in body["error"] and "nothing recorded" in body["error"]
        assert not asked.log.read()
        assert asked.post({"query": 1, "choice": "left"})[0] == 200
    finally:
        asked.close()


def test_the_page_shows_why_a_save_failed_and_gives_its_buttons_back(tmp_path, monkeypatch):
    browser_path = chromium()
    from playwright.sync_api import sync_playwright

    asked = PendingLabeler(tmp_path)
    try:
        _disk_full_once(monkeypatch)
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=browser_path, args=["--no-sandbox"])
            page = browser.new_page()
            page.goto(asked.url)
            page.wait_for_selector("body[data-query='1']", timeout=30_000)
            page.click("#left")
            page.wait_for_function("document.getElementById('status').className === 'error'", timeout=30_000)
            assert "No space left on device" in page.text_content("#status")
            page.wait_for_function("!document.getElementById('left').disabled", timeout=10_000)  # buttons back
            page.click("#right")  # the disk was freed: the same query, answered again
            page.wait_for_function("document.getElementById('status').textContent.startsWith('saved query 1')",
                                   timeout=30_000)
            browser.close()
        asked.asker.join(10)
        assert [r["choice"] for r in asked.log.read()] == ["right"]
    finally:
        asked.close()


# ------------------------------------------------------------------ case 7: one labeler per log
def test_a_second_labeler_on_one_log_stops_at_once_naming_the_first(tmp_path, capsys):
    import signal

    from pref_torchrl.labeler.__main__ import main
    from pref_torchrl.pools import make_cartpole_pool, save_pool

    pool_dir = tmp_path / "pool"
    save_pool(make_cartpole_pool(episodes=3, horizon=40, segment_length=10, stride=10), pool_dir, env="cartpole")
    log = tmp_path / "prefs.jsonl"
    holder = lock_holder(tmp_path, "prefs.jsonl.lock")  # the first labeler, holding the log
    try:
        with pytest.raises(SystemExit) as exit_:
            main(["--pool", str(pool_dir), "--budget", "3", "--log", str(log), "--port", str(_free_port())])
        assert exit_.value.code == 2
        err = capsys.readouterr().err.replace("\n", " ")
        assert f"is being written by another labeler (pid {holder.pid} " in err and "use another --log" in err
        assert not log.exists()
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
    # and a labeler's own lock, taken by the real thing: a HumanTeacher holds its log while it runs
    from pref_torchrl.labeler import HumanTeacher, SegmentRenderer
    from pref_torchrl.teachers import LogLocked

    first = HumanTeacher(log, SegmentRenderer("cartpole", tmp_path / "media"), port=0).start()
    try:
        with pytest.raises(LogLocked, match="another labeler"):
            HumanTeacher(log, SegmentRenderer("cartpole", tmp_path / "media"), port=0).start()
    finally:
        first.close()
    HumanTeacher(log, SegmentRenderer("cartpole", tmp_path / "media"), port=0).start().close()  # free again
