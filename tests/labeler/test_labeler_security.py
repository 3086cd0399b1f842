"""The web labeler's door: pictures keyed by content, answers taken only
from the labeler's own page, a loud warning and a token URL off loopback, a busy port named at
start-up, and requests that stall or nest too deeply answered instead of holding or crashing a thread."""
from __future__ import annotations

import http.client
import json
import logging
import re
import socket
import threading
import time
import urllib.request

import pytest
import torch
from tensordict import TensorDict

from pref_torchrl.config import parse_config
from pref_torchrl.labeler import LabelServer, SegmentRenderer

from conftest import PendingLabeler


def _segment(seg_id: int, swing: float = 0.2, horizon: int = 6) -> TensorDict:
    obs = torch.zeros(horizon, 4)
    obs[:, 2] = torch.linspace(-swing, swing, horizon)
    return TensorDict({"observation": obs, "segment_id": torch.full((horizon,), seg_id)}, [horizon])


def _request(port: int, method: str, path: str, body: bytes | None = None, headers: dict | None = None
             ) -> tuple[int, bytes, http.client.HTTPResponse]:
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    try:
        conn.request(method, path, body=body, headers=headers or {})
        r = conn.getresponse()
        return r.status, r.read(), r
    finally:
        conn.close()


def _answer_headers(server: LabelServer, **over) -> dict:
    """What the labeler's page sends: JSON, the page's token; no Origin (urllib/http.client send none)."""
    return {"Content-Type": "application/json", "X-Labeler-Token": server.token, **over}


@pytest.fixture
def pending(tmp_path):
    p = PendingLabeler(tmp_path)
    yield p
    p.close()


BODY = json.dumps({"query": 1, "choice": "left"}).encode()


# ------------------------------------------------------------------ 7: only the labeler's own page answers
def test_forged_answers_are_refused_and_nothing_is_recorded(pending):
    server, port = pending.server, pending.server.port
    own = f"127.0.0.1:{port}"
    forged = [
        # fetch(url, {mode: "no-cors", method: "POST", body}) from another page: text/plain, its Origin, no token
        ({"Content-Type": "text/plain;charset=UTF-8", "Origin": "http://evil.example"}, 403,
         "Origin 'http://evil.example' is not this labeler's page"),
        ({"Content-Type": "text/plain;charset=UTF-8", "Origin": "null"}, 403,  # a file:// page
         "Origin 'null' is not this labeler's page"),
        (_answer_headers(server, Origin="http://evil.example"), 403, "Origin 'http://evil.example' is not"),
        (_answer_headers(server, Origin="null"), 403, "Origin 'null' is not"),
        (_answer_headers(server, Host="rebind.attacker.example"), 403,  # DNS rebinding: the name is the attacker's
         f"Host 'rebind.attacker.example' is not this labeler's address (127.0.0.1:{port}"),
        (_answer_headers(server, Host=f"rebind.attacker.example:{port}",
                         Origin=f"http://rebind.attacker.example:{port}"), 403, "Host 'rebind.attacker.example:"),
        ({"Content-Type": "text/plain", "X-Labeler-Token": server.token}, 415,
         "Content-Type 'text/plain' is not allowed: answers are application/json"),
        ({"X-Labeler-Token": server.token}, 415, "Content-Type 'text/plain' is not allowed"),  # none sent
        ({"Content-Type": "application/json"}, 403, "missing or wrong X-Labeler-Token"),
        (_answer_headers(server, **{"X-Labeler-Token": "guess"}), 403, "missing or wrong X-Labeler-Token"),
    ]
    for headers, code, message in forged:
        status, body, _ = _request(port, "POST", "/api/answer", BODY, headers)
        assert (status, message in json.loads(body)["error"]) == (code, True), (headers, body)
    assert pending.log.read() == [] and pending.answers == [] and pending.asker.is_alive()  # recorded nowhere
    assert server._pending["query"] == 1  # noqa: SLF001 -- still waiting for the person
    # the page (which holds the token) is not served to a rebound name either
    status, body, _ = _request(port, "GET", "/", headers={"Host": f"rebind.attacker.example:{port}"})
    assert status == 403 and server.token.encode() not in body
    assert _request(port, "GET", "/api/query", headers={"Host": "rebind.attacker.example"})[0] == 403
    # the page's own answer: its token, its Host, its Origin (a browser sends one with a POST)
    status, body, _ = _request(port, "POST", "/api/answer", BODY, _answer_headers(server, Origin=f"http://{own}"))
    assert status == 200 and json.loads(body)["saved"]["choice"] == "left"
    pending.asker.join(10)
    assert [r["choice"] for r in pending.log.read()] == ["left"] and pending.answers[0]["choice"] == "left"


def test_the_page_carries_the_runs_token_and_a_genuine_answer_is_taken(pending):
    server, port = pending.server, pending.server.port
    status, page, r = _request(port, "GET", "/")
    assert status == 200 and r.headers["X-Frame-Options"] == "DENY"  # no other page can frame it and steer clicks
    token = re.search(rb'const TOKEN = "([A-Za-z0-9_-]+)"', page).group(1).decode()
    assert token == server.token and len(token) >= 32
    assert LabelServer(pending.log, port=0).token != token  # per run
    assert server.url == f"http://127.0.0.1:{port}/"  # loopback: the plain URL opens the page
    # localhost is this machine too; no Origin (urllib) is fine; charset parameters are fine
    status, body, _ = _request(port, "POST", "/api/answer", BODY, _answer_headers(
        server, Host=f"localhost:{port}", **{"Content-Type": "application/json; charset=utf-8"}))
    assert status == 200, body
    pending.asker.join(10)
    assert [r["q"] for r in pending.log.read()] == [1]


# ------------------------------------------------------------------ 8: off loopback, a warning and a token URL
def test_a_non_loopback_host_warns_and_serves_only_with_the_token(tmp_path, caplog):
    with caplog.at_level(logging.WARNING, logger="pref_torchrl.labeler.server"):
        server = LabelServer(tmp_path / "prefs.jsonl", host="0.0.0.0", port=0).start()
    try:
        port = server.port
        warned = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
        assert any("0.0.0.0" in m and "any machine on the network can reach it" in m for m in warned), warned
        assert server.url == f"http://0.0.0.0:{port}/?token={server.token}"
        assert any(server.url in m for m in warned)  # the logged URL opens the page
        for path in ("/", "/?token=wrong", "/api/query"):
            status, body, _ = _request(port, "GET", path)
            assert status == 403 and b"token" in body and server.token.encode() not in body, path
        status, page, _ = _request(port, "GET", f"/?token={server.token}")
        assert status == 200 and server.token.encode() in page
        assert _request(port, "GET", "/api/query", headers={"X-Labeler-Token": server.token})[0] == 200
    finally:
        server.stop()


def test_a_loopback_host_does_not_warn(tmp_path, caplog):
    with caplog.at_level(logging.WARNING, logger="pref_torchrl.labeler.server"):
        server = LabelServer(tmp_path / "prefs.jsonl", port=0).start()
    server.stop()
    assert not any("network" in r.getMessage() for r in caplog.records)


# ------------------------------------------------------------------ 9: a busy port, named at start-up
@pytest.fixture
def busy_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        yield s.getsockname()[1]


def test_a_busy_port_is_named_before_anything_is_built(busy_port, tmp_path, monkeypatch, capsys):
    message = f"port {busy_port} on 127.0.0.1 is already in use; pick another with "
    with pytest.raises(ValueError, match=re.escape(message + "teacher.port=")):
        parse_config({"teacher": {"preset": "human", "port": busy_port}})
    # training stops at the settings check, before the env is built or warmed up
    import pref_torchrl.trainers.pbrl as pbrl

    def built(*args, **kwargs):
        raise AssertionError("the env was built before the busy port was noticed")

    monkeypatch.setattr(pbrl, "make_parallel_env", built)
    with pytest.raises(ValueError, match=re.escape(message + "teacher.port=")):
        pbrl.train({"teacher": {"preset": "human", "port": busy_port}, "run_dir": str(tmp_path / "run")})
    # the standalone labeler: a usage error, not an OSError traceback
    from pref_torchrl.labeler.__main__ import main

    with pytest.raises(SystemExit) as exit_:
        main(["--pool", str(tmp_path / "pool"), "--log", str(tmp_path / "p.jsonl"), "--port", str(busy_port)])
    assert exit_.value.code == 2 and message + "--port" in capsys.readouterr().err
    # a server started anyway (the port taken in between) says the same
    from pref_torchrl.labeler.server import PortInUseError

    with pytest.raises(PortInUseError, match=re.escape(message)):
        LabelServer(tmp_path / "p.jsonl", port=busy_port).start()
    # port 0 (any free port) stays allowed
    assert parse_config({"teacher": {"preset": "human", "port": 0}}).teacher["port"] == 0


# ------------------------------------------------------------------ 10: stalled, nested and huge bodies
def _raw(port: int, head: bytes, body: bytes = b"") -> bytes:
    """Sends a raw request and reads until the server closes (the client gives up after 10 s)."""
    with socket.create_connection(("127.0.0.1", port), timeout=10) as s:
        s.sendall(head + body)
        out = b""
        while chunk := s.recv(65536):
            out += chunk
        return out


def _head(server: LabelServer, length: int) -> bytes:
    return (f"POST /api/answer HTTP/1.1\r\nHost: 127.0.0.1:{server.port}\r\nContent-Type: application/json\r\n"
            f"X-Labeler-Token: {server.token}\r\nContent-Length: {length}\r\n\r\n").encode()


def test_a_body_that_never_comes_times_out_and_frees_the_thread(tmp_path):
    p = PendingLabeler(tmp_path, request_timeout=0.2)
    try:
        reply = _raw(p.server.port, _head(p.server, 1000), b'{"query": 1')  # promises 1000 bytes, sends 11
        assert reply.startswith(b"HTTP/1.0 408") and b"did not arrive within 0.2 s" in reply, reply
        assert _raw(p.server.port, b"") == b""  # a connection that never sends a request is closed too
        assert p.log.read() == [] and p.asker.is_alive()
        assert _request(p.server.port, "POST", "/api/answer", BODY, _answer_headers(p.server))[0] == 200
    finally:
        p.close()


def test_a_deeply_nested_body_gets_400_and_an_over_large_one_413_unread(tmp_path):
    p = PendingLabeler(tmp_path, request_timeout=30)
    try:
        status, body, _ = _request(p.server.port, "POST", "/api/answer", b"[" * 9000, _answer_headers(p.server))
        assert status == 400 and "nested too deeply" in json.loads(body)["error"]
        # 10**6 bytes promised, none sent: refused at once (a server that waited for them would answer 408 in 30 s)
        reply = _raw(p.server.port, _head(p.server, 10 ** 6))
        assert reply.startswith(b"HTTP/1.0 413") and b"1000000 bytes is more than the 10000 allowed" in reply, reply
        assert p.log.read() == [] and p.asker.is_alive()
        assert _request(p.server.port, "POST", "/api/answer", BODY, _answer_headers(p.server))[0] == 200
    finally:
        p.close()


# ------------------------------------------------------------------ 2: pictures keyed by content, not by id
def test_segments_sharing_an_id_get_their_own_pictures(tmp_path):
    first = SegmentRenderer("cartpole", tmp_path / "media", width=60)
    a = first.path(_segment(10, swing=0.2))
    again = SegmentRenderer("cartpole", tmp_path / "media", width=60)  # a second run in the same run dir
    b = again.path(_segment(10, swing=0.5))  # another pool's segment 10
    assert a != b and a.read_bytes() != b.read_bytes()
    assert again.path(_segment(10, swing=0.2)) == a  # the same segment is still drawn once
    assert SegmentRenderer("cartpole", tmp_path / "media", width=80).path(_segment(10, swing=0.2)) != a
    # the page is shown the second segment's picture when the same id comes back with other data
    server = LabelServer(tmp_path / "prefs.jsonl", port=0).start()
    try:
        for q, (left, right) in enumerate([(a, again.path(_segment(11))), (b, again.path(_segment(12)))], start=1):
            asker = threading.Thread(target=server.ask, args=(q, 10, 11 + q - 1, left, right), kwargs={"timeout": 30},
                                     daemon=True)
            asker.start()
            deadline = time.monotonic() + 10
            while (server._pending or {}).get("query") != q and time.monotonic() < deadline:  # noqa: SLF001
                time.sleep(0.01)
            url = f"http://127.0.0.1:{server.port}"
            with urllib.request.urlopen(url + "/api/query") as r:
                media = json.loads(r.read())["query"]["media"][0]
            with urllib.request.urlopen(url + media) as r:
                assert r.read() == left.read_bytes(), q
            body = json.dumps({"query": q, "choice": "left"}).encode()
            assert _request(server.port, "POST", "/api/answer", body, _answer_headers(server))[0] == 200
            asker.join(10)
    finally:
        server.stop()
