from __future__ import annotations

import json

import pytest
import torch
from tensordict import TensorDict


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


# a script holding a run directory's lock for 60 s, for the lock tests
HOLD = """
import importlib.util, sys, time
spec = importlib.util.spec_from_file_location("run_lock", sys.argv[2])
run_lock = importlib.util.module_from_spec(spec)
spec.loader.exec_module(run_lock)
with run_lock.RunDirLock(sys.argv[1]):
    print("locked", flush=True)
    time.sleep(60)
"""


def lock_holder(run_dir):
    """A process that holds ``run_dir``'s RunDirLock (it loads run_lock.py alone: no torch import)."""
    import subprocess
    import sys

    import pref_torchrl.trainers.run_lock as run_lock

    proc = subprocess.Popen([sys.executable, "-c", HOLD, str(run_dir), run_lock.__file__], stdout=subprocess.PIPE,
                            text=True)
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
    "eval": {"every": 400, "heldout_segments": 20},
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
