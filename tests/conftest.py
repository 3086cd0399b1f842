from __future__ import annotations

import json
import os
import sys
from pathlib import Path

# pytest -n 2 (pyproject.toml's addopts) runs two test processes on the 2 cores: one thread each, and the
# same for the runs they start as subprocesses, else four threads contend for two cores
if os.environ.get("PYTEST_XDIST_WORKER"):
    os.environ.setdefault("OMP_NUM_THREADS", "1")

import pytest  # noqa: E402
import torch  # noqa: E402
from tensordict import TensorDict

#: the reward benchmark's job, as its console script (the one way to start it; installed beside this python),
BENCHMARK = str(Path(sys.executable).with_name("pref-torchrl-benchmark"))
#: and the tables of a sweep's runs, as ``pref-torchrl-aggregate``
AGGREGATE = str(Path(sys.executable).with_name("pref-torchrl-aggregate"))


def pytest_sessionstart(session):
    """The tracked runs are one record per scale (``results/<scale>/runs.jsonl.gz``): tests that read a scale's
    runs (its tables, figures, online scores) find them restored beside it, as the report restores them."""
    from pref_torchrl.evaluation.records import unpack_runs

    for record in sorted((Path(__file__).resolve().parents[1] / "results").glob("*/runs.jsonl.gz")):
        unpack_runs(record.parent)


def make_segments(n: int, horizon: int = 5, obs_dim: int = 3, act_dim: int = 2, seed: int = 0,
                  first_id: int = 0) -> TensorDict:
    """Random segments [n, horizon] with ids, and a true reward = first observation coordinate."""
    g = torch.Generator().manual_seed(seed)
    obs = torch.randn(n, horizon, obs_dim, generator=g)
    ids = torch.arange(first_id, first_id + n).unsqueeze(1).expand(n, horizon)
    return TensorDict(
        {"observation": obs, "action": torch.randn(n, horizon, act_dim, generator=g),
         "next": {"reward": obs[..., :1].clone()}, "segment_id": ids.clone()},
        batch_size=[n, horizon],
    )


@pytest.fixture
def segments():
    return make_segments(12)


# a script holding a lock file for 60 s, for the lock tests
HOLD = """
import importlib.util, sys, time
spec = importlib.util.spec_from_file_location("locks", sys.argv[2])
locks = importlib.util.module_from_spec(spec)
spec.loader.exec_module(locks)
with locks.FileLock(sys.argv[1]):
    print("locked", flush=True)
    time.sleep(60)
"""


def lock_holder(run_dir, name="run.lock"):
    """A process that holds the lock file ``run_dir / name`` (a run directory's ``RunDirLock`` by default; it
    loads pref_torchrl/locks.py alone: no torch import)."""
    import subprocess

    import pref_torchrl.locks as locks

    proc = subprocess.Popen([sys.executable, "-c", HOLD, str(Path(run_dir) / name), locks.__file__],
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "locked"
    return proc


#: a training run small enough for a test: 800 frames, 12 queries (about 10 s)
TINY = {
    "progress": False, "logger": "csv", "device": "cpu",
    "total_frames": 800, "frames_per_batch": 100, "random_steps": 100, "warmup_steps": 100, "buffer_size": 5000,
    "env": {"name": "cartpole", "horizon": 100, "continuous": False},
    "method": {"name": "hybrid", "num_members": 3},
    "agent": {"hidden": [32, 32], "batch_size": 64, "utd_ratio": 0.1},
    "reward_model": {"max_steps": 30, "batch_size": 32},
    "feedback": {"budget": 12, "query_every": 100, "queries_per_session": 3, "segment_length": 20,
                 "num_candidates": 10, "min_labels_for_auto": 4},
    "entropy": {"k": 3, "reference_size": 500},
    # one episode per evaluation (the default's 5 are tests/trainers/test_online.py's) and 6 held-out episodes (12 by
    # default): those rollouts were over a third of a tiny run's time
    "eval": {"every": 400, "heldout_segments": 20, "episodes": 1, "heldout_episodes": 6},
    "checkpoint_every_queries": 3,
}


def train_cfg(tmp_path, **over):
    """:data:`TINY` with ``over`` merged group by group, run in ``tmp_path``."""
    cfg = json.loads(json.dumps(TINY))
    for k, v in over.items():
        if isinstance(v, dict):
            cfg[k] = {**cfg.get(k, {}), **v}
        else:
            cfg[k] = v
    cfg["run_dir"] = str(tmp_path)
    return cfg


# ---------------------------------------------------------------------------- system packages
def _in_ci() -> bool:
    import os

    return os.environ.get("CI", "").strip().lower() in ("1", "true", "yes")


def require_system_package(what: str, present: bool, packages: str) -> None:
    """A test that needs a system library or program (not a Python package) calls this first.

    Missing on a developer's machine: the test is skipped, the skip naming the exact command that
    installs it. Missing in CI (``CI=true``, as ``.ci/run`` sets it): the test fails, since CI must
    install it (``.ci/run`` runs ``launch/install_system_packages.sh``).
    """
    import os

    if present:
        return
    sudo = "" if os.geteuid() == 0 else "sudo "
    install = f"{sudo}apt-get update && {sudo}apt-get install -y {packages}"
    message = f"{what} is missing; install it with: {install}  (or: sh launch/install_system_packages.sh)"
    if _in_ci():
        pytest.fail(f"{message}; CI=true, so this is a failure, not a skip")
    pytest.skip(message)


def chromium() -> str:
    """Debian's chromium for the browser tests, skipped (or failed in CI) with its install command when missing."""
    import shutil

    path = shutil.which("chromium") or "/usr/bin/chromium"
    import os

    require_system_package("Debian's chromium (the labeler's browser tests)", os.path.exists(path), "chromium")
    return path


def require_osmesa() -> None:
    """MuJoCo's software renderer (OSMesa) for tests that draw MetaWorld frames without a display."""
    import ctypes.util

    require_system_package("OSMesa, MuJoCo's software renderer (MetaWorld frames without a display)",
                           ctypes.util.find_library("OSMesa") is not None, "libosmesa6")


# ---------------------------------------------------------------------------- a labeler with a query pending
class PendingLabeler:
    """A loopback :class:`~pref_torchrl.labeler.LabelServer` with query 1 (segments 10 vs 11) pending, asked
    from a thread (``answers`` gets what ``ask`` returns); ``post`` answers as the labeler's page does."""

    def __init__(self, tmp_path, timeout: float = 60, **server_kw):
        import threading
        import time

        from pref_torchrl.labeler import LabelServer
        from pref_torchrl.teachers import PreferenceLog

        self.log = PreferenceLog(tmp_path / "prefs.jsonl")
        gifs = []
        for name in ("10-a.gif", "11-b.gif"):
            (tmp_path / name).write_bytes(b"GIF89a" + name.encode())
            gifs.append(tmp_path / name)
        self.server = LabelServer(self.log, port=0, **server_kw).start()
        self.url = f"http://127.0.0.1:{self.server.port}/"
        self.answers: list = []
        self.asker = threading.Thread(target=lambda: self.answers.append(
            self.server.ask(1, 10, 11, *gifs, timeout=timeout)), daemon=True)
        self.asker.start()
        deadline = time.monotonic() + 10
        while self.server._pending is None and time.monotonic() < deadline:  # noqa: SLF001
            time.sleep(0.01)

    def post(self, body: dict, token: str | None = None) -> tuple[int, dict]:
        """POSTs an answer with the page's headers (JSON, this run's token or ``token``): (status, reply)."""
        import urllib.error
        import urllib.request

        req = urllib.request.Request(self.url + "api/answer", data=json.dumps(body).encode(), headers={
            "Content-Type": "application/json", "X-Labeler-Token": token or self.server.token})
        try:
            with urllib.request.urlopen(req, timeout=10) as r:
                return r.status, json.loads(r.read())
        except urllib.error.HTTPError as err:
            return err.code, json.loads(err.read())

    def close(self) -> None:
        self.server.stop()


def write_online_run(runs, method: str, seed: int, evals: list[float], queries: list[int] | None = None,
                     **summary) -> None:
    """An online run's files as the trainer writes them: ``<runs>/<method>/seed<k>/`` summary.json and
    history.csv, one evaluation (true return ``evals[i]``, ``queries[i]`` asked) every 1,000 frames."""
    run = Path(runs) / method / f"seed{seed}"
    run.mkdir(parents=True)
    queries = queries or [0] * len(evals)
    base = {"method": method, "seed": seed, "final_true_return": evals[-1], "final_rho": 0.5, "human": 1, "equal": 0,
            "auto": 0, "transitive": 0, "r_aug": None, "wall_time_s": 60.0, "queries": queries[-1],
            "teacher": "oracle", "config": {"feedback": {"recent_episodes": None}}}
    (run / "summary.json").write_text(json.dumps({**base, **summary}))
    rows = ["frames,queries,rho,true_return", *(f"{1000 * (i + 1)},{q},0.5,{v}" for i, (v, q) in
                                               enumerate(zip(evals, queries, strict=True)))]
    (run / "history.csv").write_text("\n".join(rows) + "\n")


def run_all_main(argv, capsys):
    """launch/run_all.py's main in this process (a dry run only prints): (exit status, stdout, stderr)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("run_all", Path(__file__).parents[1] / "launch" / "run_all.py")
    run_all = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(run_all)
    try:
        code = run_all.main(argv)
    except SystemExit as exit_:  # argparse's usage error
        code = exit_.code
    out = capsys.readouterr()
    return code, out.out, out.err
