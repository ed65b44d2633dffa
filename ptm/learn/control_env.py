"""The local-control task of section 4.1.1 as a registered `gymnasium.Env` ("ptm/LocalControl-v0").

Start and target are frames of the training houses' exploration sequences (at most
`training.c.max_distance_m` apart and `oracle.calibration_max_gap_steps` steps apart, as for Table 5);
the hint is the noisy odometry composed from start to target, updated by each step's odometry; motion is
noisy against pybullet collisions. The reward is the reduction of the distance to the target: the
Euclidean one (the paper's; `training.c.actor_critic.reward: euclidean`) or the distance a controller must cover
(`geodesic`: straight while the two are in line of sight, else the lattice geodesic; the houses must be
opened with their truths), plus `training.c.actor_critic.success_bonus` on arrival, less `training.c.actor_critic.step_cost` a step
and `training.c.actor_critic.collision_cost` a step that meets an obstacle; an episode ends within
`nav.success_radius_m` of the target (terminated) or after `training.c.budget_steps` steps (truncated).
The observation is the flat vector [`networks.c_directions` view embeddings now; as many of the target;
cos, sin of the hint's bearing, its distance] (zeros for the hint of C without delta p).
A house opened with its ground truth also answers `teacher_action`: what the local oracle C (it knows the
occupancy near it and sees its target only in sight and close) would do, for C's imitation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import gymnasium as gym
import numpy as np
import torch

from ptm.config import Params
from ptm.data.ground_truth import GroundTruth
from ptm.data.observations import Observation, load_sequence
from ptm.data.track import Track, sample_pairs
from ptm.data.truth import load_truths
from ptm.errors import InputError
from ptm.learn.embeddings import EmbeddingTable
from ptm.learn.store import embedding_tables
from ptm.models.components import PoseHint
from ptm.models.inputs import POSE_FEATURES, hint_vector
from ptm.models.oracles import LocalOracleController
from ptm.nav.world import NavWorld
from ptm.sim.geometry import Pose
from ptm.sim.house import split_houses
from ptm.sim.motion import Action, MotionModel
from ptm.sim.scene import Scene

ENV_ID = "ptm/LocalControl-v0"


def split_observation(observations: torch.Tensor, views: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Flat env observations -> (views (B, 2 * views, D), hint (B, 3))."""
    flat = observations[:, :-POSE_FEATURES]
    return flat.reshape(len(observations), 2 * views, -1), observations[:, -POSE_FEATURES:]


@dataclass
class ControlHouse:
    """What the task needs of one training house (shared by every env of a process)."""

    scene: Scene
    table: EmbeddingTable
    tracks: list[Track]  # its exploration sequences
    truth: GroundTruth | None = None  # for the teacher (`LocalControlEnv.teacher_action`)


class LocalControlEnv(gym.Env):
    """Drive from a start frame to a target frame with the three actions."""

    metadata = {"render_modes": []}

    def __init__(self, params: Params, houses: list[ControlHouse], with_hint: bool = True, seed: int = 0) -> None:
        self.params, self.houses, self.with_hint = params, houses, with_hint
        self.directions, dim = params.networks.c_directions, houses[0].table.embeddings.shape[2]
        size = 2 * self.directions * dim + POSE_FEATURES
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (size,), np.float32)
        self.action_space = gym.spaces.Discrete(len(Action))
        self._rng = np.random.default_rng(seed)
        self._world: NavWorld | None = None
        self._house: ControlHouse | None = None
        self._target = Pose(0.0, 0.0, 0.0)
        self._target_views = np.zeros(0, np.float32)
        self._target_observation: Observation | None = None  # one object per task (components cache by it)
        self._hint: PoseHint | None = None
        self._distance = 0.0
        self._house_index = 0
        self._teachers: dict[int, LocalOracleController] = {}

    @property
    def _task_world(self) -> NavWorld:
        return cast(NavWorld, self._world)  # set by `start`, which every task begins with

    @property
    def _task_house(self) -> ControlHouse:
        return cast(ControlHouse, self._house)  # set by `start`, which every task begins with

    def _views(self, pose: Pose) -> np.ndarray:
        return self._task_house.table.lookup(pose.x, pose.y, pose.theta, self.directions).ravel()

    def agent_view_pose(self) -> Pose:
        """Where the agent's views are read from: its true pose."""
        return self._task_world.pose

    def target_view_pose(self) -> Pose:
        """Where the target's views are read from: the target's pose."""
        return self._target

    def _observation(self) -> np.ndarray:
        return np.concatenate([self._views(self.agent_view_pose()), self._target_views, hint_vector(self._hint)])

    def observations(self) -> tuple[Observation, Observation]:
        """The agent's and the target's observations as the learned components take them: the true pose and the
        embedding row at the pose each is read from (`agent_view_pose`, `target_view_pose`). The target's is one
        object for the task, as a navigator hands its target, so that the components' caches hold one entry per
        task."""
        table, seen, shown = self._task_house.table, self.agent_view_pose(), self.target_view_pose()
        if self._target_observation is None:
            self._target_observation = Observation(None, shown, table.row(shown.x, shown.y, shown.theta))
        return Observation(None, self._task_world.pose, table.row(seen.x, seen.y, seen.theta)), self._target_observation

    @property
    def pose(self) -> Pose:
        """The agent's true pose."""
        return self._task_world.pose

    @property
    def collisions(self) -> int:
        """Steps of the task so far that met an obstacle."""
        return self._task_world.collisions

    @property
    def house_index(self) -> int:
        """Which of the env's houses the task runs in."""
        return self._house_index

    @property
    def target(self) -> Pose:
        """The target's true pose."""
        return self._target

    @property
    def hint(self) -> PoseHint | None:
        """The hint as it stands (None for C without delta p)."""
        return self._hint

    def state(self) -> tuple[int, int, int, int, int, np.ndarray]:
        """Where the observation is read from: house, (node, heading bin) now and of the target, and the hint vector."""
        pose, target, table = self._task_world.pose, self._target, self._task_house.table
        return (
            self._house_index,
            *table.request(pose.x, pose.y, pose.theta),
            *table.request(target.x, target.y, target.theta),
            hint_vector(self._hint),
        )

    def teacher_action(self) -> int:
        """What the local oracle C would do now (the house must be opened with its truth)."""
        teacher = self._teachers.get(self._house_index)
        if teacher is None:
            truth = self._task_house.truth
            if truth is None:
                raise InputError("LocalControlEnv.teacher_action: the control houses were opened without their truth")
            teacher = LocalOracleController.of(truth, self.params)
            self._teachers[self._house_index] = teacher
        here, target = Observation(None, self._task_world.pose), Observation(None, self._target)
        return int(teacher.act(here, target, self._hint))

    def start(self, house: int, start: Pose, target: Pose, relative: Pose | None) -> np.ndarray:
        """Begin a task with a chosen start, target and hint source (the odometry estimate of target in start)."""
        self._house, self._house_index = self.houses[house], house
        if house in self._teachers:
            self._teachers[house].reset()
        motion = MotionModel(self.params.motion, np.random.default_rng(int(self._rng.integers(2**31))))
        self._world = NavWorld(self._house.scene, motion)
        self._world.reset(start)
        self._target, self._target_observation = target, None
        self._target_views = self._views(self.target_view_pose())
        self._hint = PoseHint.towards(relative) if (self.with_hint and relative is not None) else None
        self._distance = self._to_go(start)
        return self._observation()

    def _to_go(self, pose: Pose) -> float:
        """The distance to the target that the reward measures progress on (`training.c.actor_critic.reward`)."""
        if self.params.training.c.actor_critic.reward == "euclidean":
            return pose.distance(self._target)
        truth = self._task_house.truth
        if truth is None:
            raise InputError(
                "LocalControlEnv: training.c.actor_critic.reward is geodesic, but the control houses were opened without their truth"
            )
        to_go, _ = truth.travel_distances(np.array([[pose.x, pose.y]]), np.array([[self._target.x, self._target.y]]))
        return float(to_go[0])

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        """A new task: a random training house, start and target frames of one of its sequences."""
        super().reset(seed=seed)
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        house = int(self._rng.integers(len(self.houses)))
        tracks = self.houses[house].tracks
        track = tracks[int(self._rng.integers(len(tracks)))]
        oracle, training = self.params.oracle, self.params.training
        ((first, second),) = sample_pairs(
            track, 1, training.c.max_distance_m, oracle.calibration_max_gap_steps, self._rng
        )
        observation = self.start(house, track.pose(first), track.pose(second), track.odometry_between(first, second))
        if self._hint is not None and (
            training.c.actor_critic.hint_noise_deg > 0 or training.c.actor_critic.hint_offset_m > 0
        ):
            self._hint = self._misplaced(self._hint)
            observation = self._observation()
        return observation, {"distance_m": self._task_world.pose.distance(self._target)}

    def _misplaced(self, hint: PoseHint) -> PoseHint:
        """The hint as navigation hands it over: measured from a point off the agent and turned a little."""
        training = self.params.training
        offset = (
            self._rng.normal(0.0, training.c.actor_critic.hint_offset_m, size=2)
            if training.c.actor_critic.hint_offset_m > 0
            else (0, 0)
        )
        turn = (
            math.radians(self._rng.normal(0.0, training.c.actor_critic.hint_noise_deg))
            if training.c.actor_critic.hint_noise_deg > 0
            else 0
        )
        point = hint.as_point()
        moved = PoseHint.towards(Pose(point.x - offset[0], point.y - offset[1], 0.0))
        return PoseHint(moved.bearing + turn, moved.distance)

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict]:
        """One action: reward = reduction of the distance to the target (with the bonus on arrival, less the step
        and collision costs)."""
        teacher = self._teachers.get(self._house_index)
        if teacher is not None:  # the teacher judges being blocked by the action taken, not by its own proposal
            teacher.executed(self._task_world.pose, Action(int(action)))
        world, training = self._task_world, self.params.training
        collisions = world.collisions
        _, odometry = world.step(Action(int(action)))
        if self._hint is not None:
            self._hint = self._hint.after(odometry)
        to_go = self._to_go(world.pose)
        reward, self._distance = self._distance - to_go - training.c.actor_critic.step_cost, to_go
        collided = world.collisions > collisions
        reward -= training.c.actor_critic.collision_cost if collided else 0.0
        reached = world.pose.distance(self._target) <= self.params.nav.success_radius_m
        reward += training.c.actor_critic.success_bonus if reached else 0.0
        truncated = self._task_world.steps >= self.params.training.c.budget_steps
        return (
            self._observation(),
            float(reward),
            bool(reached),
            bool(truncated and not reached),
            {"reached": reached, "collided": collided},
        )


def open_control_houses(
    params: Params,
    data_dir: Path,
    houses: list[str],
    tables: dict[str, EmbeddingTable],
    truths: list[GroundTruth] | None = None,
) -> list[ControlHouse]:
    """Scenes, caches and exploration sequences of `houses`, and their truths: those given (for the teacher), else
    loaded when the reward measures geodesic progress (`training.c.actor_critic.reward`)."""
    from ptm.sim.house import load_house

    if truths is None and params.training.c.actor_critic.reward == "geodesic":
        truths = load_truths(params, Path(data_dir), houses)

    out = []
    for index, name in enumerate(houses):
        spec, _ = load_house(Path(data_dir) / "envs", name)
        scene = Scene(
            spec,
            Path(data_dir) / "envs",
            params.world.agent_radius_m,
            params.world.agent_height_m,
            params.camera.renderer,
        )
        tracks = [
            Track.of(load_sequence(Path(data_dir) / "explore", name, number))
            for number in range(params.explore.sequences_per_house)
        ]
        out.append(ControlHouse(scene, tables[name], tracks, truths[index] if truths is not None else None))
    return out


def control_houses(
    params: Params, data_dir: Path, split: str, with_truths: bool = False
) -> tuple[list[str], list[ControlHouse]]:
    """A split's house names and their control-task houses (with their truths, for the teacher)."""
    names = split_houses(data_dir, split)
    truths = load_truths(params, data_dir, names) if with_truths else None
    return names, open_control_houses(params, data_dir, names, embedding_tables(params, data_dir, names), truths)


def make_env(
    params_path: str = "params.yaml",
    data_dir: str = "data",
    split: str = "train",
    with_hint: bool = True,
    seed: int = 0,
    profile: str | None = None,
) -> LocalControlEnv:
    """The registered entry point: the task on a data directory's houses of `split`, from its caches."""
    from ptm.config import load_params

    params = load_params(params_path, profile)
    return LocalControlEnv(params, control_houses(params, Path(data_dir), split)[1], with_hint, seed)


if ENV_ID not in gym.registry:
    gym.register(ENV_ID, entry_point="ptm.learn.control_env:make_env")
