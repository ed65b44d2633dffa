"""The three components the memory and the navigator use, behind one interface each (section 4.1).

C (`Controller`): current observation, target observation, pose hint -> action.
L (`Reachability`): probability that C can travel between two observations.
R (`Rotation`): rotation between two panoramas.
C's visual fix (`TargetFix`, ours): where a target in sight lies, from the two panoramas.
Oracles (ptm.models.oracles) and, later, learned networks implement these; memory and navigation code
only ever sees these protocols.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ptm.data.observations import Observation
from ptm.sim.geometry import Pose
from ptm.sim.motion import Action


@dataclass(frozen=True)
class PoseHint:
    """Where the controller's target lies in the agent's current frame: bearing (rad, CCW, in (-pi, pi]) and distance."""

    bearing: float
    distance: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "bearing", math.pi - (math.pi - self.bearing) % (2.0 * math.pi))

    @classmethod
    def towards(cls, point: Pose) -> PoseHint:
        """The hint pointing at a position expressed in the agent's frame."""
        return cls(math.atan2(point.y, point.x), math.hypot(point.x, point.y))

    def as_point(self) -> Pose:
        """The target position in the agent's frame."""
        return Pose(self.distance * math.cos(self.bearing), self.distance * math.sin(self.bearing), 0.0)

    def after(self, odometry: Pose) -> PoseHint:
        """The hint after the agent moved by `odometry` (its own frame before the move)."""
        return PoseHint.towards(self.as_point().relative_to(odometry))


class Reachability(Protocol):
    """L(O_1, O_2): probability that the controller gets from one observation to the other."""

    def scores(self, query: Observation, candidates: Sequence[Observation]) -> np.ndarray:
        """L(query, candidate) for every candidate, as a float array."""


class Rotation(Protocol):
    """R(O_1, O_2): the counter-clockwise rotation that turns O_1's heading into O_2's (radians)."""

    def rotation(self, a: Observation, b: Observation) -> float:
        """The rotation from `a` to `b`."""

    def rotations(self, pairs: Sequence[tuple[Observation, Observation]]) -> list[float]:
        """`rotation` of each pair (networks answer them in one batch)."""


class Controller(Protocol):
    """C(O_current, O_target, hint) -> action."""

    def reset(self) -> None:
        """Forget what the last episode left (called when an episode starts)."""

    def act(self, current: Observation, target: Observation, hint: PoseHint | None) -> Action:
        """The next action towards `target`."""


class TargetFix(Protocol):
    """C's visual fix: where a target that is in sight lies in the agent's frame, from the two observations."""

    def locate(self, current: Observation, target: Observation) -> Pose | None:
        """The target's position (x, y; heading 0) in the frame of the agent that observes `current`; None
        when the target is not in sight."""
        ...
