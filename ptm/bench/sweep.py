"""`ptm bench sweep`: seconds per trial with one one-thread worker, and the speed-up of two, in one run."""

from __future__ import annotations

import statistics
import tempfile
import time
from datetime import timedelta
from pathlib import Path
from typing import Any, cast

import optuna

from ptm.config import Params
from ptm.experiments.paper import Paper
from ptm.experiments.spec import ExperimentSpec
from ptm.sweeps.run import SweepJob, run_sweep, study_name
from ptm.sweeps.spec import SweepSpec


def _drawn(study: optuna.Study) -> list[str]:
    """Each trial's thresholds, as sorted text."""
    return sorted(_key(trial) for trial in study.trials)


def _key(trial: optuna.trial.FrozenTrial) -> str:
    """A trial's thresholds as sorted text (the same trial in either study)."""
    return str(sorted(trial.params.items()))


def _seconds(trial: optuna.trial.FrozenTrial) -> float:
    return cast(timedelta, trial.duration).total_seconds()


def bench_sweep(
    sweep: SweepSpec, experiment: ExperimentSpec, params: Params, data_dir: Path, paper: Paper, trials: int
) -> dict[str, Any]:
    """A `trials`-trial study on a fresh sqlite file with 1 worker, then the same trials (its thresholds
    enqueued in its order) with 2 workers (worker start-up included), each worker on one thread, so that the
    lone worker's matrix products do not already use both cores; with the 1-worker study's median and
    longest trial, since a trial's cost follows its thresholds, and the median of each trial's time with two
    workers over its time alone (how much the two slow each other down on the shared cores)."""
    sweep = sweep.model_copy(update={"trials": trials})
    with tempfile.TemporaryDirectory(prefix="ptm-bench-sweep-") as folder:
        storage = f"sqlite:///{Path(folder) / 'workers1.db'}"
        start = time.perf_counter()
        lone = run_sweep(SweepJob(sweep, experiment, params, data_dir, paper, storage), 1, threads=1)
        seconds_1 = time.perf_counter() - start
        storage = f"sqlite:///{Path(folder) / 'workers2.db'}"
        again = optuna.create_study(study_name=study_name(sweep, params), storage=storage, directions=sweep.directions)
        for trial in sorted(lone.trials, key=lambda trial: trial.number):
            again.enqueue_trial(trial.params)
        start = time.perf_counter()
        pair = run_sweep(SweepJob(sweep, experiment, params, data_dir, paper, storage), 2, threads=1)
        seconds_2 = time.perf_counter() - start
    # run_sweep runs the study to its end: every trial has finished, so has its duration
    durations = [_seconds(trial) for trial in lone.trials]
    alone = {_key(trial): _seconds(trial) for trial in lone.trials}
    slowdown = [_seconds(trial) / alone[_key(trial)] for trial in pair.trials if _key(trial) in alone]
    return {
        "study": sweep.name,
        "trials": trials,
        "components": params.components,
        "trial_seconds": round(seconds_1 / trials, 2),
        "seconds_1_worker": round(seconds_1, 2),
        "trial_seconds_median": round(statistics.median(durations), 2),
        "trial_seconds_max": round(max(durations), 2),
        "seconds_2_workers": round(seconds_2, 2),
        "same_trials": _drawn(pair) == _drawn(lone),
        "speedup_2_workers_one_thread": round(seconds_1 / seconds_2, 2),
        "trial_slowdown_2_workers_median": round(statistics.median(slowdown), 2) if slowdown else None,
        "targets": {"speedup_2_workers_one_thread": ">= 1.7 (2 cores)"},
    }
