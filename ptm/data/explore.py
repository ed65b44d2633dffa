"""`ptm explore`: exploration sequences (section 5) and expert trajectories, stored as parquet.

Exploration: sample a goal among navigable cells not yet explored (none left: any cell), follow the
expert's optimal path there under noisy actuation, repeat until the sequence is long enough. A cell is
explored once the agent has stood within `explored_radius_m` of it (a disc, walls ignored: our choice).
Trajectories: random start and goal at least `min_trajectory_distance_m` apart (geodesic).

Rows hold the true pose after each step (for evaluation only), the action that led there, the noisy
odometry reading of that step (in the previous pose's frame) and whether a collision cut it short.
Row t = 0 is the start: action -1, odometry 0.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pandas as pd
from tqdm import tqdm

from ptm.config import Params
from ptm.data.expert import Expert
from ptm.io import atomic_path, read_json, sha256_file, write_json_atomic
from ptm.progress import quiet
from ptm.sim.geodesic import distance_field, inflated_costs, nearest_navigable
from ptm.sim.geometry import Pose
from ptm.sim.house import SPLIT_KEYS, load_house
from ptm.sim.motion import MotionModel
from ptm.sim.occupancy import OccupancyGrid
from ptm.sim.scene import Scene

STUCK_STEPS = 40  # give up on a goal after this many steps without PROGRESS_CELLS of planner progress
PROGRESS_CELLS = 2.0
COLUMNS = ["t", "x", "y", "theta", "action", "odo_dx", "odo_dy", "odo_dtheta", "collided"]


class _Recorder:
    """Accumulates the rows of one sequence or trajectory."""

    def __init__(self, pose: Pose) -> None:
        self.rows: list[tuple] = [(0, pose.x, pose.y, pose.theta, -1, 0.0, 0.0, 0.0, False)]
        self.pose = pose

    def add(self, action: int, pose: Pose, odometry: Pose, collided: bool) -> None:
        self.rows.append(
            (len(self.rows), pose.x, pose.y, pose.theta, int(action), odometry.x, odometry.y, odometry.theta, collided)
        )
        self.pose = pose

    def frame(self, **columns: Any) -> pd.DataFrame:
        frame = pd.DataFrame(self.rows, columns=COLUMNS)
        for name, value in columns.items():
            frame.insert(0, name, value)
        return frame


def _random_start(scene: Scene, grid: OccupancyGrid, rng: np.random.Generator) -> Pose:
    cells = np.argwhere(grid.navigable)
    for _ in range(1000):
        row, col = cells[int(rng.integers(len(cells)))]
        x, y = grid.centre_of(row, col)
        if not scene.collides(float(x), float(y)):
            return Pose(float(x), float(y), float(rng.uniform(-math.pi, math.pi)))
    raise RuntimeError("no collision-free start found on the navigable grid")


def _follow(expert: Expert, motion: MotionModel, scene: Scene, recorder: _Recorder, budget: int) -> bool:
    """Drive the expert towards its goal for at most `budget` steps; True when it got there."""
    blocked = False
    best, since_best = math.inf, 0
    for _ in range(budget):
        if expert.reached(recorder.pose):
            return True
        action = expert.act(recorder.pose, blocked)
        result = motion.step(recorder.pose, action, scene.collides, scene.clearance)
        recorder.add(action, result.pose, result.odometry, result.collided)
        blocked = result.collided
        remaining = expert.remaining(result.pose)
        best, since_best = (remaining, 0) if remaining < best - PROGRESS_CELLS else (best, since_best + 1)
        if since_best > STUCK_STEPS:
            return False
    return expert.reached(recorder.pose)


def _stamp(explored: np.ndarray, grid: OccupancyGrid, rows: list[tuple], radius: int) -> None:
    """Mark the cells within `radius` cells of each recorded position as explored."""
    for _, x, y, *_ in rows:
        row, col = grid.cell_of(x, y)
        cv2.circle(explored, (int(col), int(row)), radius, 1, thickness=-1)


def exploration_sequence(
    scene: Scene, grid: OccupancyGrid, costs: np.ndarray, params: Params, rng: np.random.Generator
) -> pd.DataFrame:
    """One exploration sequence of exactly `sequence_length` observations."""
    length = params.explore.sequence_length
    motion = MotionModel(params.motion, rng)
    expert = Expert(grid, costs, params.explore, params.motion)
    recorder = _Recorder(_random_start(scene, grid, rng))
    explored = np.zeros(grid.shape, dtype=np.uint8)
    radius = max(1, int(round(params.explore.explored_radius_m / grid.resolution)))
    targets: list[int] = []
    _stamp(explored, grid, recorder.rows, radius)
    while len(recorder.rows) < length:
        open_cells = np.argwhere(grid.navigable & (explored == 0))
        cells = open_cells if len(open_cells) else np.argwhere(grid.navigable)
        row, col = cells[int(rng.integers(len(cells)))]
        x, y = grid.centre_of(row, col)
        expert.set_goal(float(x), float(y))
        targets.append(len(recorder.rows))
        before = len(recorder.rows)
        _follow(expert, motion, scene, recorder, length - len(recorder.rows))
        _stamp(explored, grid, recorder.rows[before:], radius)
    frame = recorder.frame()
    frame["target"] = np.searchsorted(np.array(targets), frame["t"].to_numpy(), side="right") - 1
    return frame.iloc[:length]


def expert_trajectory(
    scene: Scene, grid: OccupancyGrid, costs: np.ndarray, params: Params, rng: np.random.Generator
) -> pd.DataFrame:
    """One expert trajectory between random points at least min_trajectory_distance_m apart."""
    motion = MotionModel(params.motion, rng)
    expert = Expert(grid, costs, params.explore, params.motion)
    for _ in range(100):
        start = _random_start(scene, grid, rng)
        distances = distance_field(grid, nearest_navigable(grid, start.x, start.y))
        far = np.argwhere(np.isfinite(distances) & (distances >= params.explore.min_trajectory_distance_m))
        if len(far):
            break
    else:
        raise RuntimeError(f"no two points {params.explore.min_trajectory_distance_m} m apart in this house")
    row, col = far[int(rng.integers(len(far)))]
    goal_x, goal_y = (float(value) for value in grid.centre_of(row, col))
    expert.set_goal(goal_x, goal_y)
    recorder = _Recorder(start)
    reached = _follow(expert, motion, scene, recorder, params.explore.max_trajectory_steps)
    frame = recorder.frame()
    frame["goal_x"], frame["goal_y"] = goal_x, goal_y
    frame["geodesic_m"] = float(distances[row, col])
    frame["reached"] = reached
    return frame


def _write_parquet(path: Path, frame: pd.DataFrame) -> str:
    with atomic_path(path) as tmp:
        frame.to_parquet(tmp, index=False, compression="zstd")
    return sha256_file(path)


def explore_house(params: Params, envs_dir: Path, out_dir: Path, house: str) -> dict[str, Any]:
    """Both tables for one house, unless already done with the same inputs."""
    spec, grid = load_house(envs_dir, house)
    key = f"{spec['occupancy_sha256'][:16]}-{params.section_hash('seed', 'world', 'motion', 'explore')}"
    house_dir = out_dir / house
    done_path = house_dir / "done.json"
    if done_path.is_file():
        done = read_json(done_path)
        if done.get("key") == key and all(
            (house_dir / name).is_file() and sha256_file(house_dir / name) == digest
            for name, digest in done["files"].items()
        ):
            return done
    costs = inflated_costs(grid, params.world)
    split = SPLIT_KEYS.get(spec["split"], len(SPLIT_KEYS))
    index = int(spec.get("index", 0))
    sequences, trajectories = [], []
    with Scene(spec, envs_dir, params.world.agent_radius_m, params.world.agent_height_m) as scene:
        for number in range(params.explore.sequences_per_house):
            rng = np.random.default_rng(np.random.SeedSequence(params.seed, spawn_key=(23, split, index, number)))
            sequences.append(exploration_sequence(scene, grid, costs, params, rng).assign(sequence=number))
        for number in range(params.explore.trajectories_per_house):
            rng = np.random.default_rng(np.random.SeedSequence(params.seed, spawn_key=(29, split, index, number)))
            trajectories.append(expert_trajectory(scene, grid, costs, params, rng).assign(trajectory=number))
    files = {"exploration.parquet": _write_parquet(house_dir / "exploration.parquet", pd.concat(sequences))}
    if trajectories:
        files["trajectories.parquet"] = _write_parquet(house_dir / "trajectories.parquet", pd.concat(trajectories))
    frame = pd.concat(trajectories) if trajectories else None
    done = {
        "key": key,
        "house": house,
        "files": files,
        "exploration_steps": int(sum(len(sequence) for sequence in sequences)),
        "trajectories": len(trajectories),
        "trajectory_success": float(frame.groupby("trajectory")["reached"].first().mean())
        if frame is not None
        else None,
    }
    write_json_atomic(done_path, done)
    return done


def explore_houses(
    params: Params, envs_dir: Path, out_dir: Path, houses: list[str], progress: bool = True
) -> list[dict[str, Any]]:
    """Explore every house (resuming house by house)."""
    disable = not progress or quiet()
    return [explore_house(params, envs_dir, out_dir, house) for house in tqdm(houses, desc="explore", disable=disable)]
