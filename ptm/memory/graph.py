"""The topological map: vertices hold observations, edges hold metrics (section 4.1).

An edge (u, v) stores the pose of v in u's frame (from odometry for temporal edges, (0, 0, R) for
shortcuts) and the L score between its ends. From it, `metric(u, v)` gives the paper's (theta1,
theta2, D): rotate theta1, go forward D, rotate theta2 to face as v did. True poses of vertices are kept
beside the map (`truth`) for evaluation and pictures only; the agent never reads them.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import networkx as nx
import numpy as np

from ptm.data.observations import Observation
from ptm.sim.geometry import Pose, wrap_angle


@dataclass(frozen=True)
class EdgeMetric:
    """(theta1, theta2, D) of an edge, seen from its start vertex."""

    theta1: float
    theta2: float
    distance: float


def metric_of(relative: Pose) -> EdgeMetric:
    """The (theta1, theta2, D) that takes a vertex to another whose pose in its frame is `relative`."""
    distance = math.hypot(relative.x, relative.y)
    theta1 = math.atan2(relative.y, relative.x) if distance > 1e-9 else 0.0
    return EdgeMetric(theta1, wrap_angle(relative.theta - theta1), distance)


def inverse(relative: Pose) -> Pose:
    """The pose of u in v's frame, given the pose of v in u's frame (the origin's pose relative to it)."""
    cos_t, sin_t = math.cos(relative.theta), math.sin(relative.theta)
    return Pose(
        -(cos_t * relative.x + sin_t * relative.y), sin_t * relative.x - cos_t * relative.y, wrap_angle(-relative.theta)
    )


@dataclass
class TopoMap:
    """Vertices (observations) and metric edges, on a networkx graph."""

    method: str
    graph: nx.Graph = field(default_factory=nx.Graph)
    observations: dict[int, Observation] = field(default_factory=dict)
    info: dict[str, Any] = field(default_factory=dict)
    represents: dict[int, int] = field(default_factory=dict)  # exploration step -> vertex standing for it (evaluation)

    def add_vertex(self, vertex: int, observation: Observation) -> None:
        """Add a vertex holding `observation`."""
        self.graph.add_node(vertex)
        self.observations[vertex] = observation

    def remove_vertex(self, vertex: int) -> None:
        """Remove a vertex and its edges."""
        self.graph.remove_node(vertex)
        del self.observations[vertex]

    def add_edge(self, u: int, v: int, relative: Pose, score: float, kind: str) -> None:
        """Join u and v; `relative` is v's pose in u's frame."""
        stored = relative if u < v else inverse(relative)
        self.graph.add_edge(min(u, v), max(u, v), relative=stored, score=float(score), kind=kind)

    def relative(self, u: int, v: int) -> Pose:
        """The pose of v in u's frame along the edge (u, v)."""
        stored = self.graph.edges[u, v]["relative"]
        return stored if u < v else inverse(stored)

    def metric(self, u: int, v: int) -> EdgeMetric:
        """(theta1, theta2, D) of the edge from u to v."""
        return metric_of(self.relative(u, v))

    @property
    def vertices(self) -> list[int]:
        """Vertex ids in increasing order."""
        return sorted(self.graph.nodes)

    def neighbours(self, vertex: int) -> list[int]:
        """The vertices joined to `vertex`."""
        return sorted(self.graph.neighbors(vertex))

    def edges(self) -> Iterator[tuple[int, int, dict[str, Any]]]:
        """Edges as (u, v, attributes) with u < v."""
        for u, v, data in sorted(self.graph.edges(data=True)):
            yield (u, v, data) if u < v else (v, u, data)

    def truth(self) -> dict[int, Pose]:
        """True poses of the vertices: for evaluation and pictures only."""
        return {vertex: self.observations[vertex].true_pose for vertex in self.vertices}

    def __len__(self) -> int:
        return self.graph.number_of_nodes()


def positions(topo: TopoMap) -> np.ndarray:
    """True (x, y) of the vertices in `vertices` order (evaluation only)."""
    truth = topo.truth()
    return np.array([[truth[vertex].x, truth[vertex].y] for vertex in topo.vertices])
