"""Map building rules on hand-made observations with a scripted L (a real Reachability, not a mock)."""

import math

import networkx as nx
import numpy as np
import pytest

from ptm.data.observations import Observation, Step
from ptm.errors import InputError
from ptm.experiments.measures import covered_mask
from ptm.io import ArtifactError
from ptm.memory.graph import TopoMap, inverse, metric_of
from ptm.memory.map_io import load_map, save_map
from ptm.memory.ptm_builder import PTMBuilder, raised_shortcut_threshold
from ptm.memory.sptm_builder import SPTMBuilder, smoothed, top_pairs
from ptm.sim.geometry import Pose, wrap_angle


class DistanceReach:
    """L as a fixed function of true distance: 1 within `near` metres, then falling linearly to 0."""

    def __init__(self, near=1.0, far=2.0):
        self.near, self.far = near, far

    def scores(self, query, candidates):
        d = np.array([query.true_pose.distance(c.true_pose) for c in candidates])
        return np.clip((self.far - d) / (self.far - self.near), 0.0, 1.0)


class ExactRotation:
    """R as the true heading difference (a real Rotation for hand-made observations)."""

    def rotation(self, a, b):
        return wrap_angle(b.true_pose.theta - a.true_pose.theta)

    def rotations(self, pairs):
        return [self.rotation(a, b) for a, b in pairs]


def OracleRotation():
    return ExactRotation()


def _steps(poses):
    steps, previous = [], None
    for pose in poses:
        odometry = Pose(0.0, 0.0, 0.0) if previous is None else pose.relative_to(previous)
        steps.append(Step(Observation(np.full((2, 4, 3), len(steps) % 255, np.uint8), pose), odometry))
        previous = pose
    return steps


def test_shortcut_appears_exactly_when_l_crosses_the_threshold():
    # A loop: walk 8 steps out, come back within a chosen distance of the start.
    reach = DistanceReach(near=0.0, far=1.0)  # L = 1 - d
    for gap, expect in ((0.1 - 1e-9, True), (0.1, False), (0.1 + 1e-6, False)):  # L = 0.9 exactly: not above it
        poses = [Pose(0.25 * i, 0.0, 0.0) for i in range(6)] + [Pose(0.0, gap, math.pi)]
        builder = PTMBuilder(reach, OracleRotation(), shortcut_threshold=0.9, sparsify_threshold=None, min_gap=3)
        topo = builder.build(_steps(poses))
        assert topo.graph.has_edge(0, 6) is expect, gap


def test_shortcut_metrics_are_rotation_with_zero_displacement():
    reach = DistanceReach(near=0.3, far=0.6)
    poses = [Pose(0.25 * i, 0.0, 0.0) for i in range(6)] + [Pose(0.05, 0.0, math.pi / 2)]
    topo = PTMBuilder(reach, OracleRotation(), 0.5, None, min_gap=3).build(_steps(poses))
    metric = topo.metric(6, 0)
    assert metric.distance == 0.0
    assert wrap_angle(metric.theta1 + metric.theta2) == pytest.approx(-math.pi / 2)
    assert topo.graph.edges[0, 6]["kind"] == "shortcut" and topo.graph.edges[0, 6]["score"] > 0.5


def test_a_graph_built_without_r_has_the_same_edges_and_no_rotation_on_its_shortcuts():
    reach = DistanceReach(near=0.3, far=0.6)
    poses = [Pose(0.25 * i, 0.0, 0.0) for i in range(6)] + [Pose(0.05, 0.0, math.pi / 2), Pose(0.3, 0.0, 1.0)]
    turned = PTMBuilder(reach, OracleRotation(), 0.5, None, min_gap=3).build(_steps(poses))
    graph = PTMBuilder(reach, None, 0.5, None, min_gap=3).build(_steps(poses))

    def edges(topo):
        return sorted((u, v, data["kind"], data["score"]) for u, v, data in topo.graph.edges(data=True))

    assert edges(graph) == edges(turned)
    shortcuts = [(u, v) for u, v, kind, _ in edges(turned) if kind == "shortcut"]
    assert len(shortcuts) >= 2  # 6 and 7 reach back to the start
    for edge in shortcuts:
        assert math.isnan(graph.relative(*edge).theta) and math.isfinite(turned.relative(*edge).theta)
    for u, v, kind, _ in edges(turned):
        if kind == "temporal":
            assert graph.relative(u, v) == turned.relative(u, v)
    with pytest.raises(InputError, match="cannot be sparsified"):
        PTMBuilder(reach, None, 0.5, 0.9, min_gap=3)


def test_temporal_edges_carry_the_odometry():
    poses = [Pose(0, 0, 0), Pose(0.25, 0.0, 0.2), Pose(0.4, 0.1, 0.5)]
    topo = PTMBuilder(DistanceReach(), OracleRotation(), 0.99, None, min_gap=5).build(_steps(poses))
    relative = topo.relative(1, 2)
    expected = poses[2].relative_to(poses[1])
    assert (relative.x, relative.y, relative.theta) == pytest.approx((expected.x, expected.y, expected.theta))
    back = topo.relative(2, 1)
    assert poses[2].compose(back).x == pytest.approx(poses[1].x)


@pytest.mark.parametrize("rule", ["coverage", "literal"])
def test_elimination_keeps_the_map_connected_and_composes_poses(rule):
    rng = np.random.default_rng(0)
    poses = [Pose(0.25 * i + rng.normal(0, 0.01), rng.normal(0, 0.01), rng.normal(0, 0.05)) for i in range(40)]
    builder = PTMBuilder(DistanceReach(near=0.8, far=1.2), OracleRotation(), 0.95, 0.9, min_gap=3, elimination=rule)
    topo = builder.build(_steps(poses))
    assert builder.counts["removed"] > 20 and len(topo) < 20
    assert nx.is_connected(topo.graph)
    truth = topo.truth()
    for u, v, _ in topo.edges():
        composed = truth[u].compose(topo.relative(u, v))
        assert (composed.x, composed.y) == pytest.approx((truth[v].x, truth[v].y), abs=1e-9)
        assert wrap_angle(composed.theta - truth[v].theta) == pytest.approx(0.0, abs=1e-9)
    represents = topo.represents
    assert sorted(represents) == list(range(40)) and set(represents.values()) == set(topo.vertices)


@pytest.mark.parametrize("rule", ["coverage", "literal"])
def test_the_newest_vertex_is_contracted_and_the_next_temporal_edge_composes_through_it(rule):
    # 0, 1, 2, 3 lie 1.5 m apart or more except 3, 0.7 m from 0 (L = 1 within 0.8 m, 0 beyond 1.2 m). Step 4
    # returns beside 0, facing another way: a shortcut joins it to 0, and its neighbours 0 and 3 reach each other
    # and it, so the newest vertex itself goes, into 0 (both rules: L(0, 4) = 1 ties L(3, 4); the first wins).
    poses = [
        Pose(0.0, 0.0, 0.0),
        Pose(1.5, 0.0, 0.0),
        Pose(1.5, 1.5, 0.0),
        Pose(0.0, 0.7, 0.0),
        Pose(0.0, 0.05, math.pi / 2),
        Pose(0.0, 0.30, math.pi / 2),
    ]
    builder = PTMBuilder(DistanceReach(near=0.8, far=1.2), OracleRotation(), 0.95, 0.9, min_gap=2, elimination=rule)
    topo = builder.build(_steps(poses))
    assert topo.vertices == [0, 1, 2, 3, 5] and builder.counts["removed"] == 1
    assert topo.represents[4] == 0
    # the edge from 0 to step 5 is the shortcut's turn (displacement 0, as shortcuts carry) then the odometry
    # from 4 to 5 (0.25 m forward): (0, 0.25) at a quarter turn in 0's frame
    relative = topo.relative(0, 5)
    assert (relative.x, relative.y, relative.theta) == pytest.approx((0.0, 0.25, math.pi / 2), abs=1e-9)
    assert topo.graph.edges[0, 5]["kind"] == "temporal"


@pytest.mark.parametrize("rule", ["coverage", "literal"])
def test_a_vertex_with_one_neighbour_is_never_removed(rule):
    poses = [Pose(0, 0, 0), Pose(0.01, 0, 0)]  # each has one neighbour, and L says each reaches the other
    builder = PTMBuilder(DistanceReach(), OracleRotation(), 0.9, 0.1, min_gap=0, elimination=rule)
    topo = builder.build(_steps(poses))
    assert topo.vertices == [0, 1] and builder.counts["removed"] == 0


def test_literal_rule_needs_every_pair_of_neighbours_reachable():
    # Vertex 1 sits between 0 and 2, which are 2 m apart: L(0, 2) = 0, so 1 must stay.
    poses = [Pose(0, 0, 0), Pose(1.0, 0, 0), Pose(2.0, 0, 0)]
    reach = DistanceReach(near=0.5, far=1.5)
    topo = PTMBuilder(reach, OracleRotation(), 0.99, 0.5, min_gap=5, elimination="literal").build(_steps(poses))
    assert topo.vertices == [0, 1, 2]
    close = [Pose(0, 0, 0), Pose(0.2, 0, 0), Pose(0.4, 0, 0)]
    topo = PTMBuilder(reach, OracleRotation(), 0.99, 0.5, min_gap=5, elimination="literal").build(_steps(close))
    assert topo.vertices == [0, 2] and topo.graph.edges[0, 2]["kind"] == "merged"


def test_only_the_coverage_rule_keeps_a_place_its_neighbours_cannot_reach():
    # 0 and 2 are 0.1 m apart, 1 lies 1 m away: its neighbours reach each other but not it.
    poses = [Pose(0, 0, 0), Pose(1.0, 0, 0), Pose(0.1, 0, 0)]
    reach = DistanceReach(near=0.5, far=1.5)  # L(1 m) = 0.5 < 0.6
    literal = PTMBuilder(reach, OracleRotation(), 0.99, 0.6, min_gap=5, elimination="literal").build(_steps(poses))
    coverage = PTMBuilder(reach, OracleRotation(), 0.99, 0.6, min_gap=5, elimination="coverage").build(_steps(poses))
    assert literal.vertices == [0, 2]
    assert coverage.vertices == [0, 1, 2]
    near = [Pose(0, 0, 0), Pose(0.3, 0, 0), Pose(0.1, 0, 0)]  # now 0 (best) can stand in for 1
    builder = PTMBuilder(reach, OracleRotation(), 0.99, 0.6, min_gap=5, elimination="coverage")
    topo = builder.build(_steps(near))
    assert topo.vertices == [0, 2] and topo.represents[1] == 0
    with pytest.raises(ValueError, match="elimination 'sometimes'"):
        PTMBuilder(reach, OracleRotation(), 0.99, 0.6, elimination="sometimes")


class OneWayReach(DistanceReach):
    """DistanceReach, except that nothing is reachable *from* the observation of step `blind`."""

    def __init__(self, blind, *args):
        super().__init__(*args)
        self.blind = blind

    def scores(self, query, candidates):
        scores = super().scores(query, candidates)
        return np.zeros_like(scores) if int(query.panorama[0, 0, 0]) == self.blind else scores


def test_a_stand_in_must_be_reachable_from_the_vertex_it_replaces_as_well_as_reach_it():
    near = [Pose(0, 0, 0), Pose(0.3, 0, 0), Pose(0.1, 0, 0)]  # 0 and 2 reach 1 and each other
    symmetric = PTMBuilder(DistanceReach(0.5, 1.5), OracleRotation(), 0.99, 0.6, min_gap=5).build(_steps(near))
    one_way = PTMBuilder(OneWayReach(1, 0.5, 1.5), OracleRotation(), 0.99, 0.6, min_gap=5).build(_steps(near))
    assert symmetric.vertices == [0, 2]
    assert one_way.vertices == [0, 1, 2]  # from 1's place C reaches neither: 1 stays


def test_metric_of_and_inverse():
    relative = Pose(1.0, 1.0, math.pi / 2)
    metric = metric_of(relative)
    assert metric.theta1 == pytest.approx(math.pi / 4) and metric.distance == pytest.approx(math.sqrt(2))
    assert metric.theta2 == pytest.approx(math.pi / 4)
    back = inverse(relative)
    assert Pose(0, 0, 0).compose(relative).compose(back).x == pytest.approx(0.0, abs=1e-12)


def test_sptm_subsamples_memory_and_sparsifies_uniformly():
    poses = [Pose(0.25 * (i % 20), 0.5 * (i // 20), 0.0) for i in range(100)]
    steps = _steps(poses)
    full = SPTMBuilder(DistanceReach(0.3, 0.6), subsampling=4, shortcuts_per_vertex=0.5, min_gap=5, window=1).build(
        steps
    )
    assert full.vertices == list(range(0, 100, 4))
    assert all(full.graph.has_edge(i, i + 4) for i in range(0, 96, 4))
    assert all(abs(u - v) > 5 * 4 for u, v, d in full.edges() if d["kind"] == "shortcut")
    assert full.represents[5] == 4 and full.represents[99] == 96
    sparse = SPTMBuilder(
        DistanceReach(0.3, 0.6), 4, 0.5, 1, 1, keep_fraction=0.2, narrow_view=lambda panorama: panorama[:, :2]
    ).build(steps)
    assert sparse.observations[0].panorama.shape == (2, 2, 3)  # vertices keep the narrow view
    assert sparse.vertices == list(range(0, 100, 20))
    relative = sparse.relative(0, 20)
    assert relative.x == pytest.approx(poses[20].relative_to(poses[0]).x)


def test_sptm_keeps_the_top_n_smoothed_scores_as_shortcuts():
    quality = np.zeros((8, 8))
    quality[0, 7], quality[1, 7], quality[0, 6], quality[2, 3] = 0.9, 0.8, 0.3, 1.0  # (2, 3) is too close in time
    assert top_pairs(quality, min_gap=2, count=2) == [(0, 7), (1, 7)]
    assert top_pairs(quality, min_gap=2, count=0) == []
    assert len(top_pairs(quality, min_gap=2, count=3)) >= 3


def test_sptm_smoothing_is_a_diagonal_median():
    scores = np.zeros((7, 7))
    scores[3, 3] = 1.0  # an isolated spike on the diagonal is removed
    scores[np.arange(7), np.arange(7)[::-1]] = 1.0  # the anti-diagonal is not along the window
    out = smoothed(scores, 1)
    assert out[3, 3] == 0.0 and out[2, 4] == 0.0
    line = np.zeros((7, 7))
    line[np.arange(6), np.arange(1, 7)] = 1.0  # a run along a diagonal survives
    assert smoothed(line, 1)[2, 3] == 1.0
    spike = np.zeros((7, 7))
    spike[2, 5] = 1.0
    assert smoothed(spike, 1)[2, 5] == 0.0
    end = np.zeros((5, 5))
    end[0, 1] = end[1, 2] = 1.0  # at the corner the window is truncated, not padded: median of (1, 1)
    assert smoothed(end, 1)[0, 1] == 1.0


def vertex_counts(builder, steps, lengths):
    """Vertex count after each of `lengths` steps (Figure 5), building once."""
    marks, counts = sorted(lengths), []
    for index, step in enumerate(steps, start=1):
        builder.add(step)
        while marks and marks[0] == index:
            counts.append(len(builder.topo))
            marks.pop(0)
    return counts + [len(builder.topo)] * len(marks)


@pytest.mark.parametrize("rule, covers", [("coverage", True), ("literal", False)])
def test_ptm_vertex_count_saturates_and_only_the_coverage_rule_keeps_covering(rule, covers):
    out = [Pose(0.25 * i, 0.0, 0.0) for i in range(16)]
    back = [Pose(0.25 * (15 - i), 0.0, math.pi) for i in range(16)]
    builder = PTMBuilder(DistanceReach(0.8, 1.2), OracleRotation(), 0.95, 0.9, 3, elimination=rule)
    steps = _steps((out + back) * 6)
    counts = vertex_counts(builder, steps, [32, 96, 192])
    assert counts[2] <= 1.3 * counts[1] and counts[2] < 192 / 10
    assert nx.is_connected(builder.topo.graph)
    places = np.array([[pose.x, pose.y] for pose in out])
    assert covered_mask(builder.topo, places, 1.0).all() == covers  # every place keeps a vertex within 1 m


def test_map_io_round_trip_and_corruption(tmp_path):
    poses = [Pose(0.25 * i, 0.0, 0.1 * i) for i in range(12)]
    topo = PTMBuilder(DistanceReach(0.3, 0.6), OracleRotation(), 0.9, 0.9, 3).build(_steps(poses))
    path = save_map(topo, tmp_path / "map")
    again = load_map(path)
    assert again.vertices == topo.vertices and again.method == "ptm"
    assert sorted((u, v) for u, v, _ in again.edges()) == sorted((u, v) for u, v, _ in topo.edges())
    for u, v, data in topo.edges():
        stored, loaded = topo.relative(u, v), again.relative(u, v)
        assert (loaded.x, loaded.y, loaded.theta) == pytest.approx((stored.x, stored.y, stored.theta), abs=1e-12)
        assert again.graph.edges[u, v]["score"] == pytest.approx(data["score"])
    assert np.array_equal(again.observations[topo.vertices[0]].panorama, topo.observations[topo.vertices[0]].panorama)
    assert save_map(again, tmp_path / "copy").with_suffix(".npz").read_bytes() == path.with_suffix(".npz").read_bytes()
    npz = path.with_suffix(".npz")
    npz.write_bytes(npz.read_bytes()[:-7])
    with pytest.raises(ArtifactError, match="map.npz: missing, truncated or altered"):
        load_map(path)
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "ptm-map/1"}')
    with pytest.raises(ArtifactError, match="missing key 'method'"):
        load_map(bad)
    (tmp_path / "notjson.json").write_text("{")
    with pytest.raises(ArtifactError, match="not valid JSON"):
        load_map(tmp_path / "notjson.json")


@pytest.mark.parametrize(
    "field, value, message",
    [
        (5, float("nan"), r"edges\[0\] = .*: dx, dy, dtheta must be finite numbers and the score a number in 0..1"),
        (2, float("inf"), r"edges\[0\] = .*must be finite numbers"),
        (5, 1.5, r"the score a number in 0..1"),
        (6, "teleport", r"edges\[0\]: unknown edge kind 'teleport'"),
    ],
)
def test_a_map_with_impossible_edges_is_refused_when_loaded(tmp_path, field, value, message):
    import json

    poses = [Pose(0.25 * i, 0.0, 0.0) for i in range(4)]
    path = save_map(
        PTMBuilder(DistanceReach(0.3, 0.6), OracleRotation(), 0.99, None, 3).build(_steps(poses)), tmp_path / "map"
    )
    document = json.loads(path.read_text())
    document["edges"][0][field] = value
    path.write_text(json.dumps(document))  # json writes NaN and Infinity, and reads them back
    with pytest.raises(ArtifactError, match=message):
        load_map(path)


def test_a_map_whose_poses_are_not_finite_is_refused(tmp_path):
    import hashlib
    import json

    poses = [Pose(0.25 * i, 0.0, 0.0) for i in range(3)]
    path = save_map(
        PTMBuilder(DistanceReach(0.3, 0.6), OracleRotation(), 0.99, None, 3).build(_steps(poses)), tmp_path / "map"
    )
    npz = path.with_suffix(".npz")
    arrays = dict(np.load(npz))
    arrays["truth"][1, 0] = np.nan
    np.savez(npz, **arrays)
    document = json.loads(path.read_text())
    document["npz_sha256"] = hashlib.sha256(npz.read_bytes()).hexdigest()
    path.write_text(json.dumps(document))
    with pytest.raises(ArtifactError, match=r"map.npz: truth: NaN or infinite poses"):
        load_map(path)


def test_topomap_edges_are_direction_aware():
    topo = TopoMap("ptm")
    for vertex in (3, 7):
        topo.add_vertex(vertex, Observation(None, Pose(0, 0, 0)))
    topo.add_edge(7, 3, Pose(1.0, 0.0, math.pi / 2), 0.9, "temporal")
    assert topo.relative(7, 3).x == pytest.approx(1.0)
    assert topo.relative(3, 7).y == pytest.approx(1.0)


@pytest.mark.parametrize(
    ("rule", "seed", "count", "min_gap"), [("coverage", 3, 120, 3), ("literal", 3, 120, 3), ("literal", 17, 150, 1)]
)
def test_retesting_only_what_is_new_gives_the_full_rules_map(rule, seed, count, min_gap):
    # (seed 17: a removal hands a neighbour a new neighbour in place of the removed one, so its record
    # no longer describes its neighbourhood: skipping its test there would keep a vertex the rule removes)
    rng = np.random.default_rng(seed)
    poses = [Pose(*rng.uniform(0.0, 3.0, 2), rng.uniform(-math.pi, math.pi)) for _ in range(count)]
    maps = []
    for remember in (True, False):
        builder = PTMBuilder(DistanceReach(0.6, 1.6), OracleRotation(), 0.7, 0.5, min_gap=min_gap, elimination=rule)
        for step in _steps(poses):
            builder.add(step)
            if not remember:
                builder.failed.clear()  # forget every failed test: each one is redone in full
        maps.append((builder.topo.vertices, sorted((u, v) for u, v, _ in builder.topo.edges()), builder.represents()))
    assert maps[0] == maps[1]
    assert 1 < len(maps[0][0]) < count


class CountingReach(DistanceReach):
    """DistanceReach that records every (query, candidate) pair of step numbers it is asked."""

    def __init__(self, *args):
        super().__init__(*args)
        self.asked = []

    def scores(self, query, candidates):
        self.asked += [(int(query.panorama[0, 0, 0]), int(c.panorama[0, 0, 0])) for c in candidates]
        return super().scores(query, candidates)


@pytest.mark.parametrize("rule", ["coverage", "literal"])
def test_l_between_two_vertices_is_asked_once_and_the_map_is_unchanged(rule):
    rng = np.random.default_rng(5)
    poses = [Pose(*rng.uniform(0.0, 3.0, 2), rng.uniform(-math.pi, math.pi)) for _ in range(120)]
    maps, asked = [], []
    for remember in (True, False):
        reach = CountingReach(0.6, 1.6)
        builder = PTMBuilder(reach, OracleRotation(), 0.7, 0.5, min_gap=3, elimination=rule)
        for step in _steps(poses):
            builder.add(step)
            if not remember:
                builder.forget_scores()
        maps.append((builder.topo.vertices, sorted((u, v) for u, v, _ in builder.topo.edges()), builder.represents()))
        asked.append(reach.asked)
    assert maps[0] == maps[1]
    assert len(asked[0]) == len(set(asked[0])) and len(asked[1]) > len(asked[0])


def _edge_table(topo):
    return sorted((u, v, data["kind"], round(data["score"], 12), data["relative"]) for u, v, data in topo.edges())


def test_an_unsparsified_map_at_a_higher_shortcut_threshold_is_the_lower_ones_less_its_weaker_shortcuts():
    rng = np.random.default_rng(7)
    poses = [Pose(*rng.uniform(0.0, 3.0, 2), rng.uniform(-math.pi, math.pi)) for _ in range(150)]
    steps = _steps(poses)
    low = PTMBuilder(DistanceReach(0.4, 1.6), OracleRotation(), 0.5, None, min_gap=3).build(steps)
    for threshold in (0.5, 0.7, 0.9):
        built = PTMBuilder(DistanceReach(0.4, 1.6), OracleRotation(), threshold, None, min_gap=3).build(steps)
        derived = raised_shortcut_threshold(low, threshold)
        assert _edge_table(derived) == _edge_table(built)
        assert derived.info == built.info and derived.represents == built.represents
        copied = low.graph.copy()  # what it stands for, neighbour order included (ties in path search follow it)
        copied.remove_edges_from(
            [
                (u, v)
                for u, v, data in low.graph.edges(data=True)
                if data["kind"] == "shortcut" and data["score"] <= threshold
            ]
        )
        assert [list(derived.graph.adj[vertex]) for vertex in derived.graph] == [
            list(copied.adj[vertex]) for vertex in copied
        ]
    assert raised_shortcut_threshold(low, 0.9).info["shortcuts"] < low.info["shortcuts"]
    with pytest.raises(ValueError, match="below the map's 0.5"):
        raised_shortcut_threshold(low, 0.4)
    sparsified = PTMBuilder(DistanceReach(0.4, 1.6), OracleRotation(), 0.5, 0.5, min_gap=3).build(steps)
    with pytest.raises(ValueError, match="only an unsparsified PTM"):
        raised_shortcut_threshold(sparsified, 0.7)


def test_maps_built_over_a_houses_steps_share_their_l_and_r_matrices_and_stay_the_maps_built_alone(micro, micro_world):
    """L and R do not depend on the thresholds: a second build over the same steps asks them only for new pairs."""
    from ptm.experiments.common import ptm_snapshots
    from ptm.experiments.context import HouseContext

    context = HouseContext.open(micro, micro_world["root"], micro_world["houses"][-1], with_pixels=False)
    asked = {"L": [], "R": []}

    class Counting:
        def __init__(self, inner):
            self.inner = inner

        def scores(self, query, candidates):
            asked["L"].append(len(candidates))
            return self.inner.scores(query, candidates)

        def rotations(self, pairs):
            asked["R"].append(len(pairs))
            return self.inner.rotations(pairs)

    selected_reach, selected_rotation = context.reach, context.rotation
    context.reach = lambda sptm=False, seed=0: Counting(selected_reach(sptm, seed))
    context.rotation = lambda seed=0: Counting(selected_rotation(seed))
    try:
        steps = context.steps(0)
        assert context.steps(0) is steps
        length = len(steps)
        alone = {}
        for shortcut, sparsify in ((0.9, 0.9), (0.9, 0.6), (0.8, 0.9)):
            builder = PTMBuilder(
                selected_reach(),
                selected_rotation(),
                shortcut,
                sparsify,
                micro.memory.min_gap,
                micro.memory.elimination,
            )
            alone[shortcut, sparsify] = builder.build(steps)
        counts = []
        for shortcut, sparsify in ((0.9, 0.9), (0.9, 0.9), (0.9, 0.6), (0.8, 0.9)):
            for kind in asked:
                asked[kind].clear()
            shared = ptm_snapshots(context, steps, shortcut, sparsify, [length])[length]
            counts.append({kind: sum(sizes) for kind, sizes in asked.items()})
            assert _edge_table(shared) == _edge_table(alone[shortcut, sparsify])
        assert counts[0]["L"] > 0 and counts[1]["L"] == 0 and counts[2]["L"] < counts[0]["L"]
        assert counts[0]["R"] == alone[0.9, 0.9].info["shortcuts"] > 0 and counts[1]["R"] == 0
        for index, thresholds in ((2, (0.9, 0.6)), (3, (0.8, 0.9))):  # only shortcuts no earlier build made
            assert 0 < counts[index]["R"] < alone[thresholds].info["shortcuts"]
        tables = context.pair_tables(list(steps))  # a list of its own: matrices of their own
        assert np.isnan(tables.scores).all() and np.isnan(tables.turns).all()
    finally:
        context.close()


def test_a_saved_map_keeps_each_vertex_s_own_encoder_rows(tmp_path):
    topo = TopoMap("sptm")
    rows = {vertex: np.full((4, 3), vertex, np.float16) for vertex in (0, 3, 7)}
    for vertex, row in rows.items():
        own = {"sptm_retrieval": row + 1, "sptm_locomotion": row + 2}
        topo.add_vertex(vertex, Observation(None, Pose(float(vertex), 0.0, 0.0), row, own))
    again = load_map(save_map(topo, tmp_path / "map"))
    for vertex, row in rows.items():
        loaded = again.observations[vertex]
        assert np.array_equal(loaded.embedding, row)
        assert sorted(loaded.own_embeddings) == ["sptm_locomotion", "sptm_retrieval"]
        assert np.array_equal(loaded.own_embeddings["sptm_retrieval"], np.full((4, 3), vertex + 1, np.float16))
        assert np.array_equal(loaded.own_embeddings["sptm_locomotion"], np.full((4, 3), vertex + 2, np.float16))


def test_a_query_turned_for_the_cross_check_turns_its_own_encoder_rows_too():
    from ptm.experiments.localization import rotated

    row = np.arange(8, dtype=np.float16)[:, None] * np.ones((1, 2), np.float16)  # bin b holds b
    query = Observation(None, Pose(0.0, 0.0, 0.0), row, {"r": row + 10})
    turned = rotated(query, math.pi / 2)  # a quarter turn CCW: index 0 is now the old bin 2 of 8
    assert turned.embedding[:, 0].tolist() == [2, 3, 4, 5, 6, 7, 0, 1]
    assert turned.own_embeddings["r"][:, 0].tolist() == [12, 13, 14, 15, 16, 17, 10, 11]
