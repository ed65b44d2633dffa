"""glibc's allocator told to keep the memory a process frees, so that large tensors reuse it.

By default glibc serves every block over its mmap threshold (at most 32 MB) with a fresh `mmap` and hands it
back with `munmap` when freed, so each batch of views (tiny's encoder: 1,280 views of 64 x 64 pixels in float,
63 MB) is new memory the kernel must fault in and zero page by page: half of the embeddings stage's time was
system time. With mmap off and the heap's trim threshold high, a freed batch stays in the heap and the next
one reuses it. Only where memory comes from changes, never a value: every byte the pipeline writes is the
same. The cost is a process's resident size, which stays at its peak instead of falling between batches.

PTM_MALLOC=system leaves glibc's defaults; other C libraries (musl, macOS) are left as they are.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os

MALLOC_ENV = "PTM_MALLOC"
M_TRIM_THRESHOLD = -1  # glibc's malloc.h: free heap top kept up to this many bytes
M_MMAP_MAX = -4  # glibc's malloc.h: most blocks served by mmap at once (0: none)
KEPT_FREE_BYTES = 2**31 - 1  # mallopt takes an int: about 2 GB of freed heap kept before trimming


def _glibc() -> ctypes.CDLL | None:
    """This process's C library when it is glibc (the one with `mallopt` and `gnu_get_libc_version`)."""
    name = ctypes.util.find_library("c")
    if name is None:
        return None
    try:
        libc = ctypes.CDLL(name)
    except OSError:
        return None
    return libc if hasattr(libc, "gnu_get_libc_version") and hasattr(libc, "mallopt") else None


def keep_freed_memory() -> bool:
    """Serve large blocks from the heap and keep freed ones (glibc only, unless PTM_MALLOC=system); True when set."""
    if os.environ.get(MALLOC_ENV, "keep") == "system":
        return False
    libc = _glibc()
    if libc is None:
        return False
    return bool(libc.mallopt(M_MMAP_MAX, 0)) and bool(libc.mallopt(M_TRIM_THRESHOLD, KEPT_FREE_BYTES))
