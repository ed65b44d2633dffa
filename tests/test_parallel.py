"""Houses in worker processes: the same rows, figures and progress as one process."""

import os
import shutil
import signal
import subprocess
import sys
import time

import pandas as pd
import psutil
import pytest
import torch

from ptm.experiments.common import Evaluation
from ptm.experiments.paper import load_paper
from ptm.experiments.registry import run_experiment
from ptm.experiments.spec import load_experiment
from tests.conftest import REPO, micro_cli

PAPER = load_paper(REPO / "reports" / "paper.yaml")


def _on_two_houses(micro_world, name):
    """An experiment on micro's test house and its validation house (micro has one test house)."""
    spec = load_experiment(REPO / "experiments" / f"{name}.yaml")
    return spec.model_copy(update={"scenes": [micro_world["houses"][-1], micro_world["validation"][0]]})


@pytest.mark.slow  # worker processes, a server or a sweep: not in the fast loop
@pytest.mark.parametrize("name", ["table1", "table5", "figure4", "figure5"])
def test_houses_in_two_worker_processes_give_one_process_rows_and_figures(micro, micro_world, name):
    spec = _on_two_houses(micro_world, name)
    results, opened = {}, {}
    for workers in (1, 2):
        evaluation = Evaluation(micro, micro_world["root"], spec.scenes, workers=workers)
        try:
            results[workers] = run_experiment(spec, evaluation, PAPER)
            opened[workers] = (sorted(evaluation.contexts), evaluation.components is not None)
        finally:
            evaluation.close()
    assert opened == {1: (sorted(spec.scenes), True), 2: ([], False)}  # with two workers the parent opens no
    # house and loads no components: the rows' label comes from params
    pd.testing.assert_frame_equal(results[1].table, results[2].table)
    pd.testing.assert_frame_equal(results[1].units, results[2].units)
    assert list(results[2].units["house"].unique()) == spec.scenes  # rows in house order
    assert sorted(results[1].figures) == sorted(results[2].figures)


def _torch_threads_row(evaluation, context):
    from threadpoolctl import threadpool_info

    blas = {pool["num_threads"] for pool in threadpool_info() if pool["user_api"] == "blas"}
    return [{"house": context.name, "threads": torch.get_num_threads(), "blas": blas}]


def test_houses_in_this_process_run_their_networks_on_one_torch_and_blas_thread(micro, micro_world):
    from threadpoolctl import threadpool_limits

    houses = [micro_world["houses"][-1], micro_world["validation"][0]]
    evaluation = Evaluation(micro, micro_world["root"], houses, workers=1)
    own = torch.get_num_threads()
    try:
        torch.set_num_threads(2)  # what an in-process evaluation starts with on two cores
        with threadpool_limits(2, user_api="blas"):
            rows = evaluation.per_house(_torch_threads_row).rows
        after = torch.get_num_threads()
    finally:
        torch.set_num_threads(own)
        evaluation.close()
    assert rows == [{"house": name, "threads": 1, "blas": {1}} for name in houses]
    assert after == 2  # the process's own count again afterwards


def test_worker_progress_reaches_the_parents_bar(micro, micro_world, monkeypatch, capsys):
    monkeypatch.delenv("PTM_NO_PROGRESS", raising=False)
    spec = _on_two_houses(micro_world, "table5")
    evaluation = Evaluation(micro, micro_world["root"], spec.scenes, workers=2, progress=True)
    try:
        run_experiment(spec, evaluation, PAPER)
        done, total = evaluation._bar.n, evaluation._bar.total
    finally:
        evaluation.close()
    # three controllers (C, C w/o delta p, and that with the visual fix), two houses, four distances
    assert done == total == 3 * 2 * (micro.training.table5_pairs_per_house // 4) * 4
    assert f"{total}/{total}" in capsys.readouterr().err


def _killed_mid_run(argv: list[str], wait_for_children: int) -> list:
    """Start `ptm ARGV`, kill -9 it once it has `wait_for_children` child processes, and return those children
    still running a few seconds later."""
    process = subprocess.Popen(
        [sys.executable, "-m", "ptm.cli", *argv], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    parent = psutil.Process(process.pid)
    deadline = time.monotonic() + 60
    children = []
    while len(children) < wait_for_children and time.monotonic() < deadline and process.poll() is None:
        time.sleep(0.05)
        children = parent.children(recursive=True)
    assert process.poll() is None, "the verb ended before it could be killed"
    assert len(children) >= wait_for_children, "the verb started no worker pool"
    time.sleep(1.0)  # the workers are busy
    children = parent.children(recursive=True)
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    _, alive = psutil.wait_procs(children, timeout=10)
    left = [child for child in alive if child.status() != psutil.STATUS_ZOMBIE]
    for child in left:
        child.kill()
    return left


@pytest.mark.slow  # worker processes, a server or a sweep: not in the fast loop
def test_a_verb_killed_mid_pool_leaves_no_worker_running(micro_world, tmp_path):
    data = tmp_path / "data"
    shutil.copytree(micro_world["envs"], data / "envs")  # truth to build again, in two worker processes
    left = _killed_mid_run(
        [
            "truth",
            *micro_cli(data),
            "--workers",
            "2",
            "--quiet",
        ],
        wait_for_children=3,
    )
    assert left == []
