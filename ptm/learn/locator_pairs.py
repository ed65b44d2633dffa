"""The visual fix's training pairs: lattice nodes of one house within `MAX_DISTANCE_M`, in line of sight (the
locator learns where the target lies) or with a wall between them (it learns to place nothing), each panorama
read from the embedding cache at a random heading (`ptm train locator`, `ptm diagnose target-locator`)."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from ptm.config import Params
from ptm.data.ground_truth import GroundTruth
from ptm.data.truth import load_truths
from ptm.learn.embeddings import EmbeddingTable
from ptm.learn.store import embedding_tables
from ptm.sim.house import split_houses

MAX_DISTANCE_M = 2.0


def near_pair(truth: GroundTruth, rng: np.random.Generator, in_sight: bool) -> tuple[int, int] | None:
    """A random lattice node and another within `MAX_DISTANCE_M` of it, if the line between them is clear
    (`in_sight`) or blocked (not `in_sight`) as asked; else None (draw again)."""
    positions = truth.lattice.positions
    node = int(rng.integers(len(positions)))
    distance = np.hypot(*(positions - positions[node]).T)
    near = np.flatnonzero((distance > 0) & (distance <= MAX_DISTANCE_M))
    if not len(near):
        return None
    other = int(rng.choice(near))
    clear = bool(truth.line_of_sight(positions[node : node + 1], positions[other : other + 1])[0])
    return (node, other) if clear == in_sight else None


def sighted_pairs(
    table: EmbeddingTable,
    truth: GroundTruth,
    count: int,
    directions: int,
    rng: np.random.Generator,
    aligned: bool = False,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`count` pairs of one house: agent and target direction embeddings (count, directions, D) each, and the
    target's (x, y) in the agent's frame (count, 2), for nodes in line of sight within `MAX_DISTANCE_M`.
    `aligned` reads the target's panorama at the agent's heading (as an exact R would turn it), else at a
    heading of its own."""
    return _sighted(truth, count, rng, lambda x, y, theta: table.lookup(x, y, theta, directions), aligned)


def flow_pairs(
    table: EmbeddingTable, truth: GroundTruth, count: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`sighted_pairs`, aligned, with each panorama's whole embedding row (count, bins, D) for the flow bearing."""
    return _sighted(truth, count, rng, lambda x, y, theta: table.row(x, y, theta).astype(np.float32), True)


def _sighted(
    truth: GroundTruth,
    count: int,
    rng: np.random.Generator,
    read: Callable[[float, float, float], np.ndarray],
    aligned: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`count` sighted pairs, each panorama as `read(x, y, heading)` gives it (see `sighted_pairs`)."""
    positions = truth.lattice.positions
    agents: list[np.ndarray] = []
    targets: list[np.ndarray] = []
    where: list[tuple[float, float]] = []
    while len(where) < count:
        pair = near_pair(truth, rng, in_sight=True)
        if pair is None:
            continue
        node, other = pair
        heading, target_heading = rng.uniform(0.0, 2 * math.pi, 2)
        (x, y), (target_x, target_y) = positions[node], positions[other]
        agents.append(read(float(x), float(y), float(heading)))
        targets.append(read(float(target_x), float(target_y), float(heading if aligned else target_heading)))
        dx, dy = positions[other] - positions[node]
        cos, sin = math.cos(heading), math.sin(heading)
        where.append((cos * dx + sin * dy, -sin * dx + cos * dy))
    return np.stack(agents), np.stack(targets), np.asarray(where, np.float32)


def hidden_pairs(
    table: EmbeddingTable, truth: GroundTruth, count: int, directions: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """`count` pairs of one house that a fix must not place: lattice nodes within `MAX_DISTANCE_M` with a wall
    between them; agent and target direction embeddings (count, directions, D), the target read at the agent's
    heading (none when the house has no such pair)."""
    positions = truth.lattice.positions
    agents: list[np.ndarray] = []
    targets: list[np.ndarray] = []
    for _ in range(50 * count):
        if len(agents) == count:
            break
        pair = near_pair(truth, rng, in_sight=False)
        if pair is None:
            continue
        node, other = pair
        heading = rng.uniform(0.0, 2 * math.pi)
        (x, y), (target_x, target_y) = positions[node], positions[other]
        agents.append(table.lookup(x, y, heading, directions))
        targets.append(table.lookup(target_x, target_y, heading, directions))
    width = (0, directions, table.embeddings.shape[2])
    return (np.stack(agents), np.stack(targets)) if agents else (np.zeros(width, np.float32),) * 2


def house_pairs(
    params: Params, data_dir: Path, split: str, seed: int, pairs_of: Callable[..., tuple[np.ndarray, ...]]
) -> list[torch.Tensor]:
    """`pairs_of(table, truth, rng)` for every house of a split (each with its own seeded generator), its arrays
    concatenated over the houses as tensors."""
    houses = split_houses(data_dir, split)
    tables = embedding_tables(params, data_dir, houses)
    parts = [
        pairs_of(tables[name], truth, np.random.default_rng([seed, index]))
        for index, (name, truth) in enumerate(zip(houses, load_truths(params, data_dir, houses)))
    ]
    return [torch.from_numpy(np.concatenate([part[k] for part in parts])) for k in range(len(parts[0]))]


def sighted_split(
    params: Params, data_dir: Path, split: str, per_house: int, seed: int, aligned: bool = False
) -> list[torch.Tensor]:
    """`sighted_pairs` of every house of a split, concatenated: agents, targets, where (tensors)."""
    directions = params.networks.c_directions
    return house_pairs(
        params,
        data_dir,
        split,
        seed,
        lambda table, truth, rng: sighted_pairs(table, truth, per_house, directions, rng, aligned),
    )
