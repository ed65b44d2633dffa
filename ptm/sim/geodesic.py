"""Geodesic distances and optimal paths on the occupancy grid (Dijkstra, 8-connected).

Distances count metres along the navigable cells; planning uses an inflated cost map instead (cost rises
near obstacles, section 5's "costmap optimization"), so expert paths keep off the walls.
"""

from __future__ import annotations

import numpy as np
from skimage.graph import MCP_Geometric

from ptm.config import WorldParams
from ptm.errors import InputError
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


class CostField:
    """Dijkstra from one goal cell over a cost map, run only as far as the cells asked about.

    skimage's MCP records a cell's cost when it settles it and stops once the asked-for cell settles, so
    every recorded cost and path is what a full run gives; a cell not yet settled runs the search again
    until it is. A controller asking about the few cells it passes thus spares the rest of the map.
    """

    def __init__(self, grid: OccupancyGrid, costs: np.ndarray, goal: tuple[int, int]) -> None:
        self.grid, self.goal, self._costs = grid, goal, costs
        self._mcp: MCP_Geometric | None = None
        self._settled = np.full(costs.shape, np.inf)
        self._exhausted = False

    def cost_from(self, row: int, col: int) -> float:
        """Planner cost from (row, col) to the goal (inf where it cannot reach the goal)."""
        if not np.isfinite(self._settled[row, col]) and not self._exhausted:
            # a fresh MCP each time: skimage 0.26 reusing one after a search that stopped early gets costs wrong
            self._mcp = MCP_Geometric(self._costs, fully_connected=True)
            self._settled, _ = self._mcp.find_costs([self.goal], ends=[(row, col)])
            self._exhausted = not np.isfinite(self._settled[row, col])  # the search ran out without it
        return float(self._settled[row, col])

    def path_from(self, row: int, col: int) -> np.ndarray:
        """Cells (K, 2) of the optimal path from (row, col) to the goal, inclusive."""
        if not np.isfinite(self.cost_from(row, col)):
            raise InputError(f"cell {(row, col)} cannot reach the goal {self.goal}")
        assert self._mcp is not None
        return np.asarray(self._mcp.traceback((row, col)), dtype=int)[::-1]


def distance_field(grid: OccupancyGrid, goal_cell: tuple[int, int]) -> np.ndarray:
    """Geodesic distance in metres from every cell to `goal_cell` (inf where unreachable)."""
    mcp = MCP_Geometric(np.where(grid.navigable, 1.0, np.inf), fully_connected=True)
    return mcp.find_costs([goal_cell])[0] * grid.resolution


def nearest_navigable(grid: OccupancyGrid, x: float, y: float) -> tuple[int, int]:
    """The navigable cell closest to a world point."""
    row, col = grid.cell_of(x, y)
    rows, cols = grid.shape
    if 0 <= row < rows and 0 <= col < cols and grid.navigable[row, col]:
        return int(row), int(col)
    cells = np.argwhere(grid.navigable)
    best = np.argmin((cells[:, 0] - row) ** 2 + (cells[:, 1] - col) ** 2)
    return int(cells[best, 0]), int(cells[best, 1])
