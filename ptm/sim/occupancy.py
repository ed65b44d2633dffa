"""Occupancy grids found by ray casting, with the agent-radius clearance and connectivity check.

Cells are squares of `resolution` metres; row = y, column = x. A vertical ray comes down through each
cell centre: a first hit at floor height means free floor, a hit higher up an obstacle, no hit no floor
(outside the building). `navigable` is the free space where the agent's disk fits, restricted to one
connected region (8-connectivity).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from scipy.ndimage import distance_transform_edt

from ptm.io import read_npz, write_npz_atomic
from ptm.sim.scene import FLOOR_TOLERANCE_M, Scene


@dataclass
class OccupancyGrid:
    """Free floor, clearance to the nearest obstacle and the navigable region of one house."""

    origin: tuple[float, float]
    resolution: float
    free: np.ndarray  # bool (rows, cols): floor and no obstacle
    clearance: np.ndarray  # float32 metres from a cell centre to the nearest non-free cell edge
    navigable: np.ndarray  # bool: the agent's centre may stand here, one connected region

    @property
    def shape(self) -> tuple[int, int]:
        return self.free.shape

    def cell_of(self, x: np.ndarray | float, y: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Row and column of world points (may lie outside the grid)."""
        col = np.floor((np.asarray(x) - self.origin[0]) / self.resolution).astype(int)
        row = np.floor((np.asarray(y) - self.origin[1]) / self.resolution).astype(int)
        return row, col

    def centre_of(self, row: np.ndarray | int, col: np.ndarray | int) -> tuple[np.ndarray, np.ndarray]:
        """World coordinates of cell centres."""
        x = self.origin[0] + (np.asarray(col) + 0.5) * self.resolution
        y = self.origin[1] + (np.asarray(row) + 0.5) * self.resolution
        return x, y

    def is_navigable(self, x: float, y: float) -> bool:
        """Whether the cell under a point is navigable (False outside the grid)."""
        row, col = self.cell_of(x, y)
        rows, cols = self.shape
        return bool(0 <= row < rows and 0 <= col < cols and self.navigable[row, col])

    def save(self, path: str | Path) -> str:
        """Write as a byte-stable npz; returns its sha256."""
        return write_npz_atomic(
            path,
            {
                "origin": np.array(self.origin, dtype=np.float64),
                "resolution": np.array(self.resolution, dtype=np.float64),
                "free": self.free,
                "clearance": self.clearance,
                "navigable": self.navigable,
            },
        )

    def free_distance(self, x: np.ndarray, y: np.ndarray, headings: np.ndarray, max_m: float) -> np.ndarray:
        """Metres from each point (x, y) along each heading (radians) to the first cell that is not free floor
        (a wall, furniture or the outside), capped at `max_m`: the floor-level depth a camera there would see.
        Points (P,) and headings (P, H) give (P, H); rays march in steps of half a cell."""
        step = self.resolution / 2
        distances = np.arange(step, max_m + step, step)
        headings = np.asarray(headings, dtype=np.float64)
        xs = np.asarray(x, dtype=np.float64)[:, None, None] + np.cos(headings)[..., None] * distances
        ys = np.asarray(y, dtype=np.float64)[:, None, None] + np.sin(headings)[..., None] * distances
        row, col = self.cell_of(xs, ys)
        rows, cols = self.shape
        inside = (row >= 0) & (row < rows) & (col >= 0) & (col < cols)
        free = np.zeros(row.shape, dtype=bool)
        free[inside] = self.free[row[inside], col[inside]]
        blocked = ~free
        first = np.where(blocked.any(axis=-1), blocked.argmax(axis=-1), len(distances))
        reached = np.concatenate([[0.0], distances])[first]
        return np.minimum(reached, max_m)

    @classmethod
    def load(cls, path: str | Path) -> OccupancyGrid:
        """Read a grid written by `save`."""
        arrays = read_npz(path, ("origin", "resolution", "free", "clearance", "navigable"))
        return cls(
            tuple(arrays["origin"].tolist()),
            float(arrays["resolution"]),
            arrays["free"].astype(bool),
            arrays["clearance"],
            arrays["navigable"].astype(bool),
        )


def free_components(mask: np.ndarray) -> tuple[int, np.ndarray]:
    """Number of 8-connected components of a boolean mask, and their label image (0 = background)."""
    count, labels = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8)
    return count - 1, labels


def clearance_of(free: np.ndarray, resolution: float) -> np.ndarray:
    """Metres from each free cell centre to the nearest edge of a non-free cell (0 on non-free cells)."""
    distance = distance_transform_edt(np.pad(free, 1))[1:-1, 1:-1]
    return np.where(free, (distance - 0.5) * resolution, 0.0).astype(np.float32)


def navigable_of(free: np.ndarray, resolution: float, agent_radius: float) -> tuple[np.ndarray, np.ndarray, int]:
    """Clearance, the largest connected region where the agent fits, and how many regions there were."""
    clearance = clearance_of(free, resolution)
    fits = clearance >= agent_radius
    count, labels = free_components(fits)
    if count == 0:
        return clearance, fits, 0
    sizes = np.bincount(labels.ravel())[1:]
    return clearance, labels == (1 + int(np.argmax(sizes))), count


def grid_frame(bounds: tuple[float, float, float, float], resolution: float) -> tuple[tuple[float, float], int, int]:
    """Origin and size of a grid covering `bounds` (x0, y0, x1, y1) with one cell of margin."""
    x0, y0, x1, y1 = bounds
    origin = (x0 - resolution, y0 - resolution)
    cols = int(np.ceil((x1 - x0) / resolution)) + 2
    rows = int(np.ceil((y1 - y0) / resolution)) + 2
    return origin, rows, cols


def raycast_free(
    scene: Scene,
    origin: tuple[float, float],
    resolution: float,
    rows: slice,
    cols: slice,
    ray_top: float,
    floor_z: float = 0.0,
) -> np.ndarray:
    """Free-floor mask of a window of the grid, by one vertical ray per cell."""
    row_index, col_index = np.mgrid[rows, cols]
    xs = origin[0] + (col_index.ravel() + 0.5) * resolution
    ys = origin[1] + (row_index.ravel() + 0.5) * resolution
    heights = scene.ray_heights(xs, ys, ray_top, floor_z - 0.1)
    free = np.abs(heights - floor_z) <= FLOOR_TOLERANCE_M
    return free.reshape(row_index.shape)


MAX_SURFACE_HITS = 64


def raycast_surfaces(
    scene: Scene, origin: tuple[float, float], resolution: float, shape: tuple[int, int], heights: tuple[float, ...]
) -> np.ndarray:
    """Cells crossed by any surface at the given heights: horizontal rays along every row and column.

    Vertical rays cannot see a wall whose inside they start in, or a wall that is a bare vertical sheet;
    horizontal rays record every crossing (all hits, not just the first), so thin or closed walls of a
    user's mesh show up as obstacles. Cells enclosed by a closed wall end up cut off from the free space.
    """
    rows, cols = shape
    x0, y0 = origin
    x1, y1 = x0 + cols * resolution, y0 + rows * resolution
    ys = y0 + (np.arange(rows) + 0.5) * resolution
    xs = x0 + (np.arange(cols) + 0.5) * resolution
    start_parts: list[np.ndarray] = []
    end_parts: list[np.ndarray] = []
    for z in heights:
        start_parts += [
            np.stack([np.full(rows, x0), ys, np.full(rows, z)], 1),
            np.stack([xs, np.full(cols, y0), np.full(cols, z)], 1),
        ]
        end_parts += [
            np.stack([np.full(rows, x1), ys, np.full(rows, z)], 1),
            np.stack([xs, np.full(cols, y1), np.full(cols, z)], 1),
        ]
    starts, ends = np.concatenate(start_parts), np.concatenate(end_parts)
    surfaces = np.zeros(shape, dtype=bool)
    for hit_number in range(MAX_SURFACE_HITS):
        points = scene.ray_hits(starts, ends, hit_number)
        found = np.isfinite(points[:, 0])
        if not found.any():
            break
        row, col = (
            np.floor((points[found, 1] - y0) / resolution).astype(int),
            np.floor((points[found, 0] - x0) / resolution).astype(int),
        )
        keep = (row >= 0) & (row < rows) & (col >= 0) & (col < cols)
        surfaces[row[keep], col[keep]] = True
    return surfaces


def occupancy_from_scene(
    scene: Scene,
    bounds: tuple[float, float, float, float],
    resolution: float,
    agent_radius: float,
    ray_top: float,
    floor_z: float = 0.0,
    band_heights: tuple[float, ...] = (),
) -> tuple[OccupancyGrid, int]:
    """Ray-cast a whole scene; returns the grid and the number of separate regions the agent fits in.

    `band_heights` (above the floor) adds horizontal rays at those heights (see `raycast_surfaces`).
    """
    origin, rows, cols = grid_frame(bounds, resolution)
    free = raycast_free(scene, origin, resolution, slice(0, rows), slice(0, cols), ray_top, floor_z)
    if band_heights:
        heights = tuple(floor_z + height for height in band_heights)
        free &= ~raycast_surfaces(scene, origin, resolution, (rows, cols), heights)
    clearance, navigable, regions = navigable_of(free, resolution, agent_radius)
    return OccupancyGrid(origin, resolution, free, clearance, navigable), regions
