"""The world as the navigator meets it: act, then observe and read the odometry.

The world also holds the episode's goal and ends the episode once the agent has come within the
success radius of it (the simulator's check, as SPTM's evaluation does: the paper's action space has
no stop action). Navigators read only `done`, never the goal's position.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ptm.data.observations import BlindObserver, Observation, Observer
from ptm.nav import metrics
from ptm.sim.geometry import Pose
from ptm.sim.motion import Action, MotionModel
from ptm.sim.scene import Scene


@dataclass
class NavWorld:
    """One agent in one house: noisy motion against pybullet collisions, observations from an observer."""

    scene: Scene
    motion: MotionModel
    observer: Observer = field(default_factory=BlindObserver)
    pose: Pose = field(default_factory=lambda: Pose(0.0, 0.0, 0.0))
    travelled: float = 0.0
    steps: int = 0
    collisions: int = 0
    goal: Pose | None = None
    success_radius_m: float = 0.5
    reached: bool = False

    def observe_at(self, pose: Pose) -> Observation:
        """The observation at any pose."""
        return self.observer.observe(pose)

    def _check(self) -> None:
        if self.goal is not None and metrics.success(self.pose.distance(self.goal), self.success_radius_m):
            self.reached = True

    def reset(self, pose: Pose, goal: Pose | None = None, success_radius_m: float = 0.5) -> Observation:
        """Put the agent at `pose` (with the episode's goal, if any) and return what it sees."""
        self.pose, self.travelled, self.steps, self.collisions = pose, 0.0, 0, 0
        self.goal, self.success_radius_m, self.reached = goal, success_radius_m, False
        self._check()
        return self.observe_at(pose)

    def done(self, budget: int) -> bool:
        """Whether the episode is over: the goal reached or the step budget spent."""
        return self.reached or self.steps >= budget

    def step(self, action: Action) -> tuple[Observation, Pose]:
        """Execute an action; the new observation and the odometry reading."""
        result = self.motion.step(self.pose, action, self.scene.collides, self.scene.clearance)
        self.travelled += result.pose.distance(self.pose)
        self.pose = result.pose
        self.steps += 1
        self.collisions += int(result.collided)
        self._check()
        return self.observe_at(self.pose), result.odometry
