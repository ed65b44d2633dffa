"""Navigation episodes: start and goal a set geodesic distance apart, run, measure.

Every result row carries the success radius, the distance type and the step budget it was judged by
(definitions in ptm.nav.metrics).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from ptm.data.ground_truth import GroundTruth
from ptm.data.observations import Observation
from ptm.errors import InputError
from ptm.nav import metrics
from ptm.nav.navigators import NavLog
from ptm.nav.world import NavWorld
from ptm.sim.geometry import Pose


class Navigator(Protocol):
    """Anything that drives a NavWorld from an observation to a goal observation."""

    def run(self, world: NavWorld, observation: Observation, goal: Observation, budget: int) -> NavLog:
        """Navigate; the world counts the steps."""


@dataclass(frozen=True)
class EpisodeSpec:
    """Where an episode starts and where its goal is."""

    number: int
    start: Pose
    goal: Pose
    geodesic_m: float


def sample_episodes(
    truth: GroundTruth, world: NavWorld, count: int, distance_range: tuple[float, float], rng: np.random.Generator
) -> list[EpisodeSpec]:
    """`count` start/goal pairs on collision-free lattice nodes, geodesic distance within the range."""
    nodes = truth.lattice.positions
    free = np.array([not world.scene.collides(float(x), float(y)) for x, y in nodes])
    low, high = distance_range
    episodes: list[EpisodeSpec] = []
    for _ in range(200 * count):
        if len(episodes) == count:
            break
        start = int(rng.integers(len(nodes)))
        choices = np.flatnonzero(free & (truth.table[start] >= low) & (truth.table[start] <= high))
        if not free[start] or not len(choices):
            continue
        goal = int(rng.choice(choices))
        headings = rng.uniform(-math.pi, math.pi, 2)
        (start_x, start_y), (goal_x, goal_y) = nodes[start], nodes[goal]
        episodes.append(
            EpisodeSpec(
                len(episodes),
                Pose(start_x, start_y, headings[0]),
                Pose(goal_x, goal_y, headings[1]),
                float(truth.table[start, goal]),
            )
        )
    if len(episodes) < count:
        raise InputError(f"only {len(episodes)} of {count} episodes with geodesic distance in {distance_range} m")
    return episodes


def run_episode(
    navigator: Navigator, world: NavWorld, truth: GroundTruth, episode: EpisodeSpec, budget: int, radius_m: float
) -> dict[str, Any]:
    """Run one episode and measure it."""
    goal = world.observe_at(episode.goal)
    start = world.reset(episode.start, episode.goal, radius_m)
    log = navigator.run(world, start, goal, budget)
    final = world.pose
    final_euclid = math.hypot(final.x - episode.goal.x, final.y - episode.goal.y)
    final_geodesic = float(
        truth.geodesic(np.array([[final.x, final.y]]), np.array([[episode.goal.x, episode.goal.y]]))[0]
    )
    succeeded = world.reached
    return {
        "episode": episode.number,
        "success": succeeded,
        "spl": metrics.spl(succeeded, episode.geodesic_m, world.travelled),
        "soft_spl": metrics.soft_spl(episode.geodesic_m, final_geodesic, episode.geodesic_m, world.travelled),
        "path_length_m": world.travelled,
        "shortest_m": episode.geodesic_m,
        "steps": world.steps,
        "replans": log.replans,
        "vertices_reached": log.vertices_reached,
        "planned_vertices": log.planned_vertices,
        "last_leg_steps": log.last_leg_steps,
        "collisions": world.collisions,
        "final_distance_m": final_euclid,
        "success_radius_m": radius_m,
        "distance_type": "euclidean, reached at any step (episode ends there); SPL over geodesic shortest path",
        "step_budget": budget,
    }
