"""`ptm diagnose nav-trace`: each controller call counted on the true pose, against hand-placed walls."""

import json
import math
from collections import Counter

import numpy as np

from ptm.cli import main
from ptm.diagnose.nav_trace import TracedController, trace_summary
from ptm.nav.world import NavWorld
from ptm.sim.geometry import Pose
from ptm.sim.motion import Action
from ptm.sim.occupancy import OccupancyGrid, clearance_of
from tests.conftest import RecordingController, micro_cli


def _walled_grid() -> OccupancyGrid:
    """1 m x 1 m of 0.1 m cells, a wall filling column 7 (x in 0.7..0.8 m)."""
    free = np.ones((10, 10), bool)
    free[:, 7] = False
    return OccupancyGrid((0.0, 0.0), 0.1, free.copy(), clearance_of(free, 0.1), free.copy())


def _drive(action: Action, poses: list[Pose]) -> Counter:
    counts = Counter()
    world = NavWorld(scene=None, motion=None)
    traced = TracedController(RecordingController(action), world, _walled_grid(), counts)
    for pose in poses:
        world.pose = pose
        assert traced.act(None, None, None) == action
    return counts


# from (0.55, 0.55): the wall is 0.15 m east; west, the grid's edge is 0.55 m away; from (0.25, 0.55) east: 0.45 m
WALL_EAST = Pose(0.55, 0.55, 0.0)
OPEN_WEST = Pose(0.55, 0.55, math.pi)
FAR_EAST = Pose(0.25, 0.55, 0.0)


def test_a_forward_into_a_wall_is_counted_and_one_into_the_open_is_not():
    counts = _drive(Action.FORWARD, [WALL_EAST, OPEN_WEST, FAR_EAST])
    assert (counts["steps"], counts["wall_ahead_steps"], counts["forward_at_wall"]) == (3, 1, 1)


def test_a_turn_at_a_wall_counts_the_wall_but_no_forward():
    counts = _drive(Action.LEFT, [WALL_EAST, WALL_EAST])
    assert (counts["steps"], counts["wall_ahead_steps"], counts["forward_at_wall"]) == (2, 2, 0)


def test_the_summary_divides_by_episodes_steps_and_wall_steps():
    counts = Counter(
        episodes=4,
        success=1,
        steps=50,
        collisions=10,
        wall_ahead_steps=8,
        forward_at_wall=2,
        planned_vertices=12,
        vertices_reached=7,
        last_leg_episodes=3,
        last_leg_goals=1,
    )
    summary = trace_summary(counts)
    assert summary["success_percent"] == 25.0
    assert summary["collisions_per_step"] == 0.2
    assert summary["forward_at_wall_percent"] == 25.0
    assert (summary["goals"], summary["planned_vertices"], summary["vertices_reached"]) == (1, 12, 7)
    assert (summary["last_leg_episodes"], summary["last_leg_goals"]) == (3, 1)
    assert trace_summary(Counter())["forward_at_wall_percent"] is None


def test_the_verb_traces_the_learned_and_the_oracle_c_on_micro(micro_trained, micro_learned, capsys):
    root = micro_trained["root"]
    assert (
        main(
            [
                "diagnose",
                "nav-trace",
                *micro_cli(root),
                "--episodes",
                "2",
                "--json",
                "--quiet",
            ]
        )
        == 0
    )
    result = json.loads(capsys.readouterr().out)
    test_houses = len(json.loads((root / "envs" / "index.json").read_text())["splits"]["test"])
    assert set(result["controllers"]) == {"selected", "selected_without_fix", "oracle"}
    for name in ("selected", "selected_without_fix", "oracle"):
        trace = result["controllers"][name]
        assert trace["episodes"] == 2 * test_houses
        assert 0 < trace["steps"] <= trace["episodes"] * micro_learned.nav.step_budget
        assert 0 <= trace["wall_ahead_steps"] <= trace["steps"]
        assert trace["vertices_reached"] <= trace["planned_vertices"]
        assert trace["last_leg_goals"] <= trace["last_leg_episodes"] <= trace["episodes"]
