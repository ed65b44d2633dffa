"""Do the frozen embeddings show where the walls are? `ptm diagnose free-space`.

C can only steer round an obstacle its input shows. This probe asks the cached view embeddings that
question directly: at navigable lattice nodes of each house, facing each of `headings` random cache
directions, the label is whether the floor-level free distance straight ahead
(`OccupancyGrid.free_distance`) is below each radius; a logistic regression on the front view's
embedding is fitted on the training houses and scored (ROC AUC) on the training and the test houses.
An AUC near 0.5 on the test houses means the embedding carries no usable sign of the wall ahead there.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from sklearn.linear_model import LogisticRegression
from sklearn.metrics import roc_auc_score
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from ptm.config import Params
from ptm.data.ground_truth import GroundTruth
from ptm.data.truth import load_truths
from ptm.errors import InputError
from ptm.learn.embeddings import EmbeddingTable
from ptm.learn.store import embedding_tables
from ptm.sim.house import split_houses

RADII_M = (0.5, 1.0, 2.0)  # a wall within one step of the agent's body, within three, in the room
MAX_NODES = 400  # nodes per house
HEADINGS = 4  # cache directions per node


def front_embeddings(
    table: EmbeddingTable,
    truth: GroundTruth,
    rng: np.random.Generator,
    max_nodes: int = MAX_NODES,
    headings: int = HEADINGS,
) -> tuple[np.ndarray, np.ndarray]:
    """(embeddings (N, D) float32 of front views, free distance ahead (N,) metres) at navigable nodes of one house."""
    positions = truth.lattice.positions
    navigable = np.array([truth.grid.is_navigable(float(x), float(y)) for x, y in positions])
    nodes = rng.permutation(np.flatnonzero(navigable))[:max_nodes]
    bins = np.stack([rng.choice(table.bins, headings, replace=False) for _ in nodes])
    theta = 2 * math.pi * bins / table.bins
    free = truth.grid.free_distance(positions[nodes, 0], positions[nodes, 1], theta, max(RADII_M) + 0.5)
    embeddings = table.embeddings[nodes[:, None], bins].astype(np.float32)
    return embeddings.reshape(-1, embeddings.shape[-1]), free.ravel()


def _split(params: Params, data_dir: Path, split: str, seed: int) -> tuple[np.ndarray, np.ndarray]:
    houses = split_houses(data_dir, split)
    tables = embedding_tables(params, data_dir, houses)
    parts = [
        front_embeddings(tables[name], truth, np.random.default_rng([seed, index]))
        for index, (name, truth) in enumerate(zip(houses, load_truths(params, data_dir, houses)))
    ]
    return np.concatenate([part[0] for part in parts]), np.concatenate([part[1] for part in parts])


def free_space_diagnosis(params: Params, data_dir: Path) -> dict[str, Any]:
    """Per radius: the blocked share and the probe's ROC AUC on the training and the test houses."""
    train_x, train_free = _split(params, data_dir, "train", params.seed)
    test_x, test_free = _split(params, data_dir, "test", params.seed + 1)
    result: dict[str, Any] = {"views": {"train": int(len(train_x)), "test": int(len(test_x))}, "radii": {}}
    for radius in RADII_M:
        train_y, test_y = train_free < radius, test_free < radius
        if train_y.all() or not train_y.any():
            raise InputError(
                f"{data_dir}: every training-house view is {'blocked' if train_y.all() else 'free'} "
                f"within {radius:g} m: nothing to fit the probe on"
            )
        probe = make_pipeline(StandardScaler(), LogisticRegression(max_iter=2000)).fit(train_x, train_y)
        result["radii"][f"{radius:g}"] = {
            "blocked_share": {"train": float(train_y.mean()), "test": float(test_y.mean())},
            "roc_auc": {
                "train": _auc(train_y, probe.predict_proba(train_x)[:, 1]),
                "test": _auc(test_y, probe.predict_proba(test_x)[:, 1]),
            },
        }
    return result


def _auc(labels: np.ndarray, scores: np.ndarray) -> float | None:
    """ROC AUC (None when every view has the same label)."""
    return float(roc_auc_score(labels, scores)) if 0 < labels.mean() < 1 else None
