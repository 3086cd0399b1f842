"""Run records: a results directory's runs as one file and back, byte for byte; and the tracked tables
regenerated from a tracked record alone, as on a clean clone."""
from __future__ import annotations

import gzip
import json
import shutil
from pathlib import Path

import pytest

from pref_torchrl.evaluation.records import RECORD_NAME, pack_runs, read_record, run_directories, unpack_runs

ROOT = Path(__file__).resolve().parents[2]


def _make_run(results: Path, rel: str, files: dict[str, str]) -> Path:
    run = results / rel
    run.mkdir(parents=True)
    for name, text in files.items():
        with open(run / name, "w", newline="") as f:
            f.write(text)
    return run


def _snapshot(root: Path) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_runs_come_back_byte_for_byte_and_the_record_is_the_same_bytes_each_time(tmp_path):
    results = tmp_path / "results" / "scale"
    # CRLF and non-ASCII text survive as they are
    _make_run(results, "runs/p/oracle/hybrid/seed0", {"summary.json": '{"final_rho": 0.91, "note": "\u00e9"}\n',
                                                      "curve.csv": "queries,rho\r\n10,0.5\r\n"})
    _make_run(results, "runs_other/p/oracle/hybrid/seed1", {"summary.json": "{}", "history.csv": "step\n1\n",
                                                           "preferences.settings.json": '{"budget": 20}'})
    (results / "runs/p/oracle/hybrid/seed0/checkpoint.pt").write_bytes(b"\x00not recorded")
    (results / "tables").mkdir()
    (results / "tables" / "results.md").write_text("a table, not a run\n")
    before = {k: v for k, v in _snapshot(results).items() if k.startswith("runs/") or k.startswith("runs_")}

    assert pack_runs(results) == 2
    record = results / RECORD_NAME
    first = record.read_bytes()
    assert [r["dir"] for r in read_record(record)] == ["runs/p/oracle/hybrid/seed0", "runs_other/p/oracle/hybrid/seed1"]
    mtime = record.stat().st_mtime_ns
    assert pack_runs(results) == 2 and record.stat().st_mtime_ns == mtime  # unchanged: not rewritten

    for d in ("runs", "runs_other"):
        shutil.rmtree(results / d)
    restored = unpack_runs(results)
    assert [p.as_posix() for p in restored] == ["runs/p/oracle/hybrid/seed0", "runs_other/p/oracle/hybrid/seed1"]
    after = {k: v for k, v in _snapshot(results).items() if k.startswith("runs/") or k.startswith("runs_")}
    del before["runs/p/oracle/hybrid/seed0/checkpoint.pt"]  # checkpoints are not the tables' and not recorded
    assert after == before
    pack_runs(results)
    assert record.read_bytes() == first  # the same runs, the same bytes (no time stamp in the gzip header)
    assert run_directories(results) == [Path("runs/p/oracle/hybrid/seed0"), Path("runs_other/p/oracle/hybrid/seed1")]


def test_a_run_on_disk_is_never_overwritten_from_the_record(tmp_path):
    results = tmp_path / "scale"
    run = _make_run(results, "runs/p/t/m/seed0", {"summary.json": '{"final_rho": 0.5}'})
    pack_runs(results)
    (run / "summary.json").write_text('{"final_rho": 0.7}')  # re-run since the record was written
    (run / "curve.csv").unlink(missing_ok=True)
    assert unpack_runs(results) == []
    assert json.loads((run / "summary.json").read_text()) == {"final_rho": 0.7}
    pack_runs(results)
    assert json.loads(read_record(results / RECORD_NAME)[0]["files"]["summary.json"]) == {"final_rho": 0.7}


@pytest.mark.parametrize("line, message", [
    ({"dir": "../../escape", "files": {"summary.json": "{}"}}, "must lie inside the results directory"),
    ({"dir": "/etc/cron.d/x", "files": {"summary.json": "{}"}}, "must lie inside the results directory"),
    ({"dir": "runs/a", "files": {"checkpoint.pt": "x"}}, "files ['checkpoint.pt'] are not allowed"),
    ({"dir": "runs/a", "files": {"../summary.json": "{}"}}, "are not allowed"),
    ({"dir": "", "files": {}}, "'dir' must be a non-empty relative path"),
    ([1, 2], "a run is an object with 'dir' and 'files'"),
])
def test_a_hostile_or_broken_record_is_refused_naming_its_line_and_writes_nothing(tmp_path, line, message):
    results = tmp_path / "scale"
    results.mkdir()
    good = {"dir": "runs/ok/seed0", "files": {"summary.json": "{}"}}
    with gzip.open(results / RECORD_NAME, "wt") as f:
        f.write(json.dumps(good) + "\n" + json.dumps(line) + "\n")
    with pytest.raises(ValueError, match="line 2") as err:
        unpack_runs(results)
    assert message in str(err.value)
    assert not (results / "runs").exists() and not (tmp_path / "escape").exists()  # checked before any write


def test_a_cut_record_is_named(tmp_path):
    results = tmp_path / "scale"
    results.mkdir()
    (results / RECORD_NAME).write_bytes(gzip.compress(b'{"dir": "runs/a", "files": {}}\n')[:20])
    with pytest.raises(ValueError, match=r"runs\.jsonl\.gz: not a run record"):
        unpack_runs(results)


def _tracked_copy(scale: str, dest: Path) -> Path:
    """results/<scale> as a clean clone holds it: the tables, figures and the record, no run directory."""
    src = ROOT / "results" / scale
    run_trees = {p.as_posix().split("/")[0] for p in run_directories(src)}
    shutil.copytree(src, dest / "results" / scale,
                    ignore=lambda d, names: [n for n in names if Path(d) == src and n in run_trees | {"pools"}])
    return dest / "results" / scale


def test_the_online_tables_are_regenerated_unchanged_from_the_tracked_record_alone(tmp_path, monkeypatch):
    """End to end, as on a clean clone: the report restores the runs from results/online/runs.jsonl.gz and
    rewrites every tracked table of the scale byte for byte; the record it writes back is the same file."""
    import report

    copy = _tracked_copy("online", tmp_path)
    assert not any(copy.glob("runs_*")), "the copy must start without run directories"
    tracked = _snapshot(copy)
    monkeypatch.chdir(tmp_path)  # the report is run from the checkout's top, on a relative path
    assert report.main(["results/online", "--tables-only"]) == 0
    now = _snapshot(copy)
    runs = {p.as_posix() for p in run_directories(copy)}
    assert len(runs) == len(read_record(copy / RECORD_NAME)) > 100
    changed = [k for k, v in tracked.items() if now.get(k) != v]
    assert not changed, f"tables differ from the tracked ones: {changed[:5]}"
    # (the PDF twins of the PNG figures are written but not tracked: .gitignore's results/**/*.pdf)
    new = [k for k in now if k not in tracked and not k.endswith(".pdf")
           and not any(k.startswith(r + "/") for r in runs)]
    assert not new, f"files the tracked scale does not hold: {new[:5]}"
