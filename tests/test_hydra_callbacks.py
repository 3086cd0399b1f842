"""JobStatusCallback: where a job's status lands when the sweep dir is relative and Hydra is inside the job dir."""
from __future__ import annotations

import json
import os
from types import SimpleNamespace

from omegaconf import OmegaConf

from pref_torchrl.hydra_callbacks import JobStatusCallback


def test_a_relative_sweep_dir_is_resolved_against_the_launch_dir_not_the_job_dir(tmp_path, monkeypatch):
    launch = tmp_path / "launch"
    job_dir = launch / "sweep" / "m" / "seed0"
    job_dir.mkdir(parents=True)
    monkeypatch.chdir(job_dir)  # Hydra has changed into the job's directory (hydra.job.chdir)
    config = OmegaConf.create({"hydra": {"mode": "RunMode.MULTIRUN", "sweep": {"dir": "sweep"},
                                         "runtime": {"cwd": str(launch)}}})
    job_return = SimpleNamespace(status=SimpleNamespace(name="COMPLETED"), overrides=["seed=0"],
                                 working_dir="sweep/m/seed0")  # relative, as Hydra gives it
    JobStatusCallback().on_job_end(config, job_return)
    status = json.loads((job_dir / "job_status.json").read_text())
    assert status["status"] == "COMPLETED" and status["dir"] == str(job_dir)
    lines = (launch / "sweep" / "jobs.jsonl").read_text().splitlines()
    assert [json.loads(line)["overrides"] for line in lines] == [["seed=0"]]
    assert not (job_dir / "sweep").exists()  # nothing nested under the job's own directory
    assert os.getcwd() == str(job_dir)
