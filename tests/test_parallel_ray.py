"""The Ray backend on a real local cluster of two one-CPU worker nodes: the local pool's bytes and rows, progress,
and a node killed mid-render."""

from __future__ import annotations

import os
import socket
import threading
import time

import pandas as pd
import pytest
import ray
from ray.cluster_utils import Cluster

from ptm.data.obs_store import INDEX, PROGRESS
from ptm.data.render import render_houses
from ptm.experiments.common import Evaluation
from ptm.experiments.registry import run_experiment
from ptm.io import read_json
from tests.test_parallel import PAPER, _on_two_houses

pytestmark = pytest.mark.slow  # a Ray cluster: not in the fast loop

NODE = {"num_cpus": 1, "object_store_memory": 100 * 2**20, "include_dashboard": False}


@pytest.fixture(scope="module")
def cluster():
    """Two worker nodes of one CPU each and a head with none (every task runs on a worker node); this
    process connected as the driver."""
    cluster = Cluster(initialize_head=True, head_node_args={**NODE, "num_cpus": 0})
    cluster.add_node(**NODE)
    cluster.add_node(**NODE)
    cluster.wait_for_nodes()
    ray.init(address=cluster.address, include_dashboard=False, log_to_driver=False)
    yield cluster
    ray.shutdown()
    cluster.shutdown()


def _on_ray(params, cluster, **render):
    update = {"parallel": params.parallel.model_copy(update={"backend": "ray", "ray_address": cluster.address})}
    if render:
        update["render"] = params.render.model_copy(update=render)
    return params.model_copy(update=update)


def _same_files(left, right):
    names = sorted(path.name for path in left.iterdir())
    assert names == sorted(path.name for path in right.iterdir())
    for name in names:
        assert (left / name).read_bytes() == (right / name).read_bytes(), name


def test_render_on_ray_writes_the_local_pools_bytes(micro, micro_world, cluster, tmp_path):
    house = micro_world["houses"][0]
    summary = render_houses(_on_ray(micro, cluster), micro_world["envs"], tmp_path, [house], workers=2, progress=False)
    assert summary["chunks_rendered"] >= 2  # more than one task, so both nodes could take one
    _same_files(micro_world["obs"] / house, tmp_path / house)


@pytest.mark.parametrize("name", ["table5", "figure4"])
def test_evaluation_on_ray_gives_one_processs_rows_and_progress(micro, micro_world, cluster, name, monkeypatch):
    monkeypatch.delenv("PTM_NO_PROGRESS", raising=False)
    spec = _on_two_houses(micro_world, name)
    results = {}
    for backend, params, workers in (("one process", micro, 1), ("ray", _on_ray(micro, cluster), 2)):
        evaluation = Evaluation(params, micro_world["root"], spec.scenes, workers=workers, progress=True)
        try:
            results[backend] = run_experiment(spec, evaluation, PAPER)
            done, total = evaluation._bar.n, evaluation._bar.total
        finally:
            evaluation.close()
        assert done == total > 0  # the Ray workers' counts reached this process's bar
    pd.testing.assert_frame_equal(results["one process"].table, results["ray"].table)
    pd.testing.assert_frame_equal(results["one process"].units, results["ray"].units)


def test_a_node_killed_mid_render_is_retried_and_the_store_has_the_same_bytes(micro, micro_world, cluster, tmp_path):
    house = micro_world["houses"][0]
    params = _on_ray(micro, cluster, chunk_size=4)
    worker = cluster.list_all_nodes()[1]  # one of the two worker nodes: each runs one of the two tasks in flight
    outcome: dict = {}

    def render():
        try:
            outcome["summary"] = render_houses(
                params, micro_world["envs"], tmp_path, [house], workers=2, progress=False
            )
        except Exception as exc:  # handed to the test's thread
            outcome["error"] = exc

    thread = threading.Thread(target=render)
    thread.start()
    progress = tmp_path / house / PROGRESS
    deadline = time.time() + 120
    while time.time() < deadline and (not progress.exists() or len(read_json(progress)["chunks"]) < 2):
        time.sleep(0.05)
    killed_mid_render = not (tmp_path / house / INDEX).exists()
    cluster.remove_node(worker, allow_graceful=False)  # SIGKILLs its raylet and workers, its running task among them
    thread.join(300)
    cluster.add_node(**NODE)  # the module's other tests get their two nodes back
    assert killed_mid_render, "the render finished before the node could be killed"
    assert "error" not in outcome, outcome.get("error")
    fresh = tmp_path / "fresh"
    render_houses(
        params.model_copy(update={"parallel": micro.parallel}), micro_world["envs"], fresh, [house], 1, progress=False
    )
    _same_files(fresh / house, tmp_path / house)


def test_the_pipeline_study_on_two_ray_workers_runs_the_trials_of_one_local_worker(
    micro, micro_world, cluster, tmp_path
):
    """Two Optuna workers placed on the cluster share one sqlite study; NSGA-II seeds trial k by its number."""
    from ptm.experiments.spec import load_experiment
    from ptm.sweeps.run import SweepJob, counted, run_sweep
    from ptm.sweeps.spec import load_sweep
    from tests.conftest import REPO

    sweep, table1 = load_sweep(REPO / "sweeps" / "pipeline.yaml"), load_experiment(REPO / "experiments" / "table1.yaml")
    outcomes, workers = [], set()
    for params, count in ((micro, 1), (_on_ray(micro, cluster), 2)):
        storage = f"sqlite:///{tmp_path / f'{params.parallel.backend}.db'}"
        study = run_sweep(SweepJob(sweep, table1, params, micro_world["root"], PAPER, storage), workers=count)
        assert counted(study) == sweep.trials  # every trial once, none lost or doubled
        outcomes.append({trial.number: (trial.params, trial.values) for trial in study.trials})
        workers = {trial.user_attrs["worker"] for trial in study.trials}
    assert outcomes[1] == outcomes[0]
    assert workers and f"{socket.gethostname()}:{os.getpid()}" not in workers  # Ray's workers ran them, not this one


def test_the_ray_lock_is_held_by_one_taker_at_a_time(cluster):
    from ptm.parallel.ray_backend import RayLock

    lock = RayLock()
    assert lock.acquire(timeout=1.0)
    started = time.monotonic()
    assert not lock.acquire(timeout=0.3)  # held: the second taker waits its timeout, then gives up
    assert time.monotonic() - started >= 0.3
    lock.release()
    assert lock.acquire(timeout=0.1)
