"""The expert: follows the optimal (inflated-cost) path to a goal with the agent's discrete actions.

It sees the true pose, as the paper's expert-guided traverse does. Each step it looks `lookahead_m`
along the path from its current cell and turns until that point lies within half a turn of its
heading (or the `tolerance_deg` it is given), then goes forward.
"""

from __future__ import annotations

import math
from collections import OrderedDict

import numpy as np

from ptm.config import ExploreParams, MotionParams
from ptm.sim.geodesic import CostField, nearest_navigable
from ptm.sim.geometry import Pose, wrap_angle
from ptm.sim.motion import Action
from ptm.sim.occupancy import OccupancyGrid


class Expert:
    """Path-following policy over one house's grid and cost map."""

    def __init__(
        self,
        grid: OccupancyGrid,
        costs: np.ndarray,
        explore: ExploreParams,
        motion: MotionParams,
        cached_goals: int = 64,
        tolerance_deg: float | None = None,
    ) -> None:
        self.grid, self.costs, self.explore = grid, costs, explore
        self.tolerance = math.radians(motion.turn_deg / 2 if tolerance_deg is None else tolerance_deg)
        self.field: CostField | None = None
        self.goal: tuple[float, float] | None = None
        self._fields: OrderedDict[tuple[int, int], CostField] = OrderedDict()
        self._cached_goals = cached_goals
        self._steered: tuple[tuple[CostField, tuple[float, float], tuple[int, int]], tuple[float, float]] | None = None

    def set_goal(self, x: float, y: float) -> None:
        """Plan towards a new goal (one Dijkstra run, reused for the last `cached_goals` goal cells)."""
        self.goal = (x, y)
        cell = nearest_navigable(self.grid, x, y)
        if cell in self._fields:
            self._fields.move_to_end(cell)
        else:
            self._fields[cell] = CostField(self.grid, self.costs, cell)
            if len(self._fields) > self._cached_goals:
                self._fields.popitem(last=False)
        self.field = self._fields[cell]

    def reached(self, pose: Pose) -> bool:
        """Within goal_tolerance_m (Euclidean) of the goal."""
        assert self.goal is not None, "set_goal first"
        return math.hypot(pose.x - self.goal[0], pose.y - self.goal[1]) <= self.explore.goal_tolerance_m

    def remaining(self, pose: Pose) -> float:
        """Planner cost still to go from the agent's cell (inflated cells; decreases along the path)."""
        assert self.field is not None, "set_goal first"
        return self.field.cost_from(*nearest_navigable(self.grid, pose.x, pose.y))

    def steer_point(self, pose: Pose) -> tuple[float, float]:
        """The path point `lookahead_m` ahead of the agent's cell (the goal itself when closer); the last
        answer is kept, so turning in place reads it again instead of tracing the path anew."""
        assert self.field is not None and self.goal is not None, "set_goal first"
        key = (self.field, self.goal, nearest_navigable(self.grid, pose.x, pose.y))
        if self._steered is None or self._steered[0] != key:
            self._steered = (key, self._steer_point(key[2]))
        return self._steered[1]

    def _steer_point(self, cell: tuple[int, int]) -> tuple[float, float]:
        assert self.field is not None and self.goal is not None
        path = self.field.path_from(*cell)
        if len(path) < 2:
            return self.goal
        steps = np.hypot(*np.diff(path, axis=0).T) * self.grid.resolution
        along = np.concatenate([[0.0], np.cumsum(steps)])
        index = int(np.searchsorted(along, self.explore.lookahead_m))
        if index >= len(path):
            return self.goal
        x, y = self.grid.centre_of(path[index, 0], path[index, 1])
        return float(x), float(y)

    def act(self, pose: Pose, blocked: bool = False) -> Action:
        """The next action; after a blocked forward step it turns instead of pushing on."""
        x, y = self.steer_point(pose)
        error = wrap_angle(math.atan2(y - pose.y, x - pose.x) - pose.theta)
        if abs(error) > self.tolerance or blocked:
            return Action.LEFT if error >= 0 else Action.RIGHT
        return Action.FORWARD
