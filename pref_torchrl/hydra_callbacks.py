"""Hydra callbacks: every job records how it ended, so a sweep with a failed job says which.

Hydra's launchers run every job of a multirun even when one raises, then exit non-zero with
the first failure's error. :class:`JobStatusCallback` (registered in ``conf/config.yaml`` and
``conf/reward_benchmark.yaml``) writes ``job_status.json`` into each job directory and
appends a line per job to ``<sweep dir>/jobs.jsonl``; ``pref-torchrl-aggregate`` lists the failed
jobs with their error.
"""
from __future__ import annotations

import json
import logging
import os
import time
import traceback
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback

__all__ = ["JobStatusCallback"]

logger = logging.getLogger("pref_torchrl.sweep")


class JobStatusCallback(Callback):
    """Writes ``job_status.json`` (status, overrides, error) per job and ``jobs.jsonl`` per sweep.

    Examples:
        >>> from pref_torchrl.hydra_callbacks import JobStatusCallback
        >>> JobStatusCallback().__class__.__name__   # used from the Hydra config: hydra.callbacks
        'JobStatusCallback'
    """

    def on_job_end(self, config: Any, job_return: Any, **kwargs: Any) -> None:
        status = getattr(job_return.status, "name", str(job_return.status))
        error = getattr(job_return, "_return_value", None) if status == "FAILED" else None
        record = {
            "status": status,
            "overrides": list(job_return.overrides or []),
            "dir": str(job_return.working_dir or os.getcwd()),
            "time": round(time.time(), 1),
        }
        if isinstance(error, BaseException):
            record["error"] = f"{type(error).__name__}: {error}"
            record["traceback"] = "".join(traceback.format_exception(error))[-4000:]
        hydra = config.get("hydra") if hasattr(config, "get") else None
        # a relative sweep dir (hydra.sweep.dir=results/...) is relative to the launch directory, but this
        # runs inside the job's directory when Hydra changed into it: resolve against the launch directory
        runtime = hydra.get("runtime") if hydra is not None else None
        launch_dir = Path(str(runtime.get("cwd"))) if runtime is not None and runtime.get("cwd") else Path.cwd()
        job_dir = launch_dir / record["dir"]  # an absolute dir stays as it is
        record["dir"] = str(job_dir)
        job_dir.mkdir(parents=True, exist_ok=True)
        tmp = job_dir / "job_status.json.tmp"
        tmp.write_text(json.dumps(record, indent=2))
        os.replace(tmp, job_dir / "job_status.json")
        if hydra is not None and str(hydra.get("mode")) == "RunMode.MULTIRUN":
            sweep = launch_dir / str(hydra.sweep.dir)
            sweep.mkdir(parents=True, exist_ok=True)
            with open(sweep / "jobs.jsonl", "a") as f:
                f.write(json.dumps({k: v for k, v in record.items() if k != "traceback"}) + "\n")
        if status == "FAILED":
            logger.error("job FAILED (%s): %s; the other jobs of the sweep still run (details: %s)",
                         " ".join(record["overrides"]), record.get("error"), job_dir / "job_status.json")
