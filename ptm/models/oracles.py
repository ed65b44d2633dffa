"""Oracle components: the simulator's ground truth behind the C, L and R interfaces.

They test the memory and navigation code before any network exists, and bound what networks could do.

L_oracle(a, b) = p_max * sigmoid((reach_m - g) / width_m) * exp(-(g - e) / detour_scale_m), with e the
straight distance and g the geodesic one (g = e when the segment is navigable, i.e. in line of sight,
else the lattice geodesic table): a local controller gets round a chair, not round the house. Optional
Gaussian noise on the probability. The default curve (p_max 1, reach 2.2 m, width 0.5 m) follows the
near range of Table 5's "C w/o dp" row, since L sees no pose: L(0.5 m) = 0.968 and L(1 m) = 0.917
against the paper's 98.0% and 93.5%. It is sharper further out (L(3 m) = 0.17 against 42%), which puts
the paper's thresholds at radii a panorama map can use (0.95: 0.73 m, 0.9: 1.10 m, 0.8: 1.51 m,
0.6: 2.0 m). For SPTM's narrow view (fov_deg set) the headings must also agree within half the field
of view, else L = 0: two narrow views looking different ways share nothing, which is the limit
panoramas remove.

R_oracle is the exact heading difference (optional Gaussian noise) for panoramas of one place and a
random angle for unrelated ones. C_oracle drives the expert along the optimal path to the target's true
position, ignoring the hint, and once there turns to the target's heading (a narrow view is only
recognised facing the same way).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ptm.config import ExploreParams, MotionParams, WorldParams
from ptm.data.expert import Expert
from ptm.data.ground_truth import GroundTruth
from ptm.data.observations import Observation
from ptm.models.components import PoseHint
from ptm.sim.geodesic import inflated_costs
from ptm.sim.geometry import wrap_angle
from ptm.sim.motion import Action


NEGLIGIBLE_WIDTHS = 7.0  # beyond reach + 7 widths L < 0.001: scored 0 without a line-of-sight test


def _positions(observations: Sequence[Observation]) -> np.ndarray:
    return np.array([[obs.true_pose.x, obs.true_pose.y] for obs in observations], dtype=np.float64)


@dataclass
class OracleReachability:
    """Ground-truth L: close (geodesic) and in line of sight."""

    truth: GroundTruth
    reach_m: float = 2.2
    width_m: float = 0.5
    max_probability: float = 1.0
    detour_scale_m: float = 1.0
    fov_deg: float | None = None
    noise_std: float = 0.0
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))

    def probability(self, geodesic: np.ndarray, straight: np.ndarray) -> np.ndarray:
        """The calibration curve: L from the geodesic distance and the detour it takes over the straight one."""
        base = self.max_probability / (1.0 + np.exp((geodesic - self.reach_m) / self.width_m))
        return base * np.exp(-(geodesic - straight) / self.detour_scale_m)

    def scores(self, query: Observation, candidates: Sequence[Observation]) -> np.ndarray:
        """L(query, candidate) for every candidate."""
        if not candidates:
            return np.zeros(0)
        others = _positions(candidates)
        here = np.repeat(_positions([query]), len(others), axis=0)
        score = np.zeros(len(others))
        seen = np.ones(len(others), dtype=bool)
        if self.fov_deg is not None:
            headings = np.array([obs.true_pose.theta for obs in candidates])
            gap = np.abs((headings - query.true_pose.theta + math.pi) % (2 * math.pi) - math.pi)
            seen = gap <= math.radians(self.fov_deg) / 2
        euclidean = np.hypot(*(others - here).T)
        near = seen & (euclidean < self.reach_m + NEGLIGIBLE_WIDTHS * self.width_m)
        if near.any():
            visible = self.truth.nodes_visible(here[near], others[near])
            geodesic = np.where(visible, euclidean[near], self.truth.geodesic(here[near], others[near]))
            score[near] = self.probability(geodesic, euclidean[near])
        if self.noise_std > 0:
            score = np.clip(score + self.rng.normal(0.0, self.noise_std, len(score)), 0.0, 1.0)
        return score


@dataclass
class OracleRotation:
    """Ground-truth R: the exact heading difference for panoramas of one place (optionally noisy).

    Panoramas more than `same_place_m` apart share no view to align, so R answers a random angle, as a
    network would; that is what lets the cross-checks of Table 4 reject a wrong localization.
    """

    noise_deg: float = 0.0
    same_place_m: float = 1.5
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))

    def rotation(self, a: Observation, b: Observation) -> float:
        """The counter-clockwise rotation from a's heading to b's."""
        if a.true_pose.distance(b.true_pose) > self.same_place_m:
            return float(self.rng.uniform(-math.pi, math.pi))
        noise = self.rng.normal(0.0, math.radians(self.noise_deg)) if self.noise_deg > 0 else 0.0
        return wrap_angle(b.true_pose.theta - a.true_pose.theta + noise)


class OracleController:
    """Ground-truth C: the expert's optimal-path policy towards the target's true position."""

    def __init__(self, truth: GroundTruth, world: WorldParams, explore: ExploreParams, motion: MotionParams) -> None:
        self.expert = Expert(truth.grid, inflated_costs(truth.grid, world), explore, motion)
        self._goal: tuple[float, float] | None = None
        self._last: tuple[float, float, Action] | None = None

    def act(self, current: Observation, target: Observation, hint: PoseHint | None) -> Action:
        """Step along the optimal path to `target` (the hint is not needed with ground truth)."""
        goal = (target.true_pose.x, target.true_pose.y)
        if goal != self._goal:
            self.expert.set_goal(*goal)
            self._goal = goal
        pose = current.true_pose
        if self.expert.reached(pose):
            error = wrap_angle(target.true_pose.theta - pose.theta)
            action = Action.LEFT if error >= 0 else Action.RIGHT
            self._last = (pose.x, pose.y, action)
            return action
        blocked = self._last is not None and self._last[2] == Action.FORWARD and \
            math.hypot(pose.x - self._last[0], pose.y - self._last[1]) < 0.01
        action = self.expert.act(pose, blocked)
        self._last = (pose.x, pose.y, action)
        return action
