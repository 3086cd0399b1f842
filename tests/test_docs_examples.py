"""Every public module's ``Examples:`` blocks run and give what they say."""
from __future__ import annotations

import doctest
import importlib
import pkgutil
from pathlib import Path

import pytest

import pref_torchrl

MODULES = sorted(m.name for m in pkgutil.walk_packages(pref_torchrl.__path__, "pref_torchrl."))
#: launch/'s experiment modules (importable by name: pyproject's pytest pythonpath), their examples too: the scripts
#: with a __main__ guard and the scales' data; make_pendulum_pool.py is a plain script that runs when imported
LAUNCH = sorted(p.stem for p in (Path(__file__).resolve().parents[1] / "launch").glob("*.py")
                if 'if __name__ == "__main__":' in p.read_text() or p.stem == "scales")


@pytest.mark.parametrize("name", MODULES + LAUNCH)
def test_examples_run(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0


def test_every_public_class_has_examples():
    missing = []
    for name in MODULES:
        module = importlib.import_module(name)
        for attr in getattr(module, "__all__", []):
            obj = getattr(module, attr)
            if isinstance(obj, type) and obj.__module__ == name and not attr.isupper():
                doc = obj.__doc__ or ""
                if "Examples:" not in doc and not issubclass(obj, (Exception,)) and not _is_plain_record(obj):
                    missing.append(f"{name}.{attr}")
    assert not missing, f"public classes without an Examples: block: {missing}"


def _is_plain_record(cls) -> bool:
    """Dataclasses, enums and protocols are records, not components: no example needed."""
    import dataclasses
    import enum
    from typing import Protocol

    return dataclasses.is_dataclass(cls) or issubclass(cls, enum.Enum) or Protocol in cls.__mro__
