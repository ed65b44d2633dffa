"""The simulator's answers about space: geodesic distance and line of sight between any points.

Geodesics and line of sight go through tables over lattice nodes (one Dijkstra and one sweep of
segments per node), so oracles and metrics can ask millions of pairs cheaply; a point is snapped to
its nearest node, which costs at most one lattice half-diagonal at each end. Line of sight walks the
segment over the navigable grid (the agent's disc fits all along it). The tables are computed once per
house by `ptm truth` (`data/truth/<house>.npz`, byte-stable) and loaded by every later stage.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import cast

import numpy as np

from ptm.data.lattice import Lattice
from ptm.io import ArtifactError, read_npz, write_npz_atomic
from ptm.sim.geodesic import distance_field
from ptm.sim.occupancy import OccupancyGrid


@dataclass
class GroundTruth:
    """Geodesic and visibility queries on one house."""

    grid: OccupancyGrid
    lattice: Lattice
    table: np.ndarray  # (N, N) float32 geodesic metres between lattice nodes (inf: unreachable)
    visible: np.ndarray  # (N, N) bool: the straight segment between two nodes stays navigable

    @classmethod
    def build(cls, grid: OccupancyGrid, lattice: Lattice) -> GroundTruth:
        """One Dijkstra per lattice node over the navigable grid."""
        nodes = lattice.positions
        rows, cols = grid.cell_of(nodes[:, 0], nodes[:, 1])
        table = np.empty((len(nodes), len(nodes)), dtype=np.float32)
        for index, (row, col) in enumerate(zip(rows, cols)):
            table[index] = distance_field(grid, (int(row), int(col)))[rows, cols]
        truth = cls(grid, lattice, np.minimum(table, table.T), np.zeros((len(nodes), len(nodes)), dtype=bool))
        for index in range(len(nodes)):
            truth.visible[index] = truth.line_of_sight(np.repeat(nodes[index : index + 1], len(nodes), axis=0), nodes)
        truth.visible &= truth.visible.T
        return truth

    def save(self, path: Path, source: str) -> None:
        """Write the tables, the lattice they index and `source` (what they were built from), byte-stable and atomic."""
        write_npz_atomic(
            path,
            {
                "positions": self.lattice.positions,
                "table": self.table,
                "visible": self.visible,
                "source": np.array(source),
            },
        )

    @classmethod
    def load(cls, path: Path, grid: OccupancyGrid, lattice: Lattice, source: str) -> GroundTruth:
        """The tables `ptm truth` wrote from `source` (`truth_source`) for this house's grid and lattice."""
        if not Path(path).is_file():
            raise ArtifactError(f"{path}: missing; run `ptm truth` (DVC stage truth) after `ptm envs`")
        arrays = read_npz(path, ("positions", "table", "visible", "source"))
        if (
            str(arrays["source"]) != source
            or arrays["positions"].shape != lattice.positions.shape
            or not np.array_equal(arrays["positions"], lattice.positions)
        ):
            raise ArtifactError(
                f"{path}: built from {str(arrays['source'])!r} with {len(arrays['positions'])} "
                f"lattice nodes, expected {source!r} with {len(lattice)}; run `ptm truth` again"
            )
        return cls(grid, lattice, arrays["table"], arrays["visible"])

    def _nodes(self, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest lattice nodes of each pair's ends, in one tree query."""
        both = self.lattice.nearest(*np.concatenate([a, b]).T)
        return both[: len(a)], both[len(a) :]

    def nodes_visible(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Line of sight between the lattice nodes nearest each pair (a table look-up)."""
        a, b = np.atleast_2d(a), np.atleast_2d(b)
        return self.visible[self._nodes(a, b)]

    def geodesic(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Geodesic metres between points a (M, 2) and b (M, 2), pairwise; Euclidean when it is longer."""
        a, b = np.atleast_2d(a), np.atleast_2d(b)
        return np.maximum(self.table[self._nodes(a, b)], np.hypot(*(a - b).T))

    def travel_distances(
        self, a: np.ndarray, b: np.ndarray, nodes: tuple[np.ndarray, np.ndarray] | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """(g, e) per pair: the metres a local controller must cover (straight in line of sight, else the
        geodesic) and the straight ones; one point a (1, 2) pairs with every b. `nodes`: the lattice nodes
        of a and b when the caller has them."""
        a, b = np.atleast_2d(a), np.atleast_2d(b)
        nodes = self._nodes(a, b) if nodes is None else nodes
        straight = np.hypot(*(b - a).T)
        return np.where(self.visible[nodes], straight, np.maximum(self.table[nodes], straight)), straight

    def line_of_sight(self, a: np.ndarray, b: np.ndarray, step: float | None = None) -> np.ndarray:
        """Whether the straight segment between each pair stays on navigable cells."""
        a, b = np.atleast_2d(a), np.atleast_2d(b)
        step = step or self.grid.resolution
        samples = max(2, int(np.ceil(np.hypot(*(a - b).T).max() / step)) + 1)
        fractions = np.linspace(0.0, 1.0, samples)[None, :, None]
        points = a[:, None, :] + (b - a)[:, None, :] * fractions
        row, col = self.grid.cell_of(points[..., 0], points[..., 1])
        rows, cols = self.grid.shape
        inside = (row >= 0) & (row < rows) & (col >= 0) & (col < cols)
        ok = np.zeros(row.shape, dtype=bool)
        ok[inside] = self.grid.navigable[row[inside], col[inside]]
        return cast(np.ndarray, ok.all(axis=1))  # a 2-d array's rows: an array


def truth_path(data_dir: Path, house: str) -> Path:
    """Where `ptm truth` keeps a house's tables."""
    return Path(data_dir) / "truth" / f"{house}.npz"


def truth_source(house_spec: dict, spacing: float) -> str:
    """What a house's tables depend on: its occupancy grid (by checksum) and the lattice spacing."""
    return f"{house_spec['occupancy_sha256']}@{spacing:g}m"
