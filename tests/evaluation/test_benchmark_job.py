"""The benchmark job (pref_torchrl.evaluation.job): jobs sharing a directory keep their own runs."""
from __future__ import annotations

import pytest

from conftest import lock_holder


def test_two_benchmarks_in_one_job_directory_do_not_mix(tmp_path, monkeypatch):
    """Case 3 for the benchmark: a job directory held by a live run refuses a second benchmark job."""
    import signal
    from pathlib import Path

    from hydra import compose, initialize_config_dir

    from pref_torchrl.evaluation import main
    from pref_torchrl.trainers.run_lock import RunDirLocked

    with initialize_config_dir(config_dir=str(Path(__file__).resolve().parents[2] / "conf"), version_base=None):
        cfg = compose("reward_benchmark", overrides=["pool=navigation", "budget=4"])
    proc = lock_holder(tmp_path)
    monkeypatch.chdir(tmp_path)  # Hydra's job directory
    try:
        with pytest.raises(RunDirLocked, match=rf"is in use by another run \(pid {proc.pid} "):
            main(cfg)  # Hydra's main runs a composed config in this process
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert not (tmp_path / "preferences.jsonl").exists()


def _job(tmp_path, *overrides):
    """One benchmark job (navigation pool, budget 10) run in ``tmp_path`` as Hydra would run it; its summary."""
    import json
    from pathlib import Path

    from hydra import compose, initialize_config_dir

    from pref_torchrl.evaluation import main

    with initialize_config_dir(config_dir=str(Path(__file__).resolve().parents[2] / "conf"), version_base=None):
        cfg = compose("reward_benchmark", overrides=["pool=navigation", "budget=10", "method=hybrid", "seed=0",
                                                      "method.num_members=3", "reward_model.max_steps=20",
                                                      *overrides])
    main(cfg)
    return json.loads((tmp_path / "summary.json").read_text())


def test_a_rerun_under_other_settings_never_replays_the_old_answers(tmp_path, monkeypatch, caplog):
    """Trust probe case 1 (docs/reliability.md): a log made under other settings is set aside, not replayed."""
    import json
    import logging

    from pref_torchrl.teachers import PreferenceLog

    monkeypatch.chdir(tmp_path)  # Hydra's job directory
    oracle = _job(tmp_path)
    assert oracle["teacher"] == "oracle" and oracle["replayed"] == 0 and oracle["wrong_human"] == 0
    log = PreferenceLog(tmp_path / "preferences.jsonl")
    oracle_answers = [r["label"] for r in log.read()]

    # the same directory, another teacher (every answer wrong), skip_done=false
    with caplog.at_level(logging.WARNING):
        wrong = _job(tmp_path, "teacher=mistake", "+teacher.eps_mistake=1", "skip_done=false")
    assert wrong["teacher"] == "mistake" and wrong["replayed"] == 0
    assert wrong["wrong_human"] == 10 and wrong["final_rho"] < 0 < oracle["final_rho"]
    assert log.read_settings()["teacher"]["preset"] == "mistake"  # recorded beside the log
    assert wrong["set_aside_logs"] == ["preferences.stale-0.jsonl"]
    stale = PreferenceLog(tmp_path / "preferences.stale-0.jsonl")
    assert [r["label"] for r in stale.read()] == oracle_answers  # kept, not deleted
    assert stale.read_settings()["teacher"]["preset"] == "oracle"  # with the settings it was given under
    assert "teacher.eps_mistake: (unset) -> 1;" in caplog.text
    assert "teacher.preset: 'oracle' -> 'mistake'" in caplog.text

    # a killed job (no summary.json) rerun with other settings: the same
    (tmp_path / "summary.json").unlink()
    again = _job(tmp_path)
    assert again["teacher"] == "oracle" and again["replayed"] == 0 and again["wrong_human"] == 0
    assert again["final_rho"] == pytest.approx(oracle["final_rho"], abs=1e-6)
    assert again["set_aside_logs"] == ["preferences.stale-1.jsonl"]

    # ... and with the same settings, its answers are replayed (the run is seeded), none differs, also
    # when the log was written before a setting was added (reward_model.weight_decay: it ran with 0)
    settings = log.read_settings()
    del settings["reward_model"]["weight_decay"]
    log.write_settings(settings)
    (tmp_path / "summary.json").unlink()
    resumed = _job(tmp_path)
    assert resumed["replayed"] == 10 and resumed["replay_mismatches"] == 0 and resumed["set_aside_logs"] == []

    # a log whose last answer is not what the teacher gives (an earlier one would change the next queries):
    # the mismatch is counted in the summary and named in the log
    records = log.read()
    assert records[-1]["label"] != 0.5
    records[-1]["label"] = 1.0 - records[-1]["label"]
    (tmp_path / "preferences.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
    (tmp_path / "summary.json").unlink()
    caplog.clear()
    with caplog.at_level(logging.WARNING):
        tampered = _job(tmp_path)
    assert tampered["replayed"] == 10 and tampered["replay_mismatches"] == 1
    assert caplog.text.count("is not what the teacher answers now") == 1 and "query 10 (segments" in caplog.text


def _pool_of(cfg):
    """The pool a benchmark job makes or loads for ``cfg``: its pool settings checked first, as the job does."""
    from pref_torchrl.config import check_benchmark_config
    from pref_torchrl.pools import get_pool

    return get_pool(check_benchmark_config(cfg)["pool"])


def _compose(*overrides, hydra=False):
    from pathlib import Path

    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(Path(__file__).resolve().parents[2] / "conf"), version_base=None):
        return compose("reward_benchmark", overrides=list(overrides), return_hydra_config=hydra)


#: a cartpole pool of seconds: 4 episodes of 20 steps, windows of 10 every 5 steps
_TINY = ["pool=cartpole", "pool.episodes=4", "pool.horizon=20", "pool.segment_length=10", "pool.stride=5"]


def test_a_cached_pool_made_with_other_settings_is_refused(tmp_path):
    """Trust probe round two, case 7: a 4-episode pool copied under the 8-episode name loaded without a word."""
    import json
    import re
    import shutil
    from pathlib import Path

    pool, source = _pool_of(_compose(*_TINY, f"pool.cache_dir={tmp_path}"))
    assert Path(source).name == "cartpole-e4-h20-l10-s5-b60-p3"  # the name earlier versions gave it
    recorded = json.loads((Path(source) / "pool.json").read_text())["settings"]
    assert recorded == {"name": "cartpole", "task": None, "behaviour": "noise_ladder", "episodes": 4,
                        "random_episodes": 0, "horizon": 20, "segment_length": 10, "stride": 5, "max_level": None,
                        "kinds": None, "min_return_quantile": 0.0, "max_per_bin": 60, "seed": 0}
    again, _ = _pool_of(_compose(*_TINY, f"pool.cache_dir={tmp_path}"))  # loaded: the same pool
    assert again.batch_size == pool.batch_size and (again["observation"] == pool["observation"]).all()
    copied = tmp_path / "cartpole-e8-h20-l10-s5-b60-p3"
    shutil.copytree(source, copied)
    with pytest.raises(ValueError, match=re.escape(f"{copied} was made with other settings (pool.episodes: 4 there, "
                                                   f"8 asked for; recorded in its pool.json): a pool copied or left "
                                                   f"under this name; delete the directory {copied} to have")):
        _pool_of(_compose(*_TINY, "pool.episodes=8", f"pool.cache_dir={tmp_path}"))

    # a cache of an earlier version records no settings: checked on what its pool.json does record
    for where in (Path(source), copied):
        info = json.loads((where / "pool.json").read_text())
        del info["settings"]
        (where / "pool.json").write_text(json.dumps(info))
    legacy, _ = _pool_of(_compose(*_TINY, f"pool.cache_dir={tmp_path}"))
    assert (legacy["observation"] == pool["observation"]).all()
    with pytest.raises(ValueError, match=re.escape("(pool.episodes: 4 there, 8 asked for; recorded in its pool.json)")):
        _pool_of(_compose(*_TINY, "pool.episodes=8", f"pool.cache_dir={tmp_path}"))


def test_pool_cache_names_tell_every_setting_apart(tmp_path):
    """Trust probe round two, case 7: min_return_quantile=0.5000001 and 0.5 shared a directory (written with :g)."""
    from pathlib import Path

    sources = {q: _pool_of(_compose(*_TINY, f"pool.min_return_quantile={q}", f"pool.cache_dir={tmp_path}"))[1]
               for q in ("0.5", "0.5000001")}
    assert Path(sources["0.5"]).name == "cartpole-q0.5-e4-h20-l10-s5-b60-p3"  # as before: existing caches are found
    assert Path(sources["0.5000001"]).name == "cartpole-q0.5000001-e4-h20-l10-s5-b60-p3"


def test_the_upper_returns_and_the_bin_cap_apply_to_the_path_and_navigation_pools(tmp_path):
    """Trust probe round two, case 6: pool=path or pool=navigation with pool.min_return_quantile=0.5 gave the
    whole pool while the config recorded the quantile; settings those pools do not read are refused."""
    from pref_torchrl.pools import make_navigation_pool, save_pool, true_returns

    whole = make_navigation_pool(num_segments=400, horizon=10, seed=0)
    save_pool(whole, tmp_path / "mine", env="navigation")
    median = true_returns(whole).quantile(0.5)
    for pool_args in (["pool=path", f"pool.path={tmp_path / 'mine'}"], ["pool=navigation"]):
        upper, _ = _pool_of(_compose(*pool_args, "pool.min_return_quantile=0.5"))
        assert upper.batch_size[0] == 200 and bool((true_returns(upper) >= median).all())
        capped, _ = _pool_of(_compose(*pool_args, "pool.max_per_bin=5"))
        assert capped.batch_size[0] <= 50
    with pytest.raises(ValueError, match=r"^pool.behaviour='graded', pool.max_level=0.5 are not allowed: "
                                         r"pool.name='navigation' does not read them \(pool.behaviour: read by "
                                         r"pool.name cartpole, metaworld, pendulum; pool.max_level: read by pool.name "
                                         r"cartpole, metaworld, pendulum with pool.behaviour=graded\); remove them"):
        _pool_of(_compose("pool=navigation", "pool.min_return_quantile=0.5", "pool.behaviour=graded",
                          "pool.max_level=0.5"))


def test_a_relative_pool_cache_dir_is_the_launch_directorys(tmp_path, monkeypatch):
    """Trust probe round two: Hydra runs each job in its own directory, so a relative pool.cache_dir made the
    pool again in every job; it is read from where the command ran (and a cache path outside Hydra is made
    absolute)."""
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import open_dict

    from pref_torchrl.evaluation import job

    cfg = _compose(*_TINY, "pool.cache_dir=pools", hydra=True)
    with open_dict(cfg):
        cfg.hydra.runtime.cwd = str(tmp_path / "launch")
    seen = {}
    monkeypatch.setattr(job, "run_job", lambda c: seen.setdefault("cache_dir", c.pool.cache_dir))
    (tmp_path / "job").mkdir()
    monkeypatch.chdir(tmp_path / "job")  # Hydra's job directory
    HydraConfig.instance().set_config(cfg)
    try:
        job.main(cfg)
    finally:
        HydraConfig.instance().cfg = None
    assert seen["cache_dir"] == str(tmp_path / "launch" / "pools")
    _, source = _pool_of(_compose(*_TINY, "pool.cache_dir=pools"))
    assert source == str(tmp_path / "job" / "pools" / "cartpole-e4-h20-l10-s5-b60-p3")
