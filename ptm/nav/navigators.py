"""Navigation with a map: PTM's (section 4.3) and SPTM's (Savinov et al., 2018, as its code does it).

Both run until the world says the episode is over (goal reached or budget spent, ptm.nav.world).

PTM: localize start and goal by argmax L; plan with Dijkstra; follow the path with C, feeding the pose
hint (theta_i + theta1_{i,i+1}, D_{i,i+1}) that odometry updates every step; a vertex is reached when
L(O_current, O_next) > theta_reach, and R(O_current, O_vertex) re-anchors the heading there; when
L(O_current, O_next) has fallen for more than `fall_steps` consecutive steps the agent re-localizes
and re-plans if its vertex changed. After the goal vertex the target is the goal observation itself,
with no metric hint, so `last_leg` drives it: C trained without delta p (our choice; the hinted C was
never trained on the zero vector it would get). With no path to the goal vertex the agent has nothing to
follow but the goal observation. Ours: with a `fix` (C's visual fix), each step on which L scores the next
vertex above `fix_threshold` but below theta_reach, the hint becomes where the fix places that vertex from
the two panoramas, as the local oracle C places a target it sees; odometry updates it from there. The
fix treats the goal observation of the last leg the same way, L scoring the goal: once it places the
goal, the hinted C drives there on that hint, and the C without delta p only while there is none.

SPTM: the goal is localized as the median (by memory index) of the `neighbours` best-scoring vertices
and joined to the graph; every step the agent localizes along the prefix of its last shortest path
(`horizon` + 1 vertices) when one of them scores `local_threshold` (SPTM's s_local), else as the median
of the vertices above max(`waypoint_threshold`, the k-th best score); paths are shortest in hops. The
waypoint is the farthest of the next 1..`horizon` path vertices scoring `waypoint_threshold` (s_reach),
else the next one. C steers to it from images alone (no hint). Not localized: a few random actions, as
SPTM's navigator does. SPTM re-plans every step by design, so its log counts waypoint switches.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import networkx as nx
import numpy as np

from ptm.data.observations import Observation
from ptm.memory.graph import TopoMap
from ptm.models.components import Controller, PoseHint, Reachability, Rotation, TargetFix
from ptm.nav.route import localize, plan
from ptm.nav.world import NavWorld
from ptm.sim.motion import Action

GOAL = -1  # SPTM's goal node, joined to the graph for the episode


@dataclass
class NavLog:
    """What happened in one episode, as the agent saw it."""

    replans: int = 0
    vertices_reached: int = 0
    planned_vertices: int = 0
    last_leg_steps: int = 0  # PTM: steps driven towards the goal observation after the goal vertex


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
    last_leg: Controller | None = None  # drives from the goal vertex to the goal (None: `controller`)
    fix: TargetFix | None = None  # ours: places the next vertex from the panoramas while L says it is near
    fix_threshold: float = 1.0  # ... above this L

    def _hint(self, current: Observation, path: list[int], index: int) -> PoseHint | None:
        if index + 1 >= len(path):
            return None
        here, after = path[index], path[index + 1]
        anchor = self.rotation.rotation(current, self.topo.observations[here])
        metric = self.topo.metric(here, after)
        return PoseHint(anchor + metric.theta1, metric.distance)

    def _fixed(
        self, hint: PoseHint | None, score: float, observation: Observation, target: Observation
    ) -> PoseHint | None:
        """The hint, placed by the visual fix instead while L's `score` of the target lies above its gate."""
        if self.fix is None or score <= self.fix_threshold:
            return hint
        located = self.fix.locate(observation, target)
        return PoseHint.towards(located) if located is not None else hint

    def run(self, world: NavWorld, observation: Observation, goal: Observation, budget: int) -> NavLog:
        """Navigate from `observation` (the world's current one) to `goal` within `budget` steps."""
        log = NavLog()
        last_leg = self.last_leg or self.controller
        self.controller.reset()
        last_leg.reset()
        goal_vertex, _ = localize(self.topo, self.reach, goal)
        vertex, _ = localize(self.topo, self.reach, observation)
        path = plan(self.topo, vertex, goal_vertex, self.weight, self.mix) or [vertex]
        log.planned_vertices = len(path)
        index = 0
        hint = self._hint(observation, path, index)
        previous_score, falling = -1.0, 0
        asked: tuple[Observation, ...] = ()  # one tuple per target: L keeps its scores for the views it has seen
        while not world.done(budget):
            at_goal_vertex = index + 1 >= len(path)
            target = goal if at_goal_vertex else self.topo.observations[path[index + 1]]
            driver = last_leg if at_goal_vertex and hint is None else self.controller
            observation, odometry = world.step(driver.act(observation, target, hint))
            hint = hint.after(odometry) if hint is not None else None
            log.last_leg_steps += at_goal_vertex
            if at_goal_vertex and self.fix is None:
                continue
            if not asked or asked[0] is not target:
                asked = (target,)
            score = float(self.reach.scores(observation, asked)[0])
            if at_goal_vertex:
                hint = self._fixed(hint, score, observation, goal)
                continue
            if score > self.reach_threshold:
                index += 1
                log.vertices_reached += 1
                hint = self._hint(observation, path, index)
                previous_score, falling = -1.0, 0
                continue
            hint = self._fixed(hint, score, observation, target)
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


def median_of_best(scores: np.ndarray, vertices: list[int], floor: float, neighbours: int) -> int | None:
    """SPTM's knn-median: the median (by memory index) of the vertices scoring at least max(floor, the
    `neighbours`-th best score); None when none does."""
    k = min(neighbours, len(scores))
    threshold = max(floor, float(np.partition(scores, len(scores) - k)[len(scores) - k]))
    chosen = np.sort(np.asarray(vertices)[scores >= threshold])
    return int(chosen[len(chosen) // 2]) if len(chosen) else None


def farthest_waypoint(path: list[int], scores: dict[int, float], horizon: int, threshold: float) -> int:
    """SPTM's waypoint on a path from the current vertex: the farthest of the next 1..`horizon` vertices
    scoring at least `threshold`, else the next one (the current one when the path has no other)."""
    upper = len(path) - 1
    best = min(1, upper)
    for ahead in range(min(1, upper), min(horizon, upper) + 1):
        if scores[path[ahead]] >= threshold:
            best = ahead
    return path[best]


@dataclass
class StepScores:
    """L's scores of one SPTM step's observation against its memory (`vertices`, observed as `memory`) and its goal,
    asked only as the navigator needs them: the few vertices near its last path first, the whole memory (as one
    tuple, which L keeps answers for) only when those do not place the agent. SPTM's code scores the whole memory
    every step; the decisions are the same, since a vertex's score does not depend on the others scored beside it
    (to within the last bit of a float64 sum)."""

    reach: Reachability
    observation: Observation
    vertices: list[int]
    memory: tuple[Observation, ...]
    goals: tuple[Observation]
    position: dict[int, int]  # vertex -> its place in `vertices`
    _known: dict[int, float] = field(default_factory=dict)
    _whole: np.ndarray | None = None

    def of(self, names: list[int]) -> dict[int, float]:
        """The scores of memory vertices (and GOAL) by name: the whole memory's once scored, else asked of L."""
        missing = [name for name in names if name not in self._known]
        if missing:
            shown = [self.goals[0] if name == GOAL else self.memory[self.position[name]] for name in missing]
            self._known.update(zip(missing, self.reach.scores(self.observation, shown).tolist()))
        return {name: self._known[name] for name in names}

    def whole_memory(self) -> np.ndarray:
        """The whole memory's scores, in `vertices`' order; later asks read these."""
        if self._whole is None:
            self._whole = self.reach.scores(self.observation, self.memory)
            self._known.update(zip(self.vertices, self._whole.tolist()))
        return self._whole


@dataclass
class SPTMNavigator:
    """SPTM's agent: re-localize and pick a waypoint every step."""

    topo: TopoMap
    reach: Reachability
    controller: Controller
    waypoint_threshold: float = 0.95
    local_threshold: float = 0.7
    horizon: int = 7
    neighbours: int = 5
    explore_actions: int = 5
    seed: int = 0
    _paths: dict[int, list[int]] = field(default_factory=dict, init=False, repr=False)
    _last: int | None = field(default=None, init=False, repr=False)

    def _median_of_best(self, scores: np.ndarray, vertices: list[int], floor: float) -> int | None:
        return median_of_best(scores, vertices, floor, self.neighbours)

    def _localize(self, scores: StepScores) -> int | None:
        """The vertex the agent stands at: the best of its last path's prefix while that scores s_local, else
        the median of the memory's best (the whole memory scored only then)."""
        if self._last is not None:
            prefix = [vertex for vertex in self._paths[self._last][: self.horizon + 1] if vertex != GOAL]
            if prefix:
                near = scores.of(prefix)
                best = max(prefix, key=lambda vertex: near[vertex])
                if near[best] >= self.local_threshold:
                    return best
        return self._median_of_best(scores.whole_memory(), scores.vertices, self.waypoint_threshold)

    def _waypoint(self, vertex: int, scores: StepScores) -> int:
        path = self._paths[vertex]
        return farthest_waypoint(path, scores.of(path[1 : self.horizon + 1]), self.horizon, self.waypoint_threshold)

    def run(self, world: NavWorld, observation: Observation, goal: Observation, budget: int) -> NavLog:
        """Navigate from `observation` to `goal` within `budget` steps."""
        log = NavLog()
        self.controller.reset()
        rng = np.random.default_rng(self.seed)
        vertices = self.topo.vertices
        memory, goals = tuple(self.topo.observations[vertex] for vertex in vertices), (goal,)  # the same tuples
        goal_vertex = self._median_of_best(self.reach.scores(goal, memory), vertices, 0.0)  # every step: L keeps them
        graph = self.topo.graph.copy()
        graph.add_edge(goal_vertex, GOAL)
        self._paths = nx.shortest_path(graph, target=GOAL)
        self._last = None
        last_waypoint = None
        position = {name: at for at, name in enumerate(vertices)}
        while not world.done(budget):
            scores = StepScores(self.reach, observation, vertices, memory, goals, position)
            vertex = self._localize(scores)
            self._last = vertex if vertex in self._paths else None
            if self._last is None:
                for _ in range(self.explore_actions):
                    if world.done(budget):
                        break
                    observation, _ = world.step(Action(int(rng.integers(len(Action)))))
                continue
            waypoint = self._waypoint(self._last, scores)
            target = goal if waypoint == GOAL else self.topo.observations[waypoint]
            if waypoint != last_waypoint:
                log.vertices_reached += last_waypoint is not None
                last_waypoint = waypoint
            log.planned_vertices = max(log.planned_vertices, len(self._paths[self._last]) - 1)
            observation, _ = world.step(self.controller.act(observation, target, None))
        return log
