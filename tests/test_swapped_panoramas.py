"""The ablation's swapped-panorama rows: the same map and episodes, each vertex showing a random place."""

import numpy as np
import pytest

from ptm.experiments.context import HouseContext
from ptm.experiments.navigation import swapped_panoramas
from ptm.experiments.paper import load_paper
from ptm.experiments.registry import evaluate
from ptm.experiments.spec import load_experiment
from ptm.memory.graph import TopoMap
from tests.conftest import REPO


def test_each_vertex_shows_a_lattice_place_drawn_by_house_sequence_and_length(micro, micro_world):
    context = HouseContext.open(micro, micro_world["root"], micro_world["houses"][0], with_pixels=False)
    try:
        steps = context.steps(0, 40)
        topo = TopoMap("ptm")
        for index in range(0, 40, 4):
            topo.add_vertex(index, steps[index].observation)
        topo.graph.add_edge(0, 4)
        shown = swapped_panoramas(topo, context, sequence=0, length=40)
        assert shown.graph is topo.graph and sorted(shown.observations) == sorted(topo.observations)
        nodes = {tuple(np.round(position, 6)) for position in context.truth.lattice.positions}
        poses = [shown.observations[vertex].true_pose for vertex in sorted(topo.observations)]
        assert all((round(pose.x, 6), round(pose.y, 6)) in nodes for pose in poses)
        originals = [topo.observations[vertex].true_pose for vertex in sorted(topo.observations)]
        assert sum((a.x, a.y) != (b.x, b.y) for a, b in zip(poses, originals)) >= len(poses) - 1
        again = swapped_panoramas(topo, context, sequence=0, length=40)
        assert [o.true_pose for o in again.observations.values()] == [o.true_pose for o in shown.observations.values()]
        other = swapped_panoramas(topo, context, sequence=0, length=39)
        assert [o.true_pose for o in other.observations.values()] != poses
        assert topo.observations[0] is steps[0].observation  # the map itself keeps its own
    finally:
        context.close()


@pytest.mark.slow
def test_a_map_showing_random_places_costs_ptm_its_success_on_the_same_map(micro, micro_world):
    ablation = load_experiment(REPO / "experiments" / "ablation.yaml")
    names = ("ptm", "ptm_swapped_panoramas")
    spec = ablation.model_copy(update={"methods": [ablation.method(name) for name in names]})
    table = evaluate(spec, micro, micro_world["root"], load_paper(REPO / "reports" / "paper.yaml")).table
    rows = table.set_index("method")
    assert rows.loc["ptm", "vertices"] == rows.loc["ptm_swapped_panoramas", "vertices"]  # the same map
    assert rows.loc["ptm", "success_pct"] > 0
    assert rows.loc["ptm_swapped_panoramas", "success_pct"] < rows.loc["ptm", "success_pct"]
