"""This machine's process pool: workers from a fork server, tethered to the process that started them."""

from __future__ import annotations

import multiprocessing
import os
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from multiprocessing.connection import Connection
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


@contextmanager
def lifeline(context: multiprocessing.context.BaseContext) -> Iterator[Connection]:
    """The reading end of a pipe whose only writing end this process holds while the block runs: a child
    that `tether`s itself to it ends once this process is gone (even by `kill -9`) or has left the block."""
    reader, writer = context.Pipe(duplex=False)
    try:
        yield reader
    finally:
        writer.close()
        reader.close()


def tether(reader: Connection) -> None:
    """In a child process: end it once the parent's end of its `lifeline` closes."""
    threading.Thread(target=_exit_with_parent, args=(reader,), daemon=True).start()


def _exit_with_parent(reader: Connection) -> None:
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


def _start_tethered_worker(
    reader: Connection, initializer: Callable[..., None] | None, initargs: tuple[Any, ...]
) -> None:
    tether(reader)
    if initializer is not None:
        initializer(*initargs)
