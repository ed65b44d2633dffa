"""Houses in worker processes: the same rows, figures and progress as one process."""

import pandas as pd
import pytest

from ptm.experiments.common import Evaluation
from ptm.experiments.paper import load_paper
from ptm.experiments.registry import run_experiment
from ptm.experiments.spec import load_experiment
from tests.conftest import REPO

PAPER = load_paper(REPO / "reports" / "paper.yaml")


def _on_two_houses(micro_world, name):
    """An experiment on micro's test house and its validation house (micro has one test house)."""
    spec = load_experiment(REPO / "experiments" / f"{name}.yaml")
    return spec.model_copy(update={"scenes": [micro_world["houses"][-1], micro_world["validation"][0]]})


@pytest.mark.slow  # worker processes, a server or a sweep: not in the fast loop
@pytest.mark.parametrize("name", ["table5", "figure4", "figure5"])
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


def test_worker_progress_reaches_the_parents_bar(micro, micro_world, monkeypatch, capsys):
    monkeypatch.delenv("PTM_NO_PROGRESS", raising=False)
    spec = _on_two_houses(micro_world, "table5")
    evaluation = Evaluation(micro, micro_world["root"], spec.scenes, workers=2, progress=True)
    try:
        run_experiment(spec, evaluation, PAPER)
        done, total = evaluation._bar.n, evaluation._bar.total
    finally:
        evaluation.close()
    assert done == total == 2 * 2 * (micro.training.table5_pairs_per_house // 4) * 4
    assert f"{total}/{total}" in capsys.readouterr().err
