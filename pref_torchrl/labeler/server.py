"""A small local web labeler: two segments side by side, "left", "right", "equal", "skip".

Standard library only (``http.server`` in a background thread): nothing to install, nothing
listening beyond ``127.0.0.1`` unless asked. One query is pending at a time; the page polls
``GET /api/query`` and answers with ``POST /api/answer``. An answer is written to the
preference log (flushed and fsynced) *before* the request is acknowledged, so a closed tab or
a crash loses nothing that the page showed as saved.

Routes:
    ``GET /``: the page. ``GET /api/query``: the pending query (or none), progress and counters.
    ``GET /media/<segment_id>.gif``: a rendered segment. ``POST /api/answer``: ``{"query": q,
    "choice": "left" | "right" | "equal" | "skip"}``; 400 for a malformed request, 409 for an
    answer to a query that is not the pending one (a replayed or stale request), 404 elsewhere.
"""
from __future__ import annotations

import json
import logging
import threading
import time
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any, Callable

from ..teachers.log import PreferenceLog
from .page import PAGE

__all__ = ["CHOICES", "LabelServer"]

logger = logging.getLogger(__name__)

#: an answer's label (``P(seg_1 preferred)``, right = seg_1) and whether it is a skip
CHOICES = {"left": (0.0, False), "right": (1.0, False), "equal": (0.5, False), "skip": (None, True)}


class LabelServer:
    """Serves the labeler page and hands each answer to whoever :meth:`ask` ed.

    Args:
        log (PreferenceLog | str | Path): every answer is appended here before it is acknowledged.
        host (str): interface to listen on (default ``127.0.0.1``: this machine only).
        port (int): TCP port; 0 picks a free one (see :attr:`url`).
        budget (int | None): shown as progress (queries answered / budget).
        status (callable | None): returns a dict of counters shown beside the query (the
            trainer passes the preference collector's counts: human, auto, transitive, R_aug).

    Examples:
        >>> import tempfile, pathlib
        >>> from pref_torchrl.labeler import LabelServer
        >>> server = LabelServer(pathlib.Path(tempfile.mkdtemp()) / "prefs.jsonl", port=0).start()
        >>> server.url.startswith("http://127.0.0.1:")
        True
        >>> server.stop()
    """

    def __init__(self, log: PreferenceLog | str | Path, *, host: str = "127.0.0.1", port: int = 8765,
                 budget: int | None = None, status: Callable[[], dict] | None = None) -> None:
        if not isinstance(port, int) or not 0 <= port <= 65535:
            raise ValueError(f"port={port!r} is not allowed: must be an integer in [0, 65535]")
        self.log = log if isinstance(log, PreferenceLog) else PreferenceLog(log)
        self.host, self.port = host, port
        self.budget = budget
        self.status = status
        self.answered = 0  # shown as progress; a resumed run's teacher sets where it starts
        self._cond = threading.Condition()
        self._pending: dict | None = None  # {"query", "seg_0", "seg_1", "media": {...}}
        self._answer: dict | None = None
        self._media: dict[int, Path] = {}
        self._httpd: ThreadingHTTPServer | None = None

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> LabelServer:
        server = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, fmt, *args):  # route to logging, not stderr
                logger.debug("%s " + fmt, self.address_string(), *args)

            def do_GET(self):
                server._get(self)

            def do_POST(self):
                server._post(self)

        self._httpd = ThreadingHTTPServer((self.host, self.port), Handler)
        self.port = self._httpd.server_address[1]
        threading.Thread(target=self._httpd.serve_forever, daemon=True, name="pref-labeler").start()
        logger.warning("preference labeler at %s", self.url)
        return self

    def stop(self) -> None:
        if self._httpd is not None:
            self._httpd.shutdown()
            self._httpd.server_close()
            self._httpd = None

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}/"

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
        with self._cond:
            self._media.update({seg_0: Path(media_0), seg_1: Path(media_1)})
            self._pending = {"query": int(query), "seg_0": int(seg_0), "seg_1": int(seg_1),
                             "media": [f"/media/{seg_0}.gif", f"/media/{seg_1}.gif"]}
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
        h.end_headers()
        h.wfile.write(body)

    def _json(self, h, code: int, obj: Any) -> None:
        self._send(h, code, json.dumps(obj).encode())

    def _get(self, h: BaseHTTPRequestHandler) -> None:
        path = h.path.split("?", 1)[0]
        if path == "/":
            return self._send(h, 200, PAGE.encode(), "text/html; charset=utf-8")
        if path == "/api/query":
            with self._cond:
                pending = dict(self._pending) if self._pending else None
                answered = self.answered
            counters = self.status() if self.status else {}
            return self._json(h, 200, {"query": pending, "answered": answered, "budget": self.budget,
                                       "counters": {k: v for k, v in counters.items()
                                                    if isinstance(v, (int, float)) and v == v}})
        if path.startswith("/media/") and path.endswith(".gif"):
            try:
                seg = int(path[len("/media/"):-len(".gif")])
            except ValueError:
                return self._json(h, 404, {"error": f"no such media {path!r}"})
            with self._cond:
                file = self._media.get(seg)
            if file is None or not file.exists():
                return self._json(h, 404, {"error": f"segment {seg} has no rendered media"})
            return self._send(h, 200, file.read_bytes(), "image/gif")
        return self._json(h, 404, {"error": f"no such page {path!r}"})

    def _post(self, h: BaseHTTPRequestHandler) -> None:
        if h.path.split("?", 1)[0] != "/api/answer":
            return self._json(h, 404, {"error": f"no such endpoint {h.path!r}"})
        try:
            length = int(h.headers.get("Content-Length") or 0)
            if not 0 < length <= 10_000:
                raise ValueError(f"body of {length} bytes (expected a small JSON object)")
            body = json.loads(h.rfile.read(length))
            if not isinstance(body, dict):
                raise ValueError("the body must be a JSON object")
            query, choice = body.get("query"), body.get("choice")
            if not isinstance(query, int) or isinstance(query, bool):
                raise ValueError(f"'query' must be the pending query's number, got {query!r}")
            if choice not in CHOICES:
                raise ValueError(f"'choice' must be one of {sorted(CHOICES)}, got {choice!r}")
        except (ValueError, json.JSONDecodeError) as err:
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
            self.log.append([record])  # on disk (fsynced) before the page hears "saved"
            self.answered = query  # queries come in order: the number answered so far
            self._answer = record
            # Cleared here, not when the teacher's thread wakes: a poll in between must not show the
            # answered query again (the page would offer it twice; the 409 would then be its reward).
            self._pending = None
            self._cond.notify_all()
        return self._json(h, 200, {"saved": record})
