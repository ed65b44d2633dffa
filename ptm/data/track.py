"""A sequence's poses and odometry as arrays, for look-ups per pair of steps.

Pair sampling asks a sequence for two poses and the odometry between them thousands of times (C's
tasks, L's labels, Table 5, the oracle's calibration); pandas row and column selection costs about a
millisecond each time, an array row a microsecond. The values are the frame's own. `distance_pairs`
draws Table 5's pairs (and `ptm diagnose c-vision`'s) from a track.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from ptm.sim.geometry import Pose


@dataclass(frozen=True)
class Track:
    """True poses and noisy odometry of each step of an exploration sequence or expert trajectory."""

    poses: np.ndarray  # (N, 3) x, y, theta
    odometry: np.ndarray  # (N, 3) the reading of the pose change into step i, in step i-1's frame

    @classmethod
    def of(cls, rows: pd.DataFrame) -> Track:
        """The arrays of a sequence's rows (columns x, y, theta, odo_dx, odo_dy, odo_dtheta)."""
        return cls(rows[["x", "y", "theta"]].to_numpy(), rows[["odo_dx", "odo_dy", "odo_dtheta"]].to_numpy())

    def __len__(self) -> int:
        return len(self.poses)

    def pose(self, step: int) -> Pose:
        """The true pose at `step`."""
        return Pose(*self.poses[step])

    def odometry_between(self, start: int, end: int) -> Pose:
        """The pose at `end` in the frame of `start` as the noisy odometry from one to the other tells it."""
        low, high = min(start, end), max(start, end)
        delta = Pose(0.0, 0.0, 0.0)
        for dx, dy, dtheta in self.odometry[low + 1 : high + 1]:
            delta = delta.compose(Pose(dx, dy, dtheta))
        return delta if end >= start else Pose(0.0, 0.0, 0.0).relative_to(delta)


ATTEMPTS = 50  # starts tried per pair before a distance is given up in a sequence


def distance_pairs(
    track: Track,
    count: int,
    centre: float,
    tolerance: float,
    max_gap: int,
    rng: np.random.Generator,
    later: bool = True,
) -> list[tuple[int, int]]:
    """Up to `count` (start, target) steps of a sequence whose straight distance is centre +- tolerance; with
    `later`, the target comes after the start (the way the sequence travelled), else on either side."""
    xy = track.poses[:, :2]
    pairs: list[tuple[int, int]] = []
    for _ in range(count * ATTEMPTS):
        if len(pairs) == count:
            break
        start = int(rng.integers(len(xy)))
        lo, hi = (start + 1 if later else max(0, start - max_gap)), min(len(xy), start + max_gap + 1)
        gaps = np.abs(np.hypot(*(xy[lo:hi] - xy[start]).T) - centre)
        choices = np.flatnonzero(gaps <= tolerance)
        if len(choices):
            pairs.append((start, lo + int(rng.choice(choices))))
    return pairs


def sample_pairs(
    track: Track, count: int, max_distance: float, max_gap: int, rng: np.random.Generator
) -> list[tuple[int, int]]:
    """`count` (start, target) step pairs of one sequence, straight distances spread evenly up to `max_distance`."""
    xy = track.poses[:, :2]
    pairs = []
    for _ in range(count):
        start = int(rng.integers(len(xy)))
        lo, hi = max(0, start - max_gap), min(len(xy), start + max_gap + 1)
        candidates = np.array([index for index in range(lo, hi) if index != start])
        distances = np.hypot(*(xy[candidates] - xy[start]).T)
        wanted = rng.uniform(0.0, max_distance)
        pairs.append((start, int(candidates[np.argmin(np.abs(distances - wanted))])))
    return pairs
