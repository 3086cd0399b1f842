"""One run per run directory: a lock file held for the run's lifetime.

Two runs writing into one directory interleave their preference logs and overwrite each
other's checkpoints, and neither notices. :class:`RunDirLock` takes an exclusive
``fcntl.flock`` on ``<run dir>/run.lock`` (:class:`~pref_torchrl.locks.FileLock`) and writes the
holder's pid and host into it. The kernel drops the lock when the holder dies, however it
dies, so a lock file left by a killed run is stale by construction: the next run takes it over
and says so in the log.
"""
from __future__ import annotations

from pathlib import Path

from ..locks import FileLock, Locked

__all__ = ["RunDirLock", "RunDirLocked"]


class RunDirLocked(Locked):
    """Another live process holds the run directory."""


class RunDirLock(FileLock):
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
        super().__init__(self.run_dir / name, self._busy, RunDirLocked)

    def _busy(self, holder: dict) -> str:
        return (f"run directory {self.run_dir} is in use by another run (pid {holder.get('pid', '?')} on "
                f"{holder.get('host', '?')}, since {holder.get('started', '?')}); two runs in one directory would "
                "mix their preference logs and overwrite each other's checkpoint: give this run its own run_dir, "
                "or wait for that one to end")
