"""What every fan-out worker does, on either backend: its threads, and the counts it reports to the bar."""

from __future__ import annotations

import os
import queue
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Protocol

from ptm.allocator import keep_freed_memory
from ptm.profiling import profile_process, record_unwaited_cpu

STEP_THREADS = 1  # torch threads for networks that act a step at a time (rollouts, evaluation episodes): more only
# contend on batches this small, and one thread's sums round alike in every process (rows do not depend on workers)


def cpu_workers() -> int:
    """One worker per core of this machine."""
    return os.cpu_count() or 1


def threads_per_worker(workers: int) -> int:
    """This machine's cores shared among `workers` processes (at least one each)."""
    return max(1, cpu_workers() // max(1, workers))


def limit_threads(threads: int) -> None:
    """Cap this process's math libraries (BLAS, OpenMP, torch) at `threads` threads, so workers do not oversubscribe."""
    import torch
    from threadpoolctl import threadpool_limits

    threadpool_limits(threads)
    torch.set_num_threads(threads)


@contextmanager
def torch_threads(threads: int) -> Iterator[None]:
    """Run torch's operators on `threads` threads inside the block (its own count again after it)."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        yield
    finally:
        torch.set_num_threads(before)


class CountQueue(Protocol):
    """A queue of finished-unit counts that workers put on and the waiting process drains: a multiprocessing
    queue on this machine's pool, a Ray queue on a cluster."""

    def put(self, item: int) -> None:
        """Add a count."""

    def get(self, block: bool = True, timeout: float | None = None) -> int:
        """The next count, waiting up to `timeout` (queue.Empty when none comes)."""

    def get_nowait(self) -> int:
        """The next count if one is there (queue.Empty when none is)."""


_POOL_WORKER: dict[str, CountQueue | None] = {}


def start_worker(updates: CountQueue | None, threads: int, setup: Callable[[], None] | None) -> None:
    """Set up a `fan_out` worker of either backend: its math libraries' threads (left alone for 0), its updates
    queue, then `setup()`."""
    keep_freed_memory()
    profile_process()
    record_unwaited_cpu()
    if threads > 0:
        limit_threads(threads)
    _POOL_WORKER["updates"] = updates
    if setup is not None:
        setup()


def worker_updates() -> CountQueue:
    """In a `fan_out` worker, the queue its finished-unit counts go on."""
    updates = _POOL_WORKER.get("updates")
    if updates is None:
        raise RuntimeError("worker_updates: this process is not a fan_out worker (it has no updates queue)")
    return updates


def drain_updates(updates: CountQueue, advance: Callable[[int], None], wait_s: float) -> None:
    """Pass every count the workers have put on `updates` to `advance`, waiting up to `wait_s` for the first."""
    try:
        advance(updates.get(timeout=wait_s) if wait_s else updates.get_nowait())
        while True:
            advance(updates.get_nowait())
    except queue.Empty:
        pass
