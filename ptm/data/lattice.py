"""The lattice of positions where panoramas are rendered, and nearest-node lookup for any position."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ptm.sim.occupancy import OccupancyGrid


KNOWN_POINTS = 500_000


@dataclass
class Lattice:
    """Navigable points of a square lattice with `spacing` metres between neighbours."""

    spacing: float
    positions: np.ndarray  # (N, 2) float64 world x, y

    def __post_init__(self) -> None:
        self._tree = cKDTree(self.positions)
        self._known: dict[tuple[float, float], int] = {}

    def __len__(self) -> int:
        return len(self.positions)

    def nearest(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        """Index of the lattice node nearest each query point.

        Answers are remembered per exact point (maps and navigation ask about the same observations
        over and over; a dictionary look-up is several times cheaper than a tree query), up to
        `KNOWN_POINTS` points, after which the memory starts afresh.
        """
        keys = list(zip(np.atleast_1d(x).tolist(), np.atleast_1d(y).tolist()))
        known = self._known
        index = np.fromiter((known.get(key, -1) for key in keys), dtype=np.int64, count=len(keys))
        missing = np.flatnonzero(index < 0)
        if len(missing):
            if len(known) > KNOWN_POINTS:
                known.clear()
            _, found = self._tree.query(np.array([keys[i] for i in missing], dtype=np.float64))
            index[missing] = found
            known.update(zip((keys[i] for i in missing), np.asarray(found).tolist()))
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
        raise ValueError(f"no lattice point at spacing {spacing} m falls on navigable floor")
    return Lattice(spacing, np.stack([gx.ravel()[keep], gy.ravel()[keep]], axis=1))
