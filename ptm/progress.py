"""Progress bars for long work: on by default, off with PTM_NO_PROGRESS=1 (CI) or a verb's --quiet."""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from tqdm import tqdm

QUIET_ENV = "PTM_NO_PROGRESS"
SLOT_ENV = "PTM_BAR_SLOT"  # set in each of the processes that work side by side, so their bars keep apart


def quiet() -> bool:
    """Whether progress bars are off for this process."""
    return os.environ.get(QUIET_ENV) == "1"


@contextmanager
def quiet_if(silent: bool) -> Iterator[None]:
    """Progress bars off inside the block when `silent` (a verb's --quiet), also for processes it starts."""
    saved = os.environ.get(QUIET_ENV)
    if silent:
        os.environ[QUIET_ENV] = "1"
    try:
        yield
    finally:
        if saved is None:
            os.environ.pop(QUIET_ENV, None)
        else:
            os.environ[QUIET_ENV] = saved


def bar_slot() -> int:
    """Which pair of terminal lines this process's bars take: 0, unless it runs beside others (`PTM_BAR_SLOT`)."""
    return int(os.environ.get(SLOT_ENV, "0"))


def bar(*args: Any, progress: bool = True, **kwargs: Any) -> tqdm:
    """A tqdm bar, silent when `progress` is False or bars are off, on this process's `bar_slot` lines."""
    return tqdm(*args, disable=not progress or quiet(), position=2 * bar_slot() or None, **kwargs)
