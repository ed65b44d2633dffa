"""Held-out quality of the trained networks, as each trainer records it in its summary: R's angle error, L's ROC AUC."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import pandas as pd
from sklearn.metrics import brier_score_loss, roc_auc_score

from ptm.config import Params
from ptm.data.ground_truth import GroundTruth
from ptm.data.obs_store import ObservationStore
from ptm.data.observations import Observation
from ptm.learn.embeddings import EmbeddingTable
from ptm.learn.modules import PairModule, RotationModule
from ptm.learn.samples import nearby_pair
from ptm.models.learned import LearnedReachability, LearnedRotation
from ptm.models.platt import ScoreCalibration
from ptm.sim.geometry import Pose, wrap_angle

RotationEstimate = Callable[[Observation, Observation], float]  # (a, b) -> the rotation from a's heading to b's


def rotation_errors(
    estimate: RotationEstimate,
    truth: GroundTruth,
    table: EmbeddingTable,
    count: int,
    max_distance_m: float,
    rng: np.random.Generator,
    store: ObservationStore | None = None,
) -> pd.DataFrame:
    """`estimate` on `count` pairs of nodes in line of sight within `max_distance_m`, at random headings: errors
    in degrees. The pairs depend on `rng` alone, so two estimators given equal generators see the same pairs;
    with a `store` the observations carry their panoramas too."""
    nodes = truth.lattice.positions
    rows: list[dict[str, float]] = []
    while len(rows) < count:
        a, b = nearby_pair(truth, max_distance_m, rng)
        poses = [Pose(x, y, rng.uniform(-math.pi, math.pi)) for x, y in (nodes[a], nodes[b])]
        first, second = (
            Observation(
                None if store is None else store.observe(pose.x, pose.y, pose.theta),
                pose,
                table.row(pose.x, pose.y, pose.theta),
            )
            for pose in poses
        )
        error = wrap_angle(estimate(first, second) - (poses[1].theta - poses[0].theta))
        rows.append({"distance_m": float(np.hypot(*(nodes[a] - nodes[b]))), "error_deg": abs(math.degrees(error))})
    return pd.DataFrame(rows)


DISTANCE_BANDS_M = (0.0, 0.3, 0.6, 1.0)  # R's error by how far apart the two panoramas are (0: the same node)


def error_by_distance(errors: pd.DataFrame, bands_m: tuple[float, ...] = DISTANCE_BANDS_M) -> dict[str, Any]:
    """Pairs and median error per distance band: `0 m` (one node), then `(a, b] m` up to the last bound."""
    out, distance, edges = {}, errors["distance_m"], (-1.0, *bands_m)  # the first band: distance 0 only
    for low, high in zip(edges, edges[1:]):
        inside = (distance > low + 1e-9) & (distance <= high + 1e-9)
        label = f"{high:g} m" if low < 0 else f"({low:g}, {high:g}] m"
        out[label] = {
            "pairs": int(inside.sum()),
            "median_error_deg": float(errors.loc[inside, "error_deg"].median()) if inside.any() else None,
        }
    return out


def rotation_quality(
    module: RotationModule, truths: list[GroundTruth], tables: list[EmbeddingTable], params: Params, count: int = 400
) -> dict[str, Any]:
    """Median and 90th-percentile absolute error of R over houses (the target: median <= 3 degrees), and the
    median by distance between the panoramas (parallax grows with it)."""
    return estimate_quality(LearnedRotation(module).rotation, truths, tables, params, count)


def estimate_quality(
    estimate: RotationEstimate,
    truths: list[GroundTruth],
    tables: list[EmbeddingTable],
    params: Params,
    count: int = 400,
    stores: list[ObservationStore] | None = None,
) -> dict[str, Any]:
    """`rotation_quality` of any rotation estimate, on the same pairs (seeded by `params.seed`); `stores` give
    the observations their panoramas."""
    rng = np.random.default_rng(params.seed + 17)
    house_stores: Sequence[ObservationStore | None] = stores or [None] * len(truths)
    pairs = pd.concat(
        [
            rotation_errors(estimate, truth, table, count // len(truths), params.networks.r_pair_distance_m, rng, store)
            for truth, table, store in zip(truths, tables, house_stores)
        ]
    )
    errors = pairs["error_deg"]
    return {
        "pairs": int(len(errors)),
        "median_error_deg": float(errors.median()),
        "p90_error_deg": float(errors.quantile(0.9)),
        "within_10_deg": float((errors <= 10).mean()),
        "by_distance": error_by_distance(pairs),
    }


def reachability_logits(module: PairModule, labels: pd.DataFrame, tables: list[EmbeddingTable]) -> np.ndarray:
    """L's logit for each labelled pair (start and target panoramas from `tables`, L's caches of the houses)."""
    reach, network = LearnedReachability(module), str(module.hparams["network"])
    logits = []
    for row in labels.itertuples():
        table = tables[row.house]  # the shared cache, or the network's own when it has an encoder of its own
        start, target = table.row_at(row.node_start, row.front_start), table.row_at(row.node_target, row.front_target)
        first = Observation(None, Pose(0, 0, 0), start, {network: start})
        second = Observation(None, Pose(0, 0, 0), target, {network: target})
        logits.append(float(reach.logits(first, [second])[0]))
    return np.array(logits)


def reachability_scores(
    module: PairModule, labels: pd.DataFrame, tables: list[EmbeddingTable], calibration: ScoreCalibration | None = None
) -> np.ndarray:
    """L's score of each labelled pair, through `calibration` (None: L's own sigmoid)."""
    return (calibration or ScoreCalibration())(reachability_logits(module, labels, tables))


def reachability_auc(
    module: PairModule, labels: pd.DataFrame, tables: list[EmbeddingTable], calibration: ScoreCalibration | None = None
) -> dict[str, Any]:
    """ROC AUC of L's scores against the controller's outcomes on held-out pairs, and the Brier score of its
    probabilities (raw, and through `calibration` when given)."""
    logits = reachability_logits(module, labels, tables)
    scores = ScoreCalibration()(logits)
    reached = labels["reached"].to_numpy().astype(bool)
    auc = float(roc_auc_score(reached, scores)) if 0 < reached.mean() < 1 else float("nan")
    quality = {
        "pairs": int(len(labels)),
        "roc_auc": auc,
        "positive_fraction": float(reached.mean()),
        "brier_raw": float(brier_score_loss(reached, scores)),
    }
    if calibration is not None:
        quality["brier_calibrated"] = float(brier_score_loss(reached, calibration(logits)))
    return quality
