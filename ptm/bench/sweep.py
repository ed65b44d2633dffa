"""`ptm bench sweep`: seconds per trial with one one-thread worker, and the speed-up of two, in one run."""

from __future__ import annotations

import statistics
import tempfile
import time
from datetime import timedelta
from pathlib import Path
from typing import Any, cast

from ptm.config import Params
from ptm.experiments.paper import Paper
from ptm.experiments.spec import ExperimentSpec
from ptm.sweeps.run import run_sweep
from ptm.sweeps.spec import SweepSpec


def bench_sweep(
    sweep: SweepSpec, experiment: ExperimentSpec, params: Params, data_dir: Path, paper: Paper, trials: int
) -> dict[str, Any]:
    """The same `trials`-trial study on a fresh sqlite file with 1 worker, then with 2 (worker start-up
    included), each worker on one thread, so that the lone worker's matrix products do not already use both
    cores; with the 1-worker study's median and longest trial, since a trial's cost follows its thresholds."""
    sweep = sweep.model_copy(update={"trials": trials})
    seconds, durations = {}, []
    with tempfile.TemporaryDirectory(prefix="ptm-bench-sweep-") as folder:
        for workers in (1, 2):
            storage = f"sqlite:///{Path(folder) / f'workers{workers}.db'}"
            start = time.perf_counter()
            study = run_sweep(sweep, experiment, params, data_dir, paper, storage, workers, threads=1)
            seconds[workers] = time.perf_counter() - start
            if workers == 1:
                # run_sweep runs the study to its end: every trial has finished, so has its duration
                durations = [cast(timedelta, trial.duration).total_seconds() for trial in study.trials]
    return {
        "study": sweep.name,
        "trials": trials,
        "components": params.components,
        "trial_seconds": round(seconds[1] / trials, 2),
        "seconds_1_worker": round(seconds[1], 2),
        "trial_seconds_median": round(statistics.median(durations), 2),
        "trial_seconds_max": round(max(durations), 2),
        "seconds_2_workers": round(seconds[2], 2),
        "speedup_2_workers_one_thread": round(seconds[1] / seconds[2], 2),
        "targets": {"speedup_2_workers_one_thread": ">= 1.7 (2 cores)"},
    }
