"""The newcomer's set-up: the README's first command works as root and through sudo, and a
test that needs a system package skips with the exact install command outside CI and fails inside it."""
from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

import conftest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "launch" / "install_system_packages.sh"


def _fake_bin(tmp_path: Path, uid: int) -> Path:
    """A PATH with a fake id, apt-get and sudo that record their calls, and no chromium or OSMesa."""
    bin_ = tmp_path / "bin"
    bin_.mkdir()
    calls = tmp_path / "calls"
    for name, body in {"id": f"echo {uid}", "apt-get": f'echo "apt-get $*" >> {calls}',
                       "sudo": f'echo "sudo $*" >> {calls}; "$@"', "ldconfig": "exit 0",
                       "env": f'echo "env $*" >> {calls}; shift; "$@"'}.items():
        (bin_ / name).write_text(f"#!/bin/sh\n{body}\n")
        (bin_ / name).chmod(0o755)
    for tool in ("grep",):
        os.symlink(shutil.which(tool), bin_ / tool)
    return bin_


@pytest.mark.parametrize("uid,prefix", [(0, ""), (1000, "sudo ")])
def test_the_system_packages_script_installs_as_root_and_through_sudo(tmp_path, uid, prefix):
    bin_ = _fake_bin(tmp_path, uid)
    out = subprocess.run(["/bin/sh", str(SCRIPT)], env={"PATH": str(bin_)}, capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stderr
    calls = (tmp_path / "calls").read_text().splitlines()
    assert calls[0] == f"{prefix}apt-get update -qq"  # first the package lists (a fresh machine has none)
    assert "apt-get install -y -qq chromium libosmesa6" in calls
    assert any(c.startswith("sudo ") for c in calls) == bool(prefix)  # sudo only when not root


def test_readme_and_ci_install_the_system_packages_with_that_script():
    readme = (ROOT / "README.md").read_text()
    setup = readme[readme.index("## Set-up on a fresh machine"):readme.index("Requirements:")]
    assert "sh launch/install_system_packages.sh" in setup
    assert not re.search(r"^sudo ", setup, re.M), "a bare sudo line fails on a root machine without sudo"
    assert "sh launch/install_system_packages.sh" in (ROOT / ".ci" / "run").read_text()
    assert "CI=true" in (ROOT / ".ci" / "run").read_text()


def test_a_missing_system_package_skips_with_its_install_command_and_fails_in_ci(monkeypatch):
    monkeypatch.delenv("CI", raising=False)
    with pytest.raises(pytest.skip.Exception) as skipped:
        conftest.require_system_package("OSMesa", False, "libosmesa6")
    sudo = "" if os.geteuid() == 0 else "sudo "
    assert f"install it with: {sudo}apt-get update && {sudo}apt-get install -y libosmesa6" in str(skipped.value)
    monkeypatch.setenv("CI", "true")
    with pytest.raises(pytest.fail.Exception, match="CI=true, so this is a failure, not a skip"):
        conftest.require_system_package("OSMesa", False, "libosmesa6")
    conftest.require_system_package("OSMesa", True, "libosmesa6")  # present: nothing happens
