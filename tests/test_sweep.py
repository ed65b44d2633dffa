"""Optuna sweeps on micro's validation house: two workers on one sqlite file, failures, resume, best.yaml."""

import sqlite3
import threading
import time

import optuna
import pytest
import yaml

from ptm.cli import main
from ptm.experiments.common import Evaluation
from ptm.experiments.context import HouseContext
from ptm.experiments.evaluators import load_method
from ptm.experiments.paper import load_paper
from ptm.experiments.registry import run_experiment
from ptm.experiments.spec import load_experiment, with_swept_thresholds
from ptm.sweeps import run as sweep_run
from ptm.sweeps.run import (
    SweepJob,
    counted,
    open_storage,
    reclaim_dead_workers,
    run_sweep,
    study_name,
    take_trials,
    trial_spec,
    worker_id,
)
from ptm.sweeps.samplers import make_sampler
from ptm.sweeps.spec import load_sweep
from tests.conftest import REPO, chain_map, micro_cli

PAPER = load_paper(REPO / "reports" / "paper.yaml")
TABLE1 = load_experiment(REPO / "experiments" / "table1.yaml")


def _spec(tmp_path, trials, **changes):
    raw = yaml.safe_load((REPO / "sweeps" / "ptm_success.yaml").read_text())
    raw.update({"name": "study", "trials": trials, "lengths": [200], **changes})
    path = tmp_path / f"study{trials}.yaml"
    path.write_text(yaml.safe_dump(raw))
    return load_sweep(path)


@pytest.mark.slow  # worker processes, a server or a sweep: not in the fast loop
def test_two_workers_share_one_sqlite_study_and_best_thresholds_round_trip(
    micro, micro_world, tmp_path, capfd, monkeypatch
):
    monkeypatch.delenv("PTM_NO_PROGRESS")
    sweep = _spec(tmp_path, 4)
    storage = f"sqlite:///{tmp_path / 'study.db'}"
    study = run_sweep(
        SweepJob(sweep, TABLE1, micro, micro_world["root"], PAPER, storage), workers=2, out_dir=tmp_path, progress=True
    )
    shown = capfd.readouterr().err
    assert f"sweep {sweep.name}: 100%" in shown and "4/4 [" in shown  # the bar followed the workers' trials
    numbers = [trial.number for trial in study.trials]
    assert sorted(numbers) == list(range(4)) and counted(study) == 4  # every trial once, none lost or doubled
    states = optuna.trial.TrialState
    assert {trial.state for trial in study.trials} <= {
        states.COMPLETE,
        states.PRUNED,
    }  # the median pruner may stop some
    assert all(set(trial.params) == {"shortcut", "sparsify", "reach"} for trial in study.trials)
    assert len({tuple(sorted(trial.params.items())) for trial in study.trials}) == 4  # the workers drew apart
    best = yaml.safe_load((tmp_path / sweep.name / "best.yaml").read_text())
    assert best["values"]["success_pct"] == max(trial.value for trial in study.trials if trial.state == states.COMPLETE)
    (tmp_path / "experiments").mkdir()
    tuned = tmp_path / "experiments" / "tuned.yaml"
    tuned.write_text(
        yaml.safe_dump(
            {
                **yaml.safe_load((REPO / "experiments" / "table1.yaml").read_text()),
                "scenes": "val",
                "lengths": [200],
                "thresholds_from": f"{sweep.name}/best.yaml",
                "methods": [{"id": "ptm", "label": "Ours, swept", "builder": "ptm", "swept": True}],
            }
        )
    )
    evaluation = Evaluation(micro, micro_world["root"], "val")
    try:  # an experiment taking the best thresholds gives the best trial's number back
        table = run_experiment(load_experiment(tuned), evaluation, PAPER).table
    finally:
        evaluation.close()
    assert table["success_pct"].mean() == pytest.approx(best["values"]["success_pct"])
    assert table["theta_sparsify"].tolist() == pytest.approx([best["thresholds"]["sparsify"]] * len(table))
    assert table["theta_shortcut"].tolist() == pytest.approx([best["thresholds"]["shortcut"]] * len(table))
    again = run_sweep(SweepJob(_spec(tmp_path, 6), TABLE1, micro, micro_world["root"], PAPER, storage), workers=1)
    assert sorted(trial.number for trial in again.trials) == list(range(6))  # resumed: two more, not six


@pytest.mark.slow  # worker processes, a server or a sweep: not in the fast loop
def test_the_pipeline_study_runs_the_same_trials_in_two_workers_as_in_one(micro, micro_world, tmp_path):
    """Trial k draws what it draws on one worker: NSGA-II's first generation seeds each trial by its number."""
    sweep = load_sweep(REPO / "sweeps" / "pipeline.yaml")
    outcomes = []
    for workers in (1, 2):
        study = run_sweep(
            SweepJob(sweep, TABLE1, micro, micro_world["root"], PAPER, f"sqlite:///{tmp_path / f'{workers}.db'}"),
            workers=workers,
        )
        outcomes.append({trial.number: (trial.params, trial.values) for trial in study.trials})
    assert sorted(outcomes[0]) == list(range(sweep.trials))
    assert len({tuple(sorted(params.items())) for params, _ in outcomes[0].values()}) == sweep.trials  # drawn apart
    assert outcomes[1] == outcomes[0]


def _swept(tmp_path, experiment: str, thresholds: dict[str, float]):
    """A shipped experiment that takes `thresholds` as its sweep's best, with its swept methods filled in."""
    (tmp_path / "best.yaml").write_text(yaml.safe_dump({"thresholds": thresholds}))
    raw = yaml.safe_load((REPO / "experiments" / f"{experiment}.yaml").read_text())
    raw["thresholds_from"] = str(tmp_path / "best.yaml")
    (tmp_path / "swept.yaml").write_text(yaml.safe_dump(raw))
    return with_swept_thresholds(load_experiment(tmp_path / "swept.yaml"))


def _navigators(micro, micro_world, builder: str, methods: list) -> tuple[list, HouseContext]:
    """`builder`'s navigators for `methods` on a two-vertex map of the first micro house (its context closed)."""
    evaluation = Evaluation(micro, micro_world["root"], "val")
    context = HouseContext.open(micro, micro_world["root"], micro_world["houses"][0], with_pixels=False)
    try:
        topo = chain_map(context.truth.lattice.positions, 2)
        return [load_method(builder).navigator(evaluation, context, topo, method, 0) for method in methods], context
    finally:
        context.close()
        evaluation.close()


def test_a_swept_visual_fix_gate_reaches_the_navigator_and_a_method_without_one_keeps_the_default(
    micro, micro_world, tmp_path
):
    spec = _swept(tmp_path, "table1_swept", {"fix": 0.37, "sparsify": 0.8})
    swept, fixed = spec.method("ptm_swept"), spec.method("ptm_sparsify_09")
    assert (swept.fix, swept.sparsify, fixed.fix, fixed.sparsify) == (0.37, 0.8, None, 0.9)
    navigators, context = _navigators(micro, micro_world, "ptm", [swept, fixed])
    oracle_gate = context.curves[0].at(micro.nav.fix.gate_m)  # the oracle L's value at the fix's radius
    assert [navigator.fix_threshold for navigator in navigators] == [0.37, pytest.approx(oracle_gate)]
    assert 0.0 < oracle_gate < 1.0
    sweep = _spec(tmp_path, 1, search={"fix": {"low": 0.02, "high": 0.9, "log": True}})
    assert list(sweep.search.ranges()) == ["fix"]
    assert trial_spec(sweep, TABLE1, {"fix": 0.5}, micro).method("ptm_sparsify_09").fix == 0.5


def test_swept_sptm_thresholds_reach_its_navigator_and_its_published_ones_stay_the_default(
    micro, micro_world, tmp_path
):
    from ptm.experiments.spec import MethodSpec

    spec = _swept(tmp_path, "table1_sptm_swept", {"reach": 0.61, "local": 0.42})
    navigators, _ = _navigators(micro, micro_world, "sptm", [spec.method("sptm_swept"), spec.method("sptm")])
    thresholds = [(navigator.waypoint_threshold, navigator.local_threshold) for navigator in navigators]
    assert thresholds == [(0.61, 0.42), (0.95, 0.7)]  # SPTM's published s_reach and s_local, params' defaults
    sweep = load_sweep(REPO / "sweeps" / "sptm.yaml")
    assert sweep.method == "sptm" and sorted(sweep.search.ranges()) == ["local", "reach"]
    with pytest.raises(ValueError, match="local: SPTM's s_local, for builder sptm only"):
        MethodSpec(id="p", label="p", builder="ptm", local=0.5)


def test_a_failing_trial_is_recorded_and_the_sweep_goes_on(micro, micro_world, tmp_path, monkeypatch):
    real = sweep_run.run_experiment
    calls = []

    def flaky(spec, evaluation, paper):
        calls.append(1)
        if len(calls) == 2:
            raise RuntimeError("the map builder fell over")
        return real(spec, evaluation, paper)

    monkeypatch.setattr(sweep_run, "run_experiment", flaky)
    study = run_sweep(
        SweepJob(
            _spec(tmp_path, 3, pruner={"name": "none"}),
            TABLE1,
            micro,
            micro_world["root"],
            PAPER,
            f"sqlite:///{tmp_path / 'fail.db'}",
        ),
        workers=1,
    )
    states = [trial.state for trial in sorted(study.trials, key=lambda trial: trial.number)]
    assert states.count(optuna.trial.TrialState.FAIL) == 1 and states.count(optuna.trial.TrialState.COMPLETE) == 2
    failed = next(trial for trial in study.trials if trial.state == optuna.trial.TrialState.FAIL)
    assert failed.user_attrs["error"] == "RuntimeError: the map builder fell over"


@pytest.mark.parametrize(
    "change, expected",
    [
        ({"search": {"theta_x": {"low": 0.5, "high": 0.9}}}, "search.theta_x: unknown field"),
        ({"search": {"shortcut": {"low": 0.9, "high": 0.5}}}, "search.shortcut: Value error, empty or inverted range"),
        ({"search": {"shortcut": {"low": 0.5, "high": 0.5}}}, "search.shortcut: Value error, empty or inverted range"),
        ({"sampler": {"name": "grid"}}, "sampler.name: Input should be 'tpe', 'random' or 'nsga2'"),
        (
            {"objectives": [{"metric": "path_length_m", "direction": "maximize"}]},
            "objectives[0].metric: Input should be",
        ),
        ({"scenes": "test"}, "scenes: trials never run on the test houses"),
    ],
)
def test_a_bad_study_spec_is_a_one_line_error_naming_file_and_key(tmp_path, capsys, change, expected):
    raw = yaml.safe_load((REPO / "sweeps" / "ptm_success.yaml").read_text())
    raw.update(change)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(raw))
    assert main(["sweep", str(path), "--params", str(REPO / "params.yaml"), "--no-mlflow"]) == 2
    error = capsys.readouterr().err.strip()
    assert error.count("\n") == 0 and str(path) in error and expected in error, error


def test_the_shipped_studies_name_real_experiments_and_methods():
    for name in ("ptm_success", "ptm_pareto"):
        sweep = load_sweep(REPO / "sweeps" / f"{name}.yaml")
        method = load_experiment(REPO / "experiments" / f"{sweep.experiment}.yaml").method(sweep.method)
        assert method.builder == "ptm" and sweep.scenes == "val"
    assert len(load_sweep(REPO / "sweeps" / "ptm_pareto.yaml").objectives) == 2


def test_a_sweep_logs_a_parent_run_with_one_nested_run_per_trial(micro_world, tmp_path, monkeypatch):
    from mlflow.tracking import MlflowClient

    monkeypatch.chdir(tmp_path)
    raw = yaml.safe_load((REPO / "sweeps" / "ptm_pareto.yaml").read_text())
    path = tmp_path / "pareto.yaml"
    path.write_text(yaml.safe_dump({**raw, "trials": 3, "lengths": [200]}))
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    assert (
        main(
            [
                "sweep",
                str(path),
                *micro_cli(micro_world["root"]),
                "--set",
                "components=oracle",
                "--tracking-uri",
                uri,
                "--quiet",
            ]
        )
        == 0
    )
    client = MlflowClient(tracking_uri=uri)
    runs = client.search_runs([client.get_experiment_by_name("ptm").experiment_id])
    parent = next(run for run in runs if "mlflow.parentRunId" not in run.data.tags)
    children = [run for run in runs if run.data.tags.get("mlflow.parentRunId") == parent.info.run_id]
    assert len(runs) == 4 and len(children) == 3 and parent.data.tags["stage"] == "sweep@pareto"
    assert all({"theta_shortcut", "theta_sparsify"} <= set(run.data.params) for run in children)
    assert {"best.json", "sweeps/pareto-trials.csv", "figures/pareto_front.png"} <= {
        entry.path
        for folder in ("", "sweeps", "figures")
        for entry in client.list_artifacts(parent.info.run_id, folder)
    }
    assert (tmp_path / "pareto" / "best.yaml").is_file() and (tmp_path / "pareto.db").is_file()


def test_a_study_can_rank_trials_by_soft_spl(micro_world, tmp_path, monkeypatch):
    """Soft SPL (a fraction, the mean over episodes) is a trial's value; success_pct beside it is a percentage."""
    monkeypatch.chdir(tmp_path)
    raw = yaml.safe_load((REPO / "sweeps" / "ptm_success.yaml").read_text())
    path = tmp_path / "soft.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                **raw,
                "trials": 2,
                "lengths": [200],
                "pruner": {"name": "none"},
                "objectives": [
                    {"metric": "soft_spl", "direction": "maximize"},
                    {"metric": "success_pct", "direction": "maximize"},
                ],
                "sampler": {"name": "nsga2", "seed": 0},
            }
        )
    )
    assert (
        main(
            [
                "sweep",
                str(path),
                *micro_cli(micro_world["root"]),
                "--set",
                "components=oracle",
                "--no-mlflow",
                "--quiet",
            ]
        )
        == 0
    )
    trials = optuna.load_study(study_name=None, storage=f"sqlite:///{tmp_path / 'soft.db'}").trials
    values = [trial.values for trial in trials if trial.state == optuna.trial.TrialState.COMPLETE]
    assert len(values) == 2
    assert any(success > 1.0 for _, success in values)  # a percentage, where a fraction could not be
    assert all(0.0 <= soft_spl <= 1.0 for soft_spl, _ in values)


@pytest.mark.slow  # worker processes, a server or a sweep: not in the fast loop
@pytest.mark.parametrize("kind", ["sqlite", "journal"])
def test_a_worker_killed_mid_trial_is_failed_retried_and_the_study_completes(micro, micro_world, tmp_path, kind):
    import subprocess
    import sys
    import time
    from pathlib import Path

    raw = yaml.safe_load((REPO / "sweeps" / "ptm_success.yaml").read_text())
    path = tmp_path / "killed.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                **raw,
                "trials": 3,
                "lengths": [200],
                "pruner": {"name": "none"},  # every trial
                "heartbeat": {"interval_s": 1, "grace_s": 2},
            }
        )
    )  # runs to its end
    sweep = load_sweep(path)
    storage = f"sqlite:///{tmp_path / 'killed.db'}" if kind == "sqlite" else f"journal:{tmp_path / 'killed.log'}"
    worker = subprocess.Popen(
        [
            str(Path(sys.executable).parent / "ptm"),
            "sweep",
            str(path),
            *micro_cli(micro_world["root"]),
            "--set",
            "components=oracle",
            "--no-mlflow",
            "--quiet",
            "--storage",
            storage,
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    running = False
    # bounded by five minutes: the worker imports torch, MLflow and Optuna on two cores that the micro `dvc repro`
    # shares (one fresh-clone CI run saw no trial start within the minute this bound was)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and worker.poll() is None:
        time.sleep(0.1)
        try:
            trials = optuna.load_study(study_name=study_name(sweep, micro), storage=open_storage(storage, sweep)).trials
        except (KeyError, Exception):
            continue
        if any(trial.state == optuna.trial.TrialState.RUNNING for trial in trials):
            running = True
            break
    worker.kill()  # SIGKILL; nothing to send once a worker that ended is reaped
    worker.wait(timeout=30)
    assert running, "no trial started within five minutes, or the worker ended first"
    time.sleep(sweep.heartbeat.grace_s + 1)  # the dead worker's heartbeat goes stale (journal: its pid is gone)
    study = run_sweep(SweepJob(sweep, TABLE1, micro, micro_world["root"], PAPER, storage), workers=1)
    states = [trial.state for trial in study.trials]
    assert counted(study) == 3 and states.count(optuna.trial.TrialState.COMPLETE) == 3
    assert states.count(optuna.trial.TrialState.FAIL) == 1  # the killed trial
    assert any(
        optuna.storages.RetryHeartbeatStaleTrialCallback.retried_trial_number(trial) is not None
        for trial in study.trials
    )


@pytest.mark.slow  # worker processes, a server or a sweep: not in the fast loop
def test_bench_sweep_reports_trial_seconds_and_the_one_thread_two_worker_speedup(micro_world, capsys):
    import json

    assert (
        main(
            [
                "bench",
                "sweep",
                "--params",
                str(REPO / "params.yaml"),
                "--profile",
                "micro",
                "--json",
                "--data",
                str(micro_world["root"]),
                "--set",
                "components=oracle",
                "--sweep",
                str(REPO / "sweeps" / "ptm_success.yaml"),
                "--trials",
                "2",
            ]
        )
        == 0
    )
    result = json.loads(capsys.readouterr().out)
    assert result["trials"] == 2 and result["trial_seconds"] > 0 and result["speedup_2_workers_one_thread"] > 0
    assert result["same_trials"]  # the two workers ran the lone worker's thresholds
    assert 0 < result["trial_seconds_median"] <= result["trial_seconds_max"] <= result["seconds_1_worker"]
    assert result["speedup_2_workers_one_thread"] == pytest.approx(
        result["seconds_1_worker"] / result["seconds_2_workers"], rel=0.02, abs=0.006
    )  # each figure is rounded to 0.01
    assert result["trial_slowdown_2_workers_median"] > 0  # the two studies' trials were matched by thresholds


def test_a_worker_stops_once_the_study_has_its_total_whoever_ran_the_trials():
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    study.optimize(lambda trial: trial.suggest_float("x", 0, 1), n_trials=2)  # another machine's finished trials
    elsewhere = study.ask()  # ... and one it is still running
    assert take_trials(study, lambda trial: trial.suggest_float("x", 0, 1), 6, threading.Lock()) == 3
    assert len(study.trials) == 6 and counted(study) == 5
    study.tell(elsewhere, 0.5)
    assert counted(study) == 6


def test_a_worker_that_finishes_early_takes_the_next_trial_and_the_total_is_never_passed():
    """One machine's workers take trials one at a time under one lock: no fixed shares, no trial too many."""
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    lock, fast_done, ran = threading.Lock(), threading.Event(), {"slow": 0, "fast": 0}

    def objective(name):
        def run(trial):
            ran[name] += 1
            if name == "slow":
                assert fast_done.wait(30)  # holds its first trial until the fast worker has started five
            elif ran["fast"] == 5:
                fast_done.set()
            return trial.suggest_float("x", 0, 1)

        return run

    slow = threading.Thread(target=take_trials, args=(study, objective("slow"), 6, lock))
    slow.start()
    while not study.trials:
        time.sleep(0.01)
    take_trials(study, objective("fast"), 6, lock)
    slow.join(30)
    assert ran == {"slow": 1, "fast": 5}
    assert len(study.trials) == 6 and counted(study) == 6


def test_a_lock_left_held_by_a_killed_worker_is_passed_by(monkeypatch):
    monkeypatch.setattr(sweep_run, "LOCK_WAIT_S", 0.1)
    study, lock = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0)), threading.Lock()
    lock.acquire()  # its holder died between its check and its trial's start
    assert take_trials(study, lambda trial: trial.suggest_float("x", 0, 1), 2, lock) == 2
    assert counted(study) == 2


def test_a_trial_taken_by_a_worker_killed_before_its_first_heartbeat_is_failed_and_retried(tmp_path):
    """Optuna calls a RUNNING trial stale only after a heartbeat; one taken by a worker killed before its first
    (a CI run killed one there) is failed and retried once it is older than the grace, and a live one is kept."""
    x = {"x": optuna.distributions.FloatDistribution(0.0, 1.0)}
    storage = open_storage(
        f"sqlite:///{tmp_path / 'taken.db'}", _spec(tmp_path, 3, heartbeat={"interval_s": 1, "grace_s": 2})
    )
    study = optuna.create_study(storage=storage, study_name="taken")
    taken = study.ask(x)  # its worker died before reaching the objective
    live = study.ask(x)
    live.set_user_attr("worker", worker_id())  # this process: alive
    assert reclaim_dead_workers(study, grace_s=2) == []  # younger than the grace: its worker may be starting
    time.sleep(2.5)
    optuna.storages.fail_stale_trials(study)
    assert study.trials[taken.number].state == optuna.trial.TrialState.RUNNING  # Optuna alone leaves it
    assert reclaim_dead_workers(study, grace_s=2) == [taken.number]
    states = {trial.number: trial.state for trial in study.trials}
    assert (
        states[taken.number] == optuna.trial.TrialState.FAIL and states[live.number] == optuna.trial.TrialState.RUNNING
    )
    retried = [trial for trial in study.trials if trial.state == optuna.trial.TrialState.WAITING]
    assert [optuna.storages.RetryHeartbeatStaleTrialCallback.retried_trial_number(trial) for trial in retried] == [
        taken.number
    ]


def test_a_storage_busy_while_another_machine_creates_the_tables_is_retried(tmp_path):
    """A worker that meets the database locked by another's table creation (optuna#1092) tries again."""
    database, held = tmp_path / "shared.db", threading.Event()

    def other_machine() -> None:
        connection = sqlite3.connect(database, isolation_level=None)
        connection.execute("BEGIN EXCLUSIVE")
        held.set()
        time.sleep(1.0)  # longer than the worker's 0.3 s busy timeout: its first attempt fails
        connection.execute("COMMIT")
        connection.close()

    holder = threading.Thread(target=other_machine)
    holder.start()
    held.wait()
    try:
        storage = open_storage(f"sqlite:///{database}?timeout=0.3", _spec(tmp_path, 1))
    finally:
        holder.join()
    assert optuna.create_study(storage=storage, study_name="after").study_name == "after"


@pytest.mark.parametrize("sampler", ["random", "tpe", "nsga2"])
def test_workers_sharing_a_study_never_draw_the_same_thresholds(tmp_path, sampler):
    """Two workers, each with the spec's seeded sampler, asking in turn (optuna#4714: seeded alike, they drew alike)."""
    sweep = _spec(tmp_path, 6, sampler={"name": sampler, "seed": 0})
    storage = f"sqlite:///{tmp_path / 'shared.db'}"
    workers = [
        optuna.create_study(
            study_name="shared",
            storage=storage,
            sampler=make_sampler(sweep),
            directions=sweep.directions,
            load_if_exists=True,
        )
        for _ in range(2)
    ]
    drawn = []
    for number in range(6):
        trial = workers[number % 2].ask()
        drawn.append(tuple(trial.suggest_float(name, 0.5, 0.99) for name in ("shortcut", "sparsify", "reach")))
        workers[number % 2].tell(trial, sum(drawn[-1]))
    assert len(set(drawn)) == 6
    alone = optuna.create_study(
        study_name="alone", storage=storage, sampler=make_sampler(sweep), directions=sweep.directions
    )
    trial = alone.ask()
    assert tuple(trial.suggest_float(name, 0.5, 0.99) for name in ("shortcut", "sparsify", "reach")) == drawn[0]


@pytest.mark.parametrize("name", sorted(path.name for path in (REPO / "sweeps").glob("*.yaml")))
def test_every_shipped_study_names_a_method_of_its_experiment(name):
    from ptm.experiments.spec import find_experiment
    from ptm.sweeps.spec import load_sweep

    sweep = load_sweep(REPO / "sweeps" / name)
    experiment = find_experiment(sweep.experiment, REPO / "experiments")
    method = experiment.method(sweep.method)
    searched = set(sweep.search.ranges())
    # PTM's thresholds, or SPTM's s_reach and s_local: a sweep searches what its method's navigator reads
    assert searched <= ({"reach", "local"} if method.builder == "sptm" else {"shortcut", "sparsify", "reach", "fix"})
