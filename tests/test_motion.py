import math

import numpy as np
import pytest

from ptm.sim.geometry import Pose, wrap_angle
from ptm.sim.house import load_house
from ptm.sim.motion import Action, MotionModel
from ptm.sim.scene import Scene


def _never(x, y):
    return False


# section 3 and params.yaml: forward 0.25 m, turns of 15 degrees, actuation and odometry noise N(0, 0.03 m) on x and
# y and N(0, 3 degrees) on the heading ("variance 0.03 m / 3 degree", read as standard deviations)
FORWARD_M, TURN_RAD, SIGMA_XY_M, SIGMA_THETA_RAD = 0.25, math.radians(15.0), 0.03, math.radians(3.0)


def _gaussian_shape(samples: np.ndarray, sigma: float) -> None:
    """About 68.3 % of zero-mean Gaussian samples lie within one sigma and 95.4 % within two (+-2.5 points at 4000)."""
    within = [float(np.mean(np.abs(samples) <= k * sigma)) for k in (1, 2)]
    assert within == pytest.approx([0.683, 0.954], abs=0.025)


def test_the_shipped_motion_is_the_papers(micro):
    motion = micro.motion
    assert (motion.forward_m, motion.turn_deg) == (FORWARD_M, 15.0)
    assert (motion.actuation_sigma_xy_m, motion.actuation_sigma_theta_deg) == (SIGMA_XY_M, 3.0)
    assert (motion.odometry_sigma_xy_m, motion.odometry_sigma_theta_deg) == (SIGMA_XY_M, 3.0)


def test_actuation_and_odometry_noise_are_gaussian_of_the_papers_deviation(micro):
    model = MotionModel(micro.motion, np.random.default_rng(1))
    start = Pose(0.0, 0.0, 0.0)
    moved, errors = [], []
    for _ in range(4000):
        result = model.step(start, Action.FORWARD, _never)
        true = result.pose.relative_to(start)
        moved.append([true.x, true.y, true.theta])
        errors.append(
            [result.odometry.x - true.x, result.odometry.y - true.y, wrap_angle(result.odometry.theta - true.theta)]
        )
    moved, errors = np.array(moved), np.array(errors)
    sigma = np.array([SIGMA_XY_M, SIGMA_XY_M, SIGMA_THETA_RAD])
    assert moved.mean(axis=0) == pytest.approx([FORWARD_M, 0.0, 0.0], abs=3 * sigma.max() / 60)
    assert moved.std(axis=0) == pytest.approx(sigma, rel=0.06)
    assert errors.std(axis=0) == pytest.approx(sigma, rel=0.06)
    assert np.abs(errors.mean(axis=0)).max() < 0.005
    for column in range(3):
        _gaussian_shape(moved[:, column] - [FORWARD_M, 0.0, 0.0][column], sigma[column])
        _gaussian_shape(errors[:, column], sigma[column])


@pytest.mark.parametrize("action, sign", [(Action.LEFT, 1.0), (Action.RIGHT, -1.0)])
def test_turns_rotate_by_fifteen_degrees_either_way_with_three_degrees_of_noise(micro, action, sign):
    model = MotionModel(micro.motion, np.random.default_rng(2))
    poses = [model.step(Pose(0, 0, 0), action, _never).pose for _ in range(4000)]
    turns = np.array([pose.theta for pose in poses])
    assert turns.mean() == pytest.approx(sign * TURN_RAD, abs=math.radians(0.3))
    assert turns.std() == pytest.approx(SIGMA_THETA_RAD, rel=0.06)
    shifts = np.array([[pose.x, pose.y] for pose in poses])
    assert shifts.std(axis=0) == pytest.approx([SIGMA_XY_M, SIGMA_XY_M], rel=0.06)  # a turn moves by its noise only
    assert np.abs(shifts.mean(axis=0)).max() < 0.003


def test_noise_free_motion_is_exact(micro):
    quiet = micro.motion.model_copy(
        update={
            "actuation_sigma_xy_m": 0.0,
            "actuation_sigma_theta_deg": 0.0,
            "odometry_sigma_xy_m": 0.0,
            "odometry_sigma_theta_deg": 0.0,
        }
    )
    model = MotionModel(quiet, np.random.default_rng(0))
    result = model.step(Pose(1, 1, math.pi / 2), Action.FORWARD, _never)
    assert (result.pose.x, result.pose.y) == pytest.approx((1.0, 1.25))
    assert (result.odometry.x, result.odometry.y, result.odometry.theta) == pytest.approx((0.25, 0.0, 0.0))
    for action, turn in ((Action.LEFT, TURN_RAD), (Action.RIGHT, -TURN_RAD)):
        turned = model.step(Pose(1, 1, 0.0), action, _never)
        assert (turned.pose.x, turned.pose.y, turned.pose.theta) == pytest.approx((1.0, 1.0, turn))


def _west_wall(micro, spec: dict, scene: Scene) -> tuple[float, float, float]:
    """The first room's west edge x0, its west wall's centre line and a y where that wall stands, away from
    doors, with the agent free 1 m into the room."""
    x0, y0, x1, y1 = spec["rooms"][0]["rect"]
    wall_x = x0 + micro.world.wall_thickness_m / 2
    y = next(
        y
        for y in np.linspace(y0 + 0.5, y1 - 0.5, 25)
        if scene.collides(wall_x + 0.05, y) and not scene.collides(x0 + 1.0, y)
    )
    return x0, wall_x, y


def test_collisions_stop_the_agent_at_a_wall(micro, micro_world):
    spec, grid = load_house(micro_world["envs"], micro_world["houses"][0])
    with Scene(spec, micro_world["envs"], micro.world.agent_radius_m, micro.world.agent_height_m) as scene:
        x0, wall_x, y = _west_wall(micro, spec, scene)
        assert scene.collides(wall_x, y)
        pose = Pose(x0 + 1.0, y, math.pi)
        model = MotionModel(micro.motion, np.random.default_rng(3))
        collided = False
        for _ in range(12):
            result = model.step(pose, Action.FORWARD, scene.collides)
            collided |= result.collided
            pose = Pose(result.pose.x, result.pose.y, math.pi)
            assert not scene.collides(pose.x, pose.y)
            assert pose.x - micro.world.agent_radius_m >= wall_x - 1e-6
        assert collided
        assert pose.x - micro.world.agent_radius_m < wall_x + micro.motion.collision_substep_m + 0.1


@pytest.mark.parametrize("contact", ["slide", "stop"])
def test_a_wall_met_at_an_angle_is_slid_along_or_stops_the_agent(micro, micro_world, contact):
    spec, grid = load_house(micro_world["envs"], micro_world["houses"][0])
    quiet = micro.motion.model_copy(
        update={
            "actuation_sigma_xy_m": 0.0,
            "actuation_sigma_theta_deg": 0.0,
            "odometry_sigma_xy_m": 0.0,
            "contact": contact,
        }
    )
    with Scene(spec, micro_world["envs"], micro.world.agent_radius_m, micro.world.agent_height_m) as scene:
        x0, y0, x1, y1 = spec["rooms"][0]["rect"]
        wall_x = x0 + micro.world.wall_thickness_m / 2
        # Along the west wall, a stretch of 1 m free of doors and furniture for a cylinder touching the wall.
        touching = wall_x + micro.world.agent_radius_m + 0.01
        y = next(
            y
            for y in np.linspace(y0 + 0.4, y1 - 1.4, 25)
            if all(not scene.collides(touching, y + d) for d in np.linspace(0.0, 1.0, 21))
        )
        pose = Pose(touching, y, math.radians(150.0))
        model = MotionModel(quiet, np.random.default_rng(4))
        results = []
        for _ in range(4):
            results.append(model.step(pose, Action.FORWARD, scene.collides))
            pose = results[-1].pose
        assert all(result.collided for result in results)
        assert not scene.collides(pose.x, pose.y)
        assert pose.x - micro.world.agent_radius_m >= wall_x - 1e-6
        if contact == "slide":
            assert pose.y - y == pytest.approx(4 * micro.motion.forward_m * math.sin(math.radians(150.0)), abs=0.06)
            assert abs(results[-1].odometry.y) > 0.05
        else:
            assert abs(pose.y - y) < 0.02


def test_clearance_measures_the_gap_to_a_wall_only_within_its_reach(micro, micro_world):
    spec, grid = load_house(micro_world["envs"], micro_world["houses"][0])
    with Scene(spec, micro_world["envs"], micro.world.agent_radius_m, micro.world.agent_height_m) as scene:
        x0, wall_x, y = _west_wall(micro, spec, scene)
        x = next(x for x in np.linspace(x0 + 0.3, x0 + 1.0, 15) if not scene.collides(x, y))  # nearest free spot
        gap = x - micro.world.agent_radius_m - wall_x  # what lies between the cylinder and the wall's face
        assert scene.clearance(x, y, gap + 0.1) == pytest.approx(gap, abs=0.005)
        assert scene.clearance(x, y, gap - 0.03) == gap - 0.03  # the wall lies beyond the reach: nothing nearer
        assert scene.clearance(wall_x, y, 0.0) <= 0.0 and scene.collides(wall_x, y)


def test_moves_that_skip_the_sub_step_checks_where_clear_end_where_checked_moves_end(micro, micro_world):
    spec, grid = load_house(micro_world["envs"], micro_world["houses"][0])
    cells = np.argwhere(grid.navigable)
    picks = np.random.default_rng(7).choice(len(cells), size=300, replace=False)
    with Scene(spec, micro_world["envs"], micro.world.agent_radius_m, micro.world.agent_height_m) as scene:
        checked, skipping = (MotionModel(micro.motion, np.random.default_rng(8)) for _ in range(2))
        collisions = 0
        for row, col in cells[picks]:
            x, y = grid.centre_of(row, col)
            pose = Pose(
                float(x), float(y), float(np.random.default_rng(int(row * 1000 + col)).uniform(-math.pi, math.pi))
            )
            for _ in range(6):
                slow = checked.step(pose, Action.FORWARD, scene.collides)
                fast = skipping.step(pose, Action.FORWARD, scene.collides, scene.clearance)
                assert (fast.pose, fast.odometry, fast.collided) == (slow.pose, slow.odometry, slow.collided)
                collisions += slow.collided
                pose = slow.pose
        assert collisions > 20  # many of the moves met a wall or furniture
