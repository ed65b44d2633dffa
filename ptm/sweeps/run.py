"""`ptm sweep`: an Optuna study over one method's thresholds, run by N worker processes on one storage.

Each worker opens the validation houses once (ground truth, observations, networks) and then only builds
maps and navigates per trial, reading and filling one L and one R matrix per exploration sequence that all
its trials share. One machine's workers take trials one at a time under one lock (`take_trials`), so
a worker that finishes early takes the next trial. The study is resumable (`load_if_exists`); on RDB storage workers send
heartbeats, so a trial left RUNNING by a dead worker is failed and retried; a journal file has no
heartbeat, so each trial records its worker (`host:pid`) and a sweep starting on that host fails and
retries the trials whose worker process is gone (`reclaim_dead_workers`), as it does on any storage for
trials a worker took but never started (killed before its first heartbeat, which Optuna never calls
stale). A trial that raises is recorded as failed with its error and the sweep goes on. MLflow gets one
parent run per sweep and one nested run per trial.
"""

from __future__ import annotations

import datetime
import hashlib
import json
import multiprocessing
import multiprocessing.connection
import os
import socket
import threading
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any, Protocol

import optuna
import pandas as pd

from ptm.config import Params
from ptm.errors import InputError, PtmError
from ptm.experiments.common import Evaluation, scene_houses
from ptm.experiments.paper import Paper
from ptm.experiments.registry import run_experiment
from ptm.experiments.spec import ExperimentSpec, resolve_lengths
from ptm.io import write_bytes_atomic
from ptm.parallel import lifeline, limit_threads, tether, threads_per_worker
from ptm.progress import bar
from ptm.sweeps.samplers import make_pruner, make_sampler
from ptm.sweeps.spec import SweepSpec
from ptm.tracking.runs import run_tags

warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)  # heartbeats, retries, plots
FINISHED = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED, optuna.trial.TrialState.FAIL)
SCHEMA_ATTEMPTS = 3
LOCK_WAIT_S = 60.0  # a check and a trial's start take well under a second; longer means the holder died


def study_name(sweep: SweepSpec, params: Params) -> str:
    """`<spec name>-<hash>`: one study per spec and params, so a resumed study never mixes settings and every
    machine running the same spec and params joins the same study."""
    digest = hashlib.sha256(
        json.dumps([sweep.model_dump(mode="json", exclude={"trials"}), params.section_hash()], sort_keys=True).encode()
    ).hexdigest()
    return f"{sweep.name}-{digest[:10]}"


def default_storage(sweeps_dir: Path, name: str) -> str:
    """sqlite under `sweeps/`."""
    return f"sqlite:///{(Path(sweeps_dir) / f'{name}.db').resolve()}"


def retry_once() -> optuna.storages.RetryHeartbeatStaleTrialCallback:
    """What a dead worker's trial gets, on either storage: one more run with the same parameters."""
    return optuna.storages.RetryHeartbeatStaleTrialCallback(max_retry=1)


def is_journal(url: str) -> bool:
    """Whether a storage URL names a journal file."""
    return url.startswith("journal:") or url.endswith(".log")


def open_storage(url: str, sweep: SweepSpec) -> optuna.storages.BaseStorage:
    """An Optuna storage: a journal file (`*.log`, `journal:PATH`) or any SQLAlchemy URL, with heartbeats."""
    if is_journal(url):
        from optuna.storages.journal import JournalFileBackend

        return optuna.storages.JournalStorage(JournalFileBackend(url.removeprefix("journal:")))
    import sqlalchemy.exc

    attempt = 0
    while True:
        try:
            return optuna.storages.RDBStorage(
                url,
                heartbeat_interval=sweep.heartbeat.interval_s,
                grace_period=sweep.heartbeat.grace_s,
                heartbeat_stale_trial_callback=retry_once(),
            )
        except (sqlalchemy.exc.IntegrityError, sqlalchemy.exc.ProgrammingError, sqlalchemy.exc.OperationalError):
            attempt += 1  # machines starting together on an empty database race to create Optuna's tables
            if attempt == SCHEMA_ATTEMPTS:  # (optuna#1092); a moment later the tables are there
                raise
            time.sleep(attempt)


def counted(study: optuna.Study) -> int:
    """Trials that count towards the study's total: finished ones, less those a retry replaced."""
    trials = study.get_trials(deepcopy=False)
    retried = {optuna.storages.RetryHeartbeatStaleTrialCallback.retried_trial_number(trial) for trial in trials} - {
        None
    }
    return sum(trial.state in FINISHED and trial.number not in retried for trial in trials)


def worker_id() -> str:
    """`host:pid` of this process: whose trial a RUNNING trial is."""
    return f"{socket.gethostname()}:{os.getpid()}"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass  # someone else's process: alive
    return True


def _is_dead(trial: optuna.trial.FrozenTrial, host: str, grace_s: float) -> bool:
    """Whether a RUNNING trial's worker is gone: one of this host's that exited, or one that took the trial
    and never reached the objective (no `worker` attribute) `grace_s` after taking it."""
    owner = trial.user_attrs.get("worker")
    if owner is None:
        started = trial.datetime_start or datetime.datetime.now()
        return (datetime.datetime.now() - started).total_seconds() > grace_s
    name, _, pid = str(owner).rpartition(":")
    return name == host and pid.isdigit() and not _alive(int(pid))


def reclaim_dead_workers(study: optuna.Study, grace_s: float) -> list[int]:
    """Trials left RUNNING by a dead worker (`_is_dead`) are failed and retried once, as RDB heartbeats do for
    the trials they see; numbers of the failed trials. Other hosts' started trials are left to heartbeats."""
    host, retry = socket.gethostname(), retry_once()
    storage, reclaimed = study._storage, []  # Optuna's own fail_stale_trials works on the study's storage too
    for trial in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)):
        if not _is_dead(trial, host, grace_s):
            continue
        try:
            failed = storage.set_trial_state_values(trial._trial_id, optuna.trial.TrialState.FAIL)
        except optuna.exceptions.UpdateFinishedTrialError:
            continue  # another machine's heartbeat check failed it first
        if failed:
            retry(study, storage.get_trial(trial._trial_id))
            reclaimed.append(trial.number)
    return reclaimed


def owed_now(study: optuna.Study, total: int) -> int:
    """Trials still to start for the study to reach `total`: less those finished (`counted`) and those running."""
    running = len(study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)))
    return total - counted(study) - running


class TrialLock(Protocol):
    """What a study's workers share to check what is owed one at a time: a multiprocessing or threading lock on
    one machine, a `RayLock` on a cluster."""

    def acquire(self, *, timeout: float) -> bool:
        """Take the lock, waiting up to `timeout` seconds; whether it was taken."""

    def release(self) -> None:
        """Give the lock back."""


TrialObjective = Callable[[optuna.Trial], float | tuple[float, ...]]


class _Turn:
    """The objective behind a lock held from the check of what is owed until its trial is RUNNING."""

    def __init__(self, objective: TrialObjective, lock: TrialLock, held: bool) -> None:
        self.objective, self.lock, self.held = objective, lock, held

    def release(self) -> None:
        """Let the next worker check (once)."""
        if self.held:
            self.held = False
            self.lock.release()

    def __call__(self, trial: optuna.Trial) -> float | tuple[float, ...]:
        self.release()
        return self.objective(trial)


def take_trials(
    study: optuna.Study,
    objective: TrialObjective,
    total: int,
    lock: TrialLock,
    after_trial: Callable[[], None] | None = None,
) -> int:
    """Run trials one at a time until the study has `total`, whoever runs them; the number this worker ran.

    Each check of what is owed and the start of the trial it allows happen under `lock`, so workers sharing
    the lock (one machine's) never start more than the total, and a worker that finishes early takes the
    next trial instead of idling while another works through a fixed share. Machines that share a storage
    check without a common lock: two of them may start the last owed trial together. A lock not released
    within `LOCK_WAIT_S` (its holder was killed between its check and its trial's start) is passed by, at
    the same risk.
    """
    taken = 0
    while True:
        turn = _Turn(objective, lock, lock.acquire(timeout=LOCK_WAIT_S))
        try:
            if owed_now(study, total) <= 0:
                return taken
            study.optimize(turn, n_trials=1, catch=(Exception,))
            taken += 1
        finally:
            turn.release()
        if after_trial is not None:
            after_trial()


def trial_spec(
    sweep: SweepSpec, experiment: ExperimentSpec, values: dict[str, float], params: Params
) -> ExperimentSpec:
    """The experiment with only the swept method, its thresholds set to `values`."""
    method = experiment.method(sweep.method).model_copy(update=values)
    lengths = resolve_lengths(sweep.lengths or experiment.lengths, params.explore.lengths)
    return experiment.model_copy(update={"methods": [method], "lengths": lengths})


class Objective:
    """Runs one trial on the worker's open houses (one `Evaluation` per house, so a pruner sees each)."""

    def __init__(
        self,
        sweep: SweepSpec,
        experiment: ExperimentSpec,
        evaluations: dict[str, Evaluation],
        paper: Paper,
        parent_run: str | None,
    ) -> None:
        self.sweep, self.experiment, self.evaluations = sweep, experiment, evaluations
        self.paper, self.parent_run = paper, parent_run
        self.params = next(iter(evaluations.values())).params

    def __call__(self, trial: optuna.Trial) -> float | tuple[float, ...]:
        trial.set_user_attr("worker", worker_id())
        try:
            return self._run(trial)
        except optuna.TrialPruned:
            raise
        except Exception as exc:  # recorded with the trial; Optuna marks it failed and the study goes on
            trial.set_user_attr("error", f"{type(exc).__name__}: {exc}")
            raise

    def _run(self, trial: optuna.Trial) -> float | tuple[float, ...]:
        values = {
            name: trial.suggest_float(name, bounds.low, bounds.high, log=bounds.log)
            for name, bounds in self.sweep.search.ranges().items()
        }
        spec = trial_spec(self.sweep, self.experiment, values, self.params)
        per_house = []
        for step, (house, evaluation) in enumerate(self.evaluations.items()):
            table = run_experiment(spec, evaluation, self.paper).table
            per_house.append([float(table[objective.metric].mean()) for objective in self.sweep.objectives])
            trial.set_user_attr(f"house.{house}", per_house[-1])
            if len(self.sweep.objectives) == 1:
                trial.report(sum(row[0] for row in per_house) / len(per_house), step)
                if trial.should_prune():
                    raise optuna.TrialPruned(f"pruned after {house}")
        means = tuple(
            sum(row[index] for row in per_house) / len(per_house) for index in range(len(self.sweep.objectives))
        )
        self._log(trial, values, means)
        return means[0] if len(means) == 1 else means

    def _log(self, trial: optuna.Trial, values: dict[str, float], means: tuple[float, ...]) -> None:
        if self.parent_run is None:
            return
        import mlflow

        tags = {**run_tags(f"sweep@{self.sweep.name}", self.params, self.params.components), "trial": str(trial.number)}
        with mlflow.start_run(
            run_name=f"{self.sweep.name}-trial-{trial.number}", parent_run_id=self.parent_run, nested=True, tags=tags
        ):
            mlflow.log_params({f"theta_{name}": value for name, value in values.items()})
            mlflow.log_metrics({objective.metric: value for objective, value in zip(self.sweep.objectives, means)})


@dataclass(frozen=True)
class SweepJob:
    """One study to run: the sweep, the experiment its trials evaluate, the params and data they read, the paper
    it compares with, the Optuna storage, and where its trials' MLflow runs go."""

    sweep: SweepSpec
    experiment: ExperimentSpec
    params: Params
    data_dir: Path
    paper: Paper
    storage: str
    parent_run: str | None = None  # the study's MLflow run, whose nested runs the trials log
    tracking: str | None = None  # the MLflow tracking URI the workers log to


def work(
    job: SweepJob, lock: TrialLock, threads: int | None = None, after_trial: Callable[[], None] | None = None
) -> None:
    """One worker: open the houses once, then take trials of the shared study until it has its total
    (`take_trials` under this machine's `lock`), its math libraries capped at `threads`, so workers
    sharing the machine's cores do not oversubscribe them."""
    sweep, params = job.sweep, job.params
    if threads is not None:
        limit_threads(threads)
    if job.tracking:
        os.environ["MLFLOW_TRACKING_URI"] = job.tracking
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.load_study(
        study_name=study_name(sweep, params),
        storage=open_storage(job.storage, sweep),
        sampler=make_sampler(sweep),
        pruner=make_pruner(sweep),
    )
    houses = scene_houses(job.data_dir, sweep.scenes)
    evaluations = {house: Evaluation(params, job.data_dir, [house]) for house in houses}
    try:
        objective = Objective(sweep, job.experiment, evaluations, job.paper, job.parent_run)
        take_trials(study, objective, sweep.trials, lock, after_trial)
    finally:
        for evaluation in evaluations.values():
            evaluation.close()


def _tethered_work(reader: Connection, job: SweepJob, lock: TrialLock, threads: int) -> None:
    """`work` in a worker process that ends once the sweep's own process is gone (`ptm.parallel.tether`)."""
    tether(reader)
    work(job, lock, threads)


def _run_workers(job: SweepJob, workers: int, tick: Callable[[], None], threads: int | None = None) -> None:
    """`workers` processes of `work` sharing one lock, each on `threads` threads (default: this machine's cores
    shared among them), `tick` called every few seconds until all exit."""
    context = multiprocessing.get_context("spawn")
    lock, threads = context.Lock(), threads or threads_per_worker(workers)
    with lifeline(context) as reader:
        processes = [
            context.Process(
                target=_tethered_work,
                args=(reader, job, lock, threads),
            )
            for _ in range(workers)
        ]
        for process in processes:
            process.start()
        while alive := [process.sentinel for process in processes if process.is_alive()]:
            multiprocessing.connection.wait(alive, timeout=2.0)
            tick()
    tick()
    failed = [process.exitcode for process in processes if process.exitcode]
    if failed:
        raise PtmError(f"{job.sweep.name}: {len(failed)} worker(s) exited with {failed}; run again to resume")


def run_sweep(
    job: SweepJob,
    workers: int = 1,
    out_dir: Path | None = None,
    progress: bool = False,
    threads: int | None = None,
) -> optuna.Study:
    """Create or resume the study, run the trials still owed with `workers` processes (a progress bar of the
    study's finished trials when `progress`), write best.yaml. `threads` caps each worker process's math
    libraries (default: the cores shared among them; one worker then runs in this process, uncapped)."""
    sweep, params, storage = job.sweep, job.params, job.storage
    study = optuna.create_study(
        study_name=study_name(sweep, params),
        storage=open_storage(storage, sweep),
        directions=sweep.directions,
        sampler=make_sampler(sweep),
        pruner=make_pruner(sweep),
        load_if_exists=True,
    )
    reclaim_dead_workers(study, sweep.heartbeat.grace_s)
    owed, before = owed_now(study, sweep.trials), counted(study)
    workers = min(max(1, workers), owed)
    with bar(total=max(0, owed), desc=f"sweep {sweep.name}", unit="trial", progress=progress) as trials:

        def advance() -> None:
            trials.update(counted(study) - before - trials.n)

        if params.parallel.backend == "ray":
            from ptm.parallel.ray_backend import RayLock, connect, ray_workers

            connect(params.parallel.ray_address)
            ray_workers(work, [(job, RayLock(), 1)] * workers, params.parallel.ray_address, 1, advance)
        elif workers == 1 and threads is None:
            work(job, threading.Lock(), after_trial=advance)
        elif workers >= 1:
            _run_workers(job, workers, advance, threads)
    study = optuna.load_study(study_name=study_name(sweep, params), storage=open_storage(storage, sweep))
    if out_dir is not None:
        write_best(study, sweep, Path(out_dir) / sweep.name / "best.yaml")
    return study


def best_trial(study: optuna.Study, sweep: SweepSpec) -> optuna.trial.FrozenTrial:
    """The best trial; with two objectives, the Pareto trial best on the first."""
    complete = [trial for trial in study.trials if trial.state == optuna.trial.TrialState.COMPLETE]
    if not complete:
        states = sorted({trial.state.name for trial in study.trials})
        raise InputError(
            f"study {study.study_name}: none of its {len(study.trials)} trials completed "
            f"(states: {', '.join(states) or 'none'}); each failed trial's error is in the log above"
        )
    if len(sweep.objectives) == 1:
        return study.best_trial
    sign = 1.0 if sweep.objectives[0].direction == "maximize" else -1.0
    return max(study.best_trials, key=lambda trial: sign * trial.values[0])


def write_best(study: optuna.Study, sweep: SweepSpec, path: Path) -> dict[str, Any]:
    """`best.yaml`: the method and thresholds an experiment can take, with the trial and its values."""
    import yaml

    trial = best_trial(study, sweep)
    best = {
        "study": study.study_name,
        "experiment": sweep.experiment,
        "method": sweep.method,
        "trial": trial.number,
        "thresholds": {name: float(value) for name, value in sorted(trial.params.items())},
        "values": {objective.metric: float(value) for objective, value in zip(sweep.objectives, trial.values)},
    }
    write_bytes_atomic(path, yaml.safe_dump(best, sort_keys=True).encode())
    return best


def trials_table(study: optuna.Study) -> pd.DataFrame:
    """Every trial: number, state, values, params and error."""
    return study.trials_dataframe(attrs=("number", "state", "values", "params", "user_attrs", "duration"))
