import math

import numpy as np
import pandas as pd
import pytest

from ptm.data.explore import explore_houses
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


def test_true_poses_never_collide_and_odometry_is_noisy_truth(micro, micro_world, tables):
    house, exploration, _ = tables
    spec, grid = load_house(micro_world["envs"], house)
    sequence = exploration[exploration["sequence"] == 0]
    with Scene(spec, micro_world["envs"], micro.world.agent_radius_m, micro.world.agent_height_m) as scene:
        assert not any(scene.collides(x, y) for x, y in zip(sequence["x"], sequence["y"]))
    poses = [Pose(*row) for row in sequence[["x", "y", "theta"]].to_numpy()]
    errors = []
    for before, after, (_, odo) in zip(poses, poses[1:], sequence.iloc[1:].iterrows()):
        true = after.relative_to(before)
        errors.append([odo["odo_dx"] - true.x, odo["odo_dy"] - true.y, wrap_angle(odo["odo_dtheta"] - true.theta)])
    spread = np.std(errors, axis=0)
    assert spread[:2] == pytest.approx([micro.motion.odometry_sigma_xy_m] * 2, rel=0.25)
    assert spread[2] == pytest.approx(math.radians(micro.motion.odometry_sigma_theta_deg), rel=0.25)


def test_exploration_covers_most_of_the_house(micro, micro_world, tables):
    house, exploration, _ = tables
    _, grid = load_house(micro_world["envs"], house)
    sequence = exploration[exploration["sequence"] == 0]
    cells = np.argwhere(grid.navigable)
    xs, ys = grid.centre_of(cells[:, 0], cells[:, 1])
    nearest = np.min(np.hypot(xs[:, None] - sequence["x"].to_numpy()[None], ys[:, None] - sequence["y"].to_numpy()[None]),
                     axis=1)
    assert (nearest <= micro.explore.explored_radius_m).mean() > 0.9
    assert sequence["target"].nunique() >= 3


def test_expert_trajectories_reach_distant_goals(micro, tables):
    _, _, trajectories = tables
    summary = trajectories.groupby("trajectory").agg(reached=("reached", "first"), geodesic=("geodesic_m", "first"))
    assert len(summary) == micro.explore.trajectories_per_house
    assert (summary["geodesic"] >= micro.explore.min_trajectory_distance_m).all()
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
