"""`ptm train <net>`: each network of section 4.1 trained with Lightning, in the pipeline's order.

encoder (R's rotation task on pixels, end to end) -> embeddings (the frozen encoder's cache of every
lattice node and direction) -> c, c_nohint (imitation of the local oracle C, then actor-critic in the
simulator) -> l (labels from the trained C's own rollouts) ; r ; locator (C's visual fix) ; sptm_retrieval ;
sptm_locomotion. Each network's training lives in its own module (`train_rotation`, `train_control`,
`train_reach`, `train_locator`, `train_sptm`); what they share is in `fitting`. The registry names them as
"module:function" and imports a trainer only when it runs, so that reading it (`ptm --help`) needs no torch.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ptm.config import Params
from ptm.errors import InputError
from ptm.parallel import torch_threads


@dataclass(frozen=True)
class Trainer:
    """The function that trains a network: "module:function" under ptm.learn, called with the network's name
    when `by_name` (one function training two networks)."""

    target: str
    by_name: bool = False


TRAINERS: dict[str, Trainer] = {  # every network, in the pipeline's order
    "encoder": Trainer("train_rotation:train_rotation", by_name=True),
    "embeddings": Trainer("train_rotation:build_embeddings"),
    "c": Trainer("train_control:train_controller", by_name=True),
    "c_nohint": Trainer("train_control:train_controller", by_name=True),
    "l": Trainer("train_reach:train_reachability"),
    "r": Trainer("train_rotation:train_rotation", by_name=True),
    "locator": Trainer("train_locator:train_locator_network"),
    "sptm_retrieval": Trainer("train_sptm:train_sptm", by_name=True),
    "sptm_locomotion": Trainer("train_sptm:train_sptm", by_name=True),
}


def train(params: Params, data_dir: Path, network: str) -> dict[str, Any]:
    """Train one network (or build the embedding cache) and return its summary.

    Torch's global generator is seeded first: modules draw their initial weights when they are built,
    before `fit` seeds again for the data order. It runs on `training.threads` torch threads (0: as many as
    torch takes by default); the rollouts and episodes inside it keep their own one thread (`STEP_THREADS`).
    """
    if network not in TRAINERS:
        raise InputError(f"unknown network {network!r} (have {', '.join(TRAINERS)})")
    import pytorch_lightning as pl
    import torch

    trainer = TRAINERS[network]
    module, function = trainer.target.split(":")
    run = getattr(importlib.import_module(f"ptm.learn.{module}"), function)
    pl.seed_everything(params.seed, workers=True, verbose=False)
    with torch_threads(params.training.threads or torch.get_num_threads()):
        return run(params, data_dir, network) if trainer.by_name else run(params, data_dir)
