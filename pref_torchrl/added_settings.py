"""Settings added after runs were recorded, and the value those runs ran with.

A run records its settings (summary.json, checkpoints, the preference log's settings file) and
is compared by them: resume, ``skip_done`` and the results tables refuse to mix runs whose
settings differ. A setting added later is missing from every earlier record, though those runs
did run with one value of it; :func:`with_added_settings` fills that value in, so an earlier run
compares equal to a new one at that value and different at any other. A bottom-layer module (it
imports only `pref_torchrl.dictdiff`): both the configs and the teachers' preference log read it.
"""
from __future__ import annotations

import copy
from collections.abc import Mapping

from .dictdiff import dotted_parent

__all__ = ["ADDED_SETTINGS", "with_added_settings"]

#: dotted key -> the value every run that does not record it ran with
ADDED_SETTINGS = {
    "reward_model.weight_decay": 0.0,  # EnsembleTrainer's Adam had weight_decay=0 before
    "eval.episodes": 1,  # one rollout decided an evaluation before
    "eval.heldout_episodes": 12,  # the held-out set came from 12 episodes before it was a setting
    "feedback.recent_episodes": None,  # QPA's option: candidates came from the whole buffer before
    "agent.recent_share": 0.0,  # QPA's option: uniform SAC batches before
    "agent.compile": False,  # the SAC loss ran eagerly before
}


def with_added_settings(config: Mapping | None) -> dict:
    """A copy of ``config`` with each :data:`ADDED_SETTINGS` key it lacks, in a group it has.

    Examples:
        >>> from pref_torchrl.added_settings import with_added_settings
        >>> with_added_settings({"reward_model": {"lr": 0.001}})
        {'reward_model': {'lr': 0.001, 'weight_decay': 0.0}}
        >>> with_added_settings({"budget": 10})   # no reward_model group: nothing to fill
        {'budget': 10}
    """
    out = copy.deepcopy(dict(config or {}))
    for key, value in ADDED_SETTINGS.items():
        node, leaf = dotted_parent(out, key)
        if node is not None:
            node.setdefault(leaf, value)
    _heldout_as_made(out)
    return out


def _heldout_as_made(config: dict) -> None:
    """Writes ``eval.heldout_segments`` as the size of the held-out set it gives, where the episodes cap it.

    The held-out set is cut from ``eval.heldout_episodes`` episodes of up to the episode length, in windows
    of ``feedback.segment_length`` steps, and a subset is drawn only when they give more than
    ``eval.heldout_segments``: every count at or above ``episodes x (episode length // segment length)``,
    and ``None`` (all of them, the default), gives the same set. Runs recorded with the earlier default
    (200, where 12 CartPole episodes give 48) then compare equal to runs of today's.
    """
    ev, env, feedback = (config.get(k) for k in ("eval", "env", "feedback"))
    if not (isinstance(ev, dict) and isinstance(env, dict) and isinstance(feedback, dict)):
        return
    asked, episodes, length = ev.get("heldout_segments"), ev.get("heldout_episodes"), feedback.get("segment_length")

    def count(v) -> bool:
        return isinstance(v, int) and not isinstance(v, bool) and v >= 1

    if not (count(episodes) and count(length) and (asked is None or count(asked))):
        return  # a bad value is the schema's to refuse
    # TrainConfig.episode_length's rule (this module may not import the configs)
    horizon = env.get("horizon") or env.get("max_episode_steps") or 500
    if isinstance(horizon, int) and horizon >= length:
        cap = episodes * (horizon // length)
        ev["heldout_segments"] = cap if asked is None else min(asked, cap)
