"""Progress bars for long loops (tqdm on a terminal, silent otherwise).

``POSEOPT_PROGRESS=1`` shows them also when stderr is not a terminal (a log file, a pipe);
``POSEOPT_PROGRESS=0`` hides them.  ``POSEOPT_PROGRESS_LINE=k`` puts the bars on the k-th line
below the cursor (set by ``compare`` for the methods it runs side by side, one line each).
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from typing import TypeVar

from tqdm.auto import tqdm

T = TypeVar("T")


def progress(items: Iterable[T], desc: str, unit: str = "it", **kwargs: object) -> Iterable[T]:
    """Wrap ``items`` in a progress bar on stderr; by default only when stderr is a terminal."""
    disable = {"1": False, "0": True}.get(os.environ.get("POSEOPT_PROGRESS", ""), None)
    line = os.environ.get("POSEOPT_PROGRESS_LINE", "")
    if line.isdigit():
        kwargs.setdefault("position", int(line))
    return tqdm(items, desc=desc, unit=unit, disable=disable, leave=False, mininterval=0.5, **kwargs)
