"""Opt-in profiles of a verb and of every worker it starts: with PTM_PROFILE_DIR set, each process writes its
cProfile statistics to `<dir>/<pid>.prof` as it exits (`ptm bench pipeline --top` sets it, one folder a stage)."""

from __future__ import annotations

import cProfile
import os
from multiprocessing import util
from pathlib import Path

PROFILE_ENV = "PTM_PROFILE_DIR"
_PROFILERS: dict[int, cProfile.Profile] = {}  # by process id: a forked child starts its own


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

    util.Finalize(None, dump, exitpriority=100)  # runs at a pool worker's exit and, via atexit, at the verb's
    profiler.enable()
