"""The flow bearing against geometry worked out here: panoramas of a round room whose wall carries a texture."""

import math
from pathlib import Path

import numpy as np
import pytest

from ptm.config import ParamsError, load_params
from ptm.data.observations import Observation
from ptm.models.flow_bearing import direction_offsets, flow_bearing
from ptm.models.learned import LearnedTargetFix
from ptm.sim.geometry import Pose, wrap_angle

ROOM_M = 4.0  # the wall's radius about the origin
BINS = 64
HALF_VIEW = math.radians(45.0)  # each direction's embedding: the texture across a 90-degree view
RAYS = 24


def _texture(angle: np.ndarray, bare: bool = False) -> np.ndarray:
    """The wall's texture at an angle about the room's centre (fixed random harmonics); `bare`: one even grey
    over the 120 degrees of wall about 1 rad."""
    rng = np.random.default_rng(7)
    orders = np.arange(1, 25)
    amplitudes, phases = rng.uniform(0.5, 1.0, len(orders)), rng.uniform(0, 2 * math.pi, len(orders))
    texture = (amplitudes * np.cos(orders * angle[..., None] + phases)).sum(-1)
    return np.where(np.cos(angle - 1.0) > 0.5, 0.3, texture) if bare else texture


def _row(x: float, y: float, heading: float, bare: bool = False) -> np.ndarray:
    """The embedding row (BINS, RAYS) seen from (x, y): index 0 at `heading`, then counter-clockwise; each entry
    is the texture where its view's rays meet the wall."""
    angles = heading + 2 * math.pi * np.arange(BINS)[:, None] / BINS + np.linspace(-HALF_VIEW, HALF_VIEW, RAYS)
    ux, uy = np.cos(angles), np.sin(angles)
    along = x * ux + y * uy
    reach = -along + np.sqrt(along**2 - (x * x + y * y) + ROOM_M**2)  # the ray's distance to the wall
    return _texture(np.arctan2(y + reach * uy, x + reach * ux), bare)


def _pair(
    bearing: float, distance: float, turn_error_bins: int = 0, bare: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """An agent at (0.5, -0.3) facing 0.4 rad, and the target's row from `distance` away at `bearing` (agent's
    frame), read at the agent's heading as an R off by `turn_error_bins` would turn it."""
    x, y, heading = 0.5, -0.3, 0.4
    target_x, target_y = x + distance * math.cos(heading + bearing), y + distance * math.sin(heading + bearing)
    return _row(x, y, heading, bare), np.roll(_row(target_x, target_y, heading, bare), -turn_error_bins, axis=0)


def _error_deg(estimate: float, truth: float) -> float:
    return abs(math.degrees(wrap_angle(estimate - truth)))


def _errors(turn_error_bins: int = 0, bare: bool = False) -> np.ndarray:
    """The flow bearing's error (degrees) for targets every 30 degrees round the agent, 0.5, 1 and 1.5 m away."""
    return np.array(
        [
            _error_deg(flow_bearing(*_pair(bearing, distance, turn_error_bins, bare), window=4), bearing)
            for distance in (0.5, 1.0, 1.5)
            for bearing in np.radians(np.arange(0, 360, 30))
        ]
    )


def test_the_flow_bearing_points_at_the_target_all_round():
    errors = _errors()
    # a constant bearing is 90 degrees off on the median of these, 180 at worst; the first-order flow model bends
    # where the target is 1.5 m off in a 4 m room, so the worst case is allowed two and a half bins' more
    assert np.median(errors) < 10.0 and errors.max() < 25.0, errors.round(1)


@pytest.mark.parametrize("turn_error_bins", [-1, 1])
def test_a_turn_r_left_off_by_a_bin_leaves_the_bearing_where_it_was(turn_error_bins):
    errors = _errors(turn_error_bins)
    assert np.median(errors) < 10.0 and (errors < 25.0).mean() >= 0.95, errors.round(1)


def test_directions_that_see_only_bare_wall_do_not_pull_the_bearing():
    errors = _errors(bare=True)  # their matches tie, so their best offset says nothing
    assert np.median(errors) < 10.0 and errors.max() < 40.0, errors.round(1)  # 40: under half a constant's 90


def test_directions_stream_away_from_the_bearing_travelled():
    agent, target = _pair(0.0, 1.0)  # the target straight ahead
    offsets, _ = direction_offsets(agent, target, window=4)
    left, right = BINS // 4, 3 * BINS // 4  # 90 degrees left and right of ahead
    assert offsets[left] > 0 > offsets[right]  # sin(phi - beta): a left view turns further left from the target


def test_rows_of_different_shapes_or_a_window_past_a_quarter_turn_are_refused():
    agent, target = _pair(0.0, 1.0)
    with pytest.raises(ValueError, match="shape"):
        flow_bearing(agent, target[:-1], window=4)
    with pytest.raises(ValueError, match="window"):
        flow_bearing(agent, target, window=BINS // 2)


class _Head:
    def __call__(self, agents, targets):
        import torch

        return torch.tensor([[0.8, 0.6, 2.0]])  # 1 m away, 37 degrees left, in sight


class _Locator:
    head, hparams = _Head(), {"directions": 4}

    def eval(self):
        return self


class _Turn:
    def rotation(self, a, b) -> float:
        return 0.0  # both rows face the agent's heading (the target's pose below)


def test_the_fix_keeps_the_locators_distance_and_takes_the_flow_bearing():
    bearing = math.radians(-120.0)
    agent_row, target_row = _pair(bearing, 1.2)
    agent = Observation(None, Pose(0.5, -0.3, 0.4), agent_row.astype(np.float32))
    target = Observation(None, Pose(0.0, 0.0, 0.4), target_row.astype(np.float32))
    placed = LearnedTargetFix(_Locator(), _Turn(), flow_window=4).locate(agent, target)
    assert math.hypot(placed.x, placed.y) == pytest.approx(1.0)
    assert _error_deg(math.atan2(placed.y, placed.x), bearing) < 10.0
    unflowed = LearnedTargetFix(_Locator(), _Turn()).locate(agent, target)
    assert (unflowed.x, unflowed.y) == pytest.approx((0.8, 0.6))  # without a window: the locator's own placement


def test_a_flow_window_under_half_a_heading_bin_is_refused_naming_its_key():
    params = Path(__file__).parent.parent / "params.yaml"
    with pytest.raises(ParamsError, match="nav.fix.flow_window_deg"):
        load_params(params, "micro", ["nav.fix.flow_window_deg=10"])  # micro: 16 bins of 22.5 degrees
    assert load_params(params, "micro", ["nav.fix.bearing=locator", "nav.fix.flow_window_deg=10"])


def test_the_diagnostic_scores_the_flow_bearing_on_sighted_pairs_of_a_house_against_straight_ahead():
    from ptm.data.ground_truth import GroundTruth
    from ptm.data.lattice import Lattice
    from ptm.diagnose.target_locator import flow_scores
    from ptm.learn.embeddings import EmbeddingTable
    from ptm.learn.locator_pairs import flow_pairs
    from ptm.sim.occupancy import OccupancyGrid, clearance_of

    grid_xy = np.arange(0.5, 2.51, 0.5)
    positions = np.array([(x, y) for x in grid_xy for y in grid_xy])  # inside the round room, all in sight
    free = np.ones((40, 40), bool)
    grid = OccupancyGrid((0.0, 0.0), 0.1, free, clearance_of(free, 0.1), free.copy())
    count = len(positions)
    truth = GroundTruth(
        grid, Lattice(0.5, positions), np.zeros((count, count), np.float32), np.ones((count, count), bool)
    )
    table = EmbeddingTable(truth.lattice, np.stack([_row(x, y, 0.0) for x, y in positions]).astype(np.float16))
    agents, targets, where = flow_pairs(table, truth, 300, np.random.default_rng(0))
    assert agents.shape == targets.shape == (300, BINS, RAYS) and where.shape == (300, 2)
    scores = flow_scores(agents, targets, where, window=4)
    assert sum(band["pairs"] for band in scores.values()) == 300
    for band in scores.values():  # a constant bearing straight ahead: 90 degrees off on the median, all round
        assert band["constant_median_bearing_error_deg"] > 60.0, band
    # the first-order flow model bends as the target's distance nears the wall's (2 to 3.5 m here)
    assert scores["0-1"]["median_bearing_error_deg"] < 10.0 and scores["1.5-2"]["median_bearing_error_deg"] < 20.0, (
        scores
    )
