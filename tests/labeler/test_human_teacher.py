"""The human teacher: rendering, the web labeler's protocol, replaying a saved log, and a real
browser (Debian's chromium driven by Playwright) answering a CartPole training run's queries."""
from __future__ import annotations

import json
import re
import socket
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest
import torch
from tensordict import TensorDict

from pref_torchrl.config import parse_config
from pref_torchrl.labeler import LabelServer, SegmentRenderer, render_cartpole_frames
from pref_torchrl.teachers import PreferenceLog, ReplayTeacher
from pref_torchrl.trainers.checkpoint import load_checkpoint
from pref_torchrl.trainers.pbrl import train

from conftest import chromium, require_osmesa, train_cfg

ROOT = Path(__file__).resolve().parents[2]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _token(url: str) -> str:
    """The run's token, as the labeler's page carries it (a loopback labeler serves its page at the plain URL)."""
    with urllib.request.urlopen(url, timeout=10) as r:
        return re.search(r'const TOKEN = "([A-Za-z0-9_-]+)"', r.read().decode()).group(1)


def _post(url: str, body) -> tuple[int, dict]:
    """Answers as the page does: JSON with the page's token."""
    data = body if isinstance(body, bytes) else json.dumps(body).encode()
    req = urllib.request.Request(url + "api/answer", data=data,
                                 headers={"Content-Type": "application/json", "X-Labeler-Token": _token(url)})
    try:
        with urllib.request.urlopen(req, timeout=10) as r:
            return r.status, json.loads(r.read())
    except urllib.error.HTTPError as err:
        return err.code, json.loads(err.read())


def _get(url: str) -> dict:
    with urllib.request.urlopen(url, timeout=10) as r:
        return json.loads(r.read())


def _pending_query(url: str, worker=None, timeout: float = 120) -> dict:
    """The labeler's state once a query is pending (polled as the page does); fails at once if
    ``worker`` (the process or thread that asks) has died."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        if isinstance(worker, subprocess.Popen):
            assert worker.poll() is None, worker.stderr.read()[-3000:]
        elif worker is not None:
            assert worker.is_alive(), "the thread that asks has ended"
        try:
            state = _get(url + "api/query")
            if state["query"]:
                return state
        except (urllib.error.URLError, ConnectionError):  # not listening yet
            pass
        time.sleep(0.1)
    raise AssertionError(f"no query came within {timeout} s")


def _segment(seg_id: int, horizon: int = 6) -> TensorDict:
    obs = torch.zeros(horizon, 4)
    obs[:, 2] = torch.linspace(-0.2, 0.2, horizon)  # the pole swings
    return TensorDict({"observation": obs, "segment_id": torch.full((horizon,), seg_id)}, [horizon])


def test_cartpole_frames_show_the_pole_where_the_state_puts_it():
    upright, tilted = render_cartpole_frames(torch.tensor([[0.0, 0, 0, 0], [0.0, 0, 0.5, 0]]), stride=1, width=300)
    assert upright.shape == (200, 300, 3)
    diff = abs(upright.astype(int) - tilted.astype(int)).sum(-1) > 0
    assert 100 < diff.sum() < 0.2 * diff.size  # the pole moved, the track and cart did not


def test_renderer_caches_by_content_and_refuses_metaworld(tmp_path):
    r = SegmentRenderer("cartpole", tmp_path, stride=2, width=120)
    path = r.path(_segment(4))
    stamp = path.stat().st_mtime_ns
    assert path.read_bytes()[:6] == b"GIF89a" and r.path(_segment(4)).stat().st_mtime_ns == stamp
    from PIL import Image

    assert Image.open(path).n_frames == 3  # 6 steps at stride 2
    with pytest.raises(ValueError, match="rendering MetaWorld segments needs the task"):
        SegmentRenderer("metaworld", tmp_path)
    mw = SegmentRenderer("metaworld", tmp_path, task="door-open-v3")
    with pytest.raises(KeyError, match="has no .*sim_state.*collect with env.record_sim_state=true"):
        mw.path(_segment(5))


# MetaWorld frames drawn from recorded scenes must show what the live env showed at that step.
# Run in a fresh interpreter: MuJoCo picks its GL backend (OSMesa, no display) once per process.
FIDELITY = """
import numpy as np
from pref_torchrl.envs.metaworld import make_metaworld_env
from pref_torchrl.labeler.render import render_metaworld_frames
live = make_metaworld_env("door-open", seed=3, render_mode="rgb_array", width=64, height=64, record_sim_state=True)
live.reset(seed=3)
rng, states, frames = np.random.default_rng(0), [], []
for t in range(20):
    obs, r, term, trunc, info = live.step(rng.uniform(-1, 1, 4))
    states.append(info["sim_state"]); frames.append(live.render().astype(int))
again = [f.astype(int) for f in render_metaworld_frames("door-open", np.stack(states), stride=1, width=64)]
other = make_metaworld_env("door-open", seed=99, render_mode="rgb_array", width=64, height=64)
other.reset(seed=99)
print("same", max(float(np.abs(a - b).mean()) for a, b in zip(frames, again)))
print("moved", float(np.abs(frames[0] - frames[-1]).mean()))
print("other", float(np.abs(other.render().astype(int) - again[0]).mean()))
"""


def test_metaworld_segments_render_from_their_recorded_scenes():
    require_osmesa()
    env = {k: v for k, v in __import__("os").environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    out = subprocess.run([sys.executable, "-c", FIDELITY], capture_output=True, text=True, timeout=300, env=env)
    assert out.returncode == 0, out.stderr[-3000:]
    got = dict(line.split() for line in out.stdout.splitlines() if line.split()[0] in ("same", "moved", "other"))
    same, moved, other = float(got["same"]), float(got["moved"]), float(got["other"])
    assert same < 0.5  # mean |pixel difference| of the redrawn frames (0-255): the same picture
    assert moved > max(20 * same, 0.1) and other > max(20 * same, 0.1)  # the arm moved; another reset looks other


def test_label_server_logs_before_it_acknowledges_and_refuses_bad_or_replayed_requests(tmp_path):
    log = PreferenceLog(tmp_path / "prefs.jsonl")
    media = SegmentRenderer("cartpole", tmp_path / "media", width=60)
    server = LabelServer(log, port=0, budget=2, status=lambda: {"human": 3, "r_aug": 2.5}).start()
    url = server.url
    answers: list = []
    asker = threading.Thread(target=lambda: answers.append(
        server.ask(1, 10, 11, media.path(_segment(10)), media.path(_segment(11)), timeout=30)))
    asker.start()
    state = _pending_query(url, asker)
    assert state["query"]["query"] == 1 and state["budget"] == 2 and state["counters"] == {"human": 3, "r_aug": 2.5}
    with urllib.request.urlopen(url + state["query"]["media"][0]) as r:
        assert r.headers["Content-Type"] == "image/gif" and r.read()[:3] == b"GIF"
    for bad, code, message in [
        (b"{not json", 400, "Expecting"),
        ({"query": 1, "choice": "up"}, 400, "'choice' must be one of ['equal', 'left', 'right', 'skip']"),
        ({"query": "1", "choice": "left"}, 400, "'query' must be the pending query's number"),
        ([1, 2], 400, "the body must be a JSON object"),
        ({"query": 7, "choice": "left"}, 409, "query 7 is not the pending one (pending: 1); nothing changed"),
    ]:
        status, body = _post(url, bad)
        assert (status, message in body["error"]) == (code, True), body
    assert log.read() == []  # nothing changed
    status, body = _post(url, {"query": 1, "choice": "right"})
    assert status == 200 and body["saved"]["label"] == 1.0
    assert [(r["q"], r["seg_0"], r["seg_1"], r["label"]) for r in log.read()] == [(1, 10, 11, 1.0)]  # on disk first
    status, body = _post(url, {"query": 1, "choice": "left"})  # the same request replayed, changed
    assert status == 409 and len(log.read()) == 1 and log.read()[0]["label"] == 1.0
    asker.join(10)
    assert answers[0]["choice"] == "right"
    with pytest.raises(urllib.error.HTTPError) as err:
        urllib.request.urlopen(url + "media/999.gif")
    assert err.value.code == 404
    server.stop()


class _SlowWaker(threading.Condition):
    """A condition whose waiter takes 0.5 s to wake after a notify: the window in which a page's poll can
    land between the answer being saved and the teacher's thread moving on."""

    def wait(self, timeout=None):
        woken = super().wait(timeout)
        self.release()
        time.sleep(0.5)
        self.acquire()
        return woken


def test_an_answered_query_is_no_longer_offered_even_before_the_teacher_moves_on(tmp_path):
    media = SegmentRenderer("cartpole", tmp_path / "media", width=60)
    server = LabelServer(PreferenceLog(tmp_path / "prefs.jsonl"), port=0, budget=2)
    server._cond = _SlowWaker()  # noqa: SLF001 -- widen the race the CI run once hit
    server.start()
    answers: list = []
    asker = threading.Thread(target=lambda: answers.append(
        server.ask(1, 10, 11, media.path(_segment(10)), media.path(_segment(11)), timeout=30)))
    asker.start()
    assert _pending_query(server.url, asker)["query"]["query"] == 1
    assert _post(server.url, {"query": 1, "choice": "left"})[0] == 200
    state = _get(server.url + "api/query")  # the teacher's thread is still asleep
    assert state["query"] is None and state["answered"] == 1
    assert _post(server.url, {"query": 1, "choice": "right"})[0] == 409
    asker.join(10)
    assert [a["choice"] for a in answers] == ["left"]
    server.stop()


def test_replay_teacher_reruns_a_run_without_asking(tmp_path):
    first = train(train_cfg(tmp_path / "asked", teacher={"preset": "mistake", "eps_mistake": 0.2}))
    log = tmp_path / "asked" / "preferences.jsonl"
    again = train(train_cfg(tmp_path / "replayed", teacher={"preset": "replay", "path": str(log)}))
    for key in ("queries", "human", "auto", "transitive", "equal", "contradictions", "skipped"):
        assert again[key] == first[key], key
    assert again["final_rho"] == pytest.approx(first["final_rho"], abs=1e-5)
    g = [load_checkpoint(d / "checkpoint.pt")["collector"]["graph"]["direct"] for d in
         (tmp_path / "asked", tmp_path / "replayed")]
    assert g[0] == g[1]  # the same edges, mistakes included
    with pytest.raises(KeyError, match=r"has no answer for segments \(1, 2\).*teacher.missing=skip"):
        ReplayTeacher(log)(_segment(1)[None], _segment(2)[None])
    skipping = ReplayTeacher(log, missing="skip")(_segment(1)[None], _segment(2)[None])
    assert bool(skipping["skipped"][0]) and skipping["label"].isnan().all()


@pytest.mark.parametrize("teacher,message", [
    ({"preset": "replay", "path": "/no/such/log.jsonl"},
     "teacher.path='/no/such/log.jsonl' is not allowed: must be an existing preference log"),
    ({"preset": "replay", "path": None}, "teacher.path=None is not allowed"),
    ({"preset": "human", "port": 70000}, "teacher.port=70000 is not allowed: must be an integer in [0, 65535]"),
    ({"preset": "human", "eps_mistake": 0.1}, "teacher=['eps_mistake'] is not allowed: teacher=human takes only"),
    ({"preset": "human", "timeout": -1}, "teacher.timeout=-1 is not allowed: must be > 0 seconds"),
    ({"preset": "robot"}, "teacher.preset='robot' is not allowed: one of ["),
])
def test_human_and_replay_settings_are_checked(teacher, message):
    with pytest.raises(ValueError) as err:
        parse_config({"teacher": teacher})
    assert message in str(err.value)


def test_human_teacher_on_metaworld_records_each_steps_scene():
    c = parse_config({"teacher": {"preset": "human"}, "env": {"name": "metaworld", "task": "door-open"}})
    assert c.env["record_sim_state"] is True
    assert parse_config({"env": {"name": "metaworld", "task": "door-open"}}).env["record_sim_state"] is False


# ---------------------------------------------------------------------------- a real browser
ANSWERS = ["left", "right", "equal", "skip", "right", "left", "left", "right", "equal"]  # one per query


def test_a_browser_answers_a_cartpole_training_run_through_the_page(tmp_path):
    browser_path = chromium()  # skipped with its install command where missing (failed in CI)
    from playwright.sync_api import sync_playwright

    port = _free_port()
    run_dir = tmp_path / "run"
    cfg = train_cfg(run_dir, teacher={"preset": "human", "port": port, "timeout": 120, "render_width": 150},
               feedback={"budget": len(ANSWERS)})
    result: dict = {}

    def run():
        try:
            result["summary"] = train(cfg)
        except BaseException as err:  # reported by the assertion below
            result["error"] = err

    trainer = threading.Thread(target=run, daemon=True)
    trainer.start()
    url = f"http://127.0.0.1:{port}/"
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=browser_path, args=["--no-sandbox"])
        page = browser.new_page()
        deadline = time.time() + 120
        while time.time() < deadline:  # the server starts with the first query session
            try:
                page.goto(url, timeout=2000)
                break
            except Exception:
                time.sleep(0.3)
        for q, choice in enumerate(ANSWERS, start=1):
            if q == 4:  # the tab is closed and opened again: the pending query is shown again
                page.close()
                page = browser.new_page()
                page.goto(url)
            page.wait_for_selector(f"body[data-query='{q}']", timeout=120_000)
            page.wait_for_function("document.getElementById('left-img').complete && "
                                   "document.getElementById('left-img').naturalWidth > 0")
            if q == 1:
                page.screenshot(path=str(tmp_path / "labeler.png"))
            if q % 2:  # half by the buttons, half by the keyboard shortcuts
                page.click(f"#{choice}")
            else:
                page.keyboard.press({"left": "ArrowLeft", "right": "ArrowRight", "equal": "e", "skip": "s"}[choice])
            page.wait_for_function(f"document.getElementById('status').textContent.startsWith('saved query {q}')")
        browser.close()
    trainer.join(300)
    assert "error" not in result, repr(result.get("error"))
    summary = result["summary"]
    records = PreferenceLog(run_dir / "preferences.jsonl").read()
    assert [r["choice"] for r in records] == ANSWERS and [r["q"] for r in records] == list(range(1, 10))
    assert all(r["source"] == "human" for r in records)
    label = {"left": 0.0, "right": 1.0, "equal": 0.5, "skip": None}
    assert [r["label"] for r in records] == [label[c] for c in ANSWERS]
    # the answers reached the graph: skips add no edge, equal answers are 0.5 labels
    assert summary["queries"] == 9 and summary["skipped"] == ANSWERS.count("skip")
    assert summary["equal"] == ANSWERS.count("equal")
    graph = load_checkpoint(run_dir / "checkpoint.pt")["collector"]["graph"]
    decided = [(r["seg_0"], r["seg_1"], r["label"]) for r in records if r["label"] in (0.0, 1.0)]
    seg = graph["segment_of"]
    edges = {(seg[u], seg[v]) for u, v, _source, _w in graph["direct"]}
    rejected = {(w, lo) for w, lo, source in graph["contradictions"] if source == "human"}
    for s0, s1, lab in decided:  # a winner -> loser edge, or recorded as contradicting the closure
        winner, loser = (s1, s0) if lab == 1.0 else (s0, s1)
        assert (winner, loser) in edges or (winner, loser) in rejected, (winner, loser)
    equal_pairs = {frozenset((seg[a], seg[b])) for a, b, *_ in graph["equal"]}
    assert equal_pairs == {frozenset((r["seg_0"], r["seg_1"])) for r in records if r["choice"] == "equal"}
    assert (tmp_path / "labeler.png").stat().st_size > 10_000


def test_standalone_labeler_resumes_at_the_next_unanswered_pair(tmp_path):
    from pref_torchrl.pools import make_cartpole_pool, save_pool

    pool_dir = tmp_path / "pool"
    save_pool(make_cartpole_pool(episodes=3, horizon=40, segment_length=10, stride=10), pool_dir, env="cartpole")
    from pref_torchrl.labeler.__main__ import pairs_for

    log = tmp_path / "prefs.jsonl"
    port = _free_port()
    cmd = [sys.executable, "-m", "pref_torchrl.labeler", "--pool", str(pool_dir), "--budget", "3", "--log", str(log),
           "--port", str(port)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    url = f"http://127.0.0.1:{port}/"

    def answer(q, choice, tally):
        state = _pending_query(url, proc, timeout=60)
        assert state["query"]["query"] == q and state["counters"] == tally  # the answers so far, by kind
        return _post(url, {"query": q, "choice": choice})

    none = {"left": 0, "right": 0, "equal": 0, "skip": 0}
    assert answer(1, "left", none)[0] == 200
    proc.kill()  # the tab closed, the process died: answer 1 is on disk
    proc.wait()
    assert len(PreferenceLog(log).read()) == 1
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert answer(2, "right", {**none, "left": 1})[0] == 200  # answer 1 counted after the restart
    assert answer(3, "equal", {**none, "left": 1, "right": 1})[0] == 200
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err[-2000:]
    records = PreferenceLog(log).read()
    assert [r["q"] for r in records] == [1, 2, 3] and [r["choice"] for r in records] == ["left", "right", "equal"]
    # the pairs are the seeded draw, so a third start finds nothing left to ask
    assert [(r["seg_0"], r["seg_1"]) for r in records] == [
        tuple(int(i) for i in pair) for pair in _pool_pair_ids(pool_dir, pairs_for)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and "all 3 pairs are answered" in done.stdout


def _pool_pair_ids(pool_dir, pairs_for):
    from pref_torchrl.pools import load_pool

    pool = load_pool(pool_dir)
    ids = pool.get("segment_id")[:, 0].tolist()
    return [(ids[a], ids[b]) for a, b in pairs_for(pool.batch_size[0], 3, 0)]


@pytest.mark.slow  # long: run with -m slow (docs/testing.md)
def test_a_metaworld_run_with_teacher_human_shows_rendered_segments_and_trains_on_the_answers(tmp_path):
    require_osmesa()
    port = _free_port()
    cfg = train_cfg(tmp_path, total_frames=300, frames_per_batch=50, random_steps=100, warmup_steps=50,
               teacher={"preset": "human", "port": port, "timeout": 120, "render_width": 48, "render_stride": 5},
               feedback={"budget": 4, "queries_per_session": 2, "query_every": 50, "segment_length": 10,
                         "num_candidates": 6, "min_labels_for_auto": 2},
               eval={"every": 300, "heldout_segments": 10})
    cfg["env"] = {"name": "metaworld", "task": "door-open", "max_episode_steps": 50}
    result: dict = {}
    trainer = threading.Thread(target=lambda: result.update(summary=train(cfg)), daemon=True)
    trainer.start()
    url = f"http://127.0.0.1:{port}/"
    for q, choice in enumerate(["left", "right", "equal", "left"], start=1):
        pending = _pending_query(url, trainer, timeout=180)["query"]
        assert pending["query"] == q
        with urllib.request.urlopen(url + pending["media"][0].lstrip("/")) as r:
            import io

            from PIL import Image

            gif = Image.open(io.BytesIO(r.read()))
            assert gif.size == (48, 48) and gif.n_frames == 2  # 10 steps at stride 5
        assert _post(url, {"query": q, "choice": choice})[0] == 200
    trainer.join(300)
    assert result["summary"]["queries"] == 4 and result["summary"]["equal"] == 1
    assert [r["choice"] for r in PreferenceLog(tmp_path / "preferences.jsonl").read()] == ["left", "right", "equal",
                                                                                           "left"]


JOB = "import json, sys; from pref_torchrl.trainers.pbrl import train; train(json.loads(sys.argv[1]))"


def _wait_for_query(url: str, proc: subprocess.Popen) -> int:
    return _pending_query(url, proc)["query"]["query"]


def test_a_killed_human_labelled_run_resumes_at_the_next_unanswered_query(tmp_path):
    port = _free_port()
    cfg = train_cfg(tmp_path, teacher={"preset": "human", "port": port, "timeout": 120, "render_width": 60},
               feedback={"budget": 6, "queries_per_session": 3}, checkpoint_every_queries=3)
    url = f"http://127.0.0.1:{port}/"
    env = {**__import__("os").environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
    run = subprocess.Popen([sys.executable, "-c", JOB, json.dumps(cfg)], env=env, stdout=subprocess.DEVNULL,
                           stderr=subprocess.PIPE, text=True)
    choices = ["left", "right", "equal", "right", "left", "skip"]
    for q in range(1, 5):
        assert _wait_for_query(url, run) == q
        assert _post(url, {"query": q, "choice": choices[q - 1]})[0] == 200
    assert _wait_for_query(url, run) == 5  # the person is looking at query 5 ...
    run.kill()  # ... when the machine dies: the checkpoint holds 3 answers, the log 4
    run.wait()
    assert load_checkpoint(tmp_path / "checkpoint.pt")["collector"]["counters"]["queries"] == 3
    assert len(PreferenceLog(tmp_path / "preferences.jsonl").read()) == 4
    resumed = subprocess.Popen([sys.executable, "-c", JOB, json.dumps({**cfg, "resume": True})], env=env,
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    assert _wait_for_query(url, resumed) == 5  # answer 4 is replayed from the log, not asked again
    for q in (5, 6):
        assert _wait_for_query(url, resumed) == q
        assert _post(url, {"query": q, "choice": choices[q - 1]})[0] == 200
    assert resumed.wait(timeout=300) == 0, resumed.stderr.read()[-3000:]
    records = PreferenceLog(tmp_path / "preferences.jsonl").read()
    assert [r["q"] for r in records] == [1, 2, 3, 4, 5, 6] and [r["choice"] for r in records] == choices
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["queries"] == 6 and summary["replayed"] == 1 and summary["skipped"] == 1
