import math

import networkx as nx
import numpy as np
import pandas as pd
import pytest

from ptm.data.observations import Observation
from ptm.experiments.context import HouseContext
from ptm.memory.graph import TopoMap
from ptm.memory.ptm_builder import PTMBuilder
from ptm.memory.sptm_builder import SPTMBuilder
from ptm.models.components import PoseHint
from ptm.nav.episodes import run_episode, sample_episodes
from ptm.nav.navigators import PTMNavigator, SPTMNavigator, farthest_waypoint, median_of_best
from ptm.nav.route import edge_cost, plan
from ptm.sim.geometry import Pose, wrap_angle
from ptm.sim.motion import Action
from tests.conftest import RecordingController, chain_map


def test_pose_hint_follows_odometry():
    hint = PoseHint(0.0, 2.0)
    moved = hint.after(Pose(1.0, 0.0, 0.0))
    assert (moved.bearing, moved.distance) == pytest.approx((0.0, 1.0))
    turned = moved.after(Pose(0.0, 0.0, math.pi / 2))
    assert turned.bearing == pytest.approx(-math.pi / 2) and turned.distance == pytest.approx(1.0)
    side = PoseHint(math.pi / 2, 1.0).after(Pose(0.5, 0.0, 0.0))
    assert side.distance == pytest.approx(math.hypot(0.5, 1.0))


def _square() -> TopoMap:
    topo = TopoMap("ptm")
    for vertex in range(4):
        topo.add_vertex(vertex, Observation(None, Pose(0, 0, 0)))
    topo.add_edge(0, 3, Pose(1.0, 0.0, 0.0), 0.05, "shortcut")  # short but unreliable
    topo.add_edge(0, 1, Pose(1.0, 0.0, 0.0), 0.99, "temporal")
    topo.add_edge(1, 2, Pose(1.0, 0.0, 0.0), 0.99, "temporal")
    topo.add_edge(2, 3, Pose(1.0, 0.0, 0.0), 0.99, "temporal")
    return topo


def test_dijkstra_under_each_weight():
    topo = _square()
    assert plan(topo, 0, 3, "euclidean") == [0, 3]
    assert plan(topo, 0, 3, "neglog") == [0, 1, 2, 3]
    assert plan(topo, 0, 3, "mix", mix=0.1) == [0, 3]
    assert plan(topo, 0, 3, "mix", mix=5.0) == [0, 1, 2, 3]
    topo.add_vertex(9, Observation(None, Pose(0, 0, 0)))
    assert plan(topo, 0, 9) == []
    with pytest.raises(ValueError, match="edge weight 'hops'"):
        edge_cost("hops")


def test_shortcut_edges_cost_almost_nothing_by_distance():
    cost = edge_cost("euclidean")
    assert 0 < cost(0, 1, {"relative": Pose(0.0, 0.0, 1.0), "score": 0.9}) < 0.01


class ScriptedReach:
    """Localization winners from a script; the score to the current target always falls."""

    def __init__(self, winners):
        self.winners = list(winners)
        self.target_calls = 0
        self.localized_at = []
        self.asked = []  # what each target check handed over
        self.world = None

    def scores(self, query, candidates):
        if len(candidates) == 1:
            self.target_calls += 1
            self.asked.append(candidates)
            return np.array([0.5 - 0.01 * self.target_calls])
        winner = self.winners.pop(0)
        self.localized_at.append(self.world.steps if self.world else None)
        return np.array([1.0 if index == winner else 0.0 for index in range(len(candidates))])


class TurnLeft:
    def reset(self):
        pass

    def act(self, current, target, hint):
        return Action.LEFT


def test_replanning_triggers_after_the_sixth_falling_step_not_before(micro, micro_world):
    context = HouseContext.open(micro, micro_world["root"], micro_world["houses"][0], with_pixels=False)
    try:
        nodes = context.truth.lattice.positions
        topo = chain_map(nodes, 3)
        reach = ScriptedReach(winners=[2, 0, 1, 1, 1, 1, 1])  # goal, start, then re-localizations
        world = context.world(0)
        reach.world = world
        navigator = PTMNavigator(topo, reach, context.oracle_rotation(), TurnLeft(), reach_threshold=0.99, fall_steps=5)
        start = world.reset(Pose(*nodes[0], 0.0))
        log = navigator.run(world, start, world.observe_at(Pose(*nodes[2], 0.0)), budget=14)
        assert reach.localized_at[2] == 7  # the target score fell on steps 2..7: six falls
        assert reach.localized_at[3] == 14  # the count restarts after a re-plan; same vertex: no re-plan
        assert log.replans == 1
        first, asked = reach.asked[0], reach.asked  # one tuple per target, so a learned L keeps its scores
        switch = next(index for index, candidates in enumerate(asked) if candidates is not first)
        assert switch == 7 and isinstance(first, tuple) and all(candidates is first for candidates in asked[:switch])
        assert all(candidates is asked[switch] for candidates in asked[switch:]) and len(asked) == 14
    finally:
        context.close()


class ReachedOnStep:
    """Localization from a script; the target check says "reached" on the given step numbers only."""

    def __init__(self, winners, reached_on):
        self.winners, self.reached_on, self.world = list(winners), set(reached_on), None

    def scores(self, query, candidates):
        if len(candidates) == 1:
            return np.array([1.0 if self.world.steps in self.reached_on else 0.0])
        winner = self.winners.pop(0)
        return np.array([1.0 if index == winner else 0.0 for index in range(len(candidates))])


class FixedTurn:
    """R that always says 0.3 rad."""

    def rotation(self, a, b):
        return 0.3

    def rotations(self, pairs):
        return [0.3] * len(pairs)


def _moved(point, odometry):
    """A point of the agent's frame seen from its frame after moving by `odometry` (rotation matrices, by hand)."""
    c, s = math.cos(odometry.theta), math.sin(odometry.theta)
    dx, dy = point[0] - odometry.x, point[1] - odometry.y
    return np.array([c * dx + s * dy, -s * dx + c * dy])


def test_the_hint_is_composed_from_odometry_re_anchored_by_r_at_each_vertex_and_handed_to_c(micro, micro_world):
    context = HouseContext.open(micro, micro_world["root"], micro_world["houses"][0], with_pixels=False)
    try:
        nodes = context.truth.lattice.positions
        topo = chain_map(nodes, 3)
        topo.add_edge(1, 2, Pose(0.3, 0.4, 0.0), 0.9, "temporal")  # vertex 2 lies 0.5 m away at atan2(0.4, 0.3)
        reach = ReachedOnStep(winners=[2, 0], reached_on=[3])  # goal vertex 2, start vertex 0; vertex 1 on step 3
        world = context.world(0)
        reach.world = world
        odometry = []
        step = world.step

        def recording_step(action):
            observation, reading = step(action)
            odometry.append(reading)
            return observation, reading

        world.step = recording_step
        controller = RecordingController(Action.FORWARD)
        navigator = PTMNavigator(topo, reach, FixedTurn(), controller, reach_threshold=0.5, last_leg=controller)
        start = world.reset(Pose(*nodes[0], 0.0))
        navigator.run(world, start, world.observe_at(Pose(*nodes[2], 0.0)), budget=5)
        hints = controller.hints
        assert len(hints) == 5 and all(hint is not None for hint in hints)
        # step 1: R's 0.3 rad plus edge 0-1's bearing 0, its 0.5 m
        expected = 0.5 * np.array([math.cos(0.3), math.sin(0.3)])
        for index in (0, 1, 2):  # before steps 1, 2, 3: the point moved by each odometry reading in turn
            got = hints[index].distance * np.array([math.cos(hints[index].bearing), math.sin(hints[index].bearing)])
            assert got == pytest.approx(expected, abs=1e-9), index
            expected = _moved(expected, odometry[index])
        # step 3 reached vertex 1: re-anchored there, R's 0.3 plus edge 1-2's bearing, its 0.5 m
        anchored = 0.3 + math.atan2(0.4, 0.3)
        assert (hints[3].bearing, hints[3].distance) == pytest.approx((anchored, 0.5), abs=1e-9)
        after = _moved(0.5 * np.array([math.cos(anchored), math.sin(anchored)]), odometry[3])
        assert hints[4].distance * np.array([math.cos(hints[4].bearing), math.sin(hints[4].bearing)]) == pytest.approx(
            after, abs=1e-9
        )
    finally:
        context.close()


@pytest.fixture(scope="module")
def micro_context(micro, micro_world):
    context = HouseContext.open(micro, micro_world["root"], micro_world["houses"][-1])
    yield context
    context.close()


def _edgeless(topo: TopoMap) -> TopoMap:
    bare = TopoMap(topo.method, topo.graph.copy(), dict(topo.observations), dict(topo.info))
    bare.graph.remove_edges_from(list(bare.graph.edges))
    return bare


def _run_all(navigator, context, world, episodes, budget, radius):
    return pd.DataFrame([run_episode(navigator, world, context.truth, episode, budget, radius) for episode in episodes])


@pytest.fixture(scope="module")
def micro_episodes(micro, micro_context):
    return sample_episodes(
        micro_context.truth,
        micro_context.world(0),
        micro.nav.episodes_per_house,
        micro.nav.goal_distance_m,
        np.random.default_rng(0),
    )


def test_ptm_navigation_needs_a_path_in_the_map(micro, micro_context, micro_episodes):
    context, nav = micro_context, micro.nav
    memory, theta = micro.memory, context.thresholds
    topo = PTMBuilder(
        context.oracle_reach(),
        context.oracle_rotation(),
        theta.shortcut,
        theta.sparsify,
        memory.min_gap,
        memory.elimination,
    ).build(context.steps(0))
    assert nx.is_connected(topo.graph) and len(topo) < 300 / 3
    rows = {}
    for name, shown in (("full", topo), ("edgeless", _edgeless(topo))):
        navigator = PTMNavigator(
            shown,
            context.oracle_reach(),
            context.oracle_rotation(),
            context.oracle_controller(),
            theta.reach,
            nav.weight,
        )
        rows[name] = _run_all(
            navigator, context, context.world(7), micro_episodes, nav.step_budget, nav.success_radius_m
        )
    full, edgeless = rows["full"], rows["edgeless"]
    assert full["success"].mean() >= 0.8, full[["success", "final_distance_m", "steps"]]
    assert edgeless["success"].sum() == 0, edgeless[["success", "final_distance_m"]]
    assert (full["spl"] <= 1.0).all() and (full.loc[full["success"], "spl"] > 0.3).all()
    assert (full["success_radius_m"] == 0.5).all() and (full["step_budget"] == nav.step_budget).all()
    assert (full.loc[full["success"], "steps"] < nav.step_budget).all()
    assert (full.loc[~full["success"], "steps"] == nav.step_budget).all()


def _oracle_sptm_map(context, memory) -> TopoMap:
    """SPTM's graph over the first sequence, built with the narrow-view oracle L."""
    sptm = memory.sptm
    builder = SPTMBuilder(
        context.oracle_reach(narrow=True), sptm.subsampling, sptm.shortcuts_per_vertex, sptm.min_gap, sptm.window
    )
    return builder.build(context.steps(0))


def _oracle_sptm_navigator(kind, topo, context, reach, nav):
    """`kind` (SPTM's navigator) on `topo` with `reach` and the narrow-view local oracle C, params' thresholds."""
    sptm = nav.sptm
    controller = context.oracle_controller(narrow=True)
    return kind(topo, reach, controller, sptm.waypoint_threshold, sptm.local_threshold, sptm.horizon, sptm.neighbours)


def test_sptm_navigation_needs_its_graph(micro, micro_context, micro_episodes):
    context, nav = micro_context, micro.nav
    memory = micro.memory
    topo = _oracle_sptm_map(context, memory)
    assert len(topo) == 300 // memory.sptm.subsampling
    rows = {}
    for name, shown in (("full", topo), ("edgeless", _edgeless(topo))):
        navigator = _oracle_sptm_navigator(SPTMNavigator, shown, context, context.oracle_reach(narrow=True), nav)
        rows[name] = _run_all(
            navigator, context, context.world(8), micro_episodes, nav.step_budget, nav.success_radius_m
        )
    full, edgeless = rows["full"], rows["edgeless"]
    assert full["success"].sum() > edgeless["success"].sum(), rows
    assert full["soft_spl"].mean() > edgeless["soft_spl"].mean() + 0.1, (full["soft_spl"], edgeless["soft_spl"])
    assert (full.loc[full["success"], "final_distance_m"] <= nav.success_radius_m).all()


def test_local_oracle_controller_only_knows_what_it_sees_or_is_told(micro, micro_context):
    context = micro_context
    controller = context.oracle_controller()
    nodes = context.truth.lattice.positions
    here = Pose(*nodes[0], 0.0)
    far = int(np.argmax(np.hypot(*(nodes - nodes[0]).T)))
    there = Pose(*nodes[far], 0.0)
    assert not controller.sees(here, there)
    goal, seen = controller.belief(Observation(None, here), Observation(None, there), None)
    assert goal is None and not seen  # no hint, not in sight: no idea where the target is
    wrong = PoseHint(0.0, 1.0)
    goal, seen = controller.belief(Observation(None, here), Observation(None, there), wrong)
    assert not seen and goal == pytest.approx((here.x + 1.0, here.y))  # follows the hint, right or wrong
    near = Pose(here.x + 0.5, here.y, 1.0)
    if context.truth.line_of_sight(np.array([[here.x, here.y]]), np.array([[near.x, near.y]]))[0]:
        goal, seen = controller.belief(Observation(None, here), Observation(None, near), wrong)
        assert seen and goal == pytest.approx((near.x, near.y))  # a visual match beats the hint
    narrow = context.oracle_controller(narrow=True)
    assert not narrow.sees(here, Pose(here.x + 0.3, here.y, math.pi))  # facing away: nothing shared


def test_pose_hint_bearing_is_wrapped():
    assert PoseHint(3 * math.pi / 2, 1.0).bearing == pytest.approx(-math.pi / 2)
    assert PoseHint(-math.pi, 1.0).bearing == pytest.approx(math.pi)
    assert -math.pi < PoseHint(-7.0, 2.0).after(Pose(0.1, 0.0, 0.3)).bearing <= math.pi


def test_episodes_respect_the_distance_range(micro, micro_context):
    world = micro_context.world(0)
    episodes = sample_episodes(micro_context.truth, world, 5, (3.0, 5.0), np.random.default_rng(3))
    assert all(3.0 <= episode.geodesic_m <= 5.0 for episode in episodes)
    with pytest.raises(ValueError, match="episodes with geodesic distance"):
        sample_episodes(micro_context.truth, world, 2, (500.0, 600.0), np.random.default_rng(3))


class _OverlapRotation:
    """R that is exact for panoramas within 1 m and answers 0 whatever it is shown beyond (no shared view)."""

    def rotations(self, pairs):
        return [
            wrap_angle(b.true_pose.theta - a.true_pose.theta) if a.true_pose.distance(b.true_pose) <= 1.0 else 0.0
            for a, b in pairs
        ]


class _TableReach:
    """L from a fixed score per vertex position (x)."""

    def __init__(self, by_x):
        self.by_x = by_x

    def scores(self, query, candidates):
        return np.array([self.by_x[candidate.true_pose.x] for candidate in candidates])


def test_a_cross_check_rejects_a_best_scoring_vertex_whose_rotation_does_not_follow_the_rolls():
    from ptm.experiments.localization import localize_checked

    topo = TopoMap("ptm")
    for vertex, x in ((0, 3.0), (1, 0.5), (2, 6.0)):
        topo.add_vertex(vertex, Observation(None, Pose(x, 0.0, 0.3)))
    reach = _TableReach({3.0: 0.99, 0.5: 0.9, 6.0: 0.8})  # L prefers the far vertex 0
    query = Observation(None, Pose(0.0, 0.0, 1.0))
    tolerance = math.radians(10.0)
    assert localize_checked(topo, reach, _OverlapRotation(), query, 1, tolerance, 3) == 0
    for ways in (2, 4):
        assert localize_checked(topo, reach, _OverlapRotation(), query, ways, tolerance, 3) == 1
    assert localize_checked(topo, reach, _OverlapRotation(), query, 2, tolerance, 1) == 0  # none agrees: best L stands


def test_sptm_localizes_to_the_median_of_its_best_vertices():
    scores = np.array([0.99, 0.2, 0.99, 0.97, 0.1, 0.99])
    vertices = [10, 11, 12, 13, 14, 15]
    # the 3 best score 0.99 (10, 12, 15): their median by memory index is 12, not the first (10)
    assert median_of_best(scores, vertices, 0.5, 3) == 12
    # with 4 neighbours the 4th best (0.97) joins: 10, 12, 13, 15 -> index 2 of 4
    assert median_of_best(scores, vertices, 0.5, 4) == 13
    # the floor above every score leaves none
    assert median_of_best(scores, vertices, 0.995, 3) is None


def test_sptm_steers_to_the_farthest_reachable_waypoint_within_its_horizon():
    path = [0, 1, 2, 3, 4, 5, 6]
    scores = {1: 0.99, 2: 0.5, 3: 0.99, 4: 0.2, 5: 0.99, 6: 0.99}
    assert farthest_waypoint(path, scores, 3, 0.95) == 3  # past the gap at 2; 5 lies beyond the horizon
    assert farthest_waypoint(path, scores, 7, 0.95) == 6
    assert farthest_waypoint(path, {1: 0.1, 2: 0.1, 3: 0.1, 4: 0.1, 5: 0.1, 6: 0.1}, 7, 0.95) == 1  # else the next
    assert farthest_waypoint([4], {4: 0.1}, 7, 0.95) == 4  # at the goal's vertex


class RecordingLeft(TurnLeft):
    """Turns left and keeps every hint it is handed."""

    def __init__(self):
        self.hints = []

    def act(self, current, target, hint):
        self.hints.append(hint)
        return Action.LEFT


class FixedFix:
    """A visual fix that always places the target 2 m straight ahead."""

    def locate(self, current, target):
        return Pose(2.0, 0.0, 0.0)


def _fixed_run(context, winners, controller, threshold, last_leg=None):
    """PTM with `FixedFix` on a 3-vertex chain, from lattice node 0 to node 2 for 6 steps; its log."""
    nodes = context.truth.lattice.positions
    navigator = PTMNavigator(
        chain_map(nodes, 3),
        ScriptedReach(winners),
        context.oracle_rotation(),
        controller,
        reach_threshold=0.99,
        fall_steps=50,
        last_leg=last_leg,
        fix=FixedFix(),
        fix_threshold=threshold,
    )
    world = context.world(0)
    start = world.reset(Pose(*nodes[0], 0.0))
    return navigator.run(world, start, world.observe_at(Pose(*nodes[2], 0.0)), budget=6)


def _placed(hint):
    return abs(hint.distance - 2.0) < 1e-9 and abs(hint.bearing) < 1e-9


@pytest.mark.parametrize("threshold, fixed", [(0.3, True), (0.6, False)])
def test_the_visual_fix_replaces_the_hint_while_l_scores_the_next_vertex_above_its_gate(
    micro, micro_world, threshold, fixed
):
    context = HouseContext.open(micro, micro_world["root"], micro_world["houses"][0], with_pixels=False)
    try:
        controller = RecordingLeft()
        _fixed_run(context, [2, 0, 0, 0], controller, threshold)  # goal, start; the target's score falls from 0.49
        later = controller.hints[1:]  # the first action comes before any score
        assert len(later) == 5
        placed = [_placed(hint) for hint in later]
        assert all(placed) if fixed else not any(placed)  # scores 0.49 .. 0.45: above 0.3, below 0.6
    finally:
        context.close()


@pytest.mark.parametrize("threshold, fixed", [(0.3, True), (0.6, False)])
def test_on_the_last_leg_the_hinted_c_drives_on_the_fix_while_l_scores_the_goal_above_its_gate(
    micro, micro_world, threshold, fixed
):
    context = HouseContext.open(micro, micro_world["root"], micro_world["houses"][0], with_pixels=False)
    try:
        hinted, unhinted = RecordingLeft(), RecordingLeft()
        log = _fixed_run(context, [2, 2], hinted, threshold, last_leg=unhinted)  # goal and start at vertex 2
        assert log.last_leg_steps == 6
        assert unhinted.hints == ([None] if fixed else [None] * 6)  # no hint before the first score
        assert len(hinted.hints) == (5 if fixed else 0)  # scores 0.49 .. 0.45: above 0.3, below 0.6
        assert all(_placed(hint) for hint in hinted.hints)
    finally:
        context.close()


class _CountedReach:
    """A reachability that counts the candidates it is asked about (the real oracle answers)."""

    def __init__(self, reach) -> None:
        self.reach, self.asked = reach, 0

    def scores(self, query, candidates):
        self.asked += len(candidates)
        return self.reach.scores(query, candidates)


class _WholeMemoryEveryStep(SPTMNavigator):
    """SPTM as its code runs it: the whole memory scored every step, before anything is read."""

    def _localize(self, scores):
        scores.whole_memory()
        return super()._localize(scores)


def test_sptm_scores_its_whole_memory_only_when_its_last_path_does_not_place_it(micro, micro_context, micro_episodes):
    context, nav, memory = micro_context, micro.nav, micro.memory
    topo = _oracle_sptm_map(context, memory)
    rows, asked = {}, {}
    for kind in (SPTMNavigator, _WholeMemoryEveryStep):
        reach = _CountedReach(context.oracle_reach(narrow=True))
        navigator = _oracle_sptm_navigator(kind, topo, context, reach, nav)
        rows[kind] = _run_all(
            navigator, context, context.world(8), micro_episodes, nav.step_budget, nav.success_radius_m
        )
        asked[kind] = reach.asked
    pd.testing.assert_frame_equal(rows[SPTMNavigator], rows[_WholeMemoryEveryStep])
    assert rows[SPTMNavigator]["success"].any() and rows[SPTMNavigator]["steps"].sum() > 100
    assert asked[SPTMNavigator] < 0.8 * asked[_WholeMemoryEveryStep], asked
