"""Training samples for the heads, as view requests (house, node, direction bin) with inputs and labels.

- R (section 4.1.3): pairs of nearby nodes in line of sight at random headings; the label of each
  narrowing round is the candidate rotation nearest the true one (labels come free from panorama rolls).
- SPTM's retrieval network: frames of one exploration sequence within `networks.sptm.horizon_steps` are
  positives, frames at least `networks.sptm.negative_gap_steps` apart negatives (SPTM's rule).
- SPTM's locomotion network: the action taken at a frame, given the frame and one up to
  `networks.sptm.action_horizon` steps later (SPTM's self-supervised rule).
- L's pretraining: lattice node pairs at random headings, soft-labelled by the oracle L's calibrated
  curve (the local oracle C's measured success against distance).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ptm.data.ground_truth import GroundTruth
from ptm.learn.embeddings import front_bin, view_bins
from ptm.models.inputs import network_view_indices, round_offsets, round_spacing


@dataclass
class Samples:
    """requests (N, K, 3) int64, extra (N, E) float32 (E may be 0), labels (N,) (int64 or float32), rounds (N,)."""

    requests: np.ndarray
    extra: np.ndarray
    labels: np.ndarray
    rounds: np.ndarray

    def __len__(self) -> int:
        return len(self.labels)

    @staticmethod
    def concat(parts: list[Samples]) -> Samples:
        """One set from several (houses)."""
        return Samples(
            *(
                np.concatenate([getattr(part, name) for part in parts])
                for name in ("requests", "extra", "labels", "rounds")
            )
        )


def panorama_requests(house: int, node: int, front: int, bins: int, views: int) -> np.ndarray:
    """(views, 3) requests of an observation's network views: view i looks i quarter turns clockwise."""
    return np.stack([np.full(views, house), np.full(views, node), view_bins(front, bins, views)], axis=1)


def pair_requests(
    house: int | np.ndarray,
    first: np.ndarray,
    front_first: np.ndarray,
    second: np.ndarray,
    front_second: np.ndarray,
    bins: int,
    views: int,
) -> np.ndarray:
    """(N, 2 * views, 3) requests of N observation pairs: `panorama_requests` of each end, side by side."""
    nodes = np.stack([first, second], axis=1)
    directions = (np.stack([front_first, front_second], axis=1)[:, :, None] + network_view_indices(bins, views)) % bins
    ends = np.repeat(nodes[:, :, None], views, axis=2)
    houses = np.broadcast_to(np.asarray(house).reshape(-1, 1, 1), ends.shape)
    return np.stack([houses, ends, directions], axis=3).reshape(len(nodes), 2 * views, 3).astype(np.int64)


def correct_choice(rotation: int, centre: int, round_index: int, bins: int) -> int:
    """The candidate whose interval holds `rotation` (all bins)."""
    spacing = round_spacing(round_index, bins)
    shifted = (rotation - centre - round_offsets(round_index, bins)[0] + spacing // 2) % bins
    return min(int(shifted // spacing), 3)


def teacher_path(rotation: int, bins: int, rounds: int) -> tuple[list[int], list[int]]:
    """Centres before each round and correct choices when every earlier round chose right."""
    centre, centres, choices = 0, [], []
    for round_index in range(rounds):
        choice = correct_choice(rotation, centre, round_index, bins)
        centres.append(centre)
        choices.append(choice)
        centre = int(centre + round_offsets(round_index, bins)[choice])
    return centres, choices


def nearby_pair(truth: GroundTruth, max_distance_m: float, rng: np.random.Generator) -> tuple[int, int]:
    """Two lattice nodes (possibly the same) in line of sight within `max_distance_m`: R's "close by" pairs."""
    nodes = truth.lattice.positions
    while True:
        a = int(rng.integers(len(nodes)))
        b = int(rng.choice(np.flatnonzero(np.hypot(*(nodes - nodes[a]).T) <= max_distance_m)))
        if b == a or truth.nodes_visible(nodes[a], nodes[b : b + 1])[0]:
            return a, b


def rotation_samples(
    truth: GroundTruth, house: int, count: int, bins: int, rounds: int, max_distance_m: float, rng: np.random.Generator
) -> Samples:
    """R's samples in one house: A's four candidate views, B's front view, the round and its label."""
    requests: list[np.ndarray] = []
    labels: list[int] = []
    round_of: list[int] = []
    while len(labels) < count:
        a, b = nearby_pair(truth, max_distance_m, rng)
        front_a, front_b = (int(value) for value in rng.integers(bins, size=2))
        rotation = (front_b - front_a) % bins
        centres, choices = teacher_path(rotation, bins, rounds)
        round_index = int(rng.integers(rounds))
        directions = (front_a + centres[round_index] + round_offsets(round_index, bins)) % bins
        candidate = np.stack([np.full(4, house), np.full(4, a), directions], axis=1)
        requests.append(np.concatenate([candidate, [[house, b, front_b]]]))
        labels.append(choices[round_index])
        round_of.append(round_index)
    return Samples(
        np.array(requests, dtype=np.int64),
        np.zeros((count, 0), np.float32),
        np.array(labels, dtype=np.int64),
        np.array(round_of, dtype=np.int64),
    )


def sequence_nodes(truth: GroundTruth, rows: pd.DataFrame, bins: int) -> tuple[np.ndarray, np.ndarray]:
    """Lattice node and front bin of every frame of a sequence."""
    return truth.lattice.nearest(rows["x"].to_numpy(), rows["y"].to_numpy()), front_bin(rows["theta"].to_numpy(), bins)


def sptm_retrieval_samples(
    truth: GroundTruth,
    house: int,
    rows: pd.DataFrame,
    count: int,
    bins: int,
    positive_steps: int,
    negative_steps: int,
    rng: np.random.Generator,
) -> Samples:
    """SPTM's retrieval pairs from one exploration sequence, half positive, half negative."""
    nodes, fronts = sequence_nodes(truth, rows, bins)
    frames = len(rows)
    requests, labels = [], []
    for index in range(count):
        first = int(rng.integers(frames))
        if index % 2 == 0:
            second = int(np.clip(first + rng.integers(-positive_steps, positive_steps + 1), 0, frames - 1))
        else:
            far = np.concatenate(
                [
                    np.arange(0, max(0, first - negative_steps + 1)),
                    np.arange(min(frames, first + negative_steps), frames),
                ]
            )
            if not len(far):
                continue
            second = int(rng.choice(far))
        requests.append([[house, nodes[first], fronts[first]], [house, nodes[second], fronts[second]]])
        labels.append(float(index % 2 == 0))
    return Samples(
        np.array(requests, dtype=np.int64),
        np.zeros((len(labels), 0), np.float32),
        np.array(labels, dtype=np.float32),
        np.zeros(len(labels), np.int64),
    )


def sptm_locomotion_samples(
    truth: GroundTruth, house: int, rows: pd.DataFrame, count: int, bins: int, horizon: int, rng: np.random.Generator
) -> Samples:
    """SPTM's locomotion samples: (frame t, frame t + k), k in 1..horizon -> the action taken at t."""
    nodes, fronts = sequence_nodes(truth, rows, bins)
    actions = rows["action"].to_numpy()
    starts = rng.integers(len(rows) - 1, size=count)
    leads = np.minimum(starts + rng.integers(1, horizon + 1, size=count), len(rows) - 1)
    requests = np.stack(
        [
            np.stack([np.full(count, house), nodes[starts], fronts[starts]], axis=1),
            np.stack([np.full(count, house), nodes[leads], fronts[leads]], axis=1),
        ],
        axis=1,
    )
    return Samples(
        requests.astype(np.int64),
        np.zeros((count, 0), np.float32),
        actions[starts + 1].astype(np.int64),
        np.zeros(count, np.int64),
    )


def reach_curve_samples(
    truth: GroundTruth,
    house: int,
    count: int,
    bins: int,
    views: int,
    curve: Callable[[np.ndarray, np.ndarray], np.ndarray],
    max_distance_m: float,
    rng: np.random.Generator,
) -> Samples:
    """L's pretraining pairs: half within `max_distance_m`, half anywhere, labelled curve(travel, straight)."""
    nodes = truth.lattice.positions
    first = rng.integers(len(nodes), size=count)
    second = rng.integers(len(nodes), size=count)
    for index in range(0, count, 2):
        near = np.flatnonzero(np.hypot(*(nodes - nodes[first[index]]).T) <= max_distance_m)
        second[index] = int(rng.choice(near))
    labels = curve(*truth.travel_distances(nodes[first], nodes[second])).astype(np.float32)
    fronts = rng.integers(bins, size=(count, 2))
    requests = pair_requests(house, first, fronts[:, 0], second, fronts[:, 1], bins, views)
    return Samples(requests, np.zeros((count, 0), np.float32), labels, np.zeros(count, np.int64))


def view_depths(
    truths: list[GroundTruth], requests: np.ndarray, bins: int, fov_deg: float, depth_bins: int, max_m: float
) -> np.ndarray:
    """The encoder's depth labels: for each view request (house, node, bin) of `requests` (N, K, 3), the floor-level
    free distance (`OccupancyGrid.free_distance`) at `depth_bins` bearings across the view, from its left edge
    (heading + fov / 2) to its right, as log metres (at least 0.1 m): (N, K * depth_bins) float32."""
    flat = requests.reshape(-1, 3)
    offsets = np.radians(fov_deg) * (0.5 - (np.arange(depth_bins) + 0.5) / depth_bins)
    out = np.empty((len(flat), depth_bins), np.float32)
    for house in np.unique(flat[:, 0]):
        rows = np.flatnonzero(flat[:, 0] == house)
        truth = truths[int(house)]
        points = truth.lattice.positions[flat[rows, 1]]
        headings = 2 * np.pi * flat[rows, 2][:, None] / bins + offsets[None, :]
        out[rows] = np.log(np.maximum(truth.grid.free_distance(points[:, 0], points[:, 1], headings, max_m), 0.1))
    return out.reshape(len(requests), -1)


DEPTH_TABLE_CHUNK = 64  # lattice nodes ray-cast at a time (bounds the ray march's memory)


def view_depth_table(truth: GroundTruth, bins: int, fov_deg: float, depth_bins: int, max_m: float) -> np.ndarray:
    """`view_depths` of every (lattice node, heading bin) of one house: (nodes, bins, depth_bins) float32, so
    that a batch's labels are a lookup."""
    nodes = len(truth.lattice.positions)
    out = np.empty((nodes, bins, depth_bins), np.float32)
    for start in range(0, nodes, DEPTH_TABLE_CHUNK):
        chunk = np.arange(start, min(start + DEPTH_TABLE_CHUNK, nodes))
        requests = np.stack(
            [
                np.zeros((len(chunk), bins), np.int64),
                np.repeat(chunk[:, None], bins, 1),
                np.tile(np.arange(bins), (len(chunk), 1)),
            ],
            axis=2,
        )
        out[chunk] = view_depths([truth], requests, bins, fov_deg, depth_bins, max_m).reshape(
            len(chunk), bins, depth_bins
        )
    return out
