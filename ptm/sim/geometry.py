"""Planar poses (x, y, theta): composition, relative pose, heading wrap."""

from __future__ import annotations

import math
from dataclasses import dataclass


def wrap_angle(theta: float) -> float:
    """Wrap an angle in radians to [-pi, pi)."""
    return (theta + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True)
class Pose:
    """A planar pose in the world frame: position in metres, heading in radians (counter-clockwise)."""

    x: float
    y: float
    theta: float

    def compose(self, delta: Pose) -> Pose:
        """Apply `delta`, expressed in this pose's own frame (forward = +x, left = +y)."""
        cos_t, sin_t = math.cos(self.theta), math.sin(self.theta)
        return Pose(
            self.x + cos_t * delta.x - sin_t * delta.y,
            self.y + sin_t * delta.x + cos_t * delta.y,
            wrap_angle(self.theta + delta.theta),
        )

    def relative_to(self, origin: Pose) -> Pose:
        """This pose expressed in `origin`'s frame, so that `origin.compose(result) == self`."""
        dx, dy = self.x - origin.x, self.y - origin.y
        cos_t, sin_t = math.cos(origin.theta), math.sin(origin.theta)
        return Pose(cos_t * dx + sin_t * dy, -sin_t * dx + cos_t * dy, wrap_angle(self.theta - origin.theta))

    def distance(self, other: Pose) -> float:
        """Euclidean distance between the positions."""
        return math.hypot(self.x - other.x, self.y - other.y)
