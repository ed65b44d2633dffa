"""Where does C fail inside navigation? `ptm diagnose nav-trace`.

PTM (theta_sparsify 0.9) navigates the first `episodes` fixed episodes of each test house on the map
built from exploration sequence 0's first `length` steps, with the oracle R and the oracle L fitted to the
learned C (`l_of_learned_c`; the local oracle C's on an oracle run), so that only the controller changes:
once with the selected C (and C without delta p on the last leg), once with the local oracle C that C
imitates, and once with the selected C without its visual fix
(`selected_without_fix`: the hint is the paper's alone, from R and the edge; `nav.fix.enabled`). Every
call to a controller is traced on the agent's true pose: a step "has a wall ahead" when the floor-level free distance straight ahead (`OccupancyGrid.free_distance`)
is below `WALL_AHEAD_M`, and going forward there is what a controller that sees the wall would not do.
Per controller the trace gives the episodes' success, the planned and reached vertices, collisions per
step, the share of wall-ahead steps on which it went forward, and how many episodes came to the goal
vertex and drove the last leg (`last_leg_episodes`) and how many of those reached the goal.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import replace
from pathlib import Path
from typing import Any, Literal

import numpy as np

from ptm.config import Params
from ptm.data.observations import Observation
from ptm.errors import InputError
from ptm.experiments.common import Evaluation
from ptm.experiments.methods import method_maps
from ptm.experiments.spec import MethodSpec
from ptm.models.components import Controller, PoseHint
from ptm.nav.episodes import run_episode
from ptm.nav.world import NavWorld
from ptm.sim.motion import Action
from ptm.sim.occupancy import OccupancyGrid

WALL_AHEAD_M = (
    0.35  # a wall closer than the agent's radius (0.18 m) plus one forward step (0.25 m) would allow, less noise
)
SPARSIFY = 0.9  # Table 1's theta_sparsify
ORACLE_L_R: tuple[Literal["l", "r"], ...] = ("l", "r")


class TracedController:
    """A controller that acts as `inner` does and counts, on the true pose of `world`, its steps, its
    steps with a wall ahead (free distance below `WALL_AHEAD_M`) and its forwards on those."""

    def __init__(self, inner: Controller, world: NavWorld, grid: OccupancyGrid, counts: Counter) -> None:
        self.inner, self.world, self.grid, self.counts = inner, world, grid, counts

    def reset(self) -> None:
        """Reset the inner controller (the counts keep running)."""
        self.inner.reset()

    def act(self, current: Observation, target: Observation, hint: PoseHint | None) -> Action:
        """The inner controller's action, counted."""
        action = self.inner.act(current, target, hint)
        pose = self.world.pose
        ahead = float(
            self.grid.free_distance(np.array([pose.x]), np.array([pose.y]), np.array([[pose.theta]]), 2 * WALL_AHEAD_M)[
                0, 0
            ]
        )
        self.counts["steps"] += 1
        if ahead < WALL_AHEAD_M:
            self.counts["wall_ahead_steps"] += 1
            self.counts["forward_at_wall"] += action == Action.FORWARD
        return action


def trace_summary(counts: Counter) -> dict[str, Any]:
    """The figures of one controller's trace from its counts."""
    episodes, steps, walls = counts["episodes"], counts["steps"], counts["wall_ahead_steps"]
    return {
        "episodes": episodes,
        "goals": counts["success"],
        "success_percent": 100.0 * counts["success"] / episodes if episodes else None,
        "planned_vertices": counts["planned_vertices"],
        "vertices_reached": counts["vertices_reached"],
        "steps": steps,
        "collisions_per_step": counts["collisions"] / steps if steps else None,
        "wall_ahead_steps": walls,
        "forward_at_wall_percent": 100.0 * counts["forward_at_wall"] / walls if walls else None,
        "last_leg_episodes": counts["last_leg_episodes"],
        "last_leg_goals": counts["last_leg_goals"],
    }


def navigation_trace(params: Params, data_dir: Path, episodes: int = 20, length: int = 2000) -> dict[str, Any]:
    """Per controller (`selected`: the params' C; `oracle`: the local oracle C) its trace's figures."""
    if episodes < 1 or length < 2:
        raise InputError(f"nav-trace: episodes {episodes} and length {length}: expected at least 1 and 2")
    evaluation = Evaluation(params, Path(data_dir), "test")
    method = MethodSpec(
        id="trace", label="trace", builder="ptm", sparsify=SPARSIFY, oracles=list(ORACLE_L_R), l_of_learned_c=True
    )
    drivers = (("selected", ORACLE_L_R), ("selected_without_fix", ORACLE_L_R), ("oracle", ("c", *ORACLE_L_R)))
    counts: dict[str, Counter[str]] = {name: Counter() for name, _ in drivers}
    try:
        for context in evaluation.houses():
            steps = context.steps(0, length)
            topo = method_maps(context, steps, [method], [len(steps)])[(method.id, len(steps))]
            for name, roles in drivers:
                driven = context.with_oracles(frozenset(roles), l_of_learned_c=True)  # the map's L for every driver
                world, tally = driven.world(0), counts[name]
                last_leg: Counter[str] = Counter()
                navigator = evaluation.ptm_navigator(driven, topo)
                if name == "selected_without_fix":
                    navigator = replace(navigator, fix=None)
                controller = navigator.controller
                navigator = replace(
                    navigator,
                    controller=TracedController(controller, world, context.truth.grid, tally),
                    last_leg=TracedController(
                        navigator.last_leg or navigator.controller, world, context.truth.grid, last_leg
                    ),
                )
                for episode in evaluation.episodes(context)[:episodes]:
                    row = run_episode(
                        navigator, world, context.truth, episode, params.nav.step_budget, params.nav.success_radius_m
                    )
                    at_goal_vertex = row["last_leg_steps"] > 0
                    tally.update(
                        episodes=1,
                        success=int(row["success"]),
                        collisions=row["collisions"],
                        planned_vertices=row["planned_vertices"],
                        vertices_reached=row["vertices_reached"],
                        last_leg_episodes=int(at_goal_vertex),
                        last_leg_goals=int(at_goal_vertex and row["success"]),
                    )
                tally.update(last_leg)
    finally:
        evaluation.close()
    return {
        "episodes_per_house": episodes,
        "length": length,
        "wall_ahead_m": WALL_AHEAD_M,
        "controllers": {name: trace_summary(tally) for name, tally in counts.items()},
    }
