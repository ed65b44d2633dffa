"""`ptm diagnose target-locator`: the pairs it samples, by hand, and a locator that learns only from its inputs."""

import math

import numpy as np
import torch

from ptm.data.ground_truth import GroundTruth
from ptm.data.lattice import Lattice
from ptm.diagnose.target_locator import locator_scores, train_locator
from ptm.learn.embeddings import EmbeddingTable
from ptm.learn.locator_pairs import sighted_pairs
from ptm.sim.geometry import Pose
from ptm.sim.occupancy import OccupancyGrid, clearance_of


class _Scripted:
    """A random generator that answers with fixed draws: the agent's node, the target's, the two headings."""

    def __init__(self, node: int, other: int, headings: tuple[float, float]) -> None:
        self.node, self.other, self.headings = node, other, headings

    def integers(self, high: int) -> int:
        return self.node

    def choice(self, near: np.ndarray) -> int:
        assert self.other in near  # the target is drawn among the nodes within 2 m
        return self.other

    def uniform(self, low: float, high: float, size: int) -> np.ndarray:
        return np.array(self.headings)


def _open_room(positions: np.ndarray) -> GroundTruth:
    free = np.ones((40, 40), bool)
    grid = OccupancyGrid((0.0, 0.0), 0.1, free, clearance_of(free, 0.1), free.copy())
    count = len(positions)
    return GroundTruth(
        grid, Lattice(0.5, positions), np.zeros((count, count), np.float32), np.ones((count, count), bool)
    )


def test_a_target_east_of_an_agent_facing_north_lies_to_its_right_at_its_distance():
    positions = np.array([[1.0, 1.0], [1.5, 1.0], [3.5, 1.0]])
    truth = _open_room(positions)
    table = EmbeddingTable(truth.lattice, np.zeros((3, 16, 4), np.float16))
    _, _, where = sighted_pairs(table, truth, 1, 4, _Scripted(0, 1, (math.pi / 2, 0.0)))
    assert np.allclose(where, [[0.0, -0.5]], atol=1e-6)  # 0.5 m east of a north-facing agent: straight to its right
    _, _, where = sighted_pairs(table, truth, 1, 4, _Scripted(1, 0, (math.pi, 0.0)))
    assert np.allclose(where, [[0.5, 0.0]], atol=1e-6)  # facing west, the node 0.5 m west is straight ahead


def test_the_locator_learns_where_the_target_is_from_embeddings_that_hold_it_and_not_from_shuffled_labels():
    rng = np.random.default_rng(0)
    count, directions = 3000, 4
    agent_xy, target_xy = rng.uniform(0, 4, (count, 2)), rng.uniform(0, 4, (count, 2))
    heading = rng.uniform(0, 2 * math.pi, count)

    def views(xy: np.ndarray, theta: np.ndarray) -> torch.Tensor:  # each direction: position, its bearing's cos, sin
        angles = theta[:, None] - np.arange(directions) * 2 * math.pi / directions
        return torch.tensor(
            np.stack(
                [
                    np.repeat(xy[:, :1], directions, 1),
                    np.repeat(xy[:, 1:], directions, 1),
                    np.cos(angles),
                    np.sin(angles),
                ],
                axis=2,
            ),
            dtype=torch.float32,
        )

    offset = target_xy - agent_xy
    where = torch.tensor(
        np.stack(
            [
                np.cos(heading) * offset[:, 0] + np.sin(heading) * offset[:, 1],
                -np.sin(heading) * offset[:, 0] + np.cos(heading) * offset[:, 1],
            ],
            1,
        ),
        dtype=torch.float32,
    )
    agents, targets = views(agent_xy, heading), views(target_xy, np.zeros(count))
    train, held = slice(0, 2500), slice(2500, None)
    constant = where[train].mean(0, keepdim=True)
    for labels, learns in (
        (where, True),
        (where[torch.randperm(count, generator=torch.Generator().manual_seed(0))], False),
    ):
        head = train_locator(agents[train], targets[train], labels[train], 128, 3e-3, seed=0, epochs=12)
        scores = locator_scores(head, constant, agents[held], targets[held], where[held])["1-1.5"]
        assert scores["pairs"] > 10
        if learns:
            assert scores["median_error_m"] < 0.5 * scores["constant_median_error_m"], scores
        else:
            assert scores["median_error_m"] > 0.8 * scores["constant_median_error_m"], scores


def test_an_aligned_pair_reads_the_targets_panorama_at_the_agents_heading():
    positions = np.array([[1.0, 1.0], [1.5, 1.0]])
    truth = _open_room(positions)
    bins = 16
    rows = np.broadcast_to(np.arange(bins, dtype=np.float16)[None, :, None], (2, bins, 1)).copy()
    table = EmbeddingTable(truth.lattice, rows)  # each direction's embedding is its bin's number
    headings = (math.pi / 2, math.pi)  # the agent faces bin 4, the target's own heading is bin 8
    agents, targets, _ = sighted_pairs(table, truth, 1, 4, _Scripted(0, 1, headings), aligned=True)
    assert targets[0, 0, 0] == 4 and agents[0, 0, 0] == 4  # both read from the agent's heading
    _, targets, _ = sighted_pairs(table, truth, 1, 4, _Scripted(0, 1, headings))
    assert targets[0, 0, 0] == 8  # unaligned: the target's own heading


class _Turn:
    """An R that answers one rotation (the target's heading less the agent's)."""

    def __init__(self, turn: float) -> None:
        self.turn = turn

    def rotation(self, a, b) -> float:
        return self.turn


class _RecordingHead:
    """The locator's head, keeping what it is fed and placing every target 1 m ahead."""

    def __init__(self, visible: float) -> None:
        self.fed, self.visible = [], visible

    def __call__(self, agents, targets):
        self.fed.append((agents.numpy().copy(), targets.numpy().copy()))
        return torch.tensor([[1.0, 0.0, self.visible]])


class _Locator:
    def __init__(self, visible: float = 3.0) -> None:
        self.head, self.hparams = _RecordingHead(visible), {"directions": 4}

    def eval(self):
        return self


def test_the_learned_fix_turns_the_targets_panorama_to_the_agents_heading_by_rs_estimate():
    from ptm.data.observations import Observation
    from ptm.models.learned import LearnedTargetFix

    bins = 16
    row = np.arange(bins, dtype=np.float32)[:, None]  # entry i: the direction i bins counter-clockwise of the heading
    agent = Observation(None, Pose(0.0, 0.0, 0.0), row)
    target = Observation(None, Pose(1.0, 0.0, math.pi / 2), row)
    locator = _Locator()
    placed = LearnedTargetFix(locator, _Turn(math.pi / 2)).locate(agent, target)
    fed_agent, fed_target = locator.head.fed[0]
    assert placed == Pose(1.0, 0.0, 0.0)
    assert fed_agent[0, :, 0].tolist() == [0, 12, 8, 4]  # the network views: ahead, then quarter turns clockwise
    # the target faces a quarter turn left of the agent: the agent's heading is 4 bins clockwise of the target's
    assert fed_target[0, :, 0].tolist() == [12, 8, 4, 0]
    assert LearnedTargetFix(_Locator(visible=-3.0), _Turn(0.0)).locate(agent, target) is None  # not in sight


def test_the_fix_answers_a_view_seen_again_at_the_same_turn_without_the_locator_and_asks_it_at_another():
    from ptm.data.observations import Observation
    from ptm.models.learned import LearnedTargetFix

    row = np.arange(16, dtype=np.float32)[:, None]
    agent, target = Observation(None, Pose(0.0, 0.0, 0.0), row), Observation(None, Pose(1.0, 0.0, 0.0), row)
    locator, turn = _Locator(), _Turn(math.pi / 2)
    fix = LearnedTargetFix(locator, turn)
    assert fix.locate(agent, target) == fix.locate(agent, target) == Pose(1.0, 0.0, 0.0)
    assert len(locator.head.fed) == 1  # the same view and turn: the kept answer
    turn.turn = 0.0  # an oracle R answers from true poses: the same view can come with another turn
    fix.locate(agent, target)
    fix.locate(Observation(None, Pose(0.5, 0.0, 0.0), row + 1.0), target)  # another view
    fix.locate(agent, Observation(None, Pose(1.0, 0.0, 0.0), row))  # another target showing the same views
    assert len(locator.head.fed) == 3  # the kept answer: an answer is fixed by the two views and the turn
    fix.locate(agent, Observation(None, Pose(1.0, 0.0, 0.0), row + 2.0))  # a target showing other views
    assert len(locator.head.fed) == 4
