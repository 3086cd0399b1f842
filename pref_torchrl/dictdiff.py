"""Nested settings as dotted keys, and what differs between two of them (standard library only).

It sits at the bottom of the package's imports: the config checks and the preference log (which
refuses to replay answers given under other settings) both name the differing keys with it.
"""
from __future__ import annotations

from collections.abc import Mapping
from typing import Any

__all__ = ["differences", "dotted_parent", "flatten"]

_UNSET = "(unset)"


def flatten(config: Mapping, prefix: str = "") -> dict[str, Any]:
    """``{"teacher": {"preset": "oracle"}}`` as ``{"teacher.preset": "oracle"}`` (lists stay values).

    Examples:
        >>> from pref_torchrl.dictdiff import flatten
        >>> flatten({"seed": 0, "teacher": {"preset": "oracle", "ties": "equal"}})
        {'seed': 0, 'teacher.preset': 'oracle', 'teacher.ties': 'equal'}
    """
    out: dict[str, Any] = {}
    for key, value in config.items():
        if isinstance(value, Mapping) and value:
            out.update(flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def dotted_parent(tree: dict, key: str) -> tuple[dict | None, str]:
    """``(the dict holding key's last part, that part)`` of a dotted ``key`` in nested dicts;
    ``(None, part)`` when a group on the way is missing.

    Examples:
        >>> from pref_torchrl.dictdiff import dotted_parent
        >>> dotted_parent({"teacher": {"port": 1}}, "teacher.port")
        ({'port': 1}, 'port')
    """
    *parents, leaf = key.split(".")
    node = tree
    for name in parents:
        node = node.get(name) if isinstance(node, dict) else None
    return (node if isinstance(node, dict) else None), leaf


def differences(old: Mapping | None, new: Mapping | None) -> list[str]:
    """The dotted keys whose values differ, one ``"key: old -> new"`` each, sorted.

    Examples:
        >>> from pref_torchrl.dictdiff import differences
        >>> differences({"seed": 0, "teacher": {"preset": "oracle"}},
        ...             {"seed": 0, "teacher": {"preset": "mistake", "eps_mistake": 1.0}})
        ['teacher.eps_mistake: (unset) -> 1.0', "teacher.preset: 'oracle' -> 'mistake'"]
    """
    a, b = flatten(old or {}), flatten(new or {})
    return [f"{k}: {_show(a, k)} -> {_show(b, k)}" for k in sorted(set(a) | set(b))
            if a.get(k, _UNSET) != b.get(k, _UNSET)]


def _show(flat: dict, key: str) -> str:
    return _UNSET if key not in flat else repr(flat[key])
