"""`ptm train encoder`, `ptm train r` and `ptm train embeddings`: R's rotation task (with the encoder's
reach and depth tasks beside it), and the frozen encoder's cache of every lattice node and direction."""

from __future__ import annotations

from pathlib import Path
from typing import Any, cast

import numpy as np
from tqdm import tqdm

from ptm.config import Params
from ptm.data.ground_truth import GroundTruth
from ptm.data.obs_store import ObservationStore
from ptm.data.truth import load_truths
from ptm.io import ArtifactError
from ptm.learn import samples as sampling
from ptm.learn.embeddings import encode_house
from ptm.learn.fitting import end_to_end, finish, fit, initial_encoder, last_metrics, rng_for, view_source
from ptm.learn.held_out import rotation_quality
from ptm.learn.modules import R_VIEWS, REACH_VIEWS, RotationModule, RotationSpec, SamplesDataModule
from ptm.learn.own_cache import write_own_tables
from ptm.learn.store import embedding_path, embedding_tables, encoder_digest, load_weights, weights_path
from ptm.models.l_curve import load_curve
from ptm.models.networks import ViewEncoder
from ptm.progress import quiet
from ptm.sim.camera import ViewCutter
from ptm.sim.house import all_houses, split_houses


def _per_house(count: int, houses: int) -> list[int]:
    """`count` samples dealt round `houses` houses: how many each gets."""
    return [len(range(index, count, houses)) for index in range(houses)]


def rotation_set(
    params: Params,
    data_dir: Path,
    split: str,
    count: int,
    salt: str,
    truths: list[GroundTruth] | None = None,
    reach: bool = False,
    depth: bool = False,
) -> tuple[list[str], sampling.Samples]:
    """R's samples over a split's houses; with `reach`, each carries the encoder's reach pair too, and with
    `depth` its views' depth labels."""
    houses = split_houses(data_dir, split)
    rng = rng_for(params, "r", salt)
    truths = truths or load_truths(params, data_dir, houses)
    parts = [
        sampling.rotation_samples(
            truth,
            index,
            size,
            params.networks.heading_bins,
            params.networks.r_rounds,
            params.networks.r_pair_distance_m,
            rng,
        )
        for index, (truth, size) in enumerate(zip(truths, _per_house(count, len(houses))))
    ]
    samples = sampling.Samples.concat(parts)
    if reach:
        samples = _with_reach_pairs(params, data_dir, truths, samples, salt)
    return houses, _with_depths(params, truths, samples) if depth else samples


def _with_depths(params: Params, truths: list[GroundTruth], samples: sampling.Samples) -> sampling.Samples:
    """The samples with R's five views' depth labels appended to `extra` (the encoder's depth task)."""
    networks = params.networks
    depths = sampling.view_depths(
        truths,
        samples.requests[:, :R_VIEWS],
        networks.heading_bins,
        params.camera.view_fov_deg,
        networks.encoder_depth_bins,
        networks.encoder_depth_max_m,
    )
    return sampling.Samples(
        samples.requests, np.concatenate([samples.extra, depths], axis=1), samples.labels, samples.rounds
    )


def _with_reach_pairs(
    params: Params, data_dir: Path, truths: list[GroundTruth], samples: sampling.Samples, salt: str
) -> sampling.Samples:
    """R's samples, each with a lattice pair of the same houses appended for the encoder's reach task:
    its two panoramas' network views after R's five, and the oracle L's calibrated curve as its label."""
    curve, rng = load_curve(params, data_dir), rng_for(params, "encoder", f"reach{salt}")
    pairs = sampling.Samples.concat(
        [
            sampling.reach_curve_samples(
                truth,
                index,
                size,
                params.networks.heading_bins,
                REACH_VIEWS,
                curve,
                params.oracle.calibration_max_distance_m,
                rng,
            )
            for index, (truth, size) in enumerate(zip(truths, _per_house(len(samples), len(truths))))
        ]
    )
    return sampling.Samples(
        np.concatenate([samples.requests, pairs.requests], axis=1),
        pairs.labels[:, None],
        samples.labels,
        samples.rounds,
    )


def rotation_module(params: Params, end_to_end: bool, pretrain: bool = False) -> RotationModule:
    """R as the params size it (`pretrain`: the encoder's training, with its extra tasks and colour jitter)."""
    networks = params.networks
    return RotationModule(
        RotationSpec(
            networks.embedding,
            networks.hidden,
            networks.r_rounds,
            networks.heading_bins,
            networks.encoder_width,
            end_to_end,
            params.training.learning_rate,
            contrastive=networks.contrastive_weight if pretrain else 0.0,
            augment=pretrain,
            matched_views=1 if pretrain else networks.r_matched_views,
            reach=networks.encoder_reach_weight if pretrain else 0.0,
            depth=networks.encoder_depth_weight if pretrain else 0.0,
            depth_bins=networks.encoder_depth_bins,
        )
    )


def train_rotation(params: Params, data_dir: Path, network: str) -> dict[str, Any]:
    """R (and, as `encoder`, R's task on pixels training the shared encoder)."""
    training = params.training
    pretrain = network == "encoder"
    pixels = pretrain or end_to_end(params)
    count, epochs = (
        (training.encoder_samples, training.encoder_epochs)
        if pretrain
        else (training.head_samples, training.head_epochs)
    )
    reach = pretrain and params.networks.encoder_reach_weight > 0
    depth = pretrain and params.networks.encoder_depth_weight > 0
    houses, train_set = rotation_set(params, data_dir, "train", count, "train", reach=reach, depth=depth)
    val_houses, val_set = rotation_set(
        params, data_dir, "val", max(training.batch_size, count // 10), "val", reach=reach, depth=depth
    )
    module = rotation_module(params, pixels, pretrain)
    if not pretrain:
        initial_encoder(params, data_dir, module)
    data = SamplesDataModule(
        train_set,
        view_source(params, data_dir, houses, pixels),
        training.batch_size,
        val_set,
        params.seed,
        view_source(params, data_dir, val_houses, pixels),
    )
    trainer = fit(params, data_dir, network, module, data, epochs)
    summary = {
        "network": network,
        "samples": len(train_set),
        "epochs": epochs,
        "pixels": pixels,
        **last_metrics(trainer),
    }
    if not pixels:
        test_houses = split_houses(data_dir, "test")
        tables = embedding_tables(params, data_dir, test_houses)
        summary["test_houses"] = rotation_quality(
            module, load_truths(params, data_dir, test_houses), [tables[name] for name in test_houses], params
        )
    if pretrain:
        encoder = cast(ViewEncoder, module.encoder)  # the encoder's training builds R around one
        return finish(
            params,
            data_dir,
            "encoder",
            encoder,
            {"embedding": params.networks.embedding, "width": params.networks.encoder_width},
            summary,
            trainer,
        )
    summary = finish(params, data_dir, "r", module, dict(module.hparams), summary, trainer)
    if pixels:  # R reads its views through its own encoder in navigation: cache them
        write_own_tables(params, data_dir, "r", cast(ViewEncoder, module.encoder))
    return summary


def build_embeddings(params: Params, data_dir: Path) -> dict[str, Any]:
    """The frozen encoder's cache for every house (a house already cached with this encoder is kept)."""
    encoder = load_weights(weights_path(data_dir, "encoder"), "encoder", ViewEncoder)
    digest = encoder_digest(data_dir)
    houses = all_houses(data_dir)
    cutter, bins = ViewCutter(params.camera), params.networks.heading_bins
    stores = {name: ObservationStore.open(Path(data_dir) / "obs" / name) for name in houses}
    bar = tqdm(total=sum(store.index["nodes"] for store in stores.values()), desc="embed", unit="node", disable=quiet())
    done = []
    for name, store in stores.items():
        path = embedding_path(data_dir, name)
        try:
            embedding_tables(params, data_dir, [name])
            bar.update(store.index["nodes"])
        except (ArtifactError, FileNotFoundError, KeyError, ValueError):
            encode_house(encoder, store, cutter, bins, path, digest, progress=bar)
            done.append(name)
    bar.close()
    return {
        "houses": len(houses),
        "encoded": done,
        "bins": bins,
        "views": int(sum(store.index["nodes"] for store in stores.values()) * bins),
    }
