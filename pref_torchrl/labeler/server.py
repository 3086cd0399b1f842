"""A small local web labeler: two segments side by side, "left", "right", "equal", "skip".

Standard library only (``http.server`` in a background thread): nothing to install, nothing
listening beyond ``127.0.0.1`` unless asked. One query is pending at a time; the page polls
``GET /api/query`` and answers with ``POST /api/answer``. An answer is written to the
preference log (flushed and fsynced) *before* the request is acknowledged, so a closed tab or
a crash loses nothing that the page showed as saved.

Only the labeler's own page may answer. Every request must name the labeler's own address in
``Host`` (for a loopback bind also ``localhost``, ``127.0.0.1`` or ``[::1]``; a wildcard bind,
``0.0.0.0`` or ``::``, takes any name), so a DNS-rebound name cannot read the page; and an
answer must be ``application/json`` (what a ``no-cors`` fetch cannot send), carry the run's
random token in ``X-Labeler-Token`` (embedded in the page the server serves), and, where the
browser sends an ``Origin``, come from the page's own (``null``, a ``file://`` page, is
refused). Off loopback, anyone on the network can reach the port: a warning is logged and even
the page is served only to its URL with ``?token=...``.

Routes:
    ``GET /``: the page. ``GET /api/query``: the pending query (or none), progress and counters.
    ``GET /media/<name>.gif``: a rendered segment. ``POST /api/answer``: ``{"query": q,
    "choice": "left" | "right" | "equal" | "skip"}``; 400 for a malformed request (a body nested
    too deeply included), 403 for a request not from the labeler's page (Host, Origin, token),
    408 for a body that does not arrive within ``request_timeout``, 409 for an answer to a query
    that is not the pending one (a replayed or stale request), 413 for a body over ``max_body``
    (refused unread), 415 for one that is not JSON, 404 elsewhere, and 500 with the reason when
    the answer cannot be saved (a full disk): the query stays pending, the reason is logged as an
    error (the run's log) and shown on the page, whose buttons come back so the person can answer
    again once the cause is fixed. None of them records anything. A page left open across a
    restart of the labeler carries the old run's token: its answers get 403 telling the person to
    reload the page.

The token keeps other pages of the browser from answering; it is not a secret from this
machine's other users: any local process can ``GET /`` (on a loopback labeler) and read it from
the page. The threat model is other web pages, not other local accounts (docs/human_teacher.md).
"""
from __future__ import annotations

import errno
import hmac
import ipaddress
import json
import logging
import secrets
import socket
import threading
import time
from collections.abc import Callable
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, quote, unquote, urlsplit

from ..teachers.log import PreferenceLog
from .page import page

__all__ = ["CHOICES", "LabelServer", "PortInUseError", "check_port", "is_loopback"]

logger = logging.getLogger(__name__)

#: an answer's label (``P(seg_1 preferred)``, right = seg_1) and whether it is a skip
CHOICES = {"left": (0.0, False), "right": (1.0, False), "equal": (0.5, False), "skip": (None, True)}

_WILDCARD_HOSTS = ("", "0.0.0.0", "::")
_URL_SAFE_TOKEN = set("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_")
_LOOPBACK_NAMES = ("127.0.0.1", "localhost", "[::1]")


class PortInUseError(ValueError):
    """The labeler's port is taken: a setting to change (a ``ValueError``, like the other start-up checks)."""


def _family(host: str) -> socket.AddressFamily:
    return socket.AF_INET6 if ":" in host else socket.AF_INET


def is_loopback(host: str) -> bool:
    """Whether ``host`` is reachable from this machine only (``localhost`` or a loopback address);
    a name other than ``localhost`` counts as reachable from the network."""
    if host.lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _listen_error(host: str, port: int, err: OSError, option: str) -> ValueError:
    if err.errno == errno.EADDRINUSE:
        return PortInUseError(f"port {port} on {host} is already in use; pick another with {option} "
                              f"(0: any free port)")
    return ValueError(f"cannot listen on port {port} of {host} ({err}); {option} and the host must be a "
                      f"free port and an address of this machine")


def check_port(host: str, port: int, option: str = "port=N") -> None:
    """Raises now, before anything expensive, if the labeler could not listen on ``host:port``.

    Args:
        host: the interface (an address or name of this machine).
        port: the TCP port; 0 (any free port) checks only the host.
        option: how the user picks another port, named in the error (``"--port N"``,
            ``"teacher.port=N"``).

    Raises:
        PortInUseError: the port is taken. ValueError: the host cannot be listened on.

    Examples:
        >>> from pref_torchrl.labeler.server import check_port
        >>> check_port("127.0.0.1", 0)  # any free port: always possible
    """
    try:
        with socket.socket(_family(host), socket.SOCK_STREAM) as s:
            # as http.server binds: a labeler closed a moment ago (its connections in TIME_WAIT) does not count
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            s.bind((host, port))
    except OSError as err:  # socket.gaierror (an unknown host name) included
        raise _listen_error(host, port, err, option) from err


class LabelServer:
    """Serves the labeler page and hands each answer to whoever :meth:`ask` ed.

    Args:
        log (PreferenceLog | str | Path): every answer is appended here before it is acknowledged.
        host (str): interface to listen on (default ``127.0.0.1``: this machine only). Any other
            (``0.0.0.0``: every interface) is reachable from the network: a warning is logged and
            the page is served only to :attr:`url`, which then carries the token.
        port (int): TCP port; 0 picks a free one (see :attr:`url`).
        budget (int | None): shown as progress (queries answered / budget).
        status (callable | None): returns a dict of counters shown beside the query (the
            trainer passes the preference collector's counts: human, auto, transitive, R_aug).
        request_timeout (float): seconds a connection may stall (a request line, headers or a
            promised body that do not come) before it is answered 408 or closed, freeing its thread.
        max_body (int): the largest answer body in bytes; a larger ``Content-Length`` gets 413 unread.

    Attributes:
        token (str): this run's random token (``secrets.token_urlsafe``); the page carries it and
            every answer must.

    Examples:
        >>> import tempfile, pathlib
        >>> from pref_torchrl.labeler import LabelServer
        >>> server = LabelServer(pathlib.Path(tempfile.mkdtemp()) / "prefs.jsonl", port=0).start()
        >>> server.url.startswith("http://127.0.0.1:")
        True
        >>> server.stop()
    """

    def __init__(self, log: PreferenceLog | str | Path, *, host: str = "127.0.0.1", port: int = 8765,
                 budget: int | None = None, status: Callable[[], dict] | None = None,
                 request_timeout: float = 5.0, max_body: int = 10_000) -> None:
        if not isinstance(port, int) or not 0 <= port <= 65535:
            raise ValueError(f"port={port!r} is not allowed: must be an integer in [0, 65535]")
        if not request_timeout > 0:
            raise ValueError(f"request_timeout={request_timeout!r} is not allowed: must be > 0 seconds")
        if not isinstance(max_body, int) or max_body < 1:
            raise ValueError(f"max_body={max_body!r} is not allowed: must be an integer >= 1 (bytes)")
        self.log = log if isinstance(log, PreferenceLog) else PreferenceLog(log)
        self.host, self.port = host, port
        self.loopback = is_loopback(host)
        self.request_timeout, self.max_body = float(request_timeout), max_body
        self.token = secrets.token_urlsafe(32)
        self.budget = budget
        self.status = status
        self.answered = 0  # shown as progress; a resumed run's teacher sets where it starts
        self._cond = threading.Condition()
        self._pending: dict | None = None  # {"query", "seg_0", "seg_1", "media": {...}}
        self._answer: dict | None = None
        self._media: dict[str, Path] = {}  # by file name: the renderer names GIFs by content
        self._httpd: ThreadingHTTPServer | None = None

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> LabelServer:
        server = self

        class Handler(BaseHTTPRequestHandler):
            timeout = self.request_timeout  # a socket timeout: a client that stalls cannot hold its thread

            def log_message(self, fmt, *args):  # route to logging, not stderr
                logger.debug("%s " + fmt, self.address_string(), *args)

            def do_GET(self):
                server._get(self)

            def do_POST(self):
                server._post(self)

        class Server(ThreadingHTTPServer):
            address_family = _family(self.host)

        try:
            self._httpd = Server((self.host, self.port), Handler)
        except OSError as err:  # taken since check_port, or never checked
            raise _listen_error(self.host, self.port, err, "port=N") from err
        self.port = self._httpd.server_address[1]
        threading.Thread(target=self._httpd.serve_forever, daemon=True, name="pref-labeler").start()
        if not self.loopback:
            logger.warning("the labeler listens on %s, which is not a loopback address: any machine on the network "
                           "can reach it. Its page is served only to the URL with the token: %s", self.host, self.url)
        logger.warning("preference labeler at %s", self.url)
        return self

    def stop(self) -> None:
        if self._httpd is not None:
            self._httpd.shutdown()
            self._httpd.server_close()
            self._httpd = None

    @property
    def url(self) -> str:
        """The page's address; off loopback it carries the token (the page is served only to it)."""
        base = f"http://{self._name(self.host)}:{self.port}/"
        return base if self.loopback else f"{base}?token={self.token}"

    @staticmethod
    def _name(host: str) -> str:
        return f"[{host}]" if ":" in host else host  # an IPv6 address in a URL or a Host header

    # ------------------------------------------------------------------ the teacher's side
    def ask(self, query: int, seg_0: int, seg_1: int, media_0: Path, media_1: Path,
            timeout: float | None = None) -> dict:
        """Shows one query and blocks until it is answered; returns the logged record.

        Args:
            query: the 1-based query number (the log's ``q``).
            seg_0, seg_1: segment ids (left, right).
            media_0, media_1: their rendered GIFs.
            timeout: seconds to wait (None: for ever); raises ``TimeoutError`` after it.
        """
        files = [Path(media_0), Path(media_1)]
        with self._cond:
            self._media.update({f.name: f for f in files})
            self._pending = {"query": int(query), "seg_0": int(seg_0), "seg_1": int(seg_1),
                             "media": [f"/media/{quote(f.name)}" for f in files]}
            self._answer = None
            deadline = None if timeout is None else time.monotonic() + timeout
            while self._answer is None:
                left = None if deadline is None else deadline - time.monotonic()
                if left is not None and left <= 0:
                    self._pending = None
                    raise TimeoutError(f"query {query} was not answered within {timeout} s")
                self._cond.wait(timeout=left)
            answer, self._answer, self._pending = self._answer, None, None
            return answer

    # ------------------------------------------------------------------ HTTP
    def _send(self, h: BaseHTTPRequestHandler, code: int, body: bytes, ctype: str = "application/json") -> None:
        h.send_response(code)
        h.send_header("Content-Type", ctype)
        h.send_header("Content-Length", str(len(body)))
        h.send_header("Cache-Control", "no-store")
        h.send_header("X-Frame-Options", "DENY")  # no other page may frame the labeler and steer its buttons
        h.end_headers()
        h.wfile.write(body)

    def _json(self, h, code: int, obj: Any) -> None:
        self._send(h, code, json.dumps(obj).encode())

    def _own_hosts(self) -> list[str] | None:
        """The ``Host`` values that name this labeler (None: any, for a wildcard bind)."""
        if self.host in _WILDCARD_HOSTS:
            return None
        names = [self._name(self.host).lower(), *(_LOOPBACK_NAMES if self.loopback else ())]
        hosts = [f"{n}:{self.port}" for n in dict.fromkeys(names)]
        return hosts + ([n for n in dict.fromkeys(names)] if self.port == 80 else [])  # browsers omit :80

    def _token_ok(self, value: str | None) -> bool:
        return value is not None and hmac.compare_digest(value.encode("utf-8", "replace"), self.token.encode())

    def _refused(self, h: BaseHTTPRequestHandler, *, answer: bool) -> tuple[int, str] | None:
        """Why a request is not from the labeler's own page (a status and message), or None."""
        host = (h.headers.get("Host") or "").strip().lower()
        own = self._own_hosts()
        if not host or (own is not None and host not in own):
            return (HTTPStatus.FORBIDDEN, f"Host {host!r} is not this labeler's address "
                                          f"({', '.join(own or ['its host:port'])}); refused, nothing recorded")
        if not answer:
            query = parse_qs(urlsplit(h.path).query).get("token", [None])[0]
            if self.loopback or self._token_ok(query) or self._token_ok(h.headers.get("X-Labeler-Token")):
                return None
            return (HTTPStatus.FORBIDDEN, f"this labeler listens on {self.host}, reachable from the network: open it "
                                          f"with the URL it logged at start-up, which carries ?token=...")
        origin = h.headers.get("Origin")
        if origin is not None and origin.strip().lower() != f"http://{host}":
            return (HTTPStatus.FORBIDDEN, f"Origin {origin!r} is not this labeler's page (http://{host}); "
                                          f"refused, nothing recorded")
        ctype = h.headers.get_content_type()  # 'text/plain' when none is sent
        if ctype != "application/json":
            return (HTTPStatus.UNSUPPORTED_MEDIA_TYPE, f"Content-Type {ctype!r} is not allowed: answers are "
                                                       f"application/json; nothing recorded")
        token = h.headers.get("X-Labeler-Token")
        if token and not self._token_ok(token) and len(token) == len(self.token) and set(token) <= _URL_SAFE_TOKEN:
            # a token of the labeler's own form, but not this start's: a tab left open across a restart
            return (HTTPStatus.FORBIDDEN, "this page was opened before the labeler (re)started: its token is not "
                                          "this run's. Reload the page to answer; nothing recorded")
        if not self._token_ok(token):
            return (HTTPStatus.FORBIDDEN, "missing or wrong X-Labeler-Token: answers are taken only from the "
                                          "labeler's own page (it carries this run's token); nothing recorded")
        return None

    def _get(self, h: BaseHTTPRequestHandler) -> None:
        refused = self._refused(h, answer=False)
        if refused:
            logger.warning("labeler: refused GET %s: %s", urlsplit(h.path).path, refused[1])
            return self._json(h, refused[0], {"error": refused[1]})
        path = urlsplit(h.path).path
        if path == "/":
            return self._send(h, 200, page(self.token).encode(), "text/html; charset=utf-8")
        if path == "/api/query":
            with self._cond:
                pending = dict(self._pending) if self._pending else None
                answered = self.answered
            counters = self.status() if self.status else {}
            return self._json(h, 200, {"query": pending, "answered": answered, "budget": self.budget,
                                       "counters": {k: v for k, v in counters.items()
                                                    if isinstance(v, (int, float)) and v == v}})
        if path.startswith("/media/") and path.endswith(".gif"):
            name = unquote(path[len("/media/"):])
            with self._cond:
                file = self._media.get(name)
            if file is None or not file.exists():
                return self._json(h, 404, {"error": f"no rendered segment {name!r}"})
            return self._send(h, 200, file.read_bytes(), "image/gif")
        return self._json(h, 404, {"error": f"no such page {path!r}"})

    def _post(self, h: BaseHTTPRequestHandler) -> None:
        h.close_connection = True  # one request per connection: an unread or stalled body ends it
        try:
            length = int(h.headers.get("Content-Length") or 0)
        except ValueError:
            return self._json(h, HTTPStatus.BAD_REQUEST,
                              {"error": f"Content-Length {h.headers.get('Content-Length')!r} is not a number"})
        if length > self.max_body:  # refused unread: a huge or never-sent body is not waited for
            return self._json(h, HTTPStatus.REQUEST_ENTITY_TOO_LARGE, {
                "error": f"a body of {length} bytes is more than the {self.max_body} allowed (an answer is a small "
                         f"JSON object); nothing recorded"})
        try:
            # read before any refusal: closing on unread bytes would reset the connection before the reply
            raw = h.rfile.read(length) if length > 0 else b""
        except TimeoutError:
            return self._json(h, HTTPStatus.REQUEST_TIMEOUT, {
                "error": f"the body did not arrive within {self.request_timeout:g} s (Content-Length {length}); "
                         f"nothing recorded"})
        refused = self._refused(h, answer=True)
        if refused:
            logger.warning("labeler: refused an answer: %s", refused[1])
            return self._json(h, refused[0], {"error": refused[1]})
        if urlsplit(h.path).path != "/api/answer":
            return self._json(h, 404, {"error": f"no such endpoint {h.path!r}"})
        try:
            if length <= 0 or len(raw) != length:
                raise ValueError(f"body of {len(raw)} bytes (expected a small JSON object, as Content-Length says)")
            body = json.loads(raw)
            if not isinstance(body, dict):
                raise ValueError("the body must be a JSON object")
            query, choice = body.get("query"), body.get("choice")
            if not isinstance(query, int) or isinstance(query, bool):
                raise ValueError(f"'query' must be the pending query's number, got {query!r}")
            if choice not in CHOICES:
                raise ValueError(f"'choice' must be one of {sorted(CHOICES)}, got {choice!r}")
        except RecursionError:  # json's parser recurses once per nesting level
            return self._json(h, HTTPStatus.BAD_REQUEST, {
                "error": 'the body is nested too deeply to be an answer ({"query": q, "choice": ...})'})
        except ValueError as err:  # json.JSONDecodeError included
            return self._json(h, HTTPStatus.BAD_REQUEST, {"error": str(err)})
        with self._cond:
            pending = self._pending
            if pending is None or pending["query"] != query or self._answer is not None:
                now = pending["query"] if pending else None
                return self._json(h, HTTPStatus.CONFLICT,
                                  {"error": f"query {query} is not the pending one (pending: {now}); nothing changed"})
            label, skipped = CHOICES[choice]
            record = {"q": query, "seg_0": pending["seg_0"], "seg_1": pending["seg_1"], "label": label,
                      "skipped": skipped, "time": round(time.time(), 3), "choice": choice, "source": "human"}
            try:
                self.log.append([record])  # on disk (fsynced) before the page hears "saved"
            except Exception as err:  # a full disk, a read-only or removed directory: say so, keep the query
                why = err.strerror if isinstance(err, OSError) and err.strerror else f"{type(err).__name__}: {err}"
                message = (f"the answer to query {query} could not be saved to {self.log.path} ({why}); nothing "
                           "recorded, the query is still open: answer again once the cause is fixed")
                logger.error("labeler: %s", message, exc_info=True)
                return self._json(h, HTTPStatus.INTERNAL_SERVER_ERROR, {"error": message})
            self.answered = query  # queries come in order: the number answered so far
            self._answer = record
            # Cleared here, not when the teacher's thread wakes: a poll in between must not show the
            # answered query again (the page would offer it twice; the 409 would then be its reward).
            self._pending = None
            self._cond.notify_all()
        return self._json(h, 200, {"saved": record})
