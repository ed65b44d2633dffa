"""Section 3's motion: forward 0.25 m, turn 15 degrees, Gaussian actuation noise, noisy odometry.

The executed motion is the commanded one plus N(0, sigma) on x, y and theta (in the agent's frame);
forward motion advances in sub-steps. A sub-step that would make the agent's cylinder touch something
either stops the motion there (`motion.contact: stop`) or keeps the part of it along one world axis
that stays free, larger part first (`slide`): the agent glides along a wall it meets at an angle, as
habitat-sim's agents do and Gibson's physical robots roughly do. The odometry reading is the true
pose change plus independent N(0, sigma) noise.

Given the clearance around the start (`Scene.clearance`), the sub-steps that stay within it (with a
centimetre to spare) are taken without asking about each, and only the rest are checked: the same
poses, one distance query instead of a contact query for each of those sub-steps.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from ptm.config import MotionParams
from ptm.sim.geometry import Pose, wrap_angle

CLEAR_MARGIN_M = 0.01  # spare clearance before a move's sub-steps go unchecked


class Action(IntEnum):
    """The local controller's action space {forward, left, right}."""

    FORWARD = 0
    LEFT = 1
    RIGHT = 2


STAYED_PUT_M = 0.01  # a forward step that moved the agent less than this went nowhere


def stayed_put(last: tuple[float, float, int] | None, pose: Pose) -> bool:
    """Whether the last step, (x, y, action) where it was taken, was a forward one that left the agent at `pose`."""
    return (
        last is not None and last[2] == Action.FORWARD and math.hypot(pose.x - last[0], pose.y - last[1]) < STAYED_PUT_M
    )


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
        return {
            Action.FORWARD: Pose(self.params.forward_m, 0.0, 0.0),
            Action.LEFT: Pose(0.0, 0.0, turn),
            Action.RIGHT: Pose(0.0, 0.0, -turn),
        }[Action(action)]

    def _noise(self, sigma_xy: float, sigma_theta_deg: float) -> np.ndarray:
        return self.rng.normal(0.0, 1.0, 3) * np.array([sigma_xy, sigma_xy, math.radians(sigma_theta_deg)])

    def step(
        self,
        pose: Pose,
        action: Action,
        collides: Callable[[float, float], bool],
        clearance: Callable[[float, float, float], float] | None = None,
    ) -> StepResult:
        """Execute `action` from `pose`; `clearance(x, y, reach)`, when given, is how far (x, y) is from anything,
        up to `reach`."""
        command = self.commanded(action)
        noise = self._noise(self.params.actuation_sigma_xy_m, self.params.actuation_sigma_theta_deg)
        target = pose.compose(Pose(command.x + noise[0], command.y + noise[1], command.theta + noise[2]))
        x, y, collided = self._translate(pose, target, collides, clearance)
        final = Pose(x, y, target.theta)
        true_delta = final.relative_to(pose)
        reading = self._noise(self.params.odometry_sigma_xy_m, self.params.odometry_sigma_theta_deg)
        odometry = Pose(true_delta.x + reading[0], true_delta.y + reading[1], wrap_angle(true_delta.theta + reading[2]))
        return StepResult(final, odometry, collided)

    def _translate(
        self,
        pose: Pose,
        target: Pose,
        collides: Callable[[float, float], bool],
        clearance: Callable[[float, float, float], float] | None,
    ) -> tuple[float, float, bool]:
        """Where the agent's centre ends moving from `pose` towards `target`, and whether it met anything."""
        distance = pose.distance(target)
        if distance <= 1e-9:
            return pose.x, pose.y, False
        substeps = math.ceil(distance / self.params.collision_substep_m)
        dx, dy = (target.x - pose.x) / substeps, (target.y - pose.y) / substeps
        along_axes = ((dx, 0.0), (0.0, dy)) if abs(dx) >= abs(dy) else ((0.0, dy), (dx, 0.0))
        x, y, collided = pose.x, pose.y, False
        unchecked = 0
        if clearance is not None:
            reach = distance + CLEAR_MARGIN_M
            free = clearance(pose.x, pose.y, reach)
            unchecked = (
                substeps
                if free >= reach
                else min(substeps, max(0, math.floor((free - CLEAR_MARGIN_M) / (distance / substeps))))
            )
        for _ in range(unchecked):
            x, y = x + dx, y + dy
        for _ in range(substeps - unchecked):
            if not collides(x + dx, y + dy):
                x, y = x + dx, y + dy
                continue
            collided = True
            if self.params.contact == "stop":
                break
            free_axis = next(((ax, ay) for ax, ay in along_axes if (ax or ay) and not collides(x + ax, y + ay)), None)
            if free_axis is None:
                break
            x, y = x + free_axis[0], y + free_axis[1]
        return x, y, collided
