"""`ptm train sptm_retrieval` and `ptm train sptm_locomotion`: SPTM's own networks, trained SPTM's way on
the forward view."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ptm.config import Params
from ptm.data.observations import load_sequence
from ptm.data.truth import load_truths
from ptm.learn import samples as sampling
from ptm.learn.fitting import end_to_end, finish, fit, initial_encoder, last_metrics, rng_for, view_source
from ptm.learn.modules import PairModule, SamplesDataModule
from ptm.sim.house import split_houses


def train_sptm(params: Params, data_dir: Path, network: str) -> dict[str, Any]:
    """SPTM's retrieval (temporal closeness) or locomotion (action to a frame ahead) network on forward views."""
    training, networks = params.training, params.networks
    names = split_houses(data_dir, "train")
    truths = load_truths(params, data_dir, names)
    rng = rng_for(params, network)
    parts = []
    for index, (truth, name) in enumerate(zip(truths, names)):
        rows = load_sequence(Path(data_dir) / "explore", name, 0)
        count = len(range(index, training.head_samples, len(names)))
        if network == "sptm_retrieval":
            parts.append(
                sampling.sptm_retrieval_samples(
                    truth,
                    index,
                    rows,
                    count,
                    networks.heading_bins,
                    networks.sptm_horizon_steps,
                    networks.sptm_negative_gap_steps,
                    rng,
                )
            )
        else:
            parts.append(
                sampling.sptm_locomotion_samples(
                    truth, index, rows, count, networks.heading_bins, networks.sptm_action_horizon, rng
                )
            )
    samples = sampling.Samples.concat(parts)
    module = PairModule(
        network,
        1,
        networks.embedding,
        networks.hidden,
        1 if network == "sptm_retrieval" else 3,
        encoder_width=networks.encoder_width,
        end_to_end=end_to_end(params),
        learning_rate=training.learning_rate,
    )
    initial_encoder(params, data_dir, module)
    source = view_source(params, data_dir, names, end_to_end(params))
    trainer = fit(
        params,
        data_dir,
        network,
        module,
        SamplesDataModule(samples, source, training.batch_size, seed=params.seed),
        training.head_epochs,
    )
    return finish(
        params,
        data_dir,
        network,
        module,
        dict(module.hparams),
        {"network": network, "samples": len(samples), **last_metrics(trainer)},
        trainer,
    )
