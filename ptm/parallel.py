"""Worker processes for the stages that split their work (rendering chunks, evaluating houses)."""

from __future__ import annotations

import multiprocessing
import os
import queue
from contextlib import contextmanager
from typing import Any, Callable, Iterator


def pool_context(preload: list[str]) -> multiprocessing.context.BaseContext:
    """Worker processes from a fork server that has imported `preload`.

    A plain fork would copy the parent's thread pools (OpenCV's, torch's) mid-use and can deadlock; the
    server forks from a clean, pre-imported process (spawn where there is no fork server).
    """
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(preload)
    return context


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


def drain_updates(updates: Any, advance: Callable[[int], None], wait_s: float) -> None:
    """Pass every count the workers have put on `updates` to `advance`, waiting up to `wait_s` for the first."""
    try:
        advance(updates.get(timeout=wait_s) if wait_s else updates.get_nowait())
        while True:
            advance(updates.get_nowait())
    except queue.Empty:
        pass
