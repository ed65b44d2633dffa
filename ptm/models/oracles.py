"""Oracle components: the simulator's ground truth behind the C, L and R interfaces, each as limited
as the network it stands for (docs/ARCHITECTURE.md section 4).

C (`LocalOracleController`): knows its own true pose and the occupancy within `sense_m` of it, plans
on that local map (unknown cells count as free) and steers like the expert, going forward while its path
lies within `steer_tolerance_deg` of its heading (`oracle.c_steer_tolerance_deg` through `of`; half a turn,
the expert's own, when none is given). It learns where its target
is only the way a learned C could: the target's true position when the target is in sight (line of
sight, within `sight_m`, and for a narrow view sharing part of the target's view (headings less than
one field of view apart): what a visual match gives, kept for the episode once made), the pose hint otherwise, and
nothing at all without a hint (it then turns in place, scanning). So it fails for a bad hint, an unseen
target or an obstacle it meets too late, and a map that gives no path gives it nothing to follow.

L (`OracleReachability`): L(a, b) = p_max * sigmoid((reach_m - g) / width_m) * exp(-(g - e) /
detour_scale_m), e the straight distance, g the geodesic one (g = e in line of sight, else the lattice
geodesic table). The curve (`LCurve`) is fitted to the local oracle C's own measured success against
distance (`ptm calibrate`, ptm.experiments.calibrate), as section 4.1.2 labels L by C's success; the params
curve is the fallback (`oracle.l_curve: params`). For SPTM's narrow view the two views must also
overlap (headings less than one field of view apart), else L = 0.

R (`OracleRotation`): the exact heading difference (optional Gaussian noise) while the two panoramas
overlap, i.e. their positions are in line of sight and at most `overlap_m` apart; a random angle
otherwise. Its failure follows view overlap, not Table 4's 1.5 m success radius.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from itertools import chain
from typing import cast

import numpy as np

from ptm.config import ExploreParams, MotionParams, Params, WorldParams
from ptm.data.expert import Expert
from ptm.data.ground_truth import GroundTruth
from ptm.data.observations import Observation
from ptm.models.components import PoseHint
from ptm.sim.geodesic import inflated_costs
from ptm.sim.geometry import Pose, wrap_angle
from ptm.sim.motion import Action, stayed_put
from ptm.sim.occupancy import OccupancyGrid

NEGLIGIBLE_WIDTHS = 7.0  # beyond reach + 7 widths L < 0.001: scored 0 without a line-of-sight test


def _positions(observations: Sequence[Observation]) -> np.ndarray:
    poses = [obs.true_pose for obs in observations]
    return np.fromiter(chain.from_iterable((pose.x, pose.y) for pose in poses), np.float64, 2 * len(poses)).reshape(
        -1, 2
    )


def views_overlap(a: np.ndarray | float, b: np.ndarray | float, fov_deg: float) -> np.ndarray:
    """Whether two narrow views with headings a and b (radians) share part of what they see.

    Two views of `fov_deg` share a fraction 1 - |a - b| / fov of their field, so anything closer than
    one field of view apart (90 degrees for SPTM's view) overlaps.
    """
    gap = np.abs((np.asarray(b) - np.asarray(a) + math.pi) % (2 * math.pi) - math.pi)
    return gap < math.radians(fov_deg)


@dataclass(frozen=True)
class LCurve:
    """The oracle L's calibration curve: L from the geodesic distance and the detour over the straight one."""

    max_probability: float
    reach_m: float
    width_m: float
    detour_scale_m: float

    def __call__(self, geodesic: np.ndarray | float, straight: np.ndarray | float) -> np.ndarray:
        base = self.max_probability / (1.0 + np.exp((np.asarray(geodesic) - self.reach_m) / self.width_m))
        return base * np.exp(-(np.asarray(geodesic) - np.asarray(straight)) / self.detour_scale_m)

    def at(self, distance_m: float) -> float:
        """L at this straight-line distance with no detour."""
        return float(self(distance_m, distance_m))

    def radius(self, threshold: float) -> float:
        """The straight-line distance (no detour) where L falls to `threshold` (0 when L(0) is below it)."""
        if threshold >= self.max_probability:
            return 0.0
        return max(0.0, self.reach_m + self.width_m * math.log(self.max_probability / threshold - 1.0))


@dataclass
class OracleReachability:
    """Ground-truth L: close (geodesic) and in line of sight, on the calibration curve."""

    truth: GroundTruth
    curve: LCurve
    fov_deg: float | None = None
    noise_std: float = 0.0
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))
    _kept: dict[int, tuple[tuple[Observation, ...], np.ndarray, np.ndarray | None, np.ndarray]] = field(
        default_factory=dict, init=False, repr=False
    )

    def _candidates(self, candidates: Sequence[Observation]) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
        """Positions, headings (for a narrow view) and lattice nodes of the candidates; those of the last two
        tuples are kept by id, so asking about the same tuples every step (SPTM's vertices, then its goal)
        reads them again."""
        kept = self._kept.get(id(candidates))
        if kept is not None and kept[0] is candidates:
            return kept[1:]
        positions, headings = _positions(candidates), None
        if self.fov_deg is not None:
            headings = np.fromiter((obs.true_pose.theta for obs in candidates), np.float64, len(candidates))
        nodes = self.truth.lattice.nearest(*positions.T)
        if isinstance(candidates, tuple):
            if len(self._kept) >= 2:
                self._kept.pop(next(iter(self._kept)))
            self._kept[id(candidates)] = (candidates, positions, headings, nodes)
        return positions, headings, nodes

    def scores(self, query: Observation, candidates: Sequence[Observation]) -> np.ndarray:
        """L(query, candidate) for every candidate."""
        if not candidates:
            return np.zeros(0)
        others, headings, nodes = self._candidates(candidates)
        here = _positions([query])  # (1, 2): broadcasts over the others
        score = np.zeros(len(others))
        seen = np.ones(len(others), dtype=bool)
        if headings is not None:
            seen = views_overlap(query.true_pose.theta, headings, cast(float, self.fov_deg))  # headings come with a fov
        euclidean = np.hypot(*(others - here).T)
        near = seen & (euclidean < self.curve.reach_m + NEGLIGIBLE_WIDTHS * self.curve.width_m)
        if near.any():
            pairs = (self.truth.lattice.nearest(*here.T), nodes[near])
            score[near] = self.curve(*self.truth.travel_distances(here, others[near], pairs))
        if self.noise_std > 0:
            score = np.clip(score + self.rng.normal(0.0, self.noise_std, len(score)), 0.0, 1.0)
        return score


@dataclass
class OracleRotation:
    """Ground-truth R: the exact heading difference while two panoramas overlap, a random angle otherwise."""

    truth: GroundTruth
    overlap_m: float = 3.0
    noise_deg: float = 0.0
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))

    def overlaps(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Whether the views from positions a and b (M, 2) share what they see: in line of sight and close enough."""
        close = np.hypot(*(a - b).T) <= self.overlap_m
        seen = np.zeros(len(a), dtype=bool)
        if close.any():
            seen[close] = self.truth.nodes_visible(a[close], b[close])
        return seen

    def rotation(self, a: Observation, b: Observation) -> float:
        """The counter-clockwise rotation from a's heading to b's."""
        return self.rotations([(a, b)])[0]

    def rotations(self, pairs: Sequence[tuple[Observation, Observation]]) -> list[float]:
        """`rotation` of many pairs, their overlap tested in one batch (random draws in pair order)."""
        if not pairs:
            return []
        truths = [obs.true_pose for pair in pairs for obs in pair]
        poses = np.fromiter(
            chain.from_iterable((pose.x, pose.y, pose.theta) for pose in truths), np.float64, 3 * len(truths)
        ).reshape(len(pairs), 2, 3)
        turns = []
        for overlap, (a, b) in zip(self.overlaps(poses[:, 0, :2], poses[:, 1, :2]), poses[:, :, 2]):
            if not overlap:
                turns.append(float(self.rng.uniform(-math.pi, math.pi)))
                continue
            noise = self.rng.normal(0.0, math.radians(self.noise_deg)) if self.noise_deg > 0 else 0.0
            turns.append(wrap_angle(b - a + noise))
        return turns


def local_window(
    grid: OccupancyGrid, costs: np.ndarray, centre: Pose, sense_m: float, goal: tuple[float, float]
) -> tuple[OccupancyGrid, np.ndarray]:
    """The grid as a local controller knows it: true occupancy within `sense_m` of `centre`, free beyond.

    The window spans the sensed disc and the goal (with half a metre around it), clipped to the grid.
    """
    res = grid.resolution
    margin = 0.5
    xs = (min(centre.x - sense_m, goal[0] - margin), max(centre.x + sense_m, goal[0] + margin))
    ys = (min(centre.y - sense_m, goal[1] - margin), max(centre.y + sense_m, goal[1] + margin))
    rows, cols = grid.shape
    (r0, r1), (c0, c1) = grid.cell_of(np.array(xs), np.array(ys))
    r0, r1 = int(np.clip(r0, 0, rows - 1)), int(np.clip(r1, 0, rows - 1)) + 1
    c0, c1 = int(np.clip(c0, 0, cols - 1)), int(np.clip(c1, 0, cols - 1)) + 1
    cx, cy = grid.centre_of(np.arange(r0, r1)[:, None], np.arange(c0, c1)[None, :])
    unknown = np.hypot(cx - centre.x, cy - centre.y) > sense_m
    navigable = grid.navigable[r0:r1, c0:c1] | unknown
    window_costs = np.where(unknown, 1.0, costs[r0:r1, c0:c1])
    origin = (grid.origin[0] + c0 * res, grid.origin[1] + r0 * res)
    window = OccupancyGrid(origin, res, grid.free[r0:r1, c0:c1] | unknown, grid.clearance[r0:r1, c0:c1], navigable)
    return window, window_costs


@dataclass(frozen=True)
class LocalKnowledge:
    """What the local oracle C knows and sees: the occupancy within `sense_m` of itself, its target in line of sight
    within `sight_m` (and within a view of `fov_deg` when set), and how far off its heading a path may lie before
    it turns (None: the expert's half a turn)."""

    sense_m: float
    sight_m: float
    fov_deg: float | None = None
    steer_tolerance_deg: float | None = None


class LocalOracleController:
    """C with a local controller's knowledge: own pose, nearby occupancy, the target only in sight or by hint."""

    def __init__(
        self,
        truth: GroundTruth,
        world: WorldParams,
        explore: ExploreParams,
        motion: MotionParams,
        knowledge: LocalKnowledge,
        replan_steps: int = 4,
    ) -> None:
        self.truth, self.explore, self.motion = truth, explore, motion
        self.steer_tolerance_deg = knowledge.steer_tolerance_deg
        self.sense_m, self.sight_m, self.fov_deg = knowledge.sense_m, knowledge.sight_m, knowledge.fov_deg
        self.replan_steps = replan_steps
        self.costs = inflated_costs(truth.grid, world)
        self._expert: Expert | None = None
        self._planned: tuple[float, float, float, float, int] | None = None  # goal x, y, centre x, y, age
        self._last: tuple[float, float, Action] | None = None
        self._fixes: dict[tuple[float, float, float], tuple[float, float]] = {}

    @classmethod
    def of(cls, truth: GroundTruth, params: Params, fov_deg: float | None = None) -> LocalOracleController:
        """The local oracle C that params describe (`oracle.c_sense_m`, `oracle.c_sight_m`,
        `oracle.c_steer_tolerance_deg`)."""
        oracle = params.oracle
        knowledge = LocalKnowledge(oracle.c_sense_m, oracle.c_sight_m, fov_deg, oracle.c_steer_tolerance_deg)
        return cls(truth, params.world, params.explore, params.motion, knowledge)

    def reset(self) -> None:
        """Forget the last episode's visual fixes, plan and last move."""
        self._fixes.clear()
        self._expert, self._planned, self._last = None, None, None

    def sees(self, here: Pose, there: Pose) -> bool:
        """Whether a visual match would place the target: in line of sight, close, facing alike for a narrow view."""
        if here.distance(there) > self.sight_m:
            return False
        if self.fov_deg is not None and not views_overlap(here.theta, there.theta, self.fov_deg):
            return False
        return bool(self.truth.line_of_sight(np.array([[here.x, here.y]]), np.array([[there.x, there.y]]))[0])

    def belief(
        self, current: Observation, target: Observation, hint: PoseHint | None
    ) -> tuple[tuple[float, float] | None, bool]:
        """Where C thinks the target is (world x, y; None: no idea) and whether it sees it.

        A target once seen keeps its fix for the episode (C tracks its own motion), so turning away
        from a narrow-view target while steering to it does not lose it.
        """
        here, there = current.true_pose, target.true_pose
        key = (there.x, there.y, there.theta)
        if self.sees(here, there):
            self._fixes[key] = (there.x, there.y)
            return (there.x, there.y), True
        if key in self._fixes:
            return self._fixes[key], False
        if hint is None:
            return None, False
        point = here.compose(hint.as_point())
        return (point.x, point.y), False

    def _plan(self, pose: Pose, goal: tuple[float, float], blocked: bool) -> Expert:
        planned = self._planned
        stale = (
            planned is None
            or blocked
            or planned[4] >= self.replan_steps
            or math.hypot(goal[0] - planned[0], goal[1] - planned[1]) > 0.2
            or math.hypot(pose.x - planned[2], pose.y - planned[3]) > self.sense_m / 2
        )
        if stale or self._expert is None:
            window, costs = local_window(self.truth.grid, self.costs, pose, self.sense_m, goal)
            self._expert = Expert(
                window, costs, self.explore, self.motion, cached_goals=1, tolerance_deg=self.steer_tolerance_deg
            )
            self._expert.set_goal(*goal)
            self._planned = (goal[0], goal[1], pose.x, pose.y, 0)
        else:  # not stale, so there is a plan
            planned = cast(tuple[float, float, float, float, int], planned)
            self._planned = planned[:4] + (planned[4] + 1,)
        return self._expert

    def executed(self, pose: Pose, action: Action) -> None:
        """Another driver took `action` at `pose` (imitation): a forward step that stays put is then blocked, not one
        this controller only proposed."""
        self._last = (pose.x, pose.y, Action(action))

    def act(
        self, current: Observation, target: Observation, hint: PoseHint | None, plan_from: Pose | None = None
    ) -> Action:
        """The next action towards `target`; with `plan_from`, planned and steered as if the agent stood there (where
        it believes the target is, and whether its last step was blocked, are still judged at its true pose)."""
        goal, seen = self.belief(current, target, hint)
        true_pose = current.true_pose
        blocked = stayed_put(self._last, true_pose)
        pose = plan_from or true_pose
        if goal is None:
            action = Action.LEFT
        elif math.hypot(goal[0] - pose.x, goal[1] - pose.y) <= self.explore.goal_tolerance_m:
            error = wrap_angle(target.true_pose.theta - pose.theta) if seen else 1.0
            action = Action.LEFT if error >= 0 else Action.RIGHT
        else:
            try:
                action = self._plan(pose, goal, blocked).act(pose, blocked)
            except ValueError:  # walled off from the believed goal within what it knows: turn and look again
                self._planned, action = None, Action.LEFT
        self._last = (true_pose.x, true_pose.y, action)
        return action
