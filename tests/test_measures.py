"""Map measures on a hand-made map: size, coverage of explored space and of the house, empty rooms, edge error."""

import math

import numpy as np
import pytest

from ptm.data.observations import Observation, Step
from ptm.experiments.measures import map_measures
from ptm.memory.graph import TopoMap
from ptm.sim.geometry import Pose


def _map() -> TopoMap:
    """Vertices at (0, 0), (1, 0) and (1, 1), all facing +x; the edge 0-1 stores the true displacement (1, 0),
    the edge 1-2 stores (0, 0.8) where the truth is (0, 1): 0.2 m off."""
    topo = TopoMap("ptm")
    for vertex, (x, y) in enumerate([(0.0, 0.0), (1.0, 0.0), (1.0, 1.0)]):
        topo.add_vertex(vertex, Observation(None, Pose(x, y, 0.0)))
    topo.add_edge(0, 1, Pose(1.0, 0.0, 0.0), 0.9, "temporal")
    topo.add_edge(1, 2, Pose(0.0, 0.8, 0.0), 0.9, "shortcut")
    return topo


def test_map_measures_by_hand():
    nodes = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.6], [3.0, 3.0]])
    walked = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.2)]
    steps = [Step(Observation(None, Pose(x, y, 0.0)), Pose(0.0, 0.0, 0.0)) for x, y in walked]
    rooms = [[-0.5, -0.5, 1.5, 1.5], [-0.5, 1.4, 0.5, 2.0], [2.5, 2.5, 3.5, 3.5]]
    measures = map_measures(_map(), nodes, steps, rooms, explored_radius_m=0.5, localization_radius_m=0.5)
    # explored (within 0.5 m of a pose): the first four nodes, (0, 1.6) being 0.4 m from (0, 1.2); covered (a
    # vertex within 0.5 m): the first three. Room 2 holds the explored node (0, 1.6) and no vertex; room 3 only
    # an unexplored node.
    assert (measures["vertices"], measures["edges"]) == (3, 2)
    assert measures["explored_pct"] == pytest.approx(80.0)
    assert measures["coverage_pct"] == pytest.approx(75.0)  # 3 of the 4 explored nodes, not 3 of all 5
    assert measures["coverage_house_pct"] == pytest.approx(60.0)
    assert measures["rooms_without_vertex"] == 1
    assert measures["edge_error_median_m"] == pytest.approx(0.1) and measures["edge_error_max_m"] == pytest.approx(0.2)


def test_edge_error_reads_each_displacement_in_its_first_vertexs_frame():
    topo = TopoMap("ptm")
    topo.add_vertex(0, Observation(None, Pose(0.0, 0.0, math.pi / 2)))  # facing +y
    topo.add_vertex(1, Observation(None, Pose(0.0, 1.0, math.pi / 2)))
    topo.add_edge(0, 1, Pose(1.0, 0.0, 0.0), 0.9, "temporal")  # 1 m straight ahead of vertex 0: exact
    measures = map_measures(
        topo, np.array([[0.0, 0.0]]), [Step(Observation(None, Pose(0, 0, 0)), Pose(0, 0, 0))], [], 0.5, 0.5
    )
    assert measures["edge_error_max_m"] == pytest.approx(0.0, abs=1e-12)
