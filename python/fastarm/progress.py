"""Progress bars for long runs (tqdm on stderr, shown only on a terminal)."""

from __future__ import annotations

from collections.abc import Iterable
from typing import TypeVar

from tqdm import tqdm

T = TypeVar("T")

__all__ = ["progress"]


def progress(items: Iterable[T], description: str, total: int | None = None) -> Iterable[T]:
    """Iterate over ``items`` with a progress bar when stderr is a terminal."""
    return tqdm(items, desc=description, total=total, disable=None, leave=False, unit="run")
