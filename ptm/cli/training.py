"""`ptm train NETWORK`: one network of section 4.1, or the frozen encoder's embedding cache."""

from __future__ import annotations

import argparse

from ptm.cli.output import emit
from ptm.cli.verb import Verb
from ptm.config import Params
from ptm.learn.train import TRAINERS


def _arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("network", choices=list(TRAINERS), help=f"in pipeline order: {', '.join(TRAINERS)}")


def run_train(args: argparse.Namespace, params: Params) -> str | None:
    """Train one network (or build the embedding cache); write metrics/train-<net>.json."""
    from ptm.learn.train import train

    return emit(train(params, args.data, args.network), f"train-{args.network}", args)


VERBS = (
    Verb(
        "train",
        "train one network of section 4.1 (Lightning)",
        """Trains one network with Lightning, seeded and deterministic; its curves go to MLflow (run
        `train-<net>-<profile>`), it checkpoints `last.ckpt` as it runs and resumes from it, and the finished
        network is `data/models/<net>/weights.pt`, also logged as an MLflow model and registered as `ptm-<net>`.

        - `encoder`: the shared 5-layer CNN, end to end on pixels on R's rotation task plus an InfoNCE loss.
        - `embeddings`: the frozen encoder's cache, every lattice node x `networks.heading_bins` directions.
        - `c`, `c_nohint`: C with and without delta p; it imitates the local oracle C (DAgger), then advantage
          actor-critic refines it on `ptm/LocalControl-v0` and keeps its best update on the validation house.
        - `l`: L on labels from the trained C's own rollouts, calibrated as C's success probability.
        - `r`: R, three rounds of 4-way narrowing on the cache.
        - `locator`: C's visual fix (ours), which places a near target in sight from the two panoramas.
        - `sptm_retrieval`, `sptm_locomotion`: SPTM's own networks, trained SPTM's way on forward views.

        Writes `data/models/<net>/` (`data/embeddings/<house>.npz` for `embeddings`),
        `metrics/train-<net>.json`.""",
        _arguments,
        run_train,
    ),
)
