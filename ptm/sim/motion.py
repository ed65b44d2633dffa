"""Section 3's motion: forward 0.25 m, turn 15 degrees, Gaussian actuation noise, noisy odometry.

The executed motion is the commanded one plus N(0, sigma) on x, y and theta (in the agent's frame);
forward motion advances in sub-steps and stops at the last one where the agent's cylinder touches
nothing. The odometry reading is the true pose change plus independent N(0, sigma) noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from typing import Callable

import numpy as np

from ptm.config import MotionParams
from ptm.sim.geometry import Pose, wrap_angle


class Action(IntEnum):
    """The local controller's action space {forward, left, right}."""

    FORWARD = 0
    LEFT = 1
    RIGHT = 2


@dataclass(frozen=True)
class StepResult:
    """What one action did: the new true pose, the odometry reading and whether a collision stopped it."""

    pose: Pose
    odometry: Pose
    collided: bool


class MotionModel:
    """Noisy kinematic execution of actions against a collision test."""

    def __init__(self, params: MotionParams, rng: np.random.Generator) -> None:
        self.params = params
        self.rng = rng

    def commanded(self, action: Action) -> Pose:
        """The noiseless pose change of an action, in the agent's frame."""
        turn = math.radians(self.params.turn_deg)
        return {Action.FORWARD: Pose(self.params.forward_m, 0.0, 0.0), Action.LEFT: Pose(0.0, 0.0, turn),
                Action.RIGHT: Pose(0.0, 0.0, -turn)}[Action(action)]

    def _noise(self, sigma_xy: float, sigma_theta_deg: float) -> np.ndarray:
        return self.rng.normal(0.0, 1.0, 3) * np.array([sigma_xy, sigma_xy, math.radians(sigma_theta_deg)])

    def step(self, pose: Pose, action: Action, collides: Callable[[float, float], bool]) -> StepResult:
        """Execute `action` from `pose`."""
        command = self.commanded(action)
        noise = self._noise(self.params.actuation_sigma_xy_m, self.params.actuation_sigma_theta_deg)
        target = pose.compose(Pose(command.x + noise[0], command.y + noise[1], command.theta + noise[2]))
        distance = pose.distance(target)
        substeps = max(1, math.ceil(distance / self.params.collision_substep_m))
        reached, collided = pose, False
        for index in range(1, substeps + 1):
            fraction = index / substeps
            x = pose.x + (target.x - pose.x) * fraction
            y = pose.y + (target.y - pose.y) * fraction
            if distance > 1e-9 and collides(x, y):
                collided = True
                break
            reached = Pose(x, y, pose.theta)
        final = Pose(reached.x, reached.y, target.theta)
        true_delta = final.relative_to(pose)
        reading = self._noise(self.params.odometry_sigma_xy_m, self.params.odometry_sigma_theta_deg)
        odometry = Pose(true_delta.x + reading[0], true_delta.y + reading[1], wrap_angle(true_delta.theta + reading[2]))
        return StepResult(final, odometry, collided)
