"""Can the frozen embeddings place a target that is in sight? `ptm diagnose target-locator`.

The local oracle C owes its navigation to one skill: once its target is in line of sight and close
(`oracle.c_sight_m`), it knows where the target is and stops trusting a hint that may be off by the
error of the last arrival (`ptm diagnose nav-trace --set oracle.c_sight_m=0.01` takes that skill away).
A learned C can only learn it if the two panoramas' embeddings tell where the target lies. This probe
asks them directly: for pairs of lattice nodes of one house, in line of sight and at most
`MAX_DISTANCE_M` apart, the agent facing a random heading, a head of C's shape (`ControlHead`: both
panoramas' views and their direction-by-direction cosines, no hint) is trained on the training houses to
regress the target's position in the agent's frame. The target's panorama is read either at a heading of
its own (`unaligned`, as C sees it) or at the agent's heading (`aligned`: as it looks once R's estimate
of the rotation between the two turns it). Each locator is scored on the training and the test houses,
by distance band, against the constant that best fits the training labels (their mean), as median
position error and median bearing error. A locator no better than the constant on the test houses has
nothing to teach C there. Beside them, `flow` scores the visual fix's bearing (`ptm.models.flow_bearing`,
nothing trained, the window `nav.fix_flow_window_deg`) on aligned pairs of the training, validation and
test houses, against the constant bearing straight ahead."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from ptm.config import Params
from ptm.data.ground_truth import GroundTruth
from ptm.data.truth import load_truths
from ptm.learn.embeddings import EmbeddingTable
from ptm.learn.store import embedding_tables
from ptm.models.flow_bearing import flow_bearing
from ptm.models.networks import ControlHead
from ptm.sim.geometry import wrap_angle
from ptm.sim.house import split_houses

MAX_DISTANCE_M = 2.0
BANDS_M = ((0.0, 1.0), (1.0, 1.5), (1.5, 2.0))
EPOCHS = 15
FLOW_PAIRS = 1000  # sighted pairs per house the flow bearing is scored on
BATCH = 256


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


def train_locator(
    agents: torch.Tensor,
    targets: torch.Tensor,
    where: torch.Tensor,
    hidden: int,
    learning_rate: float,
    seed: int,
    epochs: int = EPOCHS,
) -> ControlHead:
    """A `ControlHead` regressing `where` (N, 2) from the direction embeddings (N, directions, D), in eval mode."""
    torch.manual_seed(seed)
    head = ControlHead(agents.shape[1], agents.shape[2], 2, 0, hidden, raw=True)
    optimizer = torch.optim.Adam(head.parameters(), lr=learning_rate)
    generator = torch.Generator().manual_seed(seed)
    for _ in range(epochs):
        head.train()
        order = torch.randperm(len(where), generator=generator)
        for start in range(0, len(order) - BATCH + 1, BATCH):
            batch = order[start : start + BATCH]
            loss = nn.functional.smooth_l1_loss(head(agents[batch], targets[batch]), where[batch])
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
    return head.eval()


def locator_scores(
    head: ControlHead, constant: torch.Tensor, agents: torch.Tensor, targets: torch.Tensor, where: torch.Tensor
) -> dict[str, Any]:
    """Per distance band (`BANDS_M`): pairs, the head's and the constant's median position error, the head's
    median bearing error."""
    with torch.no_grad():
        predicted = head(agents, targets)
    error, baseline = (predicted - where).norm(dim=1), (constant - where).norm(dim=1)
    turn = torch.atan2(predicted[:, 1], predicted[:, 0]) - torch.atan2(where[:, 1], where[:, 0])
    bearing = torch.rad2deg(torch.atan2(torch.sin(turn), torch.cos(turn))).abs()
    distance, out = where.norm(dim=1), {}
    for low, high in BANDS_M:
        band = (distance > low) & (distance <= high)
        some = bool(band.any())
        out[f"{low:g}-{high:g}"] = {
            "pairs": int(band.sum()),
            "median_error_m": float(error[band].median()) if some else None,
            "constant_median_error_m": float(baseline[band].median()) if some else None,
            "median_bearing_error_deg": float(bearing[band].median()) if some else None,
        }
    return out


def flow_scores(agents: np.ndarray, targets: np.ndarray, where: np.ndarray, window: int) -> dict[str, Any]:
    """Per distance band (`BANDS_M`): pairs, `flow_bearing`'s median bearing error and a constant bearing's
    (straight ahead), in degrees."""
    estimates = np.array([flow_bearing(agent, target, window) for agent, target in zip(agents, targets)])
    truth = np.arctan2(where[:, 1], where[:, 0])
    error = np.degrees(np.abs([wrap_angle(float(turn)) for turn in estimates - truth]))
    ahead, distance, out = np.degrees(np.abs(truth)), np.hypot(where[:, 0], where[:, 1]), {}
    for low, high in BANDS_M:
        band = (distance > low) & (distance <= high)
        some = bool(band.any())
        out[f"{low:g}-{high:g}"] = {
            "pairs": int(band.sum()),
            "median_bearing_error_deg": float(np.median(error[band])) if some else None,
            "constant_median_bearing_error_deg": float(np.median(ahead[band])) if some else None,
        }
    return out


def target_locator_diagnosis(params: Params, data_dir: Path, per_house: int = 15000) -> dict[str, Any]:
    """Per reading of the target's panorama (`unaligned`: at its own heading; `aligned`: at the agent's), split
    and distance band: the locator's and the constant's median position error, the bearing error; and `flow`:
    the flow bearing's median bearing error on `FLOW_PAIRS` aligned pairs per house of every split."""
    out: dict[str, Any] = {"max_distance_m": MAX_DISTANCE_M}
    for name, aligned in (("unaligned", False), ("aligned", True)):
        train = sighted_split(params, data_dir, "train", per_house, params.seed, aligned)
        test = sighted_split(params, data_dir, "test", max(1, per_house // 5), params.seed + 1, aligned)
        agents, targets, where = train
        head = train_locator(agents, targets, where, params.networks.hidden, params.training.learning_rate, params.seed)
        constant = train[2].mean(0, keepdim=True)
        out[name] = {
            "pairs": {"train": int(len(train[2])), "test": int(len(test[2]))},
            **{split: locator_scores(head, constant, *pairs) for split, pairs in (("train", train), ("test", test))},
        }
    out["flow"] = {}
    for split in ("train", "val", "test"):
        pairs = house_pairs(
            params,
            data_dir,
            split,
            params.seed + 3,
            lambda table, truth, rng: flow_pairs(table, truth, FLOW_PAIRS, rng),
        )
        rows, turned, placed = (part.numpy() for part in pairs)
        out["flow"][split] = flow_scores(rows, turned, placed, params.flow_window_bins)
    return out
