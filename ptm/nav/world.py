"""The world as the navigator meets it: act, then observe and read the odometry."""

from __future__ import annotations

from dataclasses import dataclass, field

from ptm.data.obs_store import ObservationStore
from ptm.data.observations import Observation
from ptm.sim.geometry import Pose
from ptm.sim.motion import Action, MotionModel
from ptm.sim.scene import Scene


@dataclass
class NavWorld:
    """One agent in one house: noisy motion against pybullet collisions, observations from the store."""

    scene: Scene
    motion: MotionModel
    store: ObservationStore | None
    pose: Pose = field(default_factory=lambda: Pose(0.0, 0.0, 0.0))
    travelled: float = 0.0
    steps: int = 0
    collisions: int = 0

    def observe_at(self, pose: Pose) -> Observation:
        """The observation at any pose (panorama from the store, or none without one)."""
        panorama = self.store.observe(pose.x, pose.y, pose.theta) if self.store is not None else None
        return Observation(panorama, pose)

    def reset(self, pose: Pose) -> Observation:
        """Put the agent at `pose` and return what it sees."""
        self.pose, self.travelled, self.steps, self.collisions = pose, 0.0, 0, 0
        return self.observe_at(pose)

    def step(self, action: Action) -> tuple[Observation, Pose]:
        """Execute an action; the new observation and the odometry reading."""
        result = self.motion.step(self.pose, action, self.scene.collides)
        self.travelled += result.pose.distance(self.pose)
        self.pose = result.pose
        self.steps += 1
        self.collisions += int(result.collided)
        return self.observe_at(self.pose), result.odometry
