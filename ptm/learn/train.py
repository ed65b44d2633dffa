"""`ptm train <net>`: each network of section 4.1 trained with Lightning, in the pipeline's order.

encoder (R's rotation task on pixels, end to end) -> embeddings (the frozen encoder's cache of every
lattice node and direction) -> c, c_nohint (imitation of the local oracle C, then actor-critic in the
simulator) -> l (labels from the trained C's own rollouts) ; r ; locator (C's visual fix) ; sptm_retrieval ;
sptm_locomotion. Each network's training lives in its own module (`train_rotation`, `train_control`,
`train_reach`, `train_locator`, `train_sptm`); what they share is in `fitting`.

`train_networks` trains several at once, one worker process per core, where they train on the CPU: C's
training keeps about one core busy (its simulator steps and small batches), so on a machine of two cores C and
C w/o delta p side by side take about as long as C alone, and the small heads that do not need C (R, the
locator, SPTM's two) train on the core C w/o delta p frees. Each process keeps to its share of the cores, so a
network's bytes depend on the threads it had (`threads_per_worker`), not on what trained beside it.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import pytorch_lightning as pl

from ptm.config import Params, TrainingParams
from ptm.errors import InputError
from ptm.learn.train_control import train_controller
from ptm.learn.train_locator import train_locator_network
from ptm.learn.train_reach import train_reachability
from ptm.learn.train_rotation import build_embeddings, train_rotation
from ptm.learn.train_sptm import train_sptm
from ptm.parallel import cpu_seconds, cpu_workers, pool_results, threads_per_worker
from ptm.progress import QUIET_ENV, SLOT_ENV

TRAINERS: dict[str, Callable[[Params, Path], dict[str, Any]]] = {  # every network, in the pipeline's order
    "encoder": partial(train_rotation, network="encoder"),
    "embeddings": build_embeddings,
    "c": partial(train_controller, network="c"),
    "c_nohint": partial(train_controller, network="c_nohint"),
    "l": train_reachability,
    "r": partial(train_rotation, network="r"),
    "locator": train_locator_network,
    "sptm_retrieval": partial(train_sptm, network="sptm_retrieval"),
    "sptm_locomotion": partial(train_sptm, network="sptm_locomotion"),
}


def train(params: Params, data_dir: Path, network: str) -> dict[str, Any]:
    """Train one network (or build the embedding cache) and return its summary.

    Torch's global generator is seeded first: modules draw their initial weights when they are built,
    before `fit` seeds again for the data order.
    """
    if network not in TRAINERS:
        raise InputError(f"unknown network {network!r} (have {', '.join(TRAINERS)})")
    pl.seed_everything(params.seed, workers=True, verbose=False)
    return TRAINERS[network](params, data_dir)


@dataclass(frozen=True)
class TrainedNetwork:
    """One network's training summary and the wall and CPU seconds its training took."""

    network: str
    summary: dict[str, Any]
    wall_s: float
    cpu_s: float


def trains_on_cpu(training: TrainingParams) -> bool:
    """Whether Lightning trains on this machine's CPU (`accelerator` cpu, or auto without a GPU)."""
    if training.accelerator == "cpu":
        return True
    import torch

    return training.accelerator == "auto" and not torch.cuda.is_available()


def train_networks(params: Params, data_dir: Path, networks: Sequence[str]) -> list[TrainedNetwork]:
    """Train each of `networks` (as `train` does), taken in their order: side by side on the `parallel`
    backend's workers, one per core (at most one per network), where there are several and they train on the
    CPU; else one after the other here (a GPU's trainings, or Lightning's strategies over several devices, keep
    the devices to themselves)."""
    unknown = [network for network in networks if network not in TRAINERS]
    if unknown or len(set(networks)) < len(networks):
        raise InputError(f"networks {', '.join(networks)}: expected distinct names among {', '.join(TRAINERS)}")
    if len(networks) == 1 or not trains_on_cpu(params.training):
        return [timed_train(params, data_dir, network) for network in networks]
    _create_experiment()
    environment = {name: os.environ[name] for name in ("MLFLOW_TRACKING_URI", QUIET_ENV) if name in os.environ}
    calls = [(params, data_dir, network, {**environment, SLOT_ENV: str(slot)}) for slot, network in enumerate(networks)]
    workers = min(len(networks), cpu_workers())
    return pool_results(
        _train_beside, calls, workers, ["ptm.learn.train"], threads_per_worker(workers), lambda c: None, params.parallel
    )


def timed_train(params: Params, data_dir: Path, network: str) -> TrainedNetwork:
    """`train`, with the wall and CPU seconds it took."""
    started, cpu_started = time.perf_counter(), cpu_seconds()
    summary = train(params, data_dir, network)
    return TrainedNetwork(network, summary, time.perf_counter() - started, cpu_seconds() - cpu_started)


def _train_beside(params: Params, data_dir: Path, network: str, environment: dict[str, str]) -> TrainedNetwork:
    """In a worker: `timed_train` with the driver's tracking store, its bars' setting and this network's bar slot."""
    os.environ.update(environment)
    return timed_train(params, data_dir, network)


def _create_experiment() -> None:
    """The project's MLflow experiment, made once here so that trainings side by side do not race to make it."""
    from mlflow.tracking import MlflowClient

    from ptm.tracking.runs import EXPERIMENT, tracking_uri

    client = MlflowClient(tracking_uri())
    if client.get_experiment_by_name(EXPERIMENT) is None:
        client.create_experiment(EXPERIMENT)
