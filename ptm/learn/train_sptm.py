"""`ptm train sptm_retrieval` and `ptm train sptm_locomotion`: SPTM's own networks, trained SPTM's way on
the forward view."""

from __future__ import annotations

from pathlib import Path
from typing import Any, cast

import numpy as np
import pandas as pd

from ptm.config import Params
from ptm.data.ground_truth import GroundTruth
from ptm.data.observations import load_runs, load_sequence
from ptm.data.truth import load_truths
from ptm.learn import samples as sampling
from ptm.learn.fitting import end_to_end, finish, fit, initial_encoder, last_metrics, rng_for, view_source
from ptm.learn.modules import PairModule, PairSpec, SamplesDataModule
from ptm.learn.own_cache import write_own_tables
from ptm.models.networks import ViewEncoder
from ptm.sim.house import split_houses


def training_runs(explore_dir: Path, house: str, frames: str) -> list[pd.DataFrame]:
    """The runs of frames SPTM's networks learn from in one house (`networks.sptm.frames`): every exploration
    sequence and expert trajectory, or the first exploration sequence alone."""
    return load_runs(explore_dir, house) if frames == "every_run" else [load_sequence(explore_dir, house, 0)]


def run_shares(runs: list[pd.DataFrame], min_frames: int = 2) -> np.ndarray:
    """Each run's share of a house's samples: its share of the frames from which a sample can start, among the
    runs of at least `min_frames` frames (shorter ones get none)."""
    starts = np.array([len(rows) - 1 if len(rows) >= max(min_frames, 2) else 0 for rows in runs], dtype=float)
    return starts / starts.sum()


def retrieval_and_locomotion_samples(
    params: Params,
    data_dir: Path,
    names: list[str],
    truths: list[GroundTruth],
    network: str,
    rng: np.random.Generator,
    total: int | None = None,
) -> sampling.Samples:
    """`network`'s samples (`sptm_retrieval` or `sptm_locomotion`) from the runs of the houses `names`, `total`
    of them (default `training.head_samples`) shared between the houses."""
    networks = params.networks
    total = params.training.head_samples if total is None else total
    # a retrieval pair's first frame needs frames networks.sptm.negative_gap_steps away on either side of it: runs
    # shorter than twice that (the expert trajectories) would give positives alone
    shortest = 2 * networks.sptm.negative_gap_steps if network == "sptm_retrieval" else 2
    parts = []
    for index, (truth, name) in enumerate(zip(truths, names)):
        runs = training_runs(Path(data_dir) / "explore", name, networks.sptm.frames)
        counts = rng.multinomial(len(range(index, total, len(names))), run_shares(runs, shortest))
        for rows, count in zip(runs, counts):
            if not count:
                continue
            if network == "sptm_retrieval":
                parts.append(
                    sampling.sptm_retrieval_samples(
                        truth,
                        index,
                        rows,
                        int(count),
                        networks.heading_bins,
                        networks.sptm.horizon_steps,
                        networks.sptm.negative_gap_steps,
                        rng,
                    )
                )
            else:
                parts.append(
                    sampling.sptm_locomotion_samples(
                        truth, index, rows, int(count), networks.heading_bins, networks.sptm.action_horizon, rng
                    )
                )
    return sampling.Samples.concat(parts)


def _sptm_module(params: Params, network: str, pixels: bool) -> PairModule:
    """SPTM's retrieval network (one logit) or locomotion network (three actions) over the front view, through an
    encoder of its own with `pixels`."""
    networks = params.networks
    return PairModule(
        PairSpec(
            network,
            1,
            networks.embedding,
            networks.hidden,
            1 if network == "sptm_retrieval" else 3,
            encoder_width=networks.encoder_width,
            end_to_end=pixels,
            learning_rate=params.training.learning_rate,
            siamese=network == "sptm_retrieval" and networks.sptm.retrieval_top == "siamese",
            augment=pixels,
        )
    )


def train_sptm(params: Params, data_dir: Path, network: str) -> dict[str, Any]:
    """SPTM's retrieval (temporal closeness) or locomotion (action to a frame ahead) network on forward views."""
    training = params.training
    names = split_houses(data_dir, "train")
    truths = load_truths(params, data_dir, names)
    rng = rng_for(params, network)
    samples = retrieval_and_locomotion_samples(params, data_dir, names, truths, network, rng)
    val_names = split_houses(data_dir, "val")  # stops the fit once its validation loss stops falling, as R's and L's
    validation = retrieval_and_locomotion_samples(
        params,
        data_dir,
        val_names,
        load_truths(params, data_dir, val_names),
        network,
        rng,
        max(training.batch_size, training.head_samples // 10),
    )
    pixels = own_encoder(params)
    module = _sptm_module(params, network, pixels)
    initial_encoder(params, data_dir, module)
    source = view_source(params, data_dir, names, pixels)
    trainer = fit(
        params,
        data_dir,
        network,
        module,
        SamplesDataModule(
            samples,
            source,
            training.batch_size,
            validation,
            params.seed,
            view_source(params, data_dir, val_names, pixels),
        ),
        training.head_epochs,
    )
    summary = finish(
        params,
        data_dir,
        network,
        module,
        dict(module.hparams),
        {"network": network, "samples": len(samples), "own_encoder": pixels, **last_metrics(trainer)},
        trainer,
    )
    if pixels:  # navigation reads the network's views through its own encoder: cache them where it navigates
        encoder = cast(ViewEncoder, module.encoder)  # built with end_to_end
        write_own_tables(params, data_dir, network, encoder)
    return summary


def own_encoder(params: Params) -> bool:
    """Whether SPTM's networks train an encoder of their own on pixels (`networks.sptm.encoder: own`, or every
    network end to end)."""
    return end_to_end(params) or params.networks.sptm.encoder == "own"
