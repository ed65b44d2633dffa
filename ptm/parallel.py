"""Worker processes for the stages that split their work (rendering chunks, evaluating houses)."""

from __future__ import annotations

import multiprocessing
import os
import queue
from concurrent.futures import ProcessPoolExecutor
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


def pool_results(function: Callable[..., Any], calls: list[tuple[Any, ...]], workers: int, preload: list[str],
                 threads: int, advance: Callable[[int], None]) -> list[Any]:
    """`function(*call)` for every call, in call order, over `workers` processes of `pool_context(preload)`.

    Each worker runs its math libraries on `threads` threads; the counts it puts on `worker_updates()`
    go to `advance` while this process waits. The first call that fails stops the wait and raises.
    """
    context = pool_context(preload)
    updates = context.Queue()
    with ProcessPoolExecutor(min(workers, len(calls)), mp_context=context, initializer=_start_pool_worker,
                             initargs=(updates, threads)) as pool:
        futures = [pool.submit(function, *call) for call in calls]
        while not all(future.done() for future in futures):
            _drain_updates(updates, advance, wait_s=0.2)
            if any(future.done() and future.exception() is not None for future in futures):
                break
        results = [future.result() for future in futures]
    _drain_updates(updates, advance, wait_s=0.0)
    return results


_POOL_WORKER: dict[str, Any] = {}


def _start_pool_worker(updates: Any, threads: int) -> None:
    limit_threads(threads)
    _POOL_WORKER["updates"] = updates


def worker_updates() -> Any:
    """In a `pool_results` worker, the queue its finished-unit counts go on."""
    return _POOL_WORKER["updates"]


def _drain_updates(updates: Any, advance: Callable[[int], None], wait_s: float) -> None:
    """Pass every count the workers have put on `updates` to `advance`, waiting up to `wait_s` for the first."""
    try:
        advance(updates.get(timeout=wait_s) if wait_s else updates.get_nowait())
        while True:
            advance(updates.get_nowait())
    except queue.Empty:
        pass
