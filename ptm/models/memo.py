"""Network answers kept by the views that fix them, for every episode of a group of navigation episodes.

An observation's embedding row is a lattice node's cached view at a heading bin, so an agent that stands,
turns back or meets a place another episode has passed sees the very same rows again, and a network
answers them as it did before. A `Memo` keeps those answers by a digest of the rows asked about: the
episodes of one group (one house, sequence, method and length) share their components' memos
(`ptm.experiments.context.HouseContext.for_group`), so the second episode to stand somewhere reads what the
first computed. A memo stops keeping once it holds `MEMO_BYTES` (an SPTM memory's scores are a row per
view asked about); what it holds and hands out then depends only on the order its group asked in.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Hashable
from typing import Generic, TypeVar

import numpy as np

T = TypeVar("T")
MEMO_BYTES = 256 * 2**20  # what one memo keeps at most: an SPTM memory of 500 vertices scored at 65,000 views
_ENTRY_BYTES = 200  # a dict entry with its key, beside its answer's own bytes


def digest(*arrays: np.ndarray) -> bytes:
    """A 16-byte digest of arrays' bytes (their shapes and dtypes as well)."""
    hashed = hashlib.blake2b(digest_size=16)
    for array in arrays:
        hashed.update(f"{array.dtype.str}{array.shape}".encode())
        hashed.update(np.ascontiguousarray(array).data)
    return hashed.digest()


class Memo(Generic[T]):
    """Answers by key, computed once each (until `capacity` bytes are kept)."""

    def __init__(self, capacity: int = MEMO_BYTES) -> None:
        self.capacity = capacity
        self._answers: dict[Hashable, T] = {}
        self._bytes = 0

    def __len__(self) -> int:
        return len(self._answers)

    def get(self, key: Hashable, compute: Callable[[], T]) -> T:
        """The answer kept for `key`, else `compute()`, kept while there is room. `compute` may pause in
        lockstep (`ptm.models.lockstep`): another task that computed the same key meanwhile keeps its answer,
        the first kept."""
        if key in self._answers:
            return self._answers[key]
        answer = compute()
        if key in self._answers:
            return self._answers[key]
        size = _ENTRY_BYTES + (answer.nbytes if isinstance(answer, np.ndarray) else 0)
        if self._bytes + size <= self.capacity:
            self._answers[key] = answer
            self._bytes += size
        return answer
