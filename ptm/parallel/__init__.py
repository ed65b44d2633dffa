"""Workers for the stages that split their work (rendering chunks, evaluating houses): this machine's
process pool (`ptm.parallel.pool`), or a Ray cluster's tasks (`ptm.parallel.ray_backend`), chosen by
`parallel.backend`, with the same results either way."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from typing import TYPE_CHECKING, TypeVar

from ptm.parallel.pool import lifeline, pool_context, process_pool, tether
from ptm.parallel.workers import (
    STEP_THREADS,
    CountQueue,
    cpu_workers,
    drain_updates,
    limit_threads,
    start_worker,
    threads_per_worker,
    torch_threads,
    worker_updates,
)

if TYPE_CHECKING:
    from ptm.config import ParallelParams

Result = TypeVar("Result")

__all__ = [
    "STEP_THREADS",
    "CountQueue",
    "cpu_workers",
    "fan_out",
    "lifeline",
    "limit_threads",
    "pool_results",
    "process_pool",
    "tether",
    "threads_per_worker",
    "torch_threads",
    "worker_updates",
]


def fan_out(
    function: Callable[..., Result],
    calls: Sequence[tuple[object, ...]],
    workers: int,
    preload: list[str],
    threads: int,
    advance: Callable[[int], None] | None = None,
    backend: ParallelParams | None = None,
    setup: Callable[[], None] | None = None,
) -> Iterator[tuple[int, Result]]:
    """`(i, function(*calls[i]))` for every call, as each finishes, over `workers` workers of the `backend`
    (this machine's `process_pool`, or Ray tasks: `ptm.parallel.ray_backend`).

    Each worker first runs `setup()` (a module-level function, or a `functools.partial` of one) and caps its math libraries at `threads` threads; the counts
    it puts on `worker_updates()` go to `advance` while this process waits. The first call that fails
    stops the wait and raises.
    """
    advance = advance or (lambda count: None)
    if backend is not None and backend.backend == "ray":
        from ptm.parallel.ray_backend import ray_fan_out

        yield from ray_fan_out(function, calls, workers, threads, advance, backend.ray_address, setup)
        return
    updates = pool_context(preload).Queue()
    initargs = (updates, threads, setup)
    with process_pool(min(workers, len(calls)), preload, start_worker, initargs) as pool:
        futures = {pool.submit(function, *call): index for index, call in enumerate(calls)}
        while futures:
            drain_updates(updates, advance, wait_s=0.2)
            for future in [future for future in futures if future.done()]:
                drain_updates(updates, advance, wait_s=0.0)
                yield futures.pop(future), future.result()
    drain_updates(updates, advance, wait_s=0.0)


def pool_results(
    function: Callable[..., Result],
    calls: Sequence[tuple[object, ...]],
    workers: int,
    preload: list[str],
    threads: int,
    advance: Callable[[int], None],
    backend: ParallelParams | None = None,
) -> list[Result]:
    """`function(*call)` for every call, in call order (`fan_out`'s results, gathered)."""
    results = dict(fan_out(function, calls, workers, preload, threads, advance, backend))
    return [results[index] for index in range(len(calls))]
