"""The sqlite tracking store is created once, whole: by two processes at once, or after one killed midway."""

import signal
import subprocess
import sys
import time

import mlflow
import pytest

from ptm.tracking.store import sqlite_file

LOG_ONE_RUN = """
import sys, mlflow
from ptm.tracking.runs import tracking_uri
mlflow.set_tracking_uri(tracking_uri())
mlflow.set_experiment("ptm")
with mlflow.start_run(run_name=sys.argv[1]):
    mlflow.log_metric("x", 1.0)
"""


def _log_one_run(db, name: str, **popen) -> subprocess.Popen:
    """A process that logs one run named `name` to the sqlite store `db` (through the project's tracking URI)."""
    return subprocess.Popen(
        [sys.executable, "-c", LOG_ONE_RUN, name],
        cwd=db.parent,
        text=True,
        env={"PATH": "/usr/bin:/bin", "MLFLOW_TRACKING_URI": f"sqlite:///{db}"},
        **popen,
    )


def _run_names(db) -> list[str]:
    client = mlflow.tracking.MlflowClient(tracking_uri=f"sqlite:///{db}")
    experiment = client.get_experiment_by_name("ptm")
    return sorted(run.info.run_name for run in client.search_runs([experiment.experiment_id]))


def test_a_sqlite_uri_names_its_file_and_other_stores_none(tmp_path):
    assert sqlite_file(f"sqlite:///{tmp_path / 'a.db'}") == tmp_path / "a.db"
    assert sqlite_file("sqlite:///relative.db").name == "relative.db"
    assert sqlite_file("sqlite:///:memory:") is None and sqlite_file("http://127.0.0.1:5000") is None


@pytest.mark.slow  # worker processes, a server or a sweep: not in the fast loop
def test_two_processes_creating_one_store_at_once_both_log(tmp_path):
    for trial in range(2):  # without the lock, most tries break one process's migrations
        db = tmp_path / f"store{trial}.db"
        processes = [_log_one_run(db, name, stderr=subprocess.PIPE) for name in ("a", "b")]
        errors = [process.communicate()[1] for process in processes]
        assert [process.returncode for process in processes] == [0, 0], errors
        assert _run_names(db) == ["a", "b"]


@pytest.mark.slow  # worker processes, a server or a sweep: not in the fast loop
def test_a_process_killed_while_creating_the_store_leaves_one_that_later_runs_use(tmp_path):
    db = tmp_path / "store.db"
    process = _log_one_run(db, "killed", stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while not any(path.name != ".store.db.lock" for path in tmp_path.glob("*store.db*")):
        assert time.monotonic() < deadline and process.poll() is None, "the store was never begun"
        time.sleep(0.01)
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert not db.exists()  # what was begun is not yet the store
    later = _log_one_run(db, "later", stderr=subprocess.PIPE)
    assert later.wait() == 0, later.stderr.read()
    assert _run_names(db) == ["later"]
    assert sorted(path.name for path in tmp_path.iterdir()) == [".store.db.lock", "store.db"]
