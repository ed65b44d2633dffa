import heapq
import math

import numpy as np
import pytest

from ptm.sim.geodesic import CostField, distance_field, inflated_costs, nearest_navigable
from ptm.sim.occupancy import OccupancyGrid, clearance_of


def _grid(navigable: np.ndarray, resolution: float = 0.1) -> OccupancyGrid:
    return OccupancyGrid((0.0, 0.0), resolution, navigable.copy(), clearance_of(navigable, resolution), navigable)


def _brute_force(navigable: np.ndarray, goal: tuple[int, int]) -> np.ndarray:
    """Plain Dijkstra over the 8-connected cell graph, unit cost per metre of centre-to-centre travel."""
    rows, cols = navigable.shape
    best = np.full(navigable.shape, np.inf)
    best[goal] = 0.0
    queue = [(0.0, goal)]
    while queue:
        cost, (r, c) = heapq.heappop(queue)
        if cost > best[r, c]:
            continue
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                nr, nc = r + dr, c + dc
                if (dr or dc) and 0 <= nr < rows and 0 <= nc < cols and navigable[nr, nc]:
                    step = cost + math.hypot(dr, dc)
                    if step < best[nr, nc]:
                        best[nr, nc] = step
                        heapq.heappush(queue, (step, (nr, nc)))
    return best


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_distance_field_matches_brute_force(seed):
    rng = np.random.default_rng(seed)
    navigable = rng.random((14, 17)) > 0.3
    goal = tuple(np.argwhere(navigable)[0])
    grid = _grid(navigable)
    expected = _brute_force(navigable, goal) * grid.resolution
    got = distance_field(grid, goal)
    finite = np.isfinite(expected)
    assert np.array_equal(finite, np.isfinite(got))
    assert got[finite] == pytest.approx(expected[finite], abs=1e-9)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_cost_field_searched_only_as_far_as_asked_gives_the_full_search_costs_and_paths(seed):
    """Cells asked in a random order (near, far, walled off): the same costs and paths as one full Dijkstra."""
    from skimage.graph import MCP_Geometric

    rng = np.random.default_rng(seed)
    navigable = rng.random((30, 40)) > 0.35
    costs = np.where(navigable, 1.0 + rng.random(navigable.shape), np.inf)
    goal = tuple(int(v) for v in np.argwhere(navigable)[len(np.argwhere(navigable)) // 2])
    full = MCP_Geometric(costs, fully_connected=True)
    expected, _ = full.find_costs([goal])
    field = CostField(_grid(navigable), costs, goal)
    cells, walled_off = np.argwhere(navigable), 0
    for row, col in cells[rng.permutation(len(cells))]:
        assert field.cost_from(row, col) == expected[row, col]
        walled_off += not np.isfinite(expected[row, col])
        if np.isfinite(expected[row, col]):
            assert np.array_equal(field.path_from(row, col), np.asarray(full.traceback((row, col)))[::-1])
        else:
            with pytest.raises(ValueError, match="cannot reach"):
                field.path_from(row, col)
    assert 0 < walled_off < len(cells)


def test_path_is_contiguous_navigable_and_ends_at_goal():
    navigable = np.ones((20, 20), dtype=bool)
    navigable[5:15, 10] = False
    grid = _grid(navigable)
    field = CostField(grid, np.where(navigable, 1.0, np.inf), (10, 18))
    path = field.path_from(10, 2)
    assert tuple(path[0]) == (10, 2) and tuple(path[-1]) == (10, 18)
    assert np.abs(np.diff(path, axis=0)).max() == 1
    assert navigable[path[:, 0], path[:, 1]].all()
    length = np.hypot(*np.diff(path, axis=0).T).sum()
    assert length == pytest.approx(field.cost_from(10, 2))
    with pytest.raises(ValueError, match="cannot reach"):
        blocked = navigable.copy()
        blocked[:, 10] = False
        CostField(grid, np.where(blocked, 1.0, np.inf), (10, 18)).path_from(10, 2)


def test_inflation_pushes_paths_off_walls(micro):
    navigable = np.zeros((40, 60), dtype=bool)
    navigable[5:35, 5:55] = True
    grid = _grid(navigable, 0.05)
    params = micro.world.model_copy(update={"agent_radius_m": 0.0, "inflation_radius_m": 0.5, "inflation_weight": 5})
    costs = inflated_costs(grid, params)
    assert costs[20, 30] == pytest.approx(1.0) and costs[5, 30] > 4.0
    inflated = CostField(grid, costs, (6, 53)).path_from(6, 6)
    plain = CostField(grid, np.where(navigable, 1.0, np.inf), (6, 53)).path_from(6, 6)
    assert inflated[:, 0].mean() > plain[:, 0].mean() + 3


def test_the_shipped_inflation_costs_five_at_the_agents_radius_and_one_past_its_reach(micro):
    """params.yaml: agent radius 0.2 m, inflation 0.3 m of weight 4: cost 1 + 4 (1 - (clearance - 0.2) / 0.3)."""
    assert (micro.world.agent_radius_m, micro.world.inflation_radius_m, micro.world.inflation_weight) == (0.2, 0.3, 4.0)
    clearance = np.array([[0.2, 0.35, 0.45, 0.5, 0.9]], np.float32)
    navigable = np.ones((1, 5), bool)
    grid = OccupancyGrid((0.0, 0.0), 0.05, navigable, clearance, navigable)
    assert inflated_costs(grid, micro.world)[0] == pytest.approx(
        [5.0, 3.0, 1 + 4 * (1 - 0.25 / 0.3), 1.0, 1.0], abs=1e-6
    )


def _l_corridor() -> OccupancyGrid:
    """A one-cell-wide L of 0.1 m cells: row 1 from column 0 to 28 (y = 0.15), then column 28 up to row 28."""
    navigable = np.zeros((30, 30), dtype=bool)
    navigable[1, :29] = True
    navigable[1:29, 28] = True
    return _grid(navigable)


def test_ground_truth_of_an_l_corridor_goes_round_its_corner():
    from ptm.data.ground_truth import GroundTruth
    from ptm.data.lattice import Lattice

    start, corner, end = (0.15, 0.15), (2.85, 0.15), (2.85, 2.85)  # cells (1, 1), (1, 28), (28, 28)
    truth = GroundTruth.build(_l_corridor(), Lattice(0.1, np.array([start, corner, end])))
    # 27 cells along the row, 27 up the column; the 8-connected path cuts the corner cell by one diagonal
    round_the_corner = 26 * 0.1 + math.sqrt(2) * 0.1 + 26 * 0.1
    assert truth.table[0, 1] == pytest.approx(2.7, abs=1e-5)
    assert truth.table[0, 2] == pytest.approx(round_the_corner, abs=1e-5)
    assert truth.visible[0, 1] and truth.visible[1, 2] and not truth.visible[0, 2]
    g, e = truth.travel_distances(np.array([start]), np.array([end]))
    assert (g[0], e[0]) == pytest.approx((round_the_corner, math.hypot(2.7, 2.7)), abs=1e-5)
    g, e = truth.travel_distances(np.array([start]), np.array([corner]))
    assert (g[0], e[0]) == pytest.approx((2.7, 2.7), abs=1e-5)
    assert list(truth.line_of_sight(np.array([start, start]), np.array([corner, end]))) == [True, False]


def test_in_sight_a_controller_covers_the_straight_line_not_the_grids_path():
    from ptm.data.ground_truth import GroundTruth
    from ptm.data.lattice import Lattice

    a, b = (0.15, 0.15), (0.45, 1.15)  # 3 cells across and 10 up: 3 diagonal and 7 straight cell steps
    truth = GroundTruth.build(_grid(np.ones((20, 20), dtype=bool)), Lattice(0.1, np.array([a, b])))
    assert truth.table[0, 1] == pytest.approx(0.3 * math.sqrt(2) + 0.7, abs=1e-5) and truth.visible[0, 1]
    g, e = truth.travel_distances(np.array([a]), np.array([b]))
    assert (g[0], e[0]) == pytest.approx((math.hypot(0.3, 1.0), math.hypot(0.3, 1.0)), abs=1e-6)


def test_lattice_points_sit_half_a_spacing_in_from_the_origin_on_navigable_floor():
    from ptm.data.lattice import build_lattice

    navigable = np.ones((20, 40), dtype=bool)  # 2 m x 1 m of 0.05 m cells
    navigable[:, 20:30] = False  # x in 1.0 .. 1.5 m blocked
    lattice = build_lattice(OccupancyGrid((0.0, 0.0), 0.05, navigable, clearance_of(navigable, 0.05), navigable), 0.5)
    expected = sorted((x, y) for x in (0.25, 0.75, 1.75) for y in (0.25, 0.75))
    assert sorted(map(tuple, lattice.positions.round(9).tolist())) == expected


def test_nearest_navigable_snaps_onto_free_cells():
    navigable = np.zeros((10, 10), dtype=bool)
    navigable[7, 7] = True
    assert nearest_navigable(_grid(navigable), 0.05, 0.05) == (7, 7)


def test_truth_tables_are_kept_reused_and_refused_when_stale(micro, micro_world, tmp_path):
    """`ptm truth` writes what GroundTruth.build gives, keeps current files, and a stale file is a clear error."""
    import shutil

    from ptm.data.ground_truth import GroundTruth, truth_path
    from ptm.data.lattice import build_lattice
    from ptm.data.truth import house_truth, load_truth
    from ptm.io import ArtifactError
    from ptm.sim.house import load_house

    house = micro_world["houses"][-1]
    shutil.copytree(micro_world["envs"], tmp_path / "envs")
    spec, grid = load_house(tmp_path / "envs", house)
    lattice = build_lattice(grid, micro.render.lattice_spacing_m)
    with pytest.raises(ArtifactError, match=f"{house}.npz: missing; run `ptm truth`"):
        load_truth(micro, tmp_path, house, spec, grid, lattice)
    assert house_truth(micro, tmp_path, house) == (house, len(lattice), True)
    first = truth_path(tmp_path, house).read_bytes()
    assert house_truth(micro, tmp_path, house)[2] is False  # current: kept, not rebuilt
    loaded, built = load_truth(micro, tmp_path, house, spec, grid, lattice), GroundTruth.build(grid, lattice)
    assert np.array_equal(loaded.table, built.table) and np.array_equal(loaded.visible, built.visible)
    truth_path(tmp_path, house).unlink()
    house_truth(micro, tmp_path, house)
    assert truth_path(tmp_path, house).read_bytes() == first  # the same bytes again
    with pytest.raises(ArtifactError, match="built from .* expected .*; run `ptm truth` again"):
        load_truth(micro, tmp_path, house, {**spec, "occupancy_sha256": "0" * 64}, grid, lattice)


def test_the_expert_steers_as_a_fresh_one_after_turning_in_place_and_after_a_new_goal(micro):
    """Its kept steer point is read again only for the same field, goal and cell."""
    from ptm.data.expert import Expert
    from ptm.sim.geometry import Pose

    navigable = np.ones((40, 60), dtype=bool)
    navigable[5:35, 30] = False
    grid = _grid(navigable, 0.05)
    costs = np.where(navigable, 1.0, np.inf)

    def fresh(goal, pose):
        expert = Expert(grid, costs, micro.explore, micro.motion)
        expert.set_goal(*goal)
        return expert.steer_point(pose)

    expert = Expert(grid, costs, micro.explore, micro.motion)
    here, turned = Pose(0.5, 1.0, 0.0), Pose(0.5, 1.0, 2.0)
    for goal in [(2.5, 1.0), (2.5, 0.1), (0.5, 1.9)]:
        expert.set_goal(*goal)
        assert expert.steer_point(here) == fresh(goal, here)
        assert expert.steer_point(turned) == fresh(goal, turned)
    assert len({fresh(goal, here) for goal in [(2.5, 1.0), (2.5, 0.1), (0.5, 1.9)]}) == 3
