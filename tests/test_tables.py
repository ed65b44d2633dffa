"""Tables' summaries on small cases worked out by hand."""

import pandas as pd
import pytest

from ptm.experiments.navigation import relative_path_table, success_table


def _episode(method, episode, success, path, *, length=100, house="h0", sequence=0, spl=0.0, shortest=1.0):
    return {
        "method": method,
        "length": length,
        "house": house,
        "sequence": sequence,
        "episode": episode,
        "success": success,
        "spl": spl,
        "soft_spl": spl,
        "path_length_m": path,
        "shortest_m": shortest,
        "steps": 10,
        "replans": 0,
        "vertices": 5,
        "coverage_pct": 50.0,
        "theta_shortcut": 0.9,
        "theta_sparsify": 0.9,
    }


def test_success_is_the_share_of_episodes_per_method_and_length():
    rows = pd.DataFrame(
        [
            _episode("a", 0, True, 4.0, spl=0.8),
            _episode("a", 1, False, 9.0),
            _episode("a", 2, True, 5.0, spl=0.5),
            _episode("a", 3, False, 7.0),
            _episode("b", 0, True, 3.0, spl=1.0),
            _episode("a", 0, True, 4.0, length=200, spl=0.4),
        ]
    )
    table, units = success_table(rows)
    at = table.set_index(["method", "length"])
    assert at.loc[("a", 100), "success_pct"] == 50.0  # 2 of 4 episodes
    assert at.loc[("a", 100), "spl"] == pytest.approx(0.325)  # (0.8 + 0 + 0.5 + 0) / 4: failures count as 0
    assert at.loc[("a", 100), "path_length_m"] == pytest.approx(6.25)
    assert at.loc[("a", 100), "episodes"] == 4
    assert at.loc[("b", 100), "success_pct"] == 100.0 and at.loc[("a", 200), "success_pct"] == 100.0
    assert sorted(units.loc[units["method"] == "a", "value"].tolist()) == [0.0, 0.0, 100.0, 100.0, 100.0]


def test_relative_path_is_a_mean_of_per_episode_ratios_over_episodes_every_method_completed():
    rows = pd.DataFrame(
        [
            _episode("ref", 0, True, 2.0),
            _episode("ours", 0, True, 1.0),  # ratio 50 %
            _episode("ref", 1, True, 10.0),
            _episode("ours", 1, True, 15.0),  # ratio 150 %
            _episode("ref", 2, True, 4.0),
            _episode("ours", 2, False, 1.0),  # ours failed: left out
            _episode("ref", 3, False, 1.0),
            _episode("ours", 3, True, 8.0),  # the reference failed: left out
        ]
    )
    table, units = relative_path_table(rows, "ref")
    ours = table.set_index("method").loc["ours"]
    assert ours["relative_path_pct"] == pytest.approx(100.0)  # mean(50, 150); the ratio of means would be 16/12 = 133
    assert ours["episodes_all_succeeded"] == 2
    assert ours["mean_path_m"] == pytest.approx(8.0)
    assert table.set_index("method").loc["ref", "relative_path_pct"] == pytest.approx(100.0)
    assert sorted(units.loc[units["method"] == "ours", "value"].tolist()) == pytest.approx([50.0, 150.0])


def test_table3_reads_each_method_on_its_own_successes_against_the_shortest_path():
    rows = pd.DataFrame(
        [
            _episode("ref", 0, True, 3.0, shortest=2.0, spl=2 / 3),  # 150 % of the shortest path
            _episode("ref", 1, False, 9.0, shortest=3.0),
            _episode("ours", 0, True, 2.0, shortest=2.0, spl=1.0),  # 100 %
            _episode("ours", 1, True, 6.0, shortest=3.0, spl=0.5),  # 200 %
            _episode("ours", 0, False, 1.0, length=200, shortest=2.0),  # no success at 200 steps
            _episode("ref", 0, False, 1.0, length=200, shortest=2.0),
        ]
    )
    table, _ = relative_path_table(rows, "ref")
    at = table.set_index(["method", "length"])
    assert at.loc[("ours", 100), "episodes_all_succeeded"] == 1  # episode 0 alone: ref failed episode 1
    assert at.loc[("ours", 100), "own_successes"] == 2 and at.loc[("ref", 100), "own_successes"] == 1
    assert at.loc[("ours", 100), "path_over_shortest_pct"] == pytest.approx(150.0)  # mean(100, 200)
    assert at.loc[("ref", 100), "path_over_shortest_pct"] == pytest.approx(150.0)  # 3 / 2, its one success
    assert at.loc[("ours", 100), "spl"] == pytest.approx(0.75) and at.loc[("ref", 100), "spl"] == pytest.approx(1 / 3)
    assert at.loc[("ours", 100), "success_pct"] == 100.0 and at.loc[("ref", 100), "success_pct"] == 50.0
    assert at.loc[("ours", 200), "own_successes"] == 0 and pd.isna(at.loc[("ours", 200), "path_over_shortest_pct"])


def test_table2_counts_close_pairs_by_one_vertex_an_edge_and_two_hops():
    from ptm.data.observations import Observation, Step
    from ptm.experiments.connectivity import pair_connectivity
    from ptm.memory.graph import TopoMap
    from ptm.sim.geometry import Pose

    xs = [0.0, 1.0, 2.0, 0.1, 1.1, 5.0, 2.1, 5.1, 9.0, 9.05]
    steps = [Step(Observation(None, Pose(x, 0.0, 0.0)), Pose(0.0, 0.0, 0.0)) for x in xs]
    topo = TopoMap("test")
    for vertex in (0, 1, 2, 5):
        topo.add_vertex(vertex, steps[vertex].observation)
    for u, v in ((0, 1), (1, 2), (2, 5)):
        topo.add_edge(u, v, Pose(1.0, 0.0, 0.0), 1.0, "temporal")
    topo.represents = {0: 0, 1: 1, 2: 2, 3: 0, 4: 2, 5: 5, 6: 0, 7: 0, 8: 5, 9: 5}
    # pairs within 0.3 m and more than 1 step apart: (0, 3) one vertex; (1, 4) an edge (1-2); (2, 6) two hops
    # (2-1-0); (5, 7) three hops (5-2-1-0). (8, 9) are temporal neighbours and do not count.
    close, none = pair_connectivity(topo, steps, 1, [0.3, 0.05])
    assert close == {"r_m": 0.3, "pairs": 4, "same_vertex": 1, "connected": 2, "two_hop": 3}
    assert none == {"r_m": 0.05, "pairs": 0, "same_vertex": 0, "connected": 0, "two_hop": 0}


def test_table4_counts_a_query_correct_within_the_radius_over_explored_space():
    from ptm.experiments.localization import accuracy_table

    def query(number, error, space="explored", method="ptm"):
        return {
            "method": method,
            "length": 100,
            "house": "h0",
            "sequence": 0,
            "query": number,
            "space": space,
            "error_m": error,
            "vertices": 7,
            "coverage_pct": 80.0,
        }

    frame = pd.DataFrame(
        [
            query(0, 0.2),
            query(1, 1.5),
            query(2, 1.51),
            query(3, 4.0),
            query(0, 0.1, "house"),
            query(1, 9.0, "house"),
            query(2, 8.0, "house"),
            query(3, 7.0, "house"),
        ]
    )
    table, units = accuracy_table(frame, 1.5)
    row = table.iloc[0]
    assert row["accuracy_pct"] == 50.0  # 0.2 and 1.5 (inclusive) of the four explored-space queries
    assert row["accuracy_house_pct"] == 25.0  # the whole-house queries are reported apart
    assert row["median_error_m"] == pytest.approx(1.505)
    assert row["queries"] == 4 and row["radius_m"] == 1.5
    assert sorted(units["value"].tolist()) == [0.0, 0.0, 100.0, 100.0]


class _Forward:
    def reset(self):
        pass

    def act(self, current, target, hint):
        return 0  # Action.FORWARD


def test_table5_counts_arrival_within_the_radius_inside_the_step_budget(micro_world):
    from ptm.config import load_params
    from ptm.experiments.calibrate import rollout
    from ptm.experiments.context import HouseContext
    from ptm.sim.geometry import Pose
    from tests.conftest import REPO

    # noise-free motion: every forward step is exactly 0.25 m, so a target 0.99 m straight ahead is 0.49 m away
    # after 2 steps and 0.24 m after 3
    params = load_params(
        REPO / "params.yaml",
        "micro",
        ["components=oracle", "motion.actuation_sigma_xy_m=0.0", "motion.actuation_sigma_theta_deg=0.0"],
    )
    context = HouseContext.open(params, micro_world["root"], micro_world["houses"][0], with_pixels=False)
    try:
        scene = context.scene
        start = next(
            Pose(x, y, 0.0)
            for x, y in context.truth.lattice.positions
            if not any(scene.collides(x + 0.05 * k, y) for k in range(30))
        )
        target = Pose(start.x + 0.99, start.y, 0.0)
        assert rollout(context, _Forward(), start, target, None, 30, 0.5, seed=0) == (True, 2)
        assert rollout(context, _Forward(), start, target, None, 30, 0.48, seed=0) == (True, 3)
        assert rollout(context, _Forward(), start, target, None, 1, 0.5, seed=0) == (False, 1)  # out of budget
        behind = Pose(start.x - 1.0, start.y, 0.0)
        assert rollout(context, _Forward(), start, behind, None, 30, 0.5, seed=0)[0] is False  # driving away
    finally:
        context.close()
