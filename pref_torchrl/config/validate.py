"""The small checks every settings group uses: each names the setting, its value and what is allowed.

    >>> from pref_torchrl.config.validate import require
    >>> require(0 < 2.5 <= 1, "method.epsilon", 2.5, "must be in [0, 1]")
    Traceback (most recent call last):
    ...
    ValueError: method.epsilon=2.5 is not allowed: must be in [0, 1]

Standard library only: the schema, the method and teacher checks all sit on top of this module.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

__all__ = ["check_finite_settings", "check_known", "is_bool", "number", "int_at_least", "require", "widths"]


def require(cond: bool, key: str, value: Any, allowed: str) -> None:
    """Raises ``ValueError("<key>=<value> is not allowed: <allowed>")`` unless ``cond``."""
    if not cond:
        raise ValueError(f"{key}={value!r} is not allowed: {allowed}")


def number(group: Mapping, key: str, where: str, kind: type = float) -> float | int:
    """``group[key]`` as a number, or an error naming ``where.key`` (a string, a bool or a list is not one)."""
    value = group.get(key)
    ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    if kind is int:
        ok = ok and float(value) == int(value)
    require(ok, f"{where}{key}", value, "must be an integer" if kind is int else "must be a number")
    return kind(value)


def int_at_least(group: Mapping, key: str, where: str, low: int, why: str = "") -> int:
    """``group[key]`` as an int ``>= low``, or an error naming ``where.key``."""
    value = number(group, key, where, int)
    require(value >= low, f"{where}{key}", group[key], f"must be >= {low}{why}")
    return value


def is_bool(group: Mapping, key: str, where: str) -> bool:
    """``group[key]`` if it is a real boolean (``resume=no`` is the string 'no' to Hydra, not false)."""
    require(isinstance(group.get(key), bool), f"{where}{key}", group.get(key), "must be true or false")
    return group[key]


def widths(value: Any) -> bool:
    """Whether ``value`` is a non-empty list of hidden-layer widths >= 1."""
    return isinstance(value, (list, tuple)) and len(value) >= 1 and all(
        isinstance(c, int) and not isinstance(c, bool) and c >= 1 for c in value)


def check_known(given: Mapping, allowed: list[str], where: str) -> None:
    """Refuses keys of ``given`` that are not in ``allowed``, naming them and the allowed ones."""
    unknown = set(given) - set(allowed)
    if unknown:
        raise ValueError(f"unknown setting(s) {sorted(f'{where}{k}' for k in unknown)}; "
                         f"allowed: {sorted(f'{where}{k}' for k in allowed)}")


def check_finite_settings(values: Any, where: str = "") -> None:
    """Refuses a NaN or infinite number anywhere in ``values`` (settings, their groups and lists), naming its key.

    No setting means anything at NaN or infinity, and a range check written ``x > 0`` or ``x >= 0``
    lets infinity through (``reward_model.weight_decay=inf``, a label weight of inf): such a run
    started and failed mid-run. So every number of every group is checked here, once, whatever its
    own range.

    Examples:
        >>> from pref_torchrl.config.validate import check_finite_settings
        >>> check_finite_settings({"method": {"label_weights": {"transitive": float("inf")}}})
        Traceback (most recent call last):
        ...
        ValueError: method.label_weights.transitive=inf is not allowed: must be a finite number
    """
    if isinstance(values, float):
        require(math.isfinite(values), where, values, "must be a finite number")
    elif isinstance(values, Mapping):
        for key, value in values.items():
            check_finite_settings(value, f"{where}.{key}" if where else str(key))
    elif isinstance(values, (list, tuple)):
        for i, value in enumerate(values):
            check_finite_settings(value, f"{where}[{i}]")
