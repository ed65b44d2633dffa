"""Localization and path planning over a topological map (section 4.3)."""

from __future__ import annotations

import math
import weakref
from collections.abc import Callable
from dataclasses import dataclass

import networkx as nx
import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from ptm.data.observations import Observation
from ptm.errors import InputError
from ptm.memory.graph import TopoMap
from ptm.models.components import Reachability

WEIGHTS = ("euclidean", "neglog", "mix")
MIN_EDGE_COST = 1e-3


def localize(topo: TopoMap, reach: Reachability, observation: Observation) -> tuple[int, float]:
    """The vertex with the highest L to `observation`, and that score."""
    vertices = topo.vertices
    scores = reach.scores(observation, [topo.observations[vertex] for vertex in vertices])
    best = int(np.argmax(scores))
    return vertices[best], float(scores[best])


def edge_cost(weight: str, mix: float = 1.0) -> Callable[[int, int, dict], float]:
    """Dijkstra edge weight: 'euclidean' (D), 'neglog' (-log L) or 'mix' (D + mix * -log L)."""
    if weight not in WEIGHTS:
        raise InputError(f"edge weight {weight!r}: expected one of {WEIGHTS}")
    distance_part = 0.0 if weight == "neglog" else 1.0
    surprise_part = {"euclidean": 0.0, "neglog": 1.0, "mix": mix}[weight]

    def cost(u: int, v: int, data: dict) -> float:
        relative = data["relative"]
        value = distance_part * math.hypot(relative.x, relative.y)
        if surprise_part:
            value -= surprise_part * math.log(max(data["score"], 1e-9))
        return max(value, MIN_EDGE_COST)

    return cost


@dataclass(frozen=True)
class CostMatrix:
    """A map's edge costs as a sparse matrix over its vertices (for scipy's Dijkstra), with the graph's size."""

    nodes: int
    edges: int
    vertices: list[int]
    index: dict[int, int]
    costs: csr_matrix


_MATRICES: weakref.WeakKeyDictionary[nx.Graph, dict[str, CostMatrix]] = weakref.WeakKeyDictionary()


def cost_matrix(topo: TopoMap, weight: str, mix: float) -> CostMatrix:
    """The map's cost matrix for this weight, built once per map (again if its vertices or edges changed)."""
    graph, name = topo.graph, f"{weight}:{mix:g}"
    cached = _MATRICES.setdefault(graph, {}).get(name)
    if cached is None or (cached.nodes, cached.edges) != (graph.number_of_nodes(), graph.number_of_edges()):
        cost = edge_cost(weight, mix)
        vertices = sorted(graph.nodes)
        index = {vertex: number for number, vertex in enumerate(vertices)}
        rows, cols, costs = [], [], []
        for u, v, data in graph.edges(data=True):
            rows.append(index[u])
            cols.append(index[v])
            costs.append(cost(u, v, data))
        matrix = csr_matrix((costs, (rows, cols)), shape=(len(vertices), len(vertices)))
        cached = CostMatrix(graph.number_of_nodes(), graph.number_of_edges(), vertices, index, matrix)
        _MATRICES[graph][name] = cached
    return cached


def plan(topo: TopoMap, start: int, goal: int, weight: str = "euclidean", mix: float = 1.0) -> list[int]:
    """Vertices of the cheapest path from start to goal (Dijkstra, scipy's); [] when none."""
    matrix = cost_matrix(topo, weight, mix)
    source, target = matrix.index[start], matrix.index[goal]
    _, previous = dijkstra(matrix.costs, directed=False, indices=source, return_predecessors=True)
    if source != target and previous[target] < 0:
        return []
    path = [target]
    while path[-1] != source:
        path.append(int(previous[path[-1]]))
    return [matrix.vertices[number] for number in reversed(path)]
