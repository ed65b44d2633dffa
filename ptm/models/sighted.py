"""A controller without delta p that places a target it sees (ours): C's visual fix asked every step.

Navigation's last leg has no metric hint, and there the visual fix (`ptm.nav.navigators`) places the goal
from the two panoramas once L scores it above the fix's gate. `SightedController` is that rule on its own,
with no odometry at all: each step the fix is asked afresh, the hinted C drives on its placement, and C
trained without delta p drives while the fix sees nothing. It is a controller from images alone, built from
four trained networks (C, C w/o delta p, L, the locator with R), which Table 5 can set beside the one
network the paper trains without delta p.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ptm.data.observations import Observation
from ptm.errors import InputError
from ptm.models.components import Controller, PoseHint, Reachability, TargetFix
from ptm.sim.motion import Action


@dataclass
class FixPlacer:
    """Where C's visual fix places a target from two observations, while L scores it above `fix_threshold`."""

    reach: Reachability
    fix: TargetFix
    fix_threshold: float
    _asked: tuple[Observation, ...] = field(default=(), init=False, repr=False)  # one tuple per target: L's cache

    def placed(self, current: Observation, target: Observation) -> PoseHint | None:
        """The hint the fix gives from these two observations, or None (L at or below the gate, or not in sight)."""
        if not self._asked or self._asked[0] is not target:
            self._asked = (target,)
        if float(self.reach.scores(current, self._asked)[0]) <= self.fix_threshold:
            return None
        located = self.fix.locate(current, target)
        return PoseHint.towards(located) if located is not None else None


@dataclass
class SightedController:
    """C w/o delta p with the visual fix: `hinted` drives on what `placer` places, `blind` (C trained without
    delta p) drives while it places nothing."""

    hinted: Controller
    blind: Controller
    placer: FixPlacer

    def reset(self) -> None:
        """A new episode for both controllers."""
        self.hinted.reset()
        self.blind.reset()

    def act(self, current: Observation, target: Observation, hint: PoseHint | None) -> Action:
        """The next action from the two observations alone."""
        if hint is not None:
            raise InputError("the sighted controller takes no pose hint: it places its target from its images")
        placed = self.placer.placed(current, target)
        if placed is None:
            return self.blind.act(current, target, None)
        return self.hinted.act(current, target, placed)
