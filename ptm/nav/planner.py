"""Localization and path planning over a topological map (section 4.3)."""

from __future__ import annotations

import math
from typing import Callable

import networkx as nx
import numpy as np

from ptm.data.observations import Observation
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
        raise ValueError(f"edge weight {weight!r}: expected one of {WEIGHTS}")
    distance_part = 0.0 if weight == "neglog" else 1.0
    surprise_part = {"euclidean": 0.0, "neglog": 1.0, "mix": mix}[weight]

    def cost(u: int, v: int, data: dict) -> float:
        relative = data["relative"]
        value = distance_part * math.hypot(relative.x, relative.y)
        if surprise_part:
            value -= surprise_part * math.log(max(data["score"], 1e-9))
        return max(value, MIN_EDGE_COST)

    return cost


def _cost_attribute(topo: TopoMap, weight: str, mix: float) -> str:
    """The edge attribute holding this weight's cost, computed once per map (again if its edges changed)."""
    name = f"cost:{weight}:{mix:g}"
    graph = topo.graph
    if graph.graph.get(name) != graph.number_of_edges():
        cost = edge_cost(weight, mix)
        for u, v, data in graph.edges(data=True):
            data[name] = cost(u, v, data)
        graph.graph[name] = graph.number_of_edges()
    return name


def plan(topo: TopoMap, start: int, goal: int, weight: str = "euclidean", mix: float = 1.0) -> list[int]:
    """Vertices of the cheapest path from start to goal (Dijkstra); [] when none."""
    try:
        return nx.dijkstra_path(topo.graph, start, goal, weight=_cost_attribute(topo, weight, mix))
    except nx.NetworkXNoPath:
        return []
