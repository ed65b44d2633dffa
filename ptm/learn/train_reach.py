"""`ptm train l`: L labelled by the trained C's own rollouts (section 4.1.2), pretrained on the oracle
curve, and scored on the test houses."""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np
import pandas as pd
import pytorch_lightning as pl
from sklearn.metrics import brier_score_loss

from ptm.config import Params
from ptm.data.truth import load_truths
from ptm.io import read_json, sha256_file, write_bytes_atomic, write_json_atomic
from ptm.learn import samples as sampling
from ptm.learn.control_env import ControlHouse, control_houses
from ptm.learn.embeddings import EmbeddingTable
from ptm.learn.fitting import end_to_end, finish, fit, initial_encoder, last_metrics, rng_for, view_source
from ptm.learn.held_out import reachability_auc, reachability_logits
from ptm.learn.modules import PairModule, PairSpec, SamplesDataModule
from ptm.learn.own_cache import write_own_tables
from ptm.learn.parallel_rollouts import RolloutSetting, run_pairs_in_workers
from ptm.learn.rollouts import Pair, draw_pairs
from ptm.learn.store import (
    calibration_path,
    controller_curve_path,
    embedding_tables,
    model_dir,
    own_embedding_table,
    weights_path,
)
from ptm.models.l_curve import curve_fields, fit_rollouts, load_curve, params_curve
from ptm.models.networks import ViewEncoder
from ptm.models.platt import ScoreCalibration, fit_platt, write_calibration
from ptm.parallel import cpu_workers
from ptm.progress import quiet
from ptm.sim.house import split_houses

LOG = logging.getLogger(__name__)
LABELS = "l_labels.parquet"
CALIBRATION_ROLLOUTS = "calibration_rollouts.parquet"  # the validation-house outcomes L's calibration is fitted to


def roll_out_labels(
    params: Params, data_dir: Path, split: str, pairs_total: int, salt: int, path: Path, desc: str
) -> tuple[pd.DataFrame, list[str], list[ControlHouse]]:
    """The trained C's rollouts between about `pairs_total` exploration pairs of a split's houses, drawn as
    L's labels are (1 = reached), written to `path` as parquet; with the houses' names and control houses."""
    names, houses = control_houses(params, data_dir, split)
    pairs = draw_pairs(
        params,
        houses,
        names,
        max(1, pairs_total // len(names)),
        params.oracle.calibration_max_distance_m,
        salt=salt,
        far_fraction=params.training.l.far_fraction,
    )
    frame = run_pairs_in_workers(
        RolloutSetting(params, data_dir, tuple(names)),
        pairs,
        params.training.c.budget_steps,
        True,
        cpu_workers(),
        desc=None if quiet() else desc,
    )
    frame["house_name"] = [names[index] for index in frame["house"]]
    path.parent.mkdir(parents=True, exist_ok=True)
    write_bytes_atomic(path, frame.to_parquet(index=False))
    return frame, names, houses


def label_reachability(params: Params, data_dir: Path) -> pd.DataFrame:
    """L's training labels: the trained C's rollouts between sampled training-house pairs (1 = reached)."""
    path = model_dir(data_dir, "l") / LABELS
    return roll_out_labels(params, data_dir, "train", params.training.l.label_pairs, 43, path, "label L")[0]


def pair_samples(
    frame: pd.DataFrame, bins: int, views: int, target_headings: int = 0, rng: np.random.Generator | None = None
) -> sampling.Samples:
    """L's samples from labelled rollouts; with `target_headings`, each label again that many times with the
    target's heading redrawn (C's success asks only to come near the target's position, so the label holds)."""
    fronts = [frame["front_target"].to_numpy()]
    if target_headings:
        fronts += list((rng or np.random.default_rng(0)).integers(bins, size=(target_headings, len(frame))))
    requests = np.concatenate(
        [
            sampling.pair_requests(
                frame["house"].to_numpy(),
                frame["node_start"].to_numpy(),
                frame["front_start"].to_numpy(),
                frame["node_target"].to_numpy(),
                target_fronts,
                bins,
                views,
            )
            for target_fronts in fronts
        ]
    )
    count = len(frame) * len(fronts)
    return sampling.Samples(
        requests,
        np.zeros((count, 0), np.float32),
        np.tile(frame["reached"].to_numpy().astype(np.float32), len(fronts)),
        np.zeros(count, np.int64),
    )


def _kept_labels(params: Params, data_dir: Path) -> tuple[pd.DataFrame, str]:
    """L's labels, read back when the same C and params labelled them, else rolled out now and kept; with the
    digest of the C that labelled them."""
    path = model_dir(data_dir, "l") / LABELS
    labelled_by = model_dir(data_dir, "l") / "labels.json"
    labelling = {
        "c_sha256": sha256_file(weights_path(data_dir, "c")),
        "params": {
            "seed": params.seed,
            "pairs": params.training.l.label_pairs,
            "far_fraction": params.training.l.far_fraction,
            "budget_steps": params.training.c.budget_steps,
            "c_actions": params.training.c.actions,
            "max_distance_m": params.oracle.calibration_max_distance_m,
            "max_gap_steps": params.oracle.calibration_max_gap_steps,
            "success_radius_m": params.nav.success_radius_m,
            "motion": params.motion.model_dump(),
        },
    }
    if (
        path.is_file()
        and labelled_by.is_file()
        and {key: read_json(labelled_by).get(key) for key in labelling} == labelling
    ):
        return pd.read_parquet(path), str(labelling["c_sha256"])
    frame = label_reachability(params, data_dir)
    write_json_atomic(labelled_by, {**labelling, "pairs": len(frame)})
    pl.seed_everything(params.seed, workers=True, verbose=False)  # building C drew from the generator
    return frame, str(labelling["c_sha256"])


def _reach_module(params: Params) -> PairModule:
    """L as the params size it: a comparison head over `networks.l_directions` directions of each panorama."""
    networks = params.networks
    return PairModule(
        PairSpec(
            "l",
            networks.l_directions,
            networks.embedding,
            networks.hidden,
            1,
            encoder_width=networks.encoder_width,
            end_to_end=end_to_end(params),
            learning_rate=params.training.learning_rate,
            compare=True,
        )
    )


def train_reachability(params: Params, data_dir: Path) -> dict[str, Any]:
    """L on the trained C's labels (a tenth held out, by pair)."""
    training, networks = params.training, params.networks
    names = split_houses(data_dir, "train")
    frame, c_sha256 = _kept_labels(params, data_dir)
    controller_curve = write_controller_curve(params, data_dir, frame, c_sha256)
    order = rng_for(params, "l", "split").permutation(len(frame))
    held = max(1, len(frame) // 10)
    bins, views = networks.heading_bins, networks.l_directions
    train_set = pair_samples(
        frame.iloc[order[held:]], bins, views, training.l.target_headings, rng_for(params, "l", "headings")
    )
    val_set = pair_samples(frame.iloc[order[:held]], bins, views)
    module = _reach_module(params)
    initial_encoder(params, data_dir, module)
    source = view_source(params, data_dir, names, end_to_end(params))
    summary: dict[str, Any] = {
        "network": "l",
        "labels": len(frame),
        "positive_fraction": float(frame["reached"].mean()),
        "c_reach_curve": controller_curve,
    }
    if training.l.pretrain_samples:
        pretraining = _reach_curve_set(params, data_dir, names, training.l.pretrain_samples)
        trainer = fit(
            params,
            data_dir,
            "l_pretrain",
            module,
            SamplesDataModule(pretraining, source, training.batch_size, val_set, params.seed),
            training.head_epochs,
        )
        summary["pretraining"] = {"samples": len(pretraining), **last_metrics(trainer)}
    trainer = fit(
        params,
        data_dir,
        "l",
        module,
        SamplesDataModule(train_set, source, training.batch_size, val_set, params.seed),
        training.head_epochs,
    )
    summary.update(last_metrics(trainer))
    if end_to_end(params):  # L sees through its own encoder: its cache, from its finished weights, comes first
        finish(params, data_dir, "l", module, dict(module.hparams), summary, trainer)
        write_own_tables(params, data_dir, "l", cast(ViewEncoder, module.encoder))
        summary.update(calibrated_quality(params, data_dir, module, lambda names, houses: own_tables(data_dir, names)))
        write_json_atomic(model_dir(data_dir, "l") / "summary.json", summary)
        return summary
    tables = embedding_tables(params, data_dir, names)
    summary["held_out_train_pairs"] = reachability_auc(module, frame.iloc[order[:held]], [tables[n] for n in names])
    summary.update(calibrated_quality(params, data_dir, module, shared_tables))
    return finish(params, data_dir, "l", module, dict(module.hparams), summary, trainer)


TablesOf = Callable[[list[str], list[ControlHouse]], list[EmbeddingTable]]  # L's caches of these houses


def shared_tables(names: list[str], houses: list[ControlHouse]) -> list[EmbeddingTable]:
    """The control houses' caches: the shared encoder's."""
    return [house.table for house in houses]


def own_tables(data_dir: Path, names: list[str]) -> list[EmbeddingTable]:
    """L's own encoder's caches of the houses `names`."""
    return [own_embedding_table(data_dir, "l", name) for name in names]


def calibrated_quality(params: Params, data_dir: Path, module: PairModule, tables_of: TablesOf) -> dict[str, Any]:
    """L's calibration on the validation houses and its quality on the test houses, L's views read from
    `tables_of`'s caches."""
    calibration = calibrate_on_validation(params, data_dir, module, tables_of)
    return {
        "calibration": read_json(calibration_path(data_dir)) if calibration else "none",
        "test_houses": reachability_on_test_houses(params, data_dir, module, calibration, tables_of),
    }


def write_controller_curve(params: Params, data_dir: Path, frame: pd.DataFrame, c_sha256: str) -> dict[str, Any]:
    """The oracle L's curve for the trained C: fitted to its rollouts between L's labelled pairs, as
    `ptm calibrate` fits the local oracle C's, and written beside L; its fields."""
    curve = fit_rollouts(frame, params_curve(params))
    write_json_atomic(
        controller_curve_path(data_dir), {"curve": curve_fields(curve), "pairs": len(frame), "c_sha256": c_sha256}
    )
    LOG.info("oracle L for the trained C fitted on %d pairs: %s", len(frame), curve)
    return curve_fields(curve)


def calibrate_on_validation(
    params: Params, data_dir: Path, module: PairModule, tables_of: TablesOf = shared_tables
) -> ScoreCalibration | None:
    """L's Platt scaling on the trained C's rollouts between validation-house pairs drawn as L's labels are,
    written beside L's weights with the rollouts; None (and no files) with `training.l.calibration_pairs: 0`.
    Where the fit fails (one outcome only, or L ranking the outcomes backwards) L stays raw, and the file's
    `fallback` says why."""
    path = calibration_path(data_dir)
    if not params.training.l.calibration_pairs:
        path.unlink(missing_ok=True)
        path.with_name(CALIBRATION_ROLLOUTS).unlink(missing_ok=True)
        return None
    frame, names, houses = roll_out_labels(
        params,
        data_dir,
        "val",
        params.training.l.calibration_pairs,
        63,
        path.with_name(CALIBRATION_ROLLOUTS),
        "calibrate L",
    )
    logits = reachability_logits(module, frame, tables_of(names, houses))
    reached = frame["reached"].to_numpy().astype(bool)
    fallback: dict[str, str] = {}
    try:
        calibration = fit_platt(logits, reached)
    except ValueError as exc:  # an L that does not rank C's outcomes there: kept raw, and said so
        LOG.warning("L is not calibrated on houses %s (%s); it is read raw", names, exc)
        calibration, fallback = ScoreCalibration(), {"fallback": f"raw sigmoid: {exc}"}
    write_calibration(
        path,
        calibration,
        {
            **fallback,
            "houses": names,
            "pairs": int(len(frame)),
            "positive_fraction": float(reached.mean()),
            "brier_raw": float(brier_score_loss(reached, ScoreCalibration()(logits))),
            "brier_calibrated": float(brier_score_loss(reached, calibration(logits))),
        },
    )
    return calibration


def _reach_curve_set(params: Params, data_dir: Path, names: list[str], count: int) -> sampling.Samples:
    """L's pretraining pairs over the training houses, soft-labelled by the oracle L's calibrated curve."""
    curve, rng, truths = (
        load_curve(params, data_dir),
        rng_for(params, "l", "pretrain"),
        load_truths(params, data_dir, names),
    )
    return sampling.Samples.concat(
        [
            sampling.reach_curve_samples(
                truth,
                index,
                count // len(names),
                params.networks.heading_bins,
                params.networks.l_directions,
                curve,
                params.oracle.calibration_max_distance_m,
                rng,
            )
            for index, truth in enumerate(truths)
        ]
    )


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
    def open(cls, params: Params, data_dir: Path) -> TestHousePairs:
        """Open the test houses and draw both pair sets (seeded: the same pairs every time)."""
        names, houses = control_houses(params, data_dir, "test")
        per_house = max(1, max(len(names), params.training.l.label_pairs // 10) // len(names))
        pair_sets = {
            name: draw_pairs(
                params,
                houses,
                names,
                per_house,
                params.oracle.calibration_max_distance_m,
                salt=salt,
                far_fraction=far_fraction,
            )
            for name, far_fraction, salt in (
                ("as_labelled", params.training.l.far_fraction, 53),
                ("near_pairs_only", 0.0, 54),
            )
        }
        return cls(Path(data_dir), names, houses, pair_sets)

    def roll_out(self, params: Params, name: str, desc: str) -> pd.DataFrame:
        """The trained C (with the hint) rolled out on pair set `name`, as `run_pairs` does under `params`."""
        return run_pairs_in_workers(
            RolloutSetting(params, self.data_dir, tuple(self.names)),
            self.pair_sets[name],
            params.training.c.budget_steps,
            True,
            cpu_workers(),
            desc=None if quiet() else desc,
        )


def reachability_on_test_houses(
    params: Params,
    data_dir: Path,
    module: PairModule,
    calibration: ScoreCalibration | None = None,
    tables_of: TablesOf = shared_tables,
) -> dict[str, Any]:
    """L's ROC AUC and Brier scores on the test houses: `TestHousePairs` rolled out there with the trained C,
    scored by L (raw, and through `calibration`) on `tables_of`'s caches."""
    test = TestHousePairs.open(params, data_dir)
    tables = tables_of(test.names, test.houses)
    return {
        name: reachability_auc(module, test.roll_out(params, name, f"L on test houses ({name})"), tables, calibration)
        for name in test.pair_sets
    }
