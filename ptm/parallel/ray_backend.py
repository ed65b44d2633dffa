"""The Ray backend of `ptm.parallel.fan_out` (`parallel.backend: ray`, `pip install -e '.[ray]'`).

Every call becomes one Ray task running the same per-item function as the local pool, on a worker that
first runs the same setup; results come back by Ray's object store, and the data directory is read and
written in place, so it must lie on a filesystem every node mounts at the same path (docs/cluster.md): a
task runs in the driver's folder. At most `workers`
tasks are in flight, each reserving `threads` CPUs. A task whose worker process or node dies is run
again (`RETRIES`), and since every per-item function writes its outputs atomically and from its inputs
alone, the retried run leaves the same bytes.
"""

from __future__ import annotations

import os
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from typing import Any, TypeVar

from ptm.errors import InputError
from ptm.parallel.workers import CountQueue, drain_updates, start_worker

Result = TypeVar("Result")

RETRIES = 3  # runs of a task after its worker died, before the stage fails
_REMOTE: dict[str, Any] = {}  # the remote function, defined once per driver process
_SET_UP: dict[str, Any] = {}  # in a Ray worker: the setup it last ran


def connect(address: str) -> None:
    """Join the Ray cluster at `address` (`auto`: the one this machine belongs to; HOST:PORT), or start one on
    this machine (`local`); nothing when this process is already connected."""
    try:
        import ray
    except ImportError:
        raise InputError("parallel.backend: ray needs Ray: pip install -e '.[ray]'") from None
    if ray.is_initialized():
        return
    try:
        ray.init(
            address=None if address == "local" else address,
            include_dashboard=False,
            log_to_driver=False,
            configure_logging=False,
        )
    except ConnectionError as exc:
        raise InputError(
            f"parallel.ray_address {address!r}: no Ray cluster answers there ({exc}); start one with "
            "`ray start --head` (docs/cluster.md) or use --ray-address local"
        ) from None


def on_this_node() -> dict[str, Any]:
    """Actor options that keep a fan-out's small actors (its progress queue, a study's lock) on the driver's
    node: a worker node lost mid-stage takes its tasks, which Ray runs again, but not these."""
    import ray
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    node = ray.get_runtime_context().get_node_id()
    return {"num_cpus": 0, "scheduling_strategy": NodeAffinitySchedulingStrategy(node, soft=False)}


def _run_call(
    function: Callable[..., Result],
    call: tuple[object, ...],
    fan: str,
    cwd: str,
    worker: tuple[CountQueue | None, int, Callable[[], None] | None],
) -> Result:
    """In a Ray worker: in the driver's folder (relative paths mean the same there), set up as a pool worker
    is (`start_worker(*worker)`, once per fan-out `fan`), then `function(*call)`."""
    os.chdir(cwd)
    if _SET_UP.get("fan") != fan:
        start_worker(*worker)
        _SET_UP["fan"] = fan
    return function(*call)


def _task(threads: int) -> Any:
    """The remote `_run_call`, reserving `threads` CPUs (at least one)."""
    import ray

    if "run" not in _REMOTE:
        _REMOTE["run"] = ray.remote(max_retries=RETRIES)(_run_call)
    return _REMOTE["run"].options(num_cpus=max(1, threads))


def ray_fan_out(
    function: Callable[..., Result],
    calls: Sequence[tuple[object, ...]],
    workers: int,
    threads: int,
    advance: Callable[[int], None],
    address: str,
    setup: Callable[[], None] | None = None,
) -> Iterator[tuple[int, Result]]:
    """`(i, function(*calls[i]))` as each task finishes, at most `workers` in flight."""
    connect(address)
    import ray
    from ray.util.queue import Queue

    task = _task(threads)
    updates = Queue(actor_options=on_this_node())
    fan, worker = uuid.uuid4().hex, ray.put((updates, threads, setup))
    pending: dict[Any, int] = {}
    submitted = 0
    try:
        while submitted < len(calls) or pending:
            while submitted < len(calls) and len(pending) < max(1, workers):
                pending[task.remote(function, calls[submitted], fan, os.getcwd(), worker)] = submitted
                submitted += 1
            done, _ = ray.wait(list(pending), num_returns=1, timeout=0.2)
            drain_updates(updates, advance, wait_s=0.0)
            for ref in done:
                yield pending.pop(ref), ray.get(ref)
        drain_updates(updates, advance, wait_s=0.0)
    finally:
        for ref in pending:
            ray.cancel(ref)
        updates.shutdown()


class RayLock:
    """A lock every Ray worker of a study shares (`acquire(timeout)`, `release()`, as `multiprocessing.Lock`):
    one small actor holding a flag."""

    def __init__(self) -> None:
        import ray

        self._actor: Any = ray.remote(_Flag).options(**on_this_node()).remote()

    def acquire(self, timeout: float) -> bool:
        """Take the lock, waiting up to `timeout` seconds; whether it was taken."""
        import ray

        deadline = time.monotonic() + timeout
        while not ray.get(self._actor.take.remote()):
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.05)
        return True

    def release(self) -> None:
        """Give the lock back."""
        import ray

        ray.get(self._actor.give.remote())


class _Flag:
    """The lock actor's state."""

    def __init__(self) -> None:
        self.held = False

    def take(self) -> bool:
        if self.held:
            return False
        self.held = True
        return True

    def give(self) -> None:
        self.held = False


def ray_workers(
    function: Callable[..., None],
    calls: Sequence[tuple[object, ...]],
    address: str,
    threads: int,
    tick: Callable[[], None],
) -> None:
    """`function(*call)` for every call, each a long-running Ray task reserving `threads` CPUs (its math
    libraries capped at as many), `tick` called every two seconds until all have returned; a failure raises."""
    connect(address)
    import ray

    task = _task(threads)
    fan, worker = uuid.uuid4().hex, ray.put((None, threads, None))
    pending = [task.remote(function, call, fan, os.getcwd(), worker) for call in calls]
    try:
        while pending:
            done, pending = ray.wait(pending, num_returns=1, timeout=2.0)
            for ref in done:
                ray.get(ref)
            tick()
    finally:
        for ref in pending:
            ray.cancel(ref)
