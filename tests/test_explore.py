import math

import numpy as np
import pandas as pd
import pytest

from ptm.data.explore import explore_houses
from ptm.sim.geodesic import distance_field
from ptm.sim.geometry import Pose, wrap_angle
from ptm.sim.house import load_house
from ptm.sim.scene import Scene


@pytest.fixture(scope="module")
def tables(micro_world):
    house = micro_world["houses"][-1]
    folder = micro_world["explore"] / house
    return house, pd.read_parquet(folder / "exploration.parquet"), pd.read_parquet(folder / "trajectories.parquet")


def test_sequences_have_the_profile_length_and_valid_actions(micro, tables):
    _, exploration, _ = tables
    for _, sequence in exploration.groupby("sequence"):
        assert len(sequence) == micro.explore.sequence_length
        assert list(sequence["t"]) == list(range(micro.explore.sequence_length))
        assert sequence["action"].iloc[0] == -1 and set(sequence["action"].iloc[1:]) <= {0, 1, 2}
    assert exploration["sequence"].nunique() == micro.explore.sequences_per_house


def test_true_poses_never_collide(micro, micro_world, tables):
    house, exploration, _ = tables
    spec, _ = load_house(micro_world["envs"], house)
    sequence = exploration[exploration["sequence"] == 0]
    with Scene(spec, micro_world["envs"], micro.world.agent_radius_m, micro.world.agent_height_m) as scene:
        assert not any(scene.collides(x, y) for x, y in zip(sequence["x"], sequence["y"]))


def test_odometry_is_the_true_motion_with_the_papers_noise(micro_world):
    """Every house's sequences pooled (about 1,200 steps): odometry minus the true pose change has mean 0 and
    the paper's deviations, 0.03 m on x and y and 3 degrees on the heading."""
    errors = []
    for house in micro_world["houses"] + micro_world["validation"] + micro_world["meshes"]:
        exploration = pd.read_parquet(micro_world["explore"] / house / "exploration.parquet")
        for _, sequence in exploration.groupby("sequence"):
            poses = [Pose(*row) for row in sequence[["x", "y", "theta"]].to_numpy()]
            odometry = sequence[["odo_dx", "odo_dy", "odo_dtheta"]].to_numpy()[1:]
            for before, after, (dx, dy, dtheta) in zip(poses, poses[1:], odometry):
                true = after.relative_to(before)
                errors.append([dx - true.x, dy - true.y, wrap_angle(dtheta - true.theta)])
    errors = np.array(errors)
    assert len(errors) >= 1000
    assert errors.std(axis=0) == pytest.approx([0.03, 0.03, math.radians(3.0)], rel=0.08)
    assert np.abs(errors[:, :2].mean(axis=0)).max() < 0.004 and abs(errors[:, 2].mean()) < math.radians(0.4)


def test_exploration_covers_most_of_the_house(micro, micro_world, tables):
    house, exploration, _ = tables
    _, grid = load_house(micro_world["envs"], house)
    sequence = exploration[exploration["sequence"] == 0]
    cells = np.argwhere(grid.navigable)
    xs, ys = grid.centre_of(cells[:, 0], cells[:, 1])
    nearest = np.min(
        np.hypot(xs[:, None] - sequence["x"].to_numpy()[None], ys[:, None] - sequence["y"].to_numpy()[None]), axis=1
    )
    assert (nearest <= micro.explore.explored_radius_m).mean() > 0.9
    assert sequence["target"].nunique() >= 3


def test_expert_trajectories_reach_distant_goals(micro, micro_world, tables):
    house, _, trajectories = tables
    _, grid = load_house(micro_world["envs"], house)
    summary = trajectories.groupby("trajectory").agg(
        reached=("reached", "first"),
        x=("x", "first"),
        y=("y", "first"),
        goal_x=("goal_x", "first"),
        goal_y=("goal_y", "first"),
        rows=("x", "size"),
    )
    assert len(summary) == micro.explore.trajectories_per_house == 4
    for _, row in summary.iterrows():  # the goal's geodesic distance measured afresh: at least micro's 2.5 m
        field = distance_field(grid, tuple(int(v) for v in grid.cell_of(row["goal_x"], row["goal_y"])))
        start = tuple(int(v) for v in grid.cell_of(row["x"], row["y"]))
        assert field[start] >= 2.5 - 2 * grid.resolution
    assert (summary["rows"] <= 150 + 1).all()  # micro's max_trajectory_steps, plus the start row
    assert summary["reached"].mean() >= 0.75
    finals = trajectories.groupby("trajectory").tail(1)
    for _, row in finals[finals["reached"]].iterrows():
        assert math.hypot(row["x"] - row["goal_x"], row["y"] - row["goal_y"]) <= micro.explore.goal_tolerance_m


def test_explore_is_byte_stable_and_skips_done_houses(micro, micro_world, tmp_path):
    house = micro_world["houses"][0]
    explore_houses(micro, micro_world["envs"], tmp_path, [house], progress=False)
    for path in (micro_world["explore"] / house).iterdir():
        assert (tmp_path / house / path.name).read_bytes() == path.read_bytes(), path.name
    stamp = (tmp_path / house / "exploration.parquet").stat().st_mtime_ns
    explore_houses(micro, micro_world["envs"], tmp_path, [house], progress=False)
    assert (tmp_path / house / "exploration.parquet").stat().st_mtime_ns == stamp
