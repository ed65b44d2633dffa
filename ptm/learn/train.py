"""`ptm train <net>`: each network of section 4.1 trained with Lightning, in the pipeline's order.

encoder (R's rotation task on pixels, end to end) -> embeddings (the frozen encoder's cache of every
lattice node and direction) -> c, c_nohint (imitation of the local oracle C, then actor-critic in the
simulator) -> l (labels from the trained C's own rollouts) ; r ; sptm_retrieval ; sptm_locomotion.
Every fit is seeded, logs to MLflow (the pipeline's sqlite store), checkpoints `last.ckpt` and resumes
from it when a killed stage runs again; the finished network is `<data>/models/<net>/weights.pt`.
A fit with a validation set (R and the encoder: the `val` houses' pairs; L: a tenth of its labels, by pair)
stops once its validation loss has not fallen for `training.patience` epochs and keeps its best epoch's
weights (`kept_epoch` in the summary): on tiny, L's and R's validation losses were lowest after the first
of six epochs and rose after it.
"""

from __future__ import annotations

import hashlib
import json
import logging
import shutil
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytorch_lightning as pl
from pytorch_lightning.callbacks import EarlyStopping, ModelCheckpoint
from pytorch_lightning.loggers import MLFlowLogger
import torch
from tqdm import tqdm

from ptm.config import Params
from ptm.data.ground_truth import GroundTruth
from ptm.data.obs_store import ObservationStore
from ptm.data.observations import load_sequence
from ptm.data.truth import load_truths
from ptm.errors import InputError
from ptm.io import ArtifactError, read_json, sha256_file, write_bytes_atomic, write_json_atomic
from ptm.learn import samples as sampling
from ptm.learn.actor_critic import ActorCriticModule
from ptm.learn.control_env import ControlHouse, LocalControlEnv, open_control_houses
from ptm.learn.embeddings import encode_house
from ptm.learn.imitation import ImitationData
from ptm.learn.modules import R_VIEWS, REACH_VIEWS, PairModule, RotationModule, SamplesDataModule
from ptm.learn.quality import reachability_auc, rotation_quality
from ptm.learn.parallel_rollouts import RolloutSetting, run_pairs_in_workers
from ptm.learn.rollouts import Pair, draw_pairs
from ptm.learn.store import (embedding_path, embedding_tables, encoder_digest, load_weights, model_dir,
                             save_weights, weights_path)
from ptm.learn.views import CachedViews, PixelViews, ViewSource
from ptm.models.calibration import load_curve
from ptm.models.networks import ViewEncoder
from ptm.parallel import cpu_workers
from ptm.progress import quiet
from ptm.sim.camera import ViewCutter
from ptm.sim.house import all_houses, split_houses
from ptm.tracking.runs import EXPERIMENT, run_tags, tracking_uri

LOG = logging.getLogger(__name__)
LABELS = "l_labels.parquet"


def rng_for(params: Params, network: str, salt: str = "") -> np.random.Generator:
    """A generator seeded by the run's seed and the network's name."""
    return np.random.default_rng(np.random.SeedSequence(params.seed, spawn_key=(zlib.crc32(f"{network}{salt}".encode()),)))


def make_trainer(params: Params, data_dir: Path, network: str, max_epochs: int = 1,
                 every_n_train_steps: int | None = None, callbacks: list[pl.Callback] | None = None,
                 **options: Any) -> pl.Trainer:
    """A Trainer with the params' hardware, MLflow logging and resumable checkpoints in `models/<net>/`
    (`options`: further Trainer arguments)."""
    training = params.training
    logger = MLFlowLogger(experiment_name=EXPERIMENT, tracking_uri=tracking_uri(), run_name=f"train-{network}-{params.profile}",
                          tags={**run_tags(f"train@{network}", params, "learned"), "encoder": training.encoder})
    checkpoint = ModelCheckpoint(dirpath=model_dir(data_dir, network) / "checkpoints", save_last=True,
                                 save_top_k=0, every_n_train_steps=every_n_train_steps)
    return pl.Trainer(accelerator=training.accelerator, devices=training.devices, strategy=training.strategy,
                      num_nodes=training.num_nodes, precision=training.precision, max_epochs=max_epochs,
                      logger=logger, callbacks=[checkpoint, *(callbacks or [])], deterministic=True, enable_progress_bar=not quiet(),
                      enable_model_summary=False, log_every_n_steps=5, default_root_dir=str(model_dir(data_dir, network)),
                      **options)


def training_key(params: Params, data_dir: Path, network: str, module: pl.LightningModule) -> str:
    """What a checkpoint was trained under: the params that shape training, the module's own hyper-parameters
    and the encoder it builds on."""
    encoder = encoder_digest(data_dir) if network != "encoder" else ""
    architecture = hashlib.sha256(json.dumps(dict(module.hparams), sort_keys=True, default=str).encode()).hexdigest()
    return (f"{params.section_hash('seed', 'camera', 'networks', 'training', 'oracle', 'motion')}-"
            f"{architecture[:16]}-{encoder[:16]}")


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
        LOG.warning("%s: unreadable checkpoint (%s: %s), discarded; %s trains from the start", last,
                    type(exc).__name__, str(exc).splitlines()[0] if str(exc) else "", network)
        last.unlink()
        return None
    return last


def fit(params: Params, data_dir: Path, network: str, module: pl.LightningModule, datamodule=None,
        max_epochs: int = 1, every_n_train_steps: int | None = None,
        callbacks: list[pl.Callback] | None = None, **options: Any) -> pl.Trainer:
    """Fit, resuming from `last.ckpt` when an interrupted run of this stage (same params) left one
    (`options`: further Trainer arguments)."""
    pl.seed_everything(params.seed, workers=True, verbose=False)
    last = resumable_checkpoint(params, data_dir, network, module)
    selecting = (params.training.patience > 0 and max_epochs > 1
                 and getattr(datamodule, "validation", None) is not None)
    extra = list(callbacks or [])
    if selecting:
        best = ModelCheckpoint(dirpath=model_dir(data_dir, network) / "checkpoints", filename="best",
                               monitor="val_loss", mode="min", save_top_k=1)
        extra += [best, EarlyStopping(monitor="val_loss", mode="min", patience=params.training.patience)]
    trainer = make_trainer(params, data_dir, network, max_epochs, every_n_train_steps, extra, **options)
    if last is not None:
        LOG.info("%s: resuming from %s", network, last)
    trainer.fit(module, datamodule=datamodule, ckpt_path=str(last) if last is not None else None, weights_only=True)
    if selecting:
        kept = torch.load(best.best_model_path, weights_only=True)
        module.load_state_dict(kept["state_dict"])
        trainer.callback_metrics.update({"kept_epoch": torch.tensor(float(kept["epoch"] + 1)),
                                         "kept_val_loss": best.best_model_score.detach().cpu()})
        LOG.info("%s: kept epoch %d of %d (lowest val_loss %.4f)", network, kept["epoch"] + 1, trainer.current_epoch,
                 float(best.best_model_score))
    shutil.rmtree(model_dir(data_dir, network) / "checkpoints", ignore_errors=True)
    return trainer


def finish(data_dir: Path, network: str, module: Any, hparams: dict[str, Any], summary: dict[str, Any]) -> dict[str, Any]:
    """Write the network's weights and its summary (`models/<net>/summary.json`)."""
    save_weights(module, network, hparams, weights_path(data_dir, network))
    write_json_atomic(model_dir(data_dir, network) / "summary.json", summary)
    return summary


def last_metrics(trainer: pl.Trainer) -> dict[str, float]:
    """The trainer's last logged values."""
    return {key: float(value) for key, value in trainer.callback_metrics.items()}


def view_source(params: Params, data_dir: Path, houses: list[str], pixels: bool) -> ViewSource:
    """Where training batches read their views: the houses' rendered pixels, or their cached embeddings."""
    if pixels:
        return PixelViews([ObservationStore.open(Path(data_dir) / "obs" / name) for name in houses],
                          ViewCutter(params.camera), params.networks.heading_bins)
    tables = embedding_tables(params, data_dir, houses)
    return CachedViews([tables[name] for name in houses])


def _end_to_end(params: Params) -> bool:
    return params.training.encoder == "end_to_end"


def _initial_encoder(params: Params, data_dir: Path, module: Any) -> None:
    if module.encoder is not None:
        module.encoder.load_state_dict(load_weights(weights_path(data_dir, "encoder"), "encoder", ViewEncoder).state_dict())


def _per_house(count: int, houses: int) -> list[int]:
    """`count` samples dealt round `houses` houses: how many each gets."""
    return [len(range(index, count, houses)) for index in range(houses)]


def rotation_set(params: Params, data_dir: Path, split: str, count: int, salt: str,
                 truths: list[GroundTruth] | None = None, reach: bool = False,
                 depth: bool = False) -> tuple[list[str], sampling.Samples]:
    """R's samples over a split's houses; with `reach`, each carries the encoder's reach pair too, and with
    `depth` its views' depth labels."""
    houses = split_houses(data_dir, split)
    rng = rng_for(params, "r", salt)
    truths = truths or load_truths(params, data_dir, houses)
    parts = [sampling.rotation_samples(truth, index, size, params.networks.heading_bins, params.networks.r_rounds,
                                       params.networks.r_pair_distance_m, rng)
             for index, (truth, size) in enumerate(zip(truths, _per_house(count, len(houses))))]
    samples = sampling.Samples.concat(parts)
    if reach:
        samples = _with_reach_pairs(params, data_dir, truths, samples, salt)
    return houses, _with_depths(params, truths, samples) if depth else samples


def _with_depths(params: Params, truths: list[GroundTruth], samples: sampling.Samples) -> sampling.Samples:
    """The samples with R's five views' depth labels appended to `extra` (the encoder's depth task)."""
    networks = params.networks
    depths = sampling.view_depths(truths, samples.requests[:, :R_VIEWS], networks.heading_bins,
                                  params.camera.view_fov_deg, networks.encoder_depth_bins, networks.encoder_depth_max_m)
    return sampling.Samples(samples.requests, np.concatenate([samples.extra, depths], axis=1), samples.labels,
                            samples.rounds)


def _with_reach_pairs(params: Params, data_dir: Path, truths: list[GroundTruth], samples: sampling.Samples,
                      salt: str) -> sampling.Samples:
    """R's samples, each with a lattice pair of the same houses appended for the encoder's reach task:
    its two panoramas' network views after R's five, and the oracle L's calibrated curve as its label."""
    curve, rng = load_curve(params, data_dir), rng_for(params, "encoder", f"reach{salt}")
    pairs = sampling.Samples.concat([
        sampling.reach_curve_samples(truth, index, size, params.networks.heading_bins, REACH_VIEWS, curve,
                                     params.oracle.calibration_max_distance_m, rng)
        for index, (truth, size) in enumerate(zip(truths, _per_house(len(samples), len(truths))))])
    return sampling.Samples(np.concatenate([samples.requests, pairs.requests], axis=1), pairs.labels[:, None],
                            samples.labels, samples.rounds)


def _rotation_module(params: Params, end_to_end: bool, pretrain: bool) -> RotationModule:
    networks = params.networks
    return RotationModule(networks.embedding, networks.hidden, networks.r_rounds, networks.heading_bins,
                          networks.encoder_width, end_to_end, params.training.learning_rate,
                          contrastive=networks.contrastive_weight if pretrain else 0.0, augment=pretrain,
                          matched_views=1 if pretrain else networks.r_matched_views,
                          reach=networks.encoder_reach_weight if pretrain else 0.0,
                          depth=networks.encoder_depth_weight if pretrain else 0.0,
                          depth_bins=networks.encoder_depth_bins)


def train_rotation(params: Params, data_dir: Path, network: str) -> dict[str, Any]:
    """R (and, as `encoder`, R's task on pixels training the shared encoder)."""
    training = params.training
    pretrain = network == "encoder"
    pixels = pretrain or _end_to_end(params)
    count, epochs = ((training.encoder_samples, training.encoder_epochs) if pretrain
                     else (training.head_samples, training.head_epochs))
    reach = pretrain and params.networks.encoder_reach_weight > 0
    depth = pretrain and params.networks.encoder_depth_weight > 0
    houses, train_set = rotation_set(params, data_dir, "train", count, "train", reach=reach, depth=depth)
    val_houses, val_set = rotation_set(params, data_dir, "val", max(training.batch_size, count // 10), "val",
                                        reach=reach, depth=depth)
    module = _rotation_module(params, pixels, pretrain)
    if not pretrain:
        _initial_encoder(params, data_dir, module)
    data = SamplesDataModule(train_set, view_source(params, data_dir, houses, pixels), training.batch_size, val_set,
                             params.seed, view_source(params, data_dir, val_houses, pixels))
    trainer = fit(params, data_dir, network, module, data, epochs)
    summary = {"network": network, "samples": len(train_set), "epochs": epochs, "pixels": pixels, **last_metrics(trainer)}
    if not pixels:
        test_houses = split_houses(data_dir, "test")
        tables = embedding_tables(params, data_dir, test_houses)
        summary["test_houses"] = rotation_quality(module, load_truths(params, data_dir, test_houses),
                                                  [tables[name] for name in test_houses], params)
    if pretrain:
        encoder = module.encoder
        return finish(data_dir, "encoder", encoder, {"embedding": params.networks.embedding,
                                                      "width": params.networks.encoder_width}, summary)
    return finish(data_dir, "r", module, dict(module.hparams), summary)


def build_embeddings(params: Params, data_dir: Path) -> dict[str, Any]:
    """The frozen encoder's cache for every house (a house already cached with this encoder is kept)."""
    encoder = load_weights(weights_path(data_dir, "encoder"), "encoder", ViewEncoder)
    digest = encoder_digest(data_dir)
    houses = all_houses(data_dir)
    cutter, bins = ViewCutter(params.camera), params.networks.heading_bins
    stores = {name: ObservationStore.open(Path(data_dir) / "obs" / name) for name in houses}
    bar = tqdm(total=sum(store.index["nodes"] for store in stores.values()), desc="embed", unit="node",
               disable=quiet())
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
    return {"houses": len(houses), "encoded": done, "bins": bins,
            "views": int(sum(store.index["nodes"] for store in stores.values()) * bins)}


def control_houses(params: Params, data_dir: Path, split: str,
                   with_truths: bool = False) -> tuple[list[str], list[ControlHouse]]:
    """A split's house names and their control-task houses (with their truths, for the teacher)."""
    names = split_houses(data_dir, split)
    truths = load_truths(params, data_dir, names) if with_truths else None
    return names, open_control_houses(params, data_dir, names, embedding_tables(params, data_dir, names), truths)


def _controller_module(params: Params, network: str, pixels: bool) -> PairModule:
    networks = params.networks
    return PairModule(network, networks.c_directions, networks.embedding, networks.hidden, 4, pose=True,
                      encoder_width=networks.encoder_width, end_to_end=pixels,
                      learning_rate=params.training.learning_rate, control=True, raw_views=networks.c_raw_views)


def train_controller(params: Params, data_dir: Path, network: str) -> dict[str, Any]:
    """C (`c`) or C without delta p (`c_nohint`): imitation of the local oracle C (DAgger), then actor-critic."""
    training = params.training
    with_hint = network == "c"
    names, houses = control_houses(params, data_dir, "train", with_truths=True)
    policy = _controller_module(params, network, pixels=False)
    summary: dict[str, Any] = {"network": network, "hint": with_hint}
    envs = [LocalControlEnv(params, houses, with_hint, seed=params.seed * 1000 + index) for index in range(training.c_envs)]
    if training.c_imitation_rounds:
        passes = training.c_imitation_epochs
        data = ImitationData(policy, envs, training.c_imitation_steps, training.c_imitation_mix,
                             CachedViews([house.table for house in houses]), training.batch_size,
                             model_dir(data_dir, f"{network}_imitation") / "checkpoints" / "rounds", passes,
                             params.seed)
        trainer = fit(params, data_dir, f"{network}_imitation", policy, data, training.c_imitation_rounds * passes,
                      reload_dataloaders_every_n_epochs=passes)
        summary["imitation"] = {"rounds": training.c_imitation_rounds, "epochs_per_round": passes,
                                "labels": len(data.samples),
                                "teacher": "local oracle C", **last_metrics(trainer)}
    if training.c_updates:
        module = ActorCriticModule(policy, envs, training.c_updates, training.c_rollout_steps, training.c_gamma,
                                   training.c_entropy, training.learning_rate, seed=params.seed,
                                   critic_warmup=training.c_critic_warmup,
                                   recalibrate=not training.c_imitation_rounds)
        trainer = fit(params, data_dir, network, module, max_epochs=1, every_n_train_steps=25,
                      gradient_clip_val=training.c_grad_clip or None)
        summary["actor_critic"] = {"updates": training.c_updates, "critic_warmup": training.c_critic_warmup,
                                   "env_steps": training.c_updates * training.c_rollout_steps * training.c_envs,
                                   **last_metrics(trainer)}
    for house in houses:
        house.scene.close()
    return finish(data_dir, network, policy, dict(policy.hparams), summary)


def label_reachability(params: Params, data_dir: Path) -> pd.DataFrame:
    """L's training labels: the trained C's rollouts between sampled exploration pairs (1 = reached)."""
    names, houses = control_houses(params, data_dir, "train")
    pairs = draw_pairs(params, houses, names, max(1, params.training.l_label_pairs // len(names)),
                       params.oracle.calibration_max_distance_m, salt=43, far_fraction=params.training.l_far_fraction)
    frame = run_pairs_in_workers(RolloutSetting(params, data_dir, tuple(names)), pairs, params.training.c_budget_steps,
                                 True, cpu_workers(), progress=not quiet(), desc="label L")
    frame["house_name"] = [names[index] for index in frame["house"]]
    path = model_dir(data_dir, "l") / LABELS
    path.parent.mkdir(parents=True, exist_ok=True)
    write_bytes_atomic(path, frame.to_parquet(index=False))
    return frame


def pair_samples(frame: pd.DataFrame, bins: int, views: int, target_headings: int = 0,
                 rng: np.random.Generator | None = None) -> sampling.Samples:
    """L's samples from labelled rollouts; with `target_headings`, each label again that many times with the
    target's heading redrawn (C's success asks only to come near the target's position, so the label holds)."""
    fronts = [frame["front_target"].to_numpy()]
    if target_headings:
        fronts += list((rng or np.random.default_rng(0)).integers(bins, size=(target_headings, len(frame))))
    requests = np.concatenate([sampling.pair_requests(frame["house"].to_numpy(), frame["node_start"].to_numpy(),
                                                      frame["front_start"].to_numpy(), frame["node_target"].to_numpy(),
                                                      target_fronts, bins, views) for target_fronts in fronts])
    count = len(frame) * len(fronts)
    return sampling.Samples(requests, np.zeros((count, 0), np.float32),
                            np.tile(frame["reached"].to_numpy().astype(np.float32), len(fronts)),
                            np.zeros(count, np.int64))


def train_reachability(params: Params, data_dir: Path) -> dict[str, Any]:
    """L on the trained C's labels (a tenth held out, by pair)."""
    training, networks = params.training, params.networks
    names = split_houses(data_dir, "train")
    path = model_dir(data_dir, "l") / LABELS
    labelled_by = model_dir(data_dir, "l") / "labels.json"
    labelling = {"c_sha256": sha256_file(weights_path(data_dir, "c")),
                 "params": {"seed": params.seed, "pairs": params.training.l_label_pairs,
                            "far_fraction": params.training.l_far_fraction,
                            "budget_steps": params.training.c_budget_steps, "c_actions": params.training.c_actions,
                            "max_distance_m": params.oracle.calibration_max_distance_m,
                            "max_gap_steps": params.oracle.calibration_max_gap_steps,
                            "success_radius_m": params.nav.success_radius_m, "motion": params.motion.model_dump()}}
    if path.is_file() and labelled_by.is_file() and {key: read_json(labelled_by).get(key) for key in labelling} == labelling:
        frame = pd.read_parquet(path)
    else:
        frame = label_reachability(params, data_dir)
        write_json_atomic(labelled_by, {**labelling, "pairs": len(frame)})
        pl.seed_everything(params.seed, workers=True, verbose=False)  # building C drew from the generator
    order = rng_for(params, "l", "split").permutation(len(frame))
    held = max(1, len(frame) // 10)
    bins, views = networks.heading_bins, networks.l_directions
    train_set = pair_samples(frame.iloc[order[held:]], bins, views, training.l_target_headings,
                              rng_for(params, "l", "headings"))
    val_set = pair_samples(frame.iloc[order[:held]], bins, views)
    module = PairModule("l", views, networks.embedding, networks.hidden, 1, encoder_width=networks.encoder_width,
                        end_to_end=_end_to_end(params), learning_rate=training.learning_rate, compare=True)
    _initial_encoder(params, data_dir, module)
    source = view_source(params, data_dir, names, _end_to_end(params))
    summary: dict[str, Any] = {"network": "l", "labels": len(frame), "positive_fraction": float(frame["reached"].mean())}
    if training.l_pretrain_samples:
        pretraining = _reach_curve_set(params, data_dir, names, training.l_pretrain_samples)
        trainer = fit(params, data_dir, "l_pretrain", module,
                      SamplesDataModule(pretraining, source, training.batch_size, val_set, params.seed),
                      training.head_epochs)
        summary["pretraining"] = {"samples": len(pretraining), **last_metrics(trainer)}
    trainer = fit(params, data_dir, "l", module, SamplesDataModule(train_set, source, training.batch_size, val_set,
                                                                  params.seed), training.head_epochs)
    summary.update(last_metrics(trainer))
    if not _end_to_end(params):
        tables = embedding_tables(params, data_dir, names)
        summary["held_out_train_pairs"] = reachability_auc(module, frame.iloc[order[:held]], [tables[n] for n in names])
        summary["test_houses"] = reachability_on_test_houses(params, data_dir, module)
    return finish(data_dir, "l", module, dict(module.hparams), summary)


def _reach_curve_set(params: Params, data_dir: Path, names: list[str], count: int) -> sampling.Samples:
    """L's pretraining pairs over the training houses, soft-labelled by the oracle L's calibrated curve."""
    curve, rng, truths = load_curve(params, data_dir), rng_for(params, "l", "pretrain"), load_truths(params, data_dir, names)
    return sampling.Samples.concat([
        sampling.reach_curve_samples(truth, index, count // len(names), params.networks.heading_bins,
                                     params.networks.l_directions, curve, params.oracle.calibration_max_distance_m, rng)
        for index, truth in enumerate(truths)])


@dataclass
class TestHousePairs:
    """The test houses and L's quality pairs on them, by set name.

    `as_labelled` is drawn as L's labels are (with the far pairs), `near_pairs_only` within the
    calibration's distance and step gap alone, where telling reachable from not is hardest.
    """

    data_dir: Path
    names: list[str]
    houses: list[ControlHouse]
    pair_sets: dict[str, list[Pair]]

    @classmethod
    def open(cls, params: Params, data_dir: Path) -> "TestHousePairs":
        """Open the test houses and draw both pair sets (seeded: the same pairs every time)."""
        names, houses = control_houses(params, data_dir, "test")
        per_house = max(1, max(len(names), params.training.l_label_pairs // 10) // len(names))
        pair_sets = {name: draw_pairs(params, houses, names, per_house, params.oracle.calibration_max_distance_m,
                                      salt=salt, far_fraction=far_fraction)
                     for name, far_fraction, salt in (("as_labelled", params.training.l_far_fraction, 53),
                                                      ("near_pairs_only", 0.0, 54))}
        return cls(Path(data_dir), names, houses, pair_sets)

    def roll_out(self, params: Params, name: str, desc: str) -> pd.DataFrame:
        """The trained C (with the hint) rolled out on pair set `name`, as `run_pairs` does under `params`."""
        return run_pairs_in_workers(RolloutSetting(params, self.data_dir, tuple(self.names)), self.pair_sets[name],
                                    params.training.c_budget_steps, True, cpu_workers(), progress=not quiet(), desc=desc)


def reachability_on_test_houses(params: Params, data_dir: Path, module: PairModule) -> dict[str, Any]:
    """L's ROC AUC on the test houses: `TestHousePairs` rolled out there with the trained C, scored by L."""
    test = TestHousePairs.open(params, data_dir)
    tables = [house.table for house in test.houses]
    return {name: reachability_auc(module, test.roll_out(params, name, f"L on test houses ({name})"), tables)
            for name in test.pair_sets}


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
            parts.append(sampling.sptm_retrieval_samples(truth, index, rows, count, networks.heading_bins,
                                                         networks.sptm_horizon_steps, networks.sptm_negative_gap_steps,
                                                         rng))
        else:
            parts.append(sampling.sptm_locomotion_samples(truth, index, rows, count, networks.heading_bins,
                                                          networks.sptm_action_horizon, rng))
    samples = sampling.Samples.concat(parts)
    module = PairModule(network, 1, networks.embedding, networks.hidden, 1 if network == "sptm_retrieval" else 3,
                        encoder_width=networks.encoder_width, end_to_end=_end_to_end(params),
                        learning_rate=training.learning_rate)
    _initial_encoder(params, data_dir, module)
    source = view_source(params, data_dir, names, _end_to_end(params))
    trainer = fit(params, data_dir, network, module, SamplesDataModule(samples, source, training.batch_size,
                                                                      seed=params.seed), training.head_epochs)
    return finish(data_dir, network, module, dict(module.hparams),
                  {"network": network, "samples": len(samples), **last_metrics(trainer)})


def train(params: Params, data_dir: Path, network: str) -> dict[str, Any]:
    """Train one network (or build the embedding cache) and return its summary.

    Torch's global generator is seeded first: modules draw their initial weights when they are built,
    before `fit` seeds again for the data order.
    """
    pl.seed_everything(params.seed, workers=True, verbose=False)
    if network in ("encoder", "r"):
        return train_rotation(params, data_dir, network)
    if network == "embeddings":
        return build_embeddings(params, data_dir)
    if network in ("c", "c_nohint"):
        return train_controller(params, data_dir, network)
    if network == "l":
        return train_reachability(params, data_dir)
    if network in ("sptm_retrieval", "sptm_locomotion"):
        return train_sptm(params, data_dir, network)
    raise InputError(f"unknown network {network!r}")


def read_summary(data_dir: Path, network: str) -> dict[str, Any]:
    """A finished network's summary."""
    return read_json(model_dir(data_dir, network) / "summary.json", f"{network} summary (run `ptm train {network}`)")
