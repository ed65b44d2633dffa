"""What every network's training shares: seeded generators, the Lightning trainer (MLflow logger, checkpoints,
early stopping), resuming an interrupted fit, and the finished network's weights and summary.

Every fit is seeded, logs to MLflow (the pipeline's sqlite store), checkpoints `last.ckpt` and resumes
from it when a killed stage runs again; the finished network is `<data>/models/<net>/weights.pt`.
A fit with a validation set (R and the encoder: the `val` houses' pairs; L: a tenth of its labels, by pair)
stops once its validation loss has not fallen for `training.patience` epochs and keeps its best epoch's
weights (`kept_epoch` in the summary); C's actor-critic keeps its update with the highest success on the
validation house (`keep_best`).
"""

from __future__ import annotations

import hashlib
import json
import logging
import shutil
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np
import pytorch_lightning as pl
import torch
from pytorch_lightning.callbacks import EarlyStopping, ModelCheckpoint
from pytorch_lightning.loggers import MLFlowLogger

from ptm.config import Params
from ptm.data.obs_store import ObservationStore
from ptm.io import read_json, sha256_file, write_json_atomic
from ptm.learn.modules import ViewsModule
from ptm.learn.store import embedding_tables, encoder_digest, load_weights, model_dir, save_weights, weights_path
from ptm.learn.views import CachedViews, PixelViews, ViewSource
from ptm.models.networks import ViewEncoder
from ptm.progress import quiet
from ptm.sim.camera import ViewCutter
from ptm.tracking.models import DIGEST_TAG, Exportable, register_network
from ptm.tracking.runs import EXPERIMENT, run_tags, tracking_uri

LOG = logging.getLogger(__name__)


def rng_for(params: Params, network: str, salt: str = "") -> np.random.Generator:
    """A generator seeded by the run's seed and the network's name."""
    return np.random.default_rng(
        np.random.SeedSequence(params.seed, spawn_key=(zlib.crc32(f"{network}{salt}".encode()),))
    )


def make_trainer(
    params: Params,
    data_dir: Path,
    network: str,
    max_epochs: int = 1,
    every_n_train_steps: int | None = None,
    callbacks: list[pl.Callback] | None = None,
    **options: Any,
) -> pl.Trainer:
    """A Trainer with the params' hardware, MLflow logging and resumable checkpoints in `models/<net>/`
    (`options`: further Trainer arguments)."""
    training = params.training
    logger = MLFlowLogger(
        experiment_name=EXPERIMENT,
        tracking_uri=tracking_uri(),
        run_name=f"train-{network}-{params.profile}",
        tags={**run_tags(f"train@{network}", params, "learned"), "encoder": training.encoder},
    )
    checkpoint = ModelCheckpoint(
        dirpath=model_dir(data_dir, network) / "checkpoints",
        save_last=True,
        save_top_k=0,
        every_n_train_steps=every_n_train_steps,
    )
    return pl.Trainer(
        accelerator=training.accelerator,
        devices=training.devices,
        strategy=training.strategy,
        num_nodes=training.num_nodes,
        precision=cast(Any, training.precision),  # a string Lightning checks (its Literal names the values)
        max_epochs=max_epochs,
        logger=logger,
        callbacks=[checkpoint, *(callbacks or [])],
        deterministic=True,
        enable_progress_bar=not quiet(),
        enable_model_summary=False,
        log_every_n_steps=5,
        default_root_dir=str(model_dir(data_dir, network)),
        **options,
    )


def training_key(params: Params, data_dir: Path, network: str, module: pl.LightningModule) -> str:
    """What a checkpoint was trained under: the params that shape training, the module's own hyper-parameters
    and the encoder it builds on."""
    encoder = encoder_digest(data_dir) if network != "encoder" else ""
    architecture = hashlib.sha256(json.dumps(dict(module.hparams), sort_keys=True, default=str).encode()).hexdigest()
    return (
        f"{params.section_hash('seed', 'camera', 'networks', 'training', 'oracle', 'motion')}-"
        f"{architecture[:16]}-{encoder[:16]}"
    )


def resumable_checkpoint(params: Params, data_dir: Path, network: str, module: pl.LightningModule) -> Path | None:
    """`last.ckpt` of an interrupted run under the same training key; stale checkpoints are removed.

    A finished fit removes its checkpoints (`finish`), so only an interrupted one is ever resumed.
    """
    folder = model_dir(data_dir, network) / "checkpoints"
    key_file, key = folder / "key.json", training_key(params, data_dir, network, module)
    if folder.is_dir() and (not key_file.is_file() or read_json(key_file).get("key") != key):
        shutil.rmtree(folder)
    folder.mkdir(parents=True, exist_ok=True)
    write_json_atomic(key_file, {"key": key})
    last = folder / "last.ckpt"
    if not last.is_file():
        return None
    try:
        torch.load(last, map_location="cpu", weights_only=True)
    except Exception as exc:  # any unreadable file (a truncated zip, a foreign pickle) is discarded
        LOG.warning(
            "%s: unreadable checkpoint (%s: %s), discarded; %s trains from the start",
            last,
            type(exc).__name__,
            str(exc).splitlines()[0] if str(exc) else "",
            network,
        )
        last.unlink()
        return None
    return last


@dataclass(frozen=True)
class Saving:
    """How a fit checkpoints: every so many training steps (None: per epoch), and which validation it keeps
    (`keep_best`: a logged metric and "min" or "max"; None: the last, or the best `val_loss` when it stops early)."""

    every_n_train_steps: int | None = None
    keep_best: tuple[str, str] | None = None


def fit(
    params: Params,
    data_dir: Path,
    network: str,
    module: pl.LightningModule,
    datamodule=None,
    max_epochs: int = 1,
    saving: Saving = Saving(),
    callbacks: list[pl.Callback] | None = None,
    **options: Any,
) -> pl.Trainer:
    """Fit, resuming from `last.ckpt` when an interrupted run of this stage (same params) left one
    (`options`: further Trainer arguments).

    A datamodule with a validation set, over several epochs, stops early on `val_loss` and keeps its best
    epoch; `saving.keep_best` (a logged metric and "min" or "max") keeps the best validation of a module that
    validates itself, without stopping early. Either way the summary gains `kept_epoch`, `kept_step` and
    `kept_<metric>`; every fit's metrics name the torch threads it ran on (`torch_threads`).
    """
    pl.seed_everything(params.seed, workers=True, verbose=False)
    last = resumable_checkpoint(params, data_dir, network, module)
    stopping = params.training.patience > 0 and max_epochs > 1 and getattr(datamodule, "validation", None) is not None
    monitor = ("val_loss", "min") if stopping else saving.keep_best
    extra = list(callbacks or [])
    if monitor is not None:
        best = ModelCheckpoint(
            dirpath=model_dir(data_dir, network) / "checkpoints",
            filename="best",
            monitor=monitor[0],
            mode=monitor[1],
            save_top_k=1,
        )
        extra.append(best)
    if stopping:
        extra.append(EarlyStopping(monitor="val_loss", mode="min", patience=params.training.patience))
    trainer = make_trainer(params, data_dir, network, max_epochs, saving.every_n_train_steps, extra, **options)
    if last is not None:
        LOG.info("%s: resuming from %s", network, last)
    trainer.fit(module, datamodule=datamodule, ckpt_path=str(last) if last is not None else None, weights_only=True)
    trainer.callback_metrics["torch_threads"] = torch.tensor(float(torch.get_num_threads()))  # what the sums ran on
    if monitor is not None:
        _restore_best(trainer, module, best, network, monitor)
    shutil.rmtree(model_dir(data_dir, network) / "checkpoints", ignore_errors=True)
    return trainer


def _restore_best(
    trainer: pl.Trainer, module: pl.LightningModule, best: ModelCheckpoint, network: str, monitor: tuple[str, str]
) -> None:
    """Load the best checkpoint's weights into `module`, its epoch, step and score into the trainer's metrics."""
    kept = torch.load(best.best_model_path, weights_only=True)
    score = cast(torch.Tensor, best.best_model_score)  # the best checkpoint just loaded has its score
    module.load_state_dict(kept["state_dict"])
    trainer.callback_metrics.update(
        {
            "kept_epoch": torch.tensor(float(kept["epoch"] + 1)),
            "kept_step": torch.tensor(float(kept["global_step"])),
            f"kept_{monitor[0]}": score.detach().cpu(),
        }
    )
    LOG.info(
        "%s: kept epoch %d of %d, step %d of %d (%s %s %.4f)",
        network,
        kept["epoch"] + 1,
        trainer.current_epoch,
        kept["global_step"],
        trainer.global_step,
        "lowest" if monitor[1] == "min" else "highest",
        monitor[0],
        float(score),
    )


def finish(
    params: Params,
    data_dir: Path,
    network: str,
    module: torch.nn.Module,
    hparams: dict[str, Any],
    summary: dict[str, Any],
    trainer: pl.Trainer,
) -> dict[str, Any]:
    """Write the network's weights and its summary (`models/<net>/summary.json`), and register the network in
    MLflow's model registry from the run of its last fit (`ptm.tracking.models`)."""
    path = weights_path(data_dir, network)
    save_weights(module, network, hparams, path)
    logger = cast(MLFlowLogger, trainer.logger)
    register_network(
        cast(str, logger.run_id),  # the fit has logged to it, so the run exists
        network,
        cast(Exportable, module),  # every network's module names the inputs to trace it with
        params.camera.view_size,
        {**run_tags(f"train@{network}", params, "learned"), DIGEST_TAG: sha256_file(path)},
    )
    write_json_atomic(model_dir(data_dir, network) / "summary.json", summary)
    return summary


def last_metrics(trainer: pl.Trainer) -> dict[str, float]:
    """The trainer's last logged values."""
    return {key: float(value) for key, value in trainer.callback_metrics.items()}


def view_source(params: Params, data_dir: Path, houses: list[str], pixels: bool) -> ViewSource:
    """Where training batches read their views: the houses' rendered pixels, or their cached embeddings."""
    if pixels:
        return PixelViews(
            [ObservationStore.open(Path(data_dir) / "obs" / name) for name in houses],
            ViewCutter(params.camera),
            params.networks.heading_bins,
        )
    tables = embedding_tables(params, data_dir, houses)
    return CachedViews([tables[name] for name in houses])


def end_to_end(params: Params) -> bool:
    """Whether the heads train through an encoder of their own on pixels (`training.encoder: end_to_end`)."""
    return params.training.encoder == "end_to_end"


def initial_encoder(params: Params, data_dir: Path, module: ViewsModule) -> None:
    """Start a module's own encoder (end to end) from the trained shared encoder's weights."""
    if module.encoder is not None:
        module.encoder.load_state_dict(
            load_weights(weights_path(data_dir, "encoder"), "encoder", ViewEncoder).state_dict()
        )
