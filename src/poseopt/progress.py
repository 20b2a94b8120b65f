"""Progress bars for long loops (tqdm on a terminal, silent otherwise)."""
from __future__ import annotations

from collections.abc import Iterable
from typing import TypeVar

from tqdm.auto import tqdm

T = TypeVar("T")


def progress(items: Iterable[T], desc: str, unit: str = "it", **kwargs: object) -> Iterable[T]:
    """Wrap ``items`` in a progress bar on stderr; disabled when stderr is not a terminal."""
    return tqdm(items, desc=desc, unit=unit, disable=None, leave=False, mininterval=0.5, **kwargs)
