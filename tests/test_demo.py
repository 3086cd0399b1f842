"""The main job (reward-learning demo) runs end to end and learns."""
from __future__ import annotations

import re

import pytest

from pref_torchrl.demo import main


def test_demo_learns_a_reward_and_prints_rho(capsys):
    # 100 steps per update, every update (the benchmark's protocol): rho 0.761 at 15 queries, 0.948 at 20
    assert main(["--budget", "20", "--segments", "200", "--horizon", "10", "--seed", "1"]) == 0
    out = capsys.readouterr().out
    rows = re.findall(r"^\s+(\d+)\s+(-?[\d.]+)\s", out, flags=re.M)
    assert [int(q) for q, _ in rows] == [5, 10, 15, 20]
    final = float(re.search(r"final: rho=(-?[\d.]+)", out).group(1))
    assert final == float(rows[-1][1]) and final > 0.85


@pytest.mark.parametrize("method", ["seqrank_root", "pebble_disagreement", "proximity", "no_ucb_lcb"])
def test_demo_runs_other_methods(method, capsys):
    assert main(["--method", method, "--budget", "10", "--segments", "200", "--horizon", "5",
                 "--max-steps", "50"]) == 0
    assert "final: rho=" in capsys.readouterr().out


def test_demo_rejects_unknown_method(capsys):
    with pytest.raises(SystemExit) as exit_:  # argparse's usage error, exit status 2
        main(["--method", "magic"])
    assert exit_.value.code == 2 and "invalid choice: 'magic'" in capsys.readouterr().err


def test_demo_rejects_bad_widths(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["--num-cells", "64,x"])
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and "--num-cells takes positive integers" in err and "'64,x'" in err

