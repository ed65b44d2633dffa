"""Opt-in records of a verb's processes, for `ptm bench pipeline`: with PTM_PROFILE_DIR set, each process
writes its cProfile statistics to `<dir>/<pid>.prof` as it exits; with PTM_CPU_DIR set, each worker that
no parent waits for (a fork server's child: its CPU time reaches no one's RUSAGE_CHILDREN) writes its user
and system seconds to `<dir>/<pid>.cpu`, which every verb adds to its stage's CPU seconds (`unwaited_cpu`)."""

from __future__ import annotations

import cProfile
import multiprocessing.util
import os
import resource
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

PROFILE_ENV = "PTM_PROFILE_DIR"
CPU_ENV = "PTM_CPU_DIR"
_PROFILERS: dict[int, cProfile.Profile] = {}  # by process id: a forked child starts its own


def _at_exit(callback: Callable[[], None]) -> None:
    """Run `callback` as this process exits: a pool worker's exit, or the verb's via atexit."""
    multiprocessing.util.Finalize(None, callback, exitpriority=100)


def profile_process() -> None:
    """Profile this process until it exits when PTM_PROFILE_DIR names a folder; once per process."""
    folder = os.environ.get(PROFILE_ENV)
    if not folder or os.getpid() in _PROFILERS:
        return
    profiler = _PROFILERS[os.getpid()] = cProfile.Profile()
    target_pid = os.getpid()
    target = Path(folder) / f"{target_pid}.prof"

    def dump() -> None:
        if os.getpid() != target_pid:  # a forked child's copy of its parent's finaliser
            return
        profiler.disable()
        target.parent.mkdir(parents=True, exist_ok=True)
        profiler.dump_stats(target)

    _at_exit(dump)
    profiler.enable()


def record_unwaited_cpu() -> None:
    """In a worker whose parent is not the process that asked for it (a fork server's child), write its CPU
    seconds to PTM_CPU_DIR as it exits; workers their requester waits for are counted there already."""
    folder = os.environ.get(CPU_ENV)
    requester = multiprocessing.parent_process()
    if not folder or (requester is not None and requester.pid == os.getppid()):
        return
    target_pid = os.getpid()

    def write() -> None:
        if os.getpid() != target_pid:
            return
        usage = resource.getrusage(resource.RUSAGE_SELF)
        Path(folder).mkdir(parents=True, exist_ok=True)
        (Path(folder) / f"{target_pid}.cpu").write_text(f"{usage.ru_utime + usage.ru_stime:.6f}\n")

    _at_exit(write)


def recorded_cpu_s(folder: Path) -> float:
    """The CPU seconds the unwaited workers recorded in `folder`."""
    return sum(float(path.read_text()) for path in Path(folder).glob("*.cpu"))


@contextmanager
def unwaited_cpu() -> Iterator[Callable[[], float]]:
    """Inside the block, the workers this process starts record their CPU seconds in a folder of the block's
    own: yields a function giving their sum so far. At the end that sum goes on, as this process's record,
    to the PTM_CPU_DIR it was started with (a bench's, or an outer verb's), which is restored."""
    outer = os.environ.get(CPU_ENV)
    with tempfile.TemporaryDirectory(prefix="ptm-cpu-") as own:
        os.environ[CPU_ENV] = own
        try:
            yield lambda: recorded_cpu_s(Path(own))
        finally:
            if outer:
                os.environ[CPU_ENV] = outer
                Path(outer).mkdir(parents=True, exist_ok=True)
                (Path(outer) / f"{os.getpid()}.cpu").write_text(f"{recorded_cpu_s(Path(own)):.6f}\n")
            else:
                del os.environ[CPU_ENV]
