"""The install works: torchrl loads its C++ extension with the pinned torch."""
from __future__ import annotations

import os
import subprocess
import sys

import pytest


def test_torchrl_imports_without_extension_warning():
    env = dict(os.environ, RL_WARNINGS="1")
    code = (
        "import warnings; warnings.simplefilter('always');\n"
        "import torchrl, torchrl._torchrl\n"
        "from torchrl.data import PrioritizedReplayBuffer, LazyTensorStorage\n"
        "import torch\n"
        "rb = PrioritizedReplayBuffer(alpha=0.7, beta=0.5, storage=LazyTensorStorage(16))\n"
        "rb.extend(torch.arange(16.0)); print(rb.sample(4).shape)\n"
    )
    out = subprocess.run([sys.executable, "-W", "always", "-c", code], capture_output=True, text=True, env=env,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    assert "Failed to import torchrl C++ binaries" not in out.stderr
    assert "C++ extension is not available" not in out.stderr
    assert "torch.Size([4])" in out.stdout


def test_pinned_versions():
    import tensordict
    import torch
    import torchrl
    from packaging.version import Version

    assert Version(torchrl.__version__) == Version("0.14.1")
    assert Version("0.14.3") <= Version(tensordict.__version__) < Version("0.15")
    assert Version(torch.__version__.split("+")[0]).release[:2] == (2, 14)


@pytest.mark.parametrize("module", ["pref_torchrl.graph", "pref_torchrl.metrics", "pref_torchrl.teachers"])
def test_light_modules_do_not_import_torchrl(module):
    code = f"import sys, {module}; print('torchrl' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"
