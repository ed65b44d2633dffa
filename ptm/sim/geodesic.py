"""Geodesic distances and optimal paths on the occupancy grid (Dijkstra, 8-connected).

Distances count metres along the navigable cells; planning uses an inflated cost map instead (cost rises
near obstacles, section 5's "costmap optimization"), so expert paths keep off the walls.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from skimage.graph import MCP_Geometric

from ptm.config import WorldParams
from ptm.sim.occupancy import OccupancyGrid


def inflated_costs(grid: OccupancyGrid, params: WorldParams) -> np.ndarray:
    """Per-cell travel cost: 1 far from obstacles, up to 1 + inflation_weight at the agent's radius."""
    costs = np.full(grid.shape, np.inf)
    margin = grid.clearance - params.agent_radius_m
    if params.inflation_radius_m > 0:
        penalty = params.inflation_weight * np.clip(1.0 - margin / params.inflation_radius_m, 0.0, 1.0)
    else:
        penalty = np.zeros(grid.shape)
    costs[grid.navigable] = 1.0 + penalty[grid.navigable]
    return costs


@dataclass
class CostField:
    """Dijkstra from one goal cell over a cost map: cost-to-go everywhere and path extraction."""

    grid: OccupancyGrid
    goal: tuple[int, int]
    cost_to_go: np.ndarray
    _mcp: MCP_Geometric

    def path_from(self, row: int, col: int) -> np.ndarray:
        """Cells (K, 2) of the optimal path from (row, col) to the goal, inclusive."""
        if not np.isfinite(self.cost_to_go[row, col]):
            raise ValueError(f"cell {(row, col)} cannot reach the goal {self.goal}")
        return np.asarray(self._mcp.traceback((row, col)), dtype=int)[::-1]


def cost_field(grid: OccupancyGrid, costs: np.ndarray, goal_cell: tuple[int, int]) -> CostField:
    """Run Dijkstra from `goal_cell` over `costs` (inf = impassable)."""
    mcp = MCP_Geometric(costs, fully_connected=True)
    cumulative, _ = mcp.find_costs([goal_cell])
    return CostField(grid, goal_cell, cumulative, mcp)


def distance_field(grid: OccupancyGrid, goal_cell: tuple[int, int]) -> np.ndarray:
    """Geodesic distance in metres from every cell to `goal_cell` (inf where unreachable)."""
    costs = np.where(grid.navigable, 1.0, np.inf)
    return cost_field(grid, costs, goal_cell).cost_to_go * grid.resolution


def nearest_navigable(grid: OccupancyGrid, x: float, y: float) -> tuple[int, int]:
    """The navigable cell closest to a world point."""
    row, col = grid.cell_of(x, y)
    rows, cols = grid.shape
    if 0 <= row < rows and 0 <= col < cols and grid.navigable[row, col]:
        return int(row), int(col)
    cells = np.argwhere(grid.navigable)
    best = np.argmin((cells[:, 0] - row) ** 2 + (cells[:, 1] - col) ** 2)
    return int(cells[best, 0]), int(cells[best, 1])
