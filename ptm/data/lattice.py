"""The lattice of positions where panoramas are rendered, and nearest-node lookup for any position."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ptm.errors import InputError
from ptm.sim.occupancy import OccupancyGrid


@dataclass
class Lattice:
    """Navigable points of a square lattice with `spacing` metres between neighbours."""

    spacing: float
    positions: np.ndarray  # (N, 2) float64 world x, y

    def __post_init__(self) -> None:
        self._tree = cKDTree(self.positions)
        self._origin = self.positions.min(axis=0)
        steps = np.rint((self.positions - self._origin) / self.spacing).astype(np.int64)
        self._index = np.full(tuple(steps.max(axis=0) + 1), -1, dtype=np.int64)
        self._index[steps[:, 0], steps[:, 1]] = np.arange(len(self.positions))
        self._table = self._index.tolist()
        self._corner = (float(self._origin[0]), float(self._origin[1]))

    def _nearest_one(self, x: float, y: float) -> int:
        i, j = round((x - self._corner[0]) / self.spacing), round((y - self._corner[1]) / self.spacing)
        if 0 <= i < len(self._table) and 0 <= j < len(self._table[0]) and self._table[i][j] >= 0:
            return self._table[i][j]
        return int(self._tree.query((x, y))[1])

    def __len__(self) -> int:
        return len(self.positions)

    def nearest(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        """Index of the lattice node nearest each query point.

        The full square lattice's nearest point is found by rounding; when a node stands there it is the
        nearest one (the nodes are a subset of that lattice), otherwise the k-d tree answers.
        """
        if np.ndim(x) == 0 and np.ndim(y) == 0:
            return np.array([self._nearest_one(float(x), float(y))])
        points = np.stack([np.atleast_1d(x), np.atleast_1d(y)], axis=1).astype(np.float64)
        steps = np.rint((points - self._origin) / self.spacing).astype(np.int64)
        shape = self._index.shape
        inside = (steps[:, 0] >= 0) & (steps[:, 0] < shape[0]) & (steps[:, 1] >= 0) & (steps[:, 1] < shape[1])
        index = np.full(len(points), -1, dtype=np.int64)
        index[inside] = self._index[steps[inside, 0], steps[inside, 1]]
        missing = np.flatnonzero(index < 0)
        if len(missing):
            index[missing] = self._tree.query(points[missing])[1]
        return index


def build_lattice(grid: OccupancyGrid, spacing: float) -> Lattice:
    """Lattice points (aligned to the grid origin, offset by half a spacing) on navigable cells."""
    rows, cols = grid.shape
    x0, y0 = grid.origin
    xs = np.arange(x0 + spacing / 2, x0 + cols * grid.resolution, spacing)
    ys = np.arange(y0 + spacing / 2, y0 + rows * grid.resolution, spacing)
    gx, gy = np.meshgrid(xs, ys)
    row, col = grid.cell_of(gx.ravel(), gy.ravel())
    inside = (row >= 0) & (row < rows) & (col >= 0) & (col < cols)
    keep = np.zeros(len(row), dtype=bool)
    keep[inside] = grid.navigable[row[inside], col[inside]]
    if not keep.any():
        raise InputError(f"no lattice point at spacing {spacing} m falls on navigable floor")
    return Lattice(spacing, np.stack([gx.ravel()[keep], gy.ravel()[keep]], axis=1))
