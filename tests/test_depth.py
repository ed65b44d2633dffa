"""The encoder's depth labels: free distances ray-cast on the occupancy grid, per view bearing."""

import math

import numpy as np

from ptm.data.ground_truth import GroundTruth
from ptm.data.lattice import Lattice
from ptm.learn.samples import view_depths
from ptm.sim.occupancy import OccupancyGrid, clearance_of


def _room(free: np.ndarray, resolution: float = 0.1) -> OccupancyGrid:
    return OccupancyGrid((0.0, 0.0), resolution, free.copy(), clearance_of(free, resolution), free.copy())


def _walled() -> np.ndarray:
    """10 x 10 cells of 0.1 m, a wall filling column 7 (x in 0.7..0.8 m) and row 9 (y in 0.9..1.0 m)."""
    free = np.ones((10, 10), bool)
    free[:, 7] = False
    free[9, :] = False
    return free


def test_free_distance_stops_within_half_a_cell_of_the_first_wall():
    grid = _room(_walled())
    # from (0.25, 0.55): east the wall starts 0.45 m away, north 0.35 m, west the grid ends 0.25 m away
    found = grid.free_distance(np.array([0.25]), np.array([0.55]), np.array([[0.0, math.pi / 2, math.pi]]), 5.0)[0]
    for distance, wall in zip(found, (0.45, 0.35, 0.25)):
        assert wall - 0.05 - 1e-9 <= distance <= wall


def test_free_distance_is_capped_and_diagonals_measure_along_the_ray():
    grid = _room(_walled())
    capped = grid.free_distance(np.array([0.25]), np.array([0.55]), np.array([[0.0]]), 0.2)[0, 0]
    assert capped == 0.2
    # north-east from (0.25, 0.25): x reaches the wall at 0.7 after 0.45 / cos(45 deg) = 0.636 m, before y reaches 0.9
    diagonal = grid.free_distance(np.array([0.25]), np.array([0.25]), np.array([[math.pi / 4]]), 5.0)[0, 0]
    assert 0.636 - 0.05 <= diagonal <= 0.637


def test_view_depths_run_from_the_views_left_edge_to_its_right():
    grid = _room(_walled())
    lattice = Lattice(0.1, np.array([[0.55, 0.15], [0.65, 0.15]]))
    truth = GroundTruth(grid, lattice, np.zeros((2, 2), np.float32), np.ones((2, 2), bool))
    # node 0 facing north (bin 4 of 16), bearings 30 degrees either side: the left one (120 deg) crosses the room
    # to the top wall (y 0.9) after 0.75 / sin(60) = 0.866 m, the right one (60 deg) meets the column (x 0.7) after
    # 0.15 / cos(60) = 0.30 m
    left, right = np.exp(view_depths([truth], np.array([[[0, 0, 4]]]), 16, 120.0, 2, 3.0)[0])
    assert abs(left - 0.866) <= 0.05 and abs(right - 0.30) <= 0.05
    # facing west (bin 8): left (210 deg) meets the floor's edge (y 0) after 0.15 / sin(30) = 0.30 m, right (150 deg)
    # the west edge (x 0) after 0.55 / cos(30) = 0.635 m
    left, right = np.exp(view_depths([truth], np.array([[[0, 0, 8]]]), 16, 120.0, 2, 3.0)[0])
    assert abs(left - 0.30) <= 0.05 and abs(right - 0.635) <= 0.05
    # node 1 is 0.1 m nearer the column: its north view's right bearing is 0.05 / cos(60) = 0.10 m from it,
    # and views of several houses' requests keep their own rows (log metres, floored at 0.1 m)
    rows = view_depths([truth, truth], np.array([[[0, 1, 4], [1, 0, 4]]]), 16, 120.0, 2, 3.0)
    assert rows.shape == (1, 4)
    assert abs(np.exp(rows[0, 1]) - 0.10) <= 0.05 + 1e-6 and abs(np.exp(rows[0, 3]) - 0.30) <= 0.05


def _brute_free(free: np.ndarray, resolution: float, x: float, y: float, heading: float, cap: float) -> float:
    """Walk 1 cm at a time until a cell that is not free floor (or the grid's edge), capped."""
    distance = 0.0
    while distance < cap:
        ahead = distance + 0.01
        col, row = (
            int((x + ahead * math.cos(heading)) // resolution),
            int((y + ahead * math.sin(heading)) // resolution),
        )
        if not (0 <= row < free.shape[0] and 0 <= col < free.shape[1]) or not free[row, col]:
            return distance
        distance = ahead
    return cap


def test_the_free_space_probe_pairs_each_front_view_with_the_distance_ahead_of_it():
    from ptm.diagnose.free_space import RADII_M, front_embeddings
    from ptm.learn.embeddings import EmbeddingTable

    free = np.ones((30, 30), bool)
    free[:, 20] = False
    free[22, :] = False
    grid = _room(free)
    positions = np.array([[x, y] for x in np.arange(0.25, 1.9, 0.2) for y in np.arange(0.25, 2.1, 0.2)])
    lattice = Lattice(0.2, positions)
    truth = GroundTruth(
        grid, lattice, np.zeros((len(positions),) * 2, np.float32), np.ones((len(positions),) * 2, bool)
    )
    bins, cap = 16, max(RADII_M) + 0.5
    rng = np.random.default_rng(0)
    embeddings = rng.normal(size=(len(positions), bins, 4))
    for node, (x, y) in enumerate(positions):  # the first feature of each view holds the distance ahead of it
        for b in range(bins):
            embeddings[node, b, 0] = _brute_free(free, 0.1, x, y, 2 * math.pi * b / bins, cap)
    table = EmbeddingTable(lattice, embeddings.astype(np.float16))
    views, ahead = front_embeddings(table, truth, np.random.default_rng(1), max_nodes=50, headings=3)
    assert views.shape == (150, 4) and ahead.shape == (150,)
    assert np.abs(views[:, 0] - ahead).max() <= 0.05 + 0.01  # half a cell of march, float16 rounding
    assert ahead.min() < 0.5 < 2.0 < ahead.max()  # views facing a wall near and far


def test_a_view_depth_table_holds_every_node_and_heading_across_chunks(monkeypatch):
    import ptm.learn.samples as sampling
    from ptm.learn.views import ViewDepths

    grid = _room(_walled())
    lattice = Lattice(0.1, np.array([[0.55, 0.15], [0.65, 0.15], [0.25, 0.55]]))
    truth = GroundTruth(grid, lattice, np.zeros((3, 3), np.float32), np.ones((3, 3), bool))
    monkeypatch.setattr(sampling, "DEPTH_TABLE_CHUNK", 2)  # nodes 0-1, then node 2
    table = sampling.view_depth_table(truth, 16, 120.0, 2, 3.0)
    assert table.shape == (3, 16, 2)
    # the hand-worked values of test_view_depths_run_from_the_views_left_edge_to_its_right
    assert abs(np.exp(table[0, 4, 0]) - 0.866) <= 0.05 and abs(np.exp(table[0, 4, 1]) - 0.30) <= 0.05
    assert abs(np.exp(table[1, 4, 1]) - 0.10) <= 0.05 + 1e-6
    # node 2 (0.25, 0.55) facing south (bin 12), bearings 30 degrees either side: left (300 deg) meets the floor's
    # edge (y 0) after 0.55 / sin(60) = 0.635 m, right (240 deg) the west edge (x 0) after 0.25 / cos(60) = 0.50 m
    assert abs(np.exp(table[2, 12, 0]) - 0.635) <= 0.05 and abs(np.exp(table[2, 12, 1]) - 0.50) <= 0.05
    shifted = table.copy() + 1.0
    labels = ViewDepths([table, shifted]).gather(np.array([[[0, 2, 12], [1, 2, 12]], [[1, 0, 4], [0, 1, 4]]]))
    assert labels.shape == (2, 2, 2)
    assert np.allclose(labels[0, 0].numpy(), table[2, 12]) and np.allclose(labels[0, 1].numpy(), table[2, 12] + 1)
    assert np.allclose(labels[1, 0].numpy(), table[0, 4] + 1) and np.allclose(labels[1, 1].numpy(), table[1, 4])
