"""One run per run directory: a lock file held for the run's lifetime.

Two runs writing into one directory interleave their preference logs and overwrite each
other's checkpoints, and neither notices. :class:`RunDirLock` takes an exclusive
``fcntl.flock`` on ``<run dir>/run.lock`` and writes the holder's pid and host into it. The
kernel drops the lock when the holder dies, however it dies, so a lock file left by a killed
run is stale by construction: the next run takes it over and says so in the log.
"""
from __future__ import annotations

import json
import logging
import os
import socket
import time
from pathlib import Path

__all__ = ["RunDirLock", "RunDirLocked"]

logger = logging.getLogger(__name__)


class RunDirLocked(RuntimeError):
    """Another live process holds the run directory."""


class RunDirLock:
    """An exclusive lock on a run directory, as a context manager.

    Args:
        run_dir: the directory (created if missing).
        name (str): the lock file's name inside it.

    Raises:
        RunDirLocked: on entry, when another live process holds the directory (its pid and
            host are named).

    Examples:
        >>> import tempfile
        >>> from pref_torchrl.trainers.run_lock import RunDirLock, RunDirLocked
        >>> d = tempfile.mkdtemp()
        >>> with RunDirLock(d):
        ...     try:
        ...         RunDirLock(d).__enter__()
        ...     except RunDirLocked as err:
        ...         print("refused")
        refused
    """

    def __init__(self, run_dir: str | Path, name: str = "run.lock") -> None:
        self.run_dir = Path(run_dir)
        self.path = self.run_dir / name
        self._fd: int | None = None

    def __enter__(self) -> RunDirLock:
        import fcntl  # POSIX only; imported here so the module imports everywhere

        self.run_dir.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _holder(fd)
            os.close(fd)
            raise RunDirLocked(
                f"run directory {self.run_dir} is in use by another run (pid {holder.get('pid', '?')} on "
                f"{holder.get('host', '?')}, since {holder.get('started', '?')}); two runs in one directory would "
                "mix their preference logs and overwrite each other's checkpoint: give this run its own run_dir, "
                "or wait for that one to end") from None
        previous = _holder(fd)
        if previous.get("pid"):  # the file outlived its holder: that run was killed
            logger.warning("%s: taking over a lock left by pid %s on %s (no longer running)", self.path,
                           previous.get("pid"), previous.get("host"))
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                                  "started": time.strftime("%Y-%m-%d %H:%M:%S")}).encode(), 0)
        self._fd = fd
        return self

    def __exit__(self, *exc) -> None:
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
