"""A results directory's runs as one record file, and back: what a repository tracks instead of run trees.

A sweep leaves one directory per run (``runs/<pool>/<teacher>/<method>/seed<k>/``) with the few files
the tables read: ``summary.json``, ``curve.csv`` (reward benchmark), ``history.csv`` (online runs) and
``preferences.settings.json``. Tracking those trees costs four files a run (about 1,500 runs here);
:func:`pack_runs` writes every run below a results directory into one gzip-compressed JSON Lines file,
``<results>/runs.jsonl.gz``, a line per run holding its directory (relative to the results directory)
and the text of each of those files, verbatim. :func:`unpack_runs` writes them back, byte for byte, so
the tables made from restored runs are the tables made from the runs.

Only directories that do not exist are restored: a run that is on disk, re-run or being re-run, is the
run's truth and is never overwritten from the record; :func:`pack_runs` then records it as it is.
Checkpoints, models, logs and per-run figures are not recorded (the tables do not read them).

Examples:
    >>> import json, tempfile
    >>> from pathlib import Path
    >>> results = Path(tempfile.mkdtemp())
    >>> run = results / "runs" / "cartpole" / "oracle" / "hybrid" / "seed0"
    >>> run.mkdir(parents=True)
    >>> _ = (run / "summary.json").write_text(json.dumps({"final_rho": 0.9}))
    >>> pack_runs(results)
    1
    >>> import shutil; shutil.rmtree(results / "runs")
    >>> [p.as_posix() for p in unpack_runs(results)]
    ['runs/cartpole/oracle/hybrid/seed0']
    >>> (run / "summary.json").read_text()
    '{"final_rho": 0.9}'
"""
from __future__ import annotations

import gzip
import io
import json
import logging
import os
import shutil
import tempfile
from pathlib import Path, PurePosixPath

__all__ = ["RECORD_NAME", "RUN_FILES", "pack_runs", "read_record", "run_directories", "unpack_runs"]

log = logging.getLogger(__name__)

#: the record's file name inside a results directory
RECORD_NAME = "runs.jsonl.gz"
#: the files of a run directory a record keeps: those the tables and figures read
RUN_FILES = ("summary.json", "curve.csv", "history.csv", "preferences.settings.json")


def run_directories(results: Path) -> list[Path]:
    """Every run directory below ``results`` (one holding a ``summary.json``), sorted, relative to it."""
    results = Path(results)
    return sorted(p.parent.relative_to(results) for p in results.rglob("summary.json")
                  if p.parent != results and "pools" not in p.relative_to(results).parts)


def _read_verbatim(path: Path) -> str:
    """A file's text as it is on disk (line endings untranslated), so that it is restored byte for byte."""
    with open(path, encoding="utf-8", newline="") as f:
        return f.read()


def _encode(runs: list[dict]) -> bytes:
    """The record's bytes: the same runs give the same bytes (sorted lines, sorted keys, no gzip time stamp)."""
    lines = (json.dumps(r, sort_keys=True, ensure_ascii=False) + "\n" for r in sorted(runs, key=lambda r: r["dir"]))
    text = "".join(lines)
    buf = io.BytesIO()
    with gzip.GzipFile(fileobj=buf, mode="wb", mtime=0, filename="") as gz:
        gz.write(text.encode())
    return buf.getvalue()


def pack_runs(results: Path, record: Path | None = None) -> int:
    """Writes every run below ``results`` into ``record`` (default ``<results>/runs.jsonl.gz``); the runs written.

    The file is replaced atomically, and left untouched when it would not change (so a clean checkout stays
    clean). Runs of the record whose directories are absent are dropped: call :func:`unpack_runs` first to
    keep them (the report does).
    """
    results = Path(results)
    record = Path(record) if record is not None else results / RECORD_NAME
    runs = []
    for rel in run_directories(results):
        files = {name: _read_verbatim(results / rel / name) for name in RUN_FILES if (results / rel / name).is_file()}
        runs.append({"dir": rel.as_posix(), "files": files})
    data = _encode(runs)
    if record.is_file() and record.read_bytes() == data:
        return len(runs)
    record.parent.mkdir(parents=True, exist_ok=True)
    tmp = record.with_name(record.name + ".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, record)
    return len(runs)


def _checked_dir(value, where: str) -> PurePosixPath:
    """A record's run directory, refused unless it is a plain relative path inside the results directory."""
    if not isinstance(value, str) or not value:
        raise ValueError(f"{where}: 'dir' must be a non-empty relative path, got {value!r}")
    rel = PurePosixPath(value)
    if rel.is_absolute() or ".." in rel.parts or "\\" in value or value.startswith("~"):
        raise ValueError(f"{where}: dir {value!r} is not allowed: a run directory must lie inside the results "
                         "directory (a relative path without '..')")
    return rel


def read_record(record: Path) -> list[dict]:
    """The runs of a record file, each ``{"dir": ..., "files": {name: text}}``, checked line by line.

    Raises:
        ValueError: naming the file and line, for a file that is not a gzip JSON Lines record, a run directory
            outside the results directory, or a file name other than :data:`RUN_FILES`.
    """
    record = Path(record)
    try:
        with gzip.open(record, "rt", encoding="utf-8") as f:
            lines = f.read().splitlines()
    except (OSError, EOFError, UnicodeDecodeError) as err:
        raise ValueError(f"{record}: not a run record (a gzip-compressed JSON Lines file): {err}") from None
    runs = []
    for i, line in enumerate(lines, 1):
        where = f"{record}, line {i}"
        try:
            run = json.loads(line)
        except json.JSONDecodeError as err:
            raise ValueError(f"{where}: not JSON ({err})") from None
        if not isinstance(run, dict) or not isinstance(run.get("files"), dict):
            raise ValueError(f"{where}: a run is an object with 'dir' and 'files'")
        _checked_dir(run.get("dir"), where)
        bad = sorted(set(run["files"]) - set(RUN_FILES))
        if bad or not all(isinstance(t, str) for t in run["files"].values()):
            raise ValueError(f"{where}: files {bad or list(run['files'])} are not allowed: a record holds the text "
                             f"of {', '.join(RUN_FILES)}")
        runs.append(run)
    return runs


def unpack_runs(results: Path, record: Path | None = None) -> list[Path]:
    """Writes the runs of ``record`` (default ``<results>/runs.jsonl.gz``) whose directories do not exist;
    the directories written, relative to ``results`` (none when there is no record)."""
    results = Path(results)
    record = Path(record) if record is not None else results / RECORD_NAME
    if not record.is_file():
        return []
    written = []
    for run in read_record(record):
        target = results / run["dir"]
        if target.exists():
            continue
        target.parent.mkdir(parents=True, exist_ok=True)
        # a directory of its own, moved into place whole: a crash leaves no half run, and two processes
        # restoring at once (pytest's workers) both end with the one run
        tmp = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp"))
        for name, text in run["files"].items():
            # newline="": the text is written as it was read, line endings included
            with open(tmp / name, "w", encoding="utf-8", newline="") as f:
                f.write(text)
        try:
            os.replace(tmp, target)
        except OSError:
            shutil.rmtree(tmp)
            if not target.is_dir():
                raise
            continue  # restored meanwhile by another process
        written.append(Path(run["dir"]))
    if written:
        log.info("restored %d runs of %s", len(written), record)
    return written
