"""Observations as the agent receives them, and the exploration sequences that deliver them.

An `Observation` carries the panorama (heading at the centre column) and, beside it, the simulator's
true pose. Memory and navigation treat observations as opaque and hand them to the components; only
oracle components and evaluation code read `true_pose`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np
import pandas as pd

from ptm.data.obs_store import ObservationStore
from ptm.errors import InputError
from ptm.sim.geometry import Pose


@dataclass(frozen=True)
class Observation:
    """What the agent sees at one moment (and the truth kept beside it for oracles and evaluation)."""

    panorama: np.ndarray | None
    true_pose: Pose
    embedding: np.ndarray | None = None  # the shared frozen encoder's row (`ptm.learn.embeddings`)
    own_embeddings: Mapping[str, np.ndarray] = field(default_factory=dict)  # rows of networks with their own encoder


class Observer(Protocol):
    """What an agent at a pose receives: pixels, cached embeddings or (for oracles) nothing but the truth."""

    def observe(self, pose: Pose) -> Observation:
        """The observation at `pose`."""


class BlindObserver:
    """Observations without pixels (oracle components read only the true pose)."""

    def observe(self, pose: Pose) -> Observation:
        """The true pose alone."""
        return Observation(None, pose)


@dataclass
class PanoramaObserver:
    """Panoramas from the observation store."""

    store: ObservationStore

    def observe(self, pose: Pose) -> Observation:
        """The stored panorama nearest `pose`, rolled to its heading."""
        return Observation(self.store.observe(pose.x, pose.y, pose.theta), pose)


@dataclass(frozen=True)
class Step:
    """One step of an exploration sequence as the agent receives it: observation and odometry."""

    observation: Observation
    odometry: Pose  # noisy reading of the pose change since the previous step, in its frame


def load_sequence(explore_dir: Path, house: str, sequence: int = 0) -> pd.DataFrame:
    """The rows of one exploration sequence."""
    frame = pd.read_parquet(Path(explore_dir) / house / "exploration.parquet")
    chosen = frame[frame["sequence"] == sequence]
    if chosen.empty:
        raise InputError(f"{explore_dir}/{house}/exploration.parquet: no sequence {sequence}")
    return chosen.reset_index(drop=True)


def load_runs(explore_dir: Path, house: str) -> list[pd.DataFrame]:
    """Every exploration sequence of a house, then every expert trajectory it has, each a run of frames in time order."""
    house_dir = Path(explore_dir) / house
    runs = [
        rows.reset_index(drop=True)
        for _, rows in pd.read_parquet(house_dir / "exploration.parquet").groupby("sequence")
    ]
    if (house_dir / "trajectories.parquet").is_file():
        trajectories = pd.read_parquet(house_dir / "trajectories.parquet").groupby("trajectory")
        runs += [rows.reset_index(drop=True) for _, rows in trajectories]
    return runs


def sequence_steps(rows: pd.DataFrame, observer: Observer, length: int | None = None) -> list[Step]:
    """Steps of a sequence (its first `length`), each observation from `observer`."""
    rows = rows.iloc[:length] if length else rows
    return [
        Step(observer.observe(Pose(x, y, theta)), Pose(dx, dy, dtheta))
        for x, y, theta, dx, dy, dtheta in rows[["x", "y", "theta", "odo_dx", "odo_dy", "odo_dtheta"]].to_numpy()
    ]
