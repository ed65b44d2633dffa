"""Worker processes for the stages that split their work (rendering chunks, evaluating houses)."""

from __future__ import annotations

import multiprocessing
import os
import queue
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from typing import Any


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


@contextmanager
def lifeline(context: multiprocessing.context.BaseContext) -> Iterator[Any]:
    """The reading end of a pipe whose only writing end this process holds while the block runs: a child
    that `tether`s itself to it ends once this process is gone (even by `kill -9`) or has left the block."""
    reader, writer = context.Pipe(duplex=False)
    try:
        yield reader
    finally:
        writer.close()
        reader.close()


def tether(reader: Any) -> None:
    """In a child process: end it once the parent's end of its `lifeline` closes."""
    threading.Thread(target=_exit_with_parent, args=(reader,), daemon=True).start()


def _exit_with_parent(reader: Any) -> None:
    try:
        reader.recv()
    except (EOFError, OSError):
        pass
    os._exit(1)


@contextmanager
def process_pool(
    workers: int, preload: list[str], initializer: Callable[..., None] | None = None, initargs: tuple[Any, ...] = ()
) -> Iterator[ProcessPoolExecutor]:
    """A `ProcessPoolExecutor` of `workers` processes from `pool_context(preload)`, each set up by
    `initializer(*initargs)` and tethered to this process (no worker outlives it)."""
    context = pool_context(preload)
    with (
        lifeline(context) as reader,
        ProcessPoolExecutor(
            workers, mp_context=context, initializer=_start_tethered_worker, initargs=(reader, initializer, initargs)
        ) as pool,
    ):
        yield pool


def _start_tethered_worker(reader: Any, initializer: Callable[..., None] | None, initargs: tuple[Any, ...]) -> None:
    tether(reader)
    if initializer is not None:
        initializer(*initargs)


def pool_results(
    function: Callable[..., Any],
    calls: list[tuple[Any, ...]],
    workers: int,
    preload: list[str],
    threads: int,
    advance: Callable[[int], None],
) -> list[Any]:
    """`function(*call)` for every call, in call order, over `workers` processes of `process_pool`.

    Each worker runs its math libraries on `threads` threads; the counts it puts on `worker_updates()`
    go to `advance` while this process waits. The first call that fails stops the wait and raises.
    """
    updates = pool_context(preload).Queue()
    with process_pool(min(workers, len(calls)), preload, _start_pool_worker, (updates, threads)) as pool:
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
