"""Checkpoints load without running code (weights_only) and keep numpy arrays and TensorDicts exactly."""
from __future__ import annotations

import os

import pytest
import torch


class _Payload:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def test_a_crafted_checkpoint_runs_no_code(tmp_path):
    """Case 6: a checkpoint.pt whose pickle calls os.system is refused, and the command never runs."""
    from pref_torchrl.trainers.checkpoint import load_checkpoint

    marker = tmp_path / "pwned"
    path = tmp_path / "checkpoint.pt"
    torch.save({"version": 2, "config": {}, "evil": _Payload(marker)}, path)
    with pytest.raises(ValueError, match="is not a readable pref_torchrl checkpoint .*could run code") as err:
        load_checkpoint(path, expected_config={"seed": 0})
    assert not marker.exists()
    # it says what the file pickles, and none of the advice of torch's message (to load it unsafely)
    assert str(err.value).endswith("could run code): it pickles posix.system") and "weights_only" not in str(err.value)


def test_checkpoints_keep_numpy_arrays_and_tensordicts_exactly(tmp_path):
    """Case 6: what a run's state holds (NumPy's RNG state, the segment store) loads back as it was."""
    import numpy as np
    from tensordict import TensorDict

    from pref_torchrl.trainers.checkpoint import load_checkpoint, save_checkpoint

    rng = np.random.RandomState(3).get_state()
    td = TensorDict({"observation": torch.randn(4, 2, 3), ("next", "reward"): torch.randn(4, 2, 1)}, [4, 2])
    save_checkpoint(tmp_path / "c.pt", {"config": {"a": (1, 2)}, "rng": rng, "store": {"data": td}, "n": np.int64(5)})
    back = load_checkpoint(tmp_path / "c.pt", expected_config={"a": (1, 2)})
    assert back["rng"][0] == rng[0] and back["rng"][1].dtype == np.uint32 and (back["rng"][1] == rng[1]).all()
    assert back["rng"][2:] == rng[2:] and back["n"] == 5
    np.random.set_state(back["rng"])  # a valid RNG state
    assert back["store"]["data"].batch_size == td.batch_size and (back["store"]["data"] == td).all()
    with pytest.raises(TypeError, match=r"checkpoint payload\['bad'\]: a builtins.set cannot be checkpointed"):
        save_checkpoint(tmp_path / "d.pt", {"bad": {1, 2}})
    assert not (tmp_path / "d.pt").exists()
