"""The benchmark's pools, made once and cached on disk in the pool format: :func:`get_pool` makes or loads
the pool of a checked config's pool settings (``check_benchmark_config(cfg)["pool"]``), :func:`pool_settings`
what a made pool records."""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import torch

from ..envs.metaworld import normalize_task_name
from .filters import balance_pool, keep_upper_returns
from .format import load_pool, save_pool
from .graded import KINDS, check_kinds, make_graded_pool
from .make import make_cartpole_pool, make_metaworld_pool
from .toy import make_navigation_pool

__all__ = ["get_pool", "pool_settings"]


def _exact(x: float) -> str:
    """A number as a cache name holds it: every distinct value its own name (``repr``; ``:g`` kept 6 digits, so
    ``0.5000001`` and ``0.5`` shared a directory), the same text as before for the values the configs use."""
    return repr(float(x))


def pool_settings(p: dict) -> dict:
    """Every setting that changes a made pool, as its ``pool.json`` records them (``settings``)."""
    behaviour = p.get("behaviour", "noise_ladder")
    graded = behaviour == "graded"
    return {"name": p["name"], "task": normalize_task_name(p["task"]) if p["name"] == "metaworld" else None,
            "behaviour": behaviour, "episodes": p["episodes"],
            "random_episodes": p["random_episodes"] if p["name"] == "metaworld" and not graded else 0,
            "horizon": p["horizon"], "segment_length": p["segment_length"], "stride": p["stride"],
            "max_level": float(p.get("max_level", 1.0)) if graded else None,
            "kinds": list(check_kinds(p.get("kinds") or KINDS)) if graded else None,
            "min_return_quantile": float(p.get("min_return_quantile", 0.0)), "max_per_bin": p["max_per_bin"],
            "seed": 0}


def get_pool(p: Mapping) -> tuple[torch.Tensor, str]:
    """The segment pool of the checked pool settings ``p``, made once and cached on disk in the pool format.

    ``p`` is a benchmark config's ``pool`` group as :func:`~pref_torchrl.config.check_benchmark_config`
    returns it: checked, a made pool's missing settings filled from ``conf/pool/cartpole.yaml`` (the pool
    group is checked there, once, before anything is made). A made pool's cache directory under
    ``pool.cache_dir`` is named by every setting that changes it,
    exactly, and its ``pool.json`` records them (:func:`pool_settings`); a cached pool is used only
    if it was made with this run's settings (a pool copied under another name is refused, naming the
    setting). A cache of an earlier version, which records no ``settings``, is checked on what its
    ``pool.json`` does record (episodes, horizon, segment length, stride, bin cap, behaviour,
    quantile, and its controller, which names the ladder's kinds and level and the random episodes).
    ``pool.min_return_quantile`` and ``pool.max_per_bin`` apply to every pool, the one read from
    ``pool.path`` and the navigation pool too.
    """
    quantile = p.get("min_return_quantile", 0.0)

    def finish(pool):  # the upper returns, then at most max_per_bin per tenth of the return range
        return balance_pool(keep_upper_returns(pool, quantile), max_per_bin=p.get("max_per_bin"))

    if p["name"] == "path":
        return finish(load_pool(p["path"])), str(p["path"])
    if p["name"] == "navigation":
        return finish(make_navigation_pool(num_segments=400, horizon=p["segment_length"], seed=0)), "navigation"
    settings = pool_settings(p)
    env = settings["task"] if p["name"] == "metaworld" else p["name"]
    behaviour, level, kinds = settings["behaviour"], settings["max_level"], settings["kinds"]
    # every setting that changes the pool names its cache directory
    random_part = f"-r{settings['random_episodes']}" if p["name"] == "metaworld" and behaviour == "noise_ladder" else ""
    kind = ("-graded" + ("" if level == 1.0 else _exact(level))) if behaviour == "graded" else ""
    kind += f"-q{_exact(quantile)}" if quantile else ""
    kind += "-k" + "+".join(kinds) if kinds is not None and tuple(kinds) != KINDS else ""
    # a relative cache_dir is the launch directory's (main resolves it), not each job directory's
    root = Path(p["cache_dir"]).expanduser().absolute()
    # "-p3": pools that record each segment's episode (the episode split); the data of "-p2" pools, which
    # drew random episodes from the pool's seed, are unchanged
    cache = root / (f"{env}{kind}-e{p['episodes']}{random_part}-h{p['horizon']}-l{p['segment_length']}"
                    f"-s{p['stride']}-b{p['max_per_bin']}-p3")
    if behaviour == "graded":
        # (the text pool.json records, as before pools had their own package: caches made then still load)
        how = (f"graded skill (pref_torchrl.envs.graded): the scripted expert under {' / '.join(kinds)} "
               f"degradation, each over levels 0..{level:g}")
    elif p["name"] == "cartpole":
        how = "push toward theta + 0.5 theta_dot, random action with probability e/(episodes-1)"
    else:
        how = (f"metaworld.policies expert + N(0, 0.1), random action with probability e/(episodes-1); "
               f"{settings['random_episodes']} random episodes")
    # what a pool.json of an earlier version records (it names no settings entry): checked on those
    legacy = {"env": env, "controller": how, "behaviour": behaviour, "min_return_quantile": quantile,
              **{k: settings[k] for k in ("episodes", "horizon", "segment_length", "stride", "max_per_bin")}}
    if (cache / "pool.json").exists():
        return load_pool(cache, env=env, settings=settings, legacy=legacy), str(cache)
    if behaviour == "graded":
        pool = make_graded_pool(p["name"], env if p["name"] == "metaworld" else None, episodes=p["episodes"],
                                horizon=p["horizon"], segment_length=p["segment_length"], stride=p["stride"],
                                max_level=level, kinds=tuple(kinds), seed=0)
    elif p["name"] == "cartpole":
        pool = make_cartpole_pool(episodes=p["episodes"], horizon=p["horizon"], segment_length=p["segment_length"],
                                  stride=p["stride"], seed=0)
    else:
        pool = make_metaworld_pool(env, episodes=p["episodes"], horizon=p["horizon"],
                                   segment_length=p["segment_length"], stride=p["stride"],
                                   random_episodes=settings["random_episodes"], seed=0)
    pool = finish(pool)
    try:
        save_pool(pool, cache, env=env, settings=settings, episodes=p["episodes"], horizon=p["horizon"],
                  stride=p["stride"], max_per_bin=p["max_per_bin"], controller=how, behaviour=behaviour,
                  min_return_quantile=quantile)
    except FileExistsError:  # a parallel job of the sweep saved it first: the same seed, the same pool
        pass
    return pool, str(cache)
