"""`ptm train <net>`: each network of section 4.1 trained with Lightning, in the pipeline's order.

encoder (R's rotation task on pixels, end to end) -> embeddings (the frozen encoder's cache of every
lattice node and direction) -> c, c_nohint (imitation of the local oracle C, then actor-critic in the
simulator) -> l (labels from the trained C's own rollouts) ; r ; locator (C's visual fix) ; sptm_retrieval ;
sptm_locomotion. Each network's training lives in its own module (`train_rotation`, `train_control`,
`train_reach`, `train_locator`, `train_sptm`); what they share is in `fitting`.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import pytorch_lightning as pl

from ptm.config import Params
from ptm.errors import InputError
from ptm.learn.train_control import train_controller
from ptm.learn.train_locator import train_locator_network
from ptm.learn.train_reach import train_reachability
from ptm.learn.train_rotation import build_embeddings, train_rotation
from ptm.learn.train_sptm import train_sptm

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
