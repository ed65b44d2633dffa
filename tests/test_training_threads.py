"""`training.threads`: a training runs its sums on that many torch threads, whatever the machine's default,
and the process gets its own count back after it."""

import shutil

import pytest
import torch

from ptm.config import load_params
from ptm.learn.train import train
from ptm.tracking.runs import tracking_at
from tests.conftest import REPO


@pytest.mark.parametrize("threads, expected", [(1, 1), (0, 2)])
def test_a_training_runs_on_the_threads_params_name(micro_world, tmp_path, threads, expected):
    data = tmp_path / "data"
    shutil.copytree(micro_world["root"], data)
    params = load_params(
        REPO / "params.yaml",
        "micro",
        [f"training.threads={threads}", "training.encoder_samples=64", "training.encoder_epochs=1"],
    )
    before = torch.get_num_threads()
    torch.set_num_threads(2)  # the default of a 2-core machine, set here so the test reads the same on any machine
    try:
        with tracking_at(f"sqlite:///{tmp_path / 'mlflow.db'}"):
            summary = train(params, data, "encoder")
        assert summary["torch_threads"] == expected
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)
