"""Navigation with a map: PTM's (section 4.3) and SPTM's.

PTM: localize start and goal by argmax L; plan with Dijkstra; follow the path with C, feeding the pose
hint (theta_i + theta1_{i,i+1}, D_{i,i+1}) that odometry updates every step; a vertex is reached when
L(O_current, O_next) > theta_reach, and R(O_current, O_vertex) re-anchors the heading there; when
L(O_current, O_next) has fallen for more than `fall_steps` consecutive steps the agent re-localizes
and re-plans if its vertex changed. After the goal vertex the target is the goal observation itself,
with no metric hint; the episode ends when L(O_current, O_goal) > theta_reach or the budget runs out.

SPTM: every step, localize (among vertices a few hops from the last one while one of them matches,
as SPTM does against erratic jumps; over the whole map otherwise), take the shortest path (in hops) to the goal vertex and pick as waypoint
the farthest of the next `horizon` path vertices whose L exceeds `waypoint_threshold` (the next one
otherwise, and the one after it once that is reached); C steers to it from images alone (no hint). SPTM re-plans every step by design, so its
log counts waypoint switches (as vertices reached), not re-plans.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import networkx as nx
import numpy as np

from ptm.data.observations import Observation
from ptm.memory.graph import TopoMap
from ptm.models.components import Controller, PoseHint, Reachability, Rotation
from ptm.nav.planner import localize, plan
from ptm.nav.world import NavWorld


@dataclass
class NavLog:
    """What happened in one episode, as the agent saw it."""

    stopped: bool = False
    replans: int = 0
    vertices_reached: int = 0
    planned_vertices: int = 0


@dataclass
class PTMNavigator:
    """Section 4.3's agent."""

    topo: TopoMap
    reach: Reachability
    rotation: Rotation
    controller: Controller
    reach_threshold: float
    weight: str = "euclidean"
    mix: float = 1.0
    fall_steps: int = 5

    def _hint(self, current: Observation, path: list[int], index: int) -> PoseHint | None:
        if index + 1 >= len(path):
            return None
        here, after = path[index], path[index + 1]
        anchor = self.rotation.rotation(current, self.topo.observations[here])
        metric = self.topo.metric(here, after)
        return PoseHint(anchor + metric.theta1, metric.distance)

    def run(self, world: NavWorld, observation: Observation, goal: Observation, budget: int) -> NavLog:
        """Navigate from `observation` (the world's current one) to `goal` within `budget` steps."""
        log = NavLog()
        goal_vertex, _ = localize(self.topo, self.reach, goal)
        vertex, _ = localize(self.topo, self.reach, observation)
        path = plan(self.topo, vertex, goal_vertex, self.weight, self.mix) or [vertex]
        log.planned_vertices = len(path)
        index = 0
        hint = self._hint(observation, path, index)
        previous_score, falling = -1.0, 0
        while world.steps < budget:
            at_goal_vertex = index + 1 >= len(path)
            target = goal if at_goal_vertex else self.topo.observations[path[index + 1]]
            observation, odometry = world.step(self.controller.act(observation, target, hint))
            hint = hint.after(odometry) if hint is not None else None
            score = float(self.reach.scores(observation, [target])[0])
            if score > self.reach_threshold:
                if at_goal_vertex:
                    log.stopped = True
                    return log
                index += 1
                log.vertices_reached += 1
                hint = self._hint(observation, path, index)
                previous_score, falling = -1.0, 0
                continue
            falling = falling + 1 if score < previous_score else 0
            previous_score = score
            if falling > self.fall_steps:
                falling, previous_score = 0, -1.0
                current, _ = localize(self.topo, self.reach, observation)
                if current != path[index]:
                    path = plan(self.topo, current, goal_vertex, self.weight, self.mix) or [current]
                    index = 0
                    hint = self._hint(observation, path, index)
                    log.replans += 1
        return log


@dataclass
class SPTMNavigator:
    """SPTM's agent: re-localize and pick a waypoint every step."""

    topo: TopoMap
    reach: Reachability
    controller: Controller
    reach_threshold: float
    waypoint_threshold: float = 0.95
    horizon: int = 5
    _previous: int | None = field(default=None, init=False, repr=False)

    def _localize(self, observation: Observation) -> int:
        """Near the previous vertex (within `horizon` hops) when that still matches; anywhere otherwise."""
        if self._previous is not None:
            nearby = sorted(nx.single_source_shortest_path_length(self.topo.graph, self._previous, self.horizon))
            scores = self.reach.scores(observation, [self.topo.observations[v] for v in nearby])
            best = int(np.argmax(scores))
            if scores[best] > self.waypoint_threshold:
                self._previous = nearby[best]
                return self._previous
        self._previous, _ = localize(self.topo, self.reach, observation)
        return self._previous

    def _waypoint(self, observation: Observation, goal_vertex: int) -> int | None:
        vertex = self._localize(observation)
        try:
            path = nx.shortest_path(self.topo.graph, vertex, goal_vertex)
        except nx.NetworkXNoPath:
            return None
        ahead = path[1 : 1 + self.horizon]
        if not ahead:
            return None
        scores = self.reach.scores(observation, [self.topo.observations[v] for v in ahead])
        recognised = [index for index, score in enumerate(scores) if score > self.waypoint_threshold]
        index = recognised[-1] if recognised else 0
        if scores[index] > self.reach_threshold and index + 1 < len(ahead):
            index += 1  # already at the farthest recognised vertex: head for the one after it
        return ahead[index]

    def run(self, world: NavWorld, observation: Observation, goal: Observation, budget: int) -> NavLog:
        """Navigate from `observation` to `goal` within `budget` steps."""
        log = NavLog()
        goal_vertex, _ = localize(self.topo, self.reach, goal)
        self._previous = None
        last_waypoint = None
        while world.steps < budget:
            if float(self.reach.scores(observation, [goal])[0]) > self.reach_threshold:
                log.stopped = True
                return log
            waypoint = self._waypoint(observation, goal_vertex)
            target = goal if waypoint is None else self.topo.observations[waypoint]
            if waypoint != last_waypoint:
                log.vertices_reached += last_waypoint is not None
                last_waypoint = waypoint
            observation, _ = world.step(self.controller.act(observation, target, None))
        return log
