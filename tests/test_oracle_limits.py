"""Each oracle's limits at their boundaries, on a hand-made open room (distances worked out by hand)."""

import math

import numpy as np
import pytest

from ptm.config import load_params
from ptm.data.ground_truth import GroundTruth
from ptm.data.lattice import Lattice
from ptm.data.observations import Observation
from ptm.models.components import PoseHint
from ptm.models.oracles import LCurve, LocalKnowledge, LocalOracleController, OracleRotation, views_overlap
from ptm.sim.geometry import Pose
from ptm.sim.motion import Action
from ptm.sim.occupancy import OccupancyGrid, clearance_of
from tests.conftest import REPO


def _open_room(points, hidden=()):
    """A 10 m x 10 m room of 0.1 m cells with a wall at x in 6.0..6.1 m from y = 0 to 5 m; `hidden` pairs of point
    indices are marked out of sight in the truth's visibility table."""
    free = np.ones((100, 100), bool)
    free[:50, 60] = False
    grid = OccupancyGrid((0.0, 0.0), 0.1, free, clearance_of(free, 0.1), free.copy())
    positions = np.array(points, float)
    table = np.hypot(*(positions[:, None, :] - positions[None, :, :]).transpose(2, 0, 1)).astype(np.float32)
    visible = np.ones((len(points), len(points)), bool)
    for a, b in hidden:
        visible[a, b] = visible[b, a] = False
    return GroundTruth(grid, Lattice(0.01, positions), table, visible)


def _at(x, y, theta=0.0):
    return Observation(None, Pose(x, y, theta))


def test_r_oracle_is_exact_within_its_overlap_distance_and_guesses_beyond_it_or_out_of_sight():
    truth = _open_room([(1.0, 1.0), (3.99, 1.0), (4.01, 1.0), (1.0, 2.0)], hidden=[(0, 3)])
    rotation = OracleRotation(truth, overlap_m=3.0, rng=np.random.default_rng(0))
    assert rotation.rotation(_at(1.0, 1.0, 0.2), _at(3.99, 1.0, -0.5)) == pytest.approx(-0.7)  # 2.99 m: exact
    beyond = {round(rotation.rotation(_at(1.0, 1.0, 0.2), _at(4.01, 1.0, -0.5)), 9) for _ in range(10)}
    assert len(beyond) == 10 and round(-0.7, 9) not in beyond  # 3.01 m: a fresh guess each time
    hidden = {round(rotation.rotation(_at(1.0, 1.0, 0.2), _at(1.0, 2.0, -0.5)), 9) for _ in range(10)}
    assert len(hidden) == 10  # 1 m but out of sight


def test_views_overlap_strictly_within_one_field_of_view():
    assert views_overlap(0.0, math.radians(89.9), 90.0)
    assert not views_overlap(0.0, math.radians(90.0), 90.0)
    assert views_overlap(math.radians(170.0), math.radians(-170.0), 30.0)  # 20 degrees apart across the wrap


def test_the_l_curve_falls_with_distance_and_with_the_detour():
    curve = LCurve(max_probability=0.9, reach_m=2.0, width_m=0.5, detour_scale_m=1.0)
    assert curve.at(2.0) == pytest.approx(0.45)  # half of p_max at reach_m
    assert curve.at(3.0) == pytest.approx(0.9 / (1.0 + math.exp(2.0)))
    # a 1 m detour (3 m to travel where the straight line is 2 m): the travelled distance's value times e^-1
    assert float(curve(3.0, 2.0)) == pytest.approx(0.9 / (1.0 + math.exp(2.0)) * math.exp(-1.0))
    assert curve.radius(0.45) == pytest.approx(2.0)


def test_the_local_oracle_c_sees_its_target_only_in_sight_and_close(micro):
    truth = _open_room([(1.0, 1.0), (2.49, 1.0), (2.51, 1.0), (5.5, 1.0), (6.6, 1.0)])
    controller = LocalOracleController(truth, micro.world, micro.explore, micro.motion, LocalKnowledge(2.0, 1.5))
    here = Pose(1.0, 1.0, 0.0)
    assert controller.sees(here, Pose(2.49, 1.0, 0.0))  # 1.49 m in the open
    assert not controller.sees(here, Pose(2.51, 1.0, 0.0))  # 1.51 m
    assert not controller.sees(Pose(5.5, 1.0, 0.0), Pose(6.6, 1.0, 0.0))  # 1.1 m, through the wall at x = 6
    narrow = LocalOracleController(truth, micro.world, micro.explore, micro.motion, LocalKnowledge(2.0, 1.5, 90.0))
    assert narrow.sees(here, Pose(2.0, 1.0, math.radians(80.0)))
    assert not narrow.sees(here, Pose(2.0, 1.0, math.radians(100.0)))  # views 100 degrees apart share nothing
    # a target out of sight is believed where the hint puts it; one in sight where it truly is
    believed, seen = controller.belief(_at(1.0, 1.0), _at(4.0, 1.0), PoseHint(0.0, 2.0))
    assert believed == pytest.approx((3.0, 1.0)) and not seen
    believed, seen = controller.belief(_at(1.0, 1.0), _at(2.0, 1.0), PoseHint(0.0, 2.0))
    assert believed == pytest.approx((2.0, 1.0)) and seen


@pytest.mark.parametrize(
    ("bearing_deg", "tolerance", "expected"),
    [(10.0, 7.5, Action.LEFT), (-10.0, 7.5, Action.RIGHT), (10.0, 15.0, Action.FORWARD), (20.0, 15.0, Action.LEFT)],
)
def test_the_local_oracle_c_goes_forward_only_while_its_target_lies_within_its_steer_tolerance(
    micro, bearing_deg, tolerance, expected
):
    truth = _open_room([(1.0, 1.0)])
    params = load_params(REPO / "params.yaml", "micro", [f"oracle.c_steer_tolerance_deg={tolerance}"])
    controller = LocalOracleController.of(truth, params)
    # a target in sight 0.4 m away (closer than the 0.5 m look-ahead, so the controller steers at it) and
    # `bearing_deg` off the heading: beyond half a turn (7.5 degrees), within one turn (15 degrees)
    angle = math.radians(bearing_deg)
    target = _at(1.0 + 0.4 * math.cos(angle), 1.0 + 0.4 * math.sin(angle))
    assert controller.act(_at(1.0, 1.0), target, None) == expected


def test_the_local_oracle_c_plans_from_the_pose_it_is_given_and_judges_a_blocked_step_by_its_true_one(micro):
    truth = _open_room([(1.0, 1.0)])
    params = load_params(REPO / "params.yaml", "micro", ["oracle.c_steer_tolerance_deg=15"])
    target = _at(1.4, 1.0)  # in sight, 0.4 m straight ahead of the true pose (1, 1) facing +x
    controller = LocalOracleController.of(truth, params)
    assert controller.act(_at(1.0, 1.0), target, None) == Action.FORWARD
    # planned from 0.1 m further up, facing 45 degrees left of +x: the target lies 59 degrees to its right
    assert controller.act(_at(1.0, 1.0), target, None, plan_from=Pose(1.0, 1.1, math.radians(45))) == Action.RIGHT
    controller = LocalOracleController.of(truth, params)
    controller.executed(Pose(1.0, 1.0, 0.0), Action.FORWARD)  # a forward step from (1, 1) that left it there
    # blocked at its true pose, though the pose it plans from is 0.1 m away: it turns instead of pushing on
    assert controller.act(_at(1.0, 1.0), target, None, plan_from=Pose(1.1, 1.0, 0.0)) != Action.FORWARD
    controller = LocalOracleController.of(truth, params)
    controller.executed(Pose(1.1, 1.0, 0.0), Action.FORWARD)  # a forward step from where it plans from: it moved
    assert controller.act(_at(1.0, 1.0), target, None, plan_from=Pose(1.1, 1.0, 0.0)) == Action.FORWARD
