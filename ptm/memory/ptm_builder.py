"""Incremental PTM construction (section 4.2): temporal edges, shortcuts, vertex elimination.

Each new observation O_t becomes a vertex joined to the previous one by the odometry's pose change.
Shortcuts go to every vertex older than t - k with L(O_t, O_i) > theta_shortcut, with rotation R(O_t,
O_i) and displacement 0. Then the new vertex and each of its direct neighbours are tested: a vertex
with two or more neighbours, every pair of which has L > theta_sparsify, is removed.

Our choices where the paper is silent (also in the report):
- a vertex with fewer than two neighbours is never removed (the rule would hold vacuously and the map
  would never grow);
- neighbours are tested oldest first, the new vertex last, each once;
- the neighbours of a removed vertex are joined pairwise (where not already joined), the pose change
  composed through the removed vertex, the score L(O_j, O_k) that the rule just computed, so the map
  stays connected;
- the "previous vertex" of the next temporal edge is the last surviving one: when it is removed, its
  best-scoring neighbour takes over, with the odometry composed through the removed vertex.

Measured, not settled: a new vertex's shortcut partners lie within r(theta_shortcut) of it, so two of
them can be 2 r(theta_shortcut) apart; the rule can only remove it when that is below
r(theta_sparsify). Where 2 r(theta_shortcut) > r(theta_sparsify) the count keeps growing on long 2-D
explorations (oracle L on a tiny house, theta_shortcut 0.95 / theta_sparsify 0.9: 61 vertices at
1000 steps, 411 at 2000); with 0.99 / 0.9 it saturates (28 -> 47).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ptm.data.observations import Step
from ptm.memory.graph import TopoMap
from ptm.models.components import Reachability, Rotation
from ptm.sim.geometry import Pose


@dataclass
class PTMBuilder:
    """Builds a PTM one exploration step at a time."""

    reach: Reachability
    rotation: Rotation
    shortcut_threshold: float
    sparsify_threshold: float | None
    min_gap: int = 10
    topo: TopoMap = field(default_factory=lambda: TopoMap("ptm"))
    anchor: int | None = None
    since_anchor: Pose = field(default_factory=lambda: Pose(0.0, 0.0, 0.0))
    counts: dict[str, int] = field(default_factory=lambda: {"steps": 0, "shortcuts": 0, "removed": 0})

    def add(self, step: Step) -> None:
        """Take one exploration step: its observation and the odometry since the previous step."""
        t = self.counts["steps"]
        self.counts["steps"] += 1
        topo = self.topo
        topo.add_vertex(t, step.observation)
        if self.anchor is not None:
            relative = self.since_anchor.compose(step.odometry)
            score = self.reach.scores(topo.observations[self.anchor], [step.observation])[0]
            topo.add_edge(self.anchor, t, relative, score, "temporal")
        older = [vertex for vertex in topo.vertices if vertex < t - self.min_gap]
        if older:
            scores = self.reach.scores(step.observation, [topo.observations[vertex] for vertex in older])
            for vertex, score in zip(older, scores):
                if score > self.shortcut_threshold and not topo.graph.has_edge(t, vertex):
                    turn = self.rotation.rotation(step.observation, topo.observations[vertex])
                    topo.add_edge(t, vertex, Pose(0.0, 0.0, turn), score, "shortcut")
                    self.counts["shortcuts"] += 1
        self.anchor, self.since_anchor = t, Pose(0.0, 0.0, 0.0)
        if self.sparsify_threshold is not None:
            for vertex in topo.neighbours(t) + [t]:
                if vertex in topo.graph:
                    self._maybe_remove(vertex)

    def _maybe_remove(self, vertex: int) -> bool:
        topo = self.topo
        around = topo.neighbours(vertex)
        if len(around) < 2:
            return False
        pair_scores = {}
        for index, j in enumerate(around[:-1]):
            later = around[index + 1:]
            scores = self.reach.scores(topo.observations[j], [topo.observations[k] for k in later])
            if (scores <= self.sparsify_threshold).any():
                return False
            pair_scores.update({(j, k): float(score) for k, score in zip(later, scores)})
        for (j, k), score in pair_scores.items():
            if not topo.graph.has_edge(j, k):
                topo.add_edge(j, k, topo.relative(j, vertex).compose(topo.relative(vertex, k)), score, "merged")
        if vertex == self.anchor:
            best = max(around, key=lambda other: topo.graph.edges[vertex, other]["score"])
            self.since_anchor = topo.relative(best, vertex).compose(self.since_anchor)
            self.anchor = best
        topo.remove_vertex(vertex)
        self.counts["removed"] += 1
        return True

    def build(self, steps: list[Step]) -> TopoMap:
        """Add every step and return the map."""
        for step in steps:
            self.add(step)
        self.topo.info.update(self.counts, shortcut_threshold=self.shortcut_threshold,
                              sparsify_threshold=self.sparsify_threshold, min_gap=self.min_gap)
        return self.topo


def vertex_counts(builder: PTMBuilder, steps: list[Step], lengths: list[int]) -> list[int]:
    """Vertex count after each of `lengths` steps (Figure 5), building once."""
    marks, counts = sorted(lengths), []
    for index, step in enumerate(steps, start=1):
        builder.add(step)
        while marks and marks[0] == index:
            counts.append(len(builder.topo))
            marks.pop(0)
    return counts + [len(builder.topo)] * len(marks)

