"""The install works: torchrl loads its C++ extension with the pinned torch, and a built wheel runs
``pref-torchrl`` from any directory (its configs ship inside the package)."""
from __future__ import annotations

import csv
import json
import os
import shutil
import site
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]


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


# the table commands (pref-torchrl-aggregate, -online, launch/report.py) load neither torch nor torchrl (about 10 s)
@pytest.mark.parametrize("module", ["pref_torchrl.graph", "pref_torchrl.metrics", "pref_torchrl.teachers",
                                    "report", "pref_torchrl.evaluation.online"])
def test_light_modules_do_not_import_torchrl(module):
    code = f"import sys, {module}; print('torchrl' in sys.modules)"
    # launch/'s scripts (the report) import each other by name, as `python launch/report.py` does
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1] / "launch")}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, env=env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"


# ---- the wheel: built from a copy of the checkout, installed into a fresh venv, run from elsewhere ----

# top-level folders the build does not read (run outputs, caches, environments)
_NOT_COPIED = {".git", ".venv", "build", "dist", "results", "outputs", "multirun", "runs", ".pytest_cache"}


def _copy_source(dest: Path) -> Path:
    """The checkout without its outputs: building there leaves no build/ or egg-info in the checkout."""
    def ignore(folder, names):
        top = Path(folder) == ROOT
        return [n for n in names if n == "__pycache__" or n.endswith(".egg-info") or (top and n in _NOT_COPIED)]

    shutil.copytree(ROOT, dest, ignore=ignore)
    return dest


def _env() -> dict:
    # without PYTHONPATH, so a checkout on it cannot stand in for the installed copy
    return {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}


def _check(cmd, cwd, **kw):
    out = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, cwd=cwd, env=kw.pop("env", _env()),
                         timeout=300, **kw)
    assert out.returncode == 0, f"{cmd}: rc {out.returncode}\n{out.stdout[-2000:]}\n{out.stderr[-3000:]}"
    return out


def _make_venv(path: Path) -> Path:
    """A fresh venv whose dependencies come from the environment running the tests (nothing is downloaded).

    ``--system-site-packages`` reaches the base interpreter's packages only; when the tests run in a venv
    (CI's .venv), the dependencies are in that venv, so a .pth line adds its site-packages after the new
    venv's own. A plain path line does not run that folder's .pth files, so the editable install of the
    checkout found there stays inactive. ``--without-pip``: pip and setuptools come from there too (the
    venv's bundled setuptools would be older than pyproject.toml's build needs); pip installs into the new
    venv and leaves a pref_torchrl it sees outside it alone ("Not uninstalling ... outside environment").
    """
    _check([sys.executable, "-m", "venv", "--system-site-packages", "--without-pip", path], cwd=path.parent)
    python = path / "bin" / "python"
    own = _check([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], cwd=path).stdout.strip()
    (Path(own) / "_test_base_env.pth").write_text("".join(f"{p}\n" for p in site.getsitepackages()))
    return python


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("wheel")
    src = _copy_source(tmp / "src")
    _check([sys.executable, "-m", "pip", "wheel", src, "--no-deps", "--no-build-isolation", "--no-index", "-w",
            tmp / "dist"], cwd=tmp)
    (whl,) = (tmp / "dist").glob("pref_torchrl-*.whl")
    return whl


@pytest.fixture(scope="module")
def wheel_venv(wheel, tmp_path_factory) -> Path:
    venv = tmp_path_factory.mktemp("installed") / "venv"
    python = _make_venv(venv)
    _check([python, "-m", "pip", "install", "--no-deps", "--no-index", wheel], cwd=venv.parent)
    return venv


def test_wheel_holds_every_module_and_every_config(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    modules = {p.relative_to(ROOT).as_posix() for p in (ROOT / "pref_torchrl").rglob("*.py")}
    configs = {"pref_torchrl/conf/" + p.relative_to(ROOT / "conf").as_posix() for p in (ROOT / "conf").rglob("*.yaml")}
    assert not modules - names, f"modules missing from the wheel (add their package to pyproject.toml): " \
                                f"{sorted(modules - names)}"
    assert {n for n in names if n.endswith(".yaml")} == configs
    assert {"pref_torchrl/conf/config.yaml", "pref_torchrl/conf/hydra/launcher/slurm.yaml",
            "pref_torchrl/conf/method/pebble_uniform.yaml", "pref_torchrl/conf/reward_benchmark.yaml"} <= names


def test_installed_pref_torchrl_runs_outside_the_checkout(wheel_venv, tmp_path):
    assert not tmp_path.resolve().is_relative_to(ROOT)
    bin_ = wheel_venv / "bin"
    where = _check([bin_ / "python", "-c", "import pref_torchrl, pref_torchrl.cli as c; "
                    "print(pref_torchrl.__file__); print(c.CONF_DIR)"], tmp_path).stdout.split()
    assert [Path(p).resolve().is_relative_to(wheel_venv.resolve()) for p in where] == [True, True], where

    helped = _check([bin_ / "pref-torchrl", "--help"], tmp_path).stdout
    assert "pref-torchrl: train a SAC agent on a reward learned from preference queries" in helped
    assert "pebble_uniform" in helped and "door_open" in helped  # the groups were found

    job = yaml.safe_load(_check([bin_ / "pref-torchrl", "method=pebble_uniform", "--cfg", "job"], tmp_path).stdout)
    assert job["method"]["name"] == "pebble_uniform" and job["env"]["name"] == "cartpole"

    assert "usage: pref-torchrl-demo" in _check([bin_ / "pref-torchrl-demo", "--help"], tmp_path).stdout
    assert not list(tmp_path.iterdir())  # --help and --cfg run no job: nothing is written


def test_installed_benchmark_runs_a_job_outside_the_checkout(wheel_venv, tmp_path):
    """The reward benchmark is part of the package: ``pref-torchrl-benchmark`` needs no checkout."""
    bin_ = wheel_venv / "bin"
    job = yaml.safe_load(_check([bin_ / "pref-torchrl-benchmark", "method=ranked_insertion", "--cfg", "job"],
                                tmp_path).stdout)
    assert job["method"]["name"] == "ranked_insertion" and job["reward_model"]["max_steps"] == 100
    run = tmp_path / "job"
    _check([bin_ / "pref-torchrl-benchmark", "pool=navigation", "budget=4", "update_every=2", "update_at=null",
            "eval_size=20", "num_candidates=10", "reward_model.max_steps=5", "method.num_members=3",
            f"hydra.run.dir={run}"], tmp_path)
    summary = json.loads((run / "summary.json").read_text())
    assert summary["queries"] == 4 and summary["method"] == "hybrid"
    assert (run / "curve.csv").is_file() and (run / "reward_benchmark.log").is_file()
    # the job's table, and its compact table, by the installed aggregation commands
    table = _check([bin_ / "pref-torchrl-aggregate", run, "--out", tmp_path / "tables" / "feedback_job",
                    "--threshold", "0.5"], tmp_path).stdout
    assert "pool navigation, teacher oracle, 1 runs" in table
    (row,) = csv.DictReader(open(tmp_path / "tables" / "feedback_job" / "results.csv"))
    assert row["method"] == "hybrid" and row["seeds"] == "1"
    assert (tmp_path / "tables" / "feedback_job" / "rho_vs_queries.png").is_file()
    # launch/'s experiment scripts run on the installed package (they are not in the wheel)
    launch = Path(__file__).resolve().parents[1] / "launch"
    compact = _check([bin_ / "python", launch / "feedback_tables.py", tmp_path / "tables"], tmp_path).stdout
    # the columns name the job's budget (4 queries), not a fixed 50 / 100
    assert compact.startswith("#### feedback_job\n\n| method | seeds | 0.5 by 2 | 0.5 by 4 |")
    assert "| hybrid | 1 |" in compact
    report_help = _check([bin_ / "python", launch / "report.py", "--help"], tmp_path).stdout
    assert "usage: python launch/report.py" in report_help
    assert "usage: pref-torchrl-online" in _check([bin_ / "pref-torchrl-online", "--help"], tmp_path).stdout


def test_installed_pref_torchrl_tab_completes_in_bash(wheel_venv, tmp_path):
    """README's ``eval "$(pref-torchrl -sc install=bash)"``, then what bash runs on <TAB>."""
    line = "pref-torchrl method=pebble_u"
    script = (f'eval "$(pref-torchrl -sc install=bash)"\n'
              f'COMP_LINE="{line}" COMP_POINT={len(line)} COMP_CWORD=1 hydra_bash_completion\n'
              'echo "${COMPREPLY[@]}"\n')
    env = dict(_env(), PATH=f"{wheel_venv / 'bin'}{os.pathsep}{os.environ['PATH']}")
    out = _check(["bash", "-c", script], tmp_path, env=env).stdout
    assert out.split() == ["method=pebble_uniform"], out


def test_editable_install_reads_the_repository_conf(tmp_path):
    """``pip install -e`` (development, CI) keeps conf/ at the top of the repository and still finds it."""
    src = _copy_source(tmp_path / "src")
    python = _make_venv(tmp_path / "venv")
    _check([python, "-m", "pip", "install", "--no-deps", "--no-index", "--no-build-isolation", "-e", src], tmp_path)
    run = tmp_path / "elsewhere"
    run.mkdir()
    conf = _check([python, "-c", "import pref_torchrl.cli as c; print(c.CONF_DIR)"], run).stdout.strip()
    assert Path(conf) == src.resolve() / "conf"
    job = yaml.safe_load(_check([tmp_path / "venv" / "bin" / "pref-torchrl", "method=pebble_uniform", "--cfg", "job"],
                                run).stdout)
    assert job["method"]["name"] == "pebble_uniform"
