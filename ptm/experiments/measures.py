"""Map measures from ground truth (evaluation only): coverage of explored space, rooms left empty,
edge displacement error.

Coverage is the share of explored places that have a vertex within the localization radius (Euclidean,
as Table 4 scores a localization): explored places are the lattice nodes within
`explore.explored_radius_m` of a pose of the exploration prefix (walls ignored, as exploration counts
them). It bounds what localization in explored space can reach.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from ptm.data.observations import Step
from ptm.memory.graph import TopoMap, positions


def explored_mask(nodes: np.ndarray, steps: list[Step], radius_m: float) -> np.ndarray:
    """Which lattice nodes lie within `radius_m` of a pose of `steps`."""
    visited = np.array([[step.observation.true_pose.x, step.observation.true_pose.y] for step in steps])
    distance, _ = cKDTree(visited).query(nodes)
    return distance <= radius_m


def covered_mask(topo: TopoMap, nodes: np.ndarray, radius_m: float) -> np.ndarray:
    """Which nodes have a vertex within `radius_m`."""
    distance, _ = cKDTree(positions(topo)).query(nodes)
    return distance <= radius_m


def rooms_without_vertex(topo: TopoMap, rooms: list[list[float]], nodes: np.ndarray, explored: np.ndarray) -> int:
    """Rooms (x0, y0, x1, y1) with an explored node inside but no vertex."""
    xy = positions(topo)
    empty = 0
    for x0, y0, x1, y1 in rooms:
        inside_nodes = (nodes[:, 0] >= x0) & (nodes[:, 0] <= x1) & (nodes[:, 1] >= y0) & (nodes[:, 1] <= y1)
        inside_vertices = (xy[:, 0] >= x0) & (xy[:, 0] <= x1) & (xy[:, 1] >= y0) & (xy[:, 1] <= y1)
        empty += int((inside_nodes & explored).any() and not inside_vertices.any())
    return empty


def edge_displacement_errors(topo: TopoMap) -> np.ndarray:
    """Per edge: metres between the stored displacement and the true one."""
    truth = topo.truth()
    errors = []
    for u, v, _ in topo.edges():
        stored, true = topo.relative(u, v), truth[v].relative_to(truth[u])
        errors.append(np.hypot(stored.x - true.x, stored.y - true.y))
    return np.array(errors)


def map_measures(
    topo: TopoMap,
    nodes: np.ndarray,
    steps: list[Step],
    rooms: list[list[float]],
    explored_radius_m: float,
    localization_radius_m: float,
) -> dict[str, Any]:
    """Size, coverage (explored space and whole house), empty rooms and edge displacement error of one map."""
    explored = explored_mask(nodes, steps, explored_radius_m)
    covered = covered_mask(topo, nodes, localization_radius_m)
    errors = edge_displacement_errors(topo)
    return {
        "vertices": len(topo),
        "edges": topo.graph.number_of_edges(),
        "coverage_pct": 100.0 * float(covered[explored].mean()) if explored.any() else float("nan"),
        "coverage_house_pct": 100.0 * float(covered.mean()),
        "explored_pct": 100.0 * float(explored.mean()),
        "rooms_without_vertex": rooms_without_vertex(topo, rooms, nodes, explored),
        "edge_error_median_m": float(np.median(errors)) if len(errors) else float("nan"),
        "edge_error_max_m": float(errors.max()) if len(errors) else float("nan"),
    }
