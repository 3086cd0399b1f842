"""Environments and segment pools."""
from __future__ import annotations

from .pools import stratified_split, true_returns
from .toy import make_navigation_pool, make_pair_dataset

__all__ = ["make_navigation_pool", "make_pair_dataset", "stratified_split", "true_returns"]
