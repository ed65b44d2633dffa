"""Each verb's wall and CPU seconds, written beside its metrics (`metrics/timings/<stage>.json`) for `ptm plan`.

CPU seconds are this process's and its finished children's (the local pool's workers, torch's threads);
work done on a Ray cluster's nodes is not counted there, so plans are measured on the local backend.
"""

from __future__ import annotations

import os
import resource
from dataclasses import asdict, dataclass
from pathlib import Path

from ptm.io import ArtifactError, read_json, write_json_atomic

TIMINGS = "timings"


@dataclass(frozen=True)
class Timing:
    """One stage's measured run."""

    stage: str
    profile: str
    wall_s: float
    cpu_s: float
    cpus: int  # the machine's cores


def cpu_seconds() -> float:
    """User and system seconds of this process and its reaped children so far."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def machine_cpus() -> int:
    """The cores this process may run on."""
    return len(os.sched_getaffinity(0))


def write_timing(metrics_dir: Path, timing: Timing) -> None:
    """Write `timing` to `<metrics>/timings/<stage>.json` (atomically)."""
    write_json_atomic(Path(metrics_dir) / TIMINGS / f"{timing.stage}.json", asdict(timing))


def read_timings(metrics_dir: Path) -> dict[str, Timing]:
    """Every stage's timing under `<metrics>/timings`, by stage; a one-line error naming a malformed file."""
    folder = Path(metrics_dir) / TIMINGS
    files = sorted(folder.glob("*.json"))
    if not files:
        raise ArtifactError(f"{folder}: no stage timings (run the pipeline, `dvc repro`, on the measured profile)")
    timings = {}
    for path in files:
        stored = read_json(path, "stage timing")
        try:
            timing = Timing(
                str(stored["stage"]),
                str(stored["profile"]),
                float(stored["wall_s"]),
                float(stored["cpu_s"]),
                int(stored["cpus"]),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise ArtifactError(f"{path}: expected stage, profile, wall_s, cpu_s, cpus ({exc!r})") from None
        timings[timing.stage] = timing
    return timings
