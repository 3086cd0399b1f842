"""An exclusive lock file held for a process's lifetime (``fcntl.flock``; standard library only).

Two writers of one run directory, or of one preference log, would interleave their records and
neither would notice. :class:`FileLock` takes an exclusive ``flock`` on a lock file and writes
the holder's pid and host into it. The kernel drops the lock when the holder dies, however it
dies, so a lock file left by a killed process is stale by construction: the next holder takes
it over and says so in the log.
"""
from __future__ import annotations

import json
import logging
import os
import socket
import time
from collections.abc import Callable
from pathlib import Path

__all__ = ["FileLock", "Locked"]

logger = logging.getLogger(__name__)


class Locked(RuntimeError):
    """Another live process holds the lock."""


class FileLock:
    """An exclusive lock on ``path``, as a context manager.

    Args:
        path: the lock file (its directory is created if missing).
        busy: the refusal's message from the holder's record (``{"pid", "host", "started"}``).
        error: the exception raised when the lock is held (a :class:`Locked` subclass).

    Examples:
        >>> import tempfile, pathlib
        >>> from pref_torchrl.locks import FileLock, Locked
        >>> path = pathlib.Path(tempfile.mkdtemp()) / "x.lock"
        >>> with FileLock(path):
        ...     try:
        ...         FileLock(path).__enter__()
        ...     except Locked as err:
        ...         print("refused")
        refused
    """

    def __init__(self, path: str | Path, busy: Callable[[dict], str] | None = None,
                 error: type[Locked] = Locked) -> None:
        self.path = Path(path)
        self.busy = busy or (lambda holder: f"{self.path} is held by pid {holder.get('pid', '?')} on "
                                            f"{holder.get('host', '?')} since {holder.get('started', '?')}")
        self.error = error
        self._fd: int | None = None

    def __enter__(self) -> FileLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()

    def acquire(self) -> FileLock:
        """Takes the lock (for a holder whose lifetime is not one ``with`` block); raises ``error`` if held."""
        import fcntl  # POSIX only; imported here so the module imports everywhere

        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _holder(fd)
            os.close(fd)
            raise self.error(self.busy(holder)) from None
        previous = _holder(fd)
        if previous.get("pid"):  # the file outlived its holder: that process was killed
            logger.warning("%s: taking over a lock left by pid %s on %s (no longer running)", self.path,
                           previous.get("pid"), previous.get("host"))
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                                  "started": time.strftime("%Y-%m-%d %H:%M:%S")}).encode(), 0)
        self._fd = fd
        return self

    def release(self) -> None:
        """Lets go of the lock (nothing when it is not held)."""
        if self._fd is None:
            return
        os.ftruncate(self._fd, 0)  # an empty file: nobody holds it (the file itself may stay)
        os.close(self._fd)  # closing drops the flock
        self._fd = None


def _holder(fd: int) -> dict:
    try:
        return json.loads(os.pread(fd, 4096, 0) or b"{}")
    except ValueError:
        return {}
