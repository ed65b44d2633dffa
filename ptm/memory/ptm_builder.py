"""Incremental PTM construction (section 4.2): temporal edges, shortcuts, vertex elimination.

Each new observation O_t becomes a vertex joined to the previous one by the odometry's pose change.
Shortcuts go to every vertex older than t - k with L(O_t, O_i) > theta_shortcut, with rotation R(O_t,
O_i) and displacement 0 (as the paper says: merged edges that compose through a shortcut therefore
carry a displacement error of up to the shortcut's true length). Then the new vertex and each of its
direct neighbours are tested for elimination, by one of two rules (`memory.elimination`):

- `literal`, section 4.2 as written: V_i goes when L(O_j, O_k) > theta_sparsify for every pair of its
  neighbours. The rule never asks whether V_i's own place stays represented, and it empties rooms:
  a vertex whose neighbours reach each other goes even when nothing else covers its place.
- `coverage` (default), our reading: V_i goes only when one neighbour j can stand in for it,
  L(O_i, O_j) and L(O_j, O_i) > theta_sparsify (C gets from V_i's place to j and back) and
  L(O_j, O_k) > theta_sparsify for every other neighbour k; V_i is contracted into j (its edges move
  to j, poses composed through V_i). The stand-in with the highest L(O_j, O_i) wins.

Choices where the paper is silent (also in the report):
- a vertex with fewer than two neighbours is never removed (the rule would hold vacuously);
- neighbours are tested oldest first, the new vertex last, each once;
- edges that a removal adds are "merged" edges, scored with the L that the rule just computed;
- the "previous vertex" of the next temporal edge is the last surviving one: when it goes, its stand-in
  (literal: its best-scoring neighbour) takes over, with the odometry composed through it;
- every exploration step keeps a representative, the vertex that now stands for it (`represents`),
  so evaluation can ask which vertex holds a place that the map has merged away;
- a vertex whose test failed is re-tested against only what is new when its neighbourhood has only
  grown since (L between two observations does not change): under either rule, neighbours that failed
  before still fail, so the result is the same as testing everything, at a fraction of the L calls;
  a removal forgets its neighbours' failed tests, so a kept record always lies inside the current
  neighbourhood, and a neighbour that gained only the new vertex, which cannot stand in for it (L
  from the new vertex already known to fail, or any incremental test under `literal`), is not
  re-tested at all;
- for the same reason, L between two map vertices is computed once and remembered (`_scores`, a dense
  matrix over step numbers, NaN where not asked yet): elimination tests ask the same pairs again and
  again as neighbourhoods change, and a matrix answers a whole neighbourhood in one look-up; a shortcut's
  R is remembered the same way (`_turns`), so builds handed the same matrices (one per exploration
  sequence, `HouseContext.pair_tables`) ask L and R only for pairs none of them asked before.

Map sizes and coverage come from measurement, not from this docstring: `ptm evaluate figure5` (and
`ptm bench build-map`) report them for the current params.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import networkx as nx
import numpy as np

from ptm.data.observations import Observation, Step
from ptm.errors import InputError
from ptm.memory.graph import TopoMap
from ptm.models.components import Reachability, Rotation
from ptm.sim.geometry import Pose

ELIMINATION_RULES = ("coverage", "literal")


@dataclass
class PTMBuilder:
    """Builds a PTM one exploration step at a time."""

    reach: Reachability
    rotation: Rotation | None  # None: a graph alone, unsparsified, its shortcuts' rotations NaN (R never asked)
    shortcut_threshold: float
    sparsify_threshold: float | None
    min_gap: int = 10
    elimination: str = "coverage"
    topo: TopoMap = field(default_factory=lambda: TopoMap("ptm"))
    anchor: int | None = None
    since_anchor: Pose = field(default_factory=lambda: Pose(0.0, 0.0, 0.0))
    counts: dict[str, int] = field(default_factory=lambda: {"steps": 0, "shortcuts": 0, "removed": 0})
    members: dict[int, list[int]] = field(default_factory=dict)
    failed: dict[int, set[int]] = field(default_factory=dict)  # neighbourhood at a vertex's last failed test
    known_scores: np.ndarray = field(default_factory=lambda: np.full((0, 0), np.nan))  # L(O_j, O_k) at [j, k]
    known_turns: np.ndarray = field(default_factory=lambda: np.full((0, 0), np.nan))  # R(O_j, O_k) at [j, k]

    def __post_init__(self) -> None:
        if self.elimination not in ELIMINATION_RULES:
            raise InputError(f"elimination {self.elimination!r}: expected one of {ELIMINATION_RULES}")
        if self.rotation is None and self.sparsify_threshold is not None:
            raise InputError("a PTM built without R cannot be sparsified: a removal composes its edges' rotations")

    def add(self, step: Step) -> None:
        """Take one exploration step: its observation and the odometry since the previous step."""
        t = self.counts["steps"]
        self.counts["steps"] += 1
        self._make_room(t + 1)
        topo = self.topo
        topo.add_vertex(t, step.observation)
        self.members[t] = [t]
        if self.anchor is not None:
            relative = self.since_anchor.compose(step.odometry)
            score = self._scores(self.anchor, [t])[0]
            topo.add_edge(self.anchor, t, relative, score, "temporal")
        older = [vertex for vertex in topo.vertices if vertex < t - self.min_gap]
        if older:
            scores = self._scores(t, older)
            linked = [
                (vertex, score)
                for vertex, score in zip(older, scores)
                if score > self.shortcut_threshold and not topo.graph.has_edge(t, vertex)
            ]
            if linked:
                turns = self._turns(t, [vertex for vertex, _ in linked])
                for (vertex, score), turn in zip(linked, turns):
                    topo.add_edge(t, vertex, Pose(0.0, 0.0, turn), score, "shortcut")
                self.counts["shortcuts"] += len(linked)
        self.anchor, self.since_anchor = t, Pose(0.0, 0.0, 0.0)
        if self.sparsify_threshold is not None:
            for vertex in topo.neighbours(t) + [t]:
                if vertex in topo.graph and not self._sure_to_stay(vertex, t):
                    self._maybe_remove(vertex)

    def _sure_to_stay(self, vertex: int, newcomer: int) -> bool:
        """Whether `vertex` failed its last test and has gained only `newcomer`, which cannot stand in for it
        (then its test would fail: the newcomer joins its failed record as that test would have recorded)."""
        failed = self.failed.get(vertex)
        if failed is None or vertex == newcomer or self.topo.graph.degree(vertex) != len(failed) + 1:
            return False
        if self.elimination == "literal" or self.known_scores[newcomer, vertex] <= self.sparsify_threshold:
            failed.add(newcomer)
            return True
        return False

    def _literal_plan(
        self, vertex: int, around: list[int], fresh: set[int] | None
    ) -> tuple[int, dict[tuple[int, int], float]] | None:
        """Section 4.2: every pair of neighbours mutually reachable; the heir is the best-scoring neighbour."""
        if fresh is not None:
            return None  # a superset of neighbours that already failed: some pair still fails
        topo, pair_scores = self.topo, {}
        for index, j in enumerate(around[:-1]):
            later = around[index + 1 :]
            scores = self._scores(j, later)
            if (scores <= self.sparsify_threshold).any():
                return None
            pair_scores.update({(j, k): float(score) for k, score in zip(later, scores)})
        heir = max(around, key=lambda other: topo.graph.edges[vertex, other]["score"])
        return heir, pair_scores

    def _coverage_plan(
        self, vertex: int, around: list[int], fresh: set[int] | None
    ) -> tuple[int, dict[tuple[int, int], float]] | None:
        """One neighbour j reaches the vertex and every other neighbour: the best such j stands in.

        Only neighbours in `fresh` can newly stand in when the neighbourhood grew from one that failed.
        """
        best = None
        candidates = around if fresh is None else sorted(fresh)
        if not candidates:
            return None
        neighbours, standing = np.array(around), np.array(candidates)
        columns = np.concatenate([[vertex], neighbours])
        known_to_fail = self.known_scores[np.ix_(standing, columns)] <= self.sparsify_threshold  # NaN: unknown
        known_to_fail[standing[:, None] == columns[None, :]] = False  # j is not asked about itself
        viable = [
            (int(j), np.concatenate([[vertex], neighbours[neighbours != j]]))
            for j in standing[~known_to_fail.any(axis=1)]
        ]  # no pair of j's already known to fail
        if not viable:
            return None
        reach_vertex = self._scores(vertex, [j for j, _ in viable])
        for (j, asked), to_vertex in zip(viable, reach_vertex):
            if to_vertex <= self.sparsify_threshold:
                continue
            others = asked[1:]
            scores = self._scores(j, asked)
            if (scores > self.sparsify_threshold).all() and (best is None or scores[0] > best[0]):
                best = (float(scores[0]), j, {(j, int(k)): float(score) for k, score in zip(others, scores[1:])})
        return None if best is None else (best[1], best[2])

    def _make_room(self, steps: int) -> None:
        """Grow the score and rotation matrices (doubling) to hold `steps` step numbers."""
        self.known_scores, self.known_turns = (_grown(known, steps) for known in (self.known_scores, self.known_turns))

    def forget_scores(self) -> None:
        """Drop every remembered L (the map does not change: L is asked again when needed)."""
        self.known_scores = np.full(self.known_scores.shape, np.nan)

    def _scores(self, vertex: int, others: list[int] | np.ndarray) -> np.ndarray:
        """L(O_vertex, O_k) for each k, asking L only for pairs not already known."""
        return self._remembered(self.known_scores, vertex, others, self.reach.scores)

    def _turns(self, vertex: int, others: list[int]) -> np.ndarray:
        """R(O_vertex, O_k) for each k, asking R only for pairs not already known (NaN without R)."""
        rotation = self.rotation
        if rotation is None:
            return np.full(len(others), np.nan)
        return self._remembered(
            self.known_turns,
            vertex,
            others,
            lambda query, candidates: rotation.rotations([(query, candidate) for candidate in candidates]),
        )

    def _remembered(
        self,
        known: np.ndarray,
        vertex: int,
        others: list[int] | np.ndarray,
        ask: Callable[[Observation, list[Observation]], Any],
    ) -> np.ndarray:
        """Row `vertex` of `known` at `others`, filled first by `ask(O_vertex, [O_k ...])` where still NaN."""
        others = np.asarray(others, dtype=np.int64)
        row = known[vertex]
        asked = others[np.isnan(row[others])]
        if len(asked):
            observations = self.topo.observations
            row[asked] = ask(observations[vertex], [observations[k] for k in asked.tolist()])
        return row[others]

    def _maybe_remove(self, vertex: int) -> bool:
        topo = self.topo
        around = topo.neighbours(vertex)
        if len(around) < 2:
            return False
        failed, present = self.failed.get(vertex), set(around)
        fresh = None if failed is None else present - failed  # a kept record lies inside `present` (removals drop them)
        plan = (self._coverage_plan if self.elimination == "coverage" else self._literal_plan)(vertex, around, fresh)
        if plan is None:
            self.failed[vertex] = present
            return False
        heir, pair_scores = plan
        for (j, k), score in pair_scores.items():
            if not topo.graph.has_edge(j, k):
                topo.add_edge(j, k, topo.relative(j, vertex).compose(topo.relative(vertex, k)), score, "merged")
        if vertex == self.anchor:
            self.since_anchor = topo.relative(heir, vertex).compose(self.since_anchor)
            self.anchor = heir
        self.members[heir].extend(self.members.pop(vertex))
        for gone in [vertex, *topo.neighbours(vertex)]:
            self.failed.pop(gone, None)  # their neighbourhoods lose `vertex`: their next test is a full one
        topo.remove_vertex(vertex)
        self.counts["removed"] += 1
        return True

    def represents(self) -> dict[int, int]:
        """Exploration step -> the vertex that now stands for it."""
        return {step: vertex for vertex, steps in self.members.items() for step in steps}

    def _info(self) -> dict[str, Any]:
        return {
            **self.counts,
            "shortcut_threshold": self.shortcut_threshold,
            "sparsify_threshold": self.sparsify_threshold,
            "min_gap": self.min_gap,
            "elimination": self.elimination,
            "length": self.counts["steps"],
        }

    def snapshot(self) -> TopoMap:
        """A copy of the map as it is now (later steps do not change it), with its settings and counts."""
        return TopoMap("ptm", self.topo.graph.copy(), dict(self.topo.observations), self._info(), self.represents())

    def build(self, steps: list[Step]) -> TopoMap:
        """Add every step and return the map."""
        for step in steps:
            self.add(step)
        self.topo.info.update(self._info())
        self.topo.represents = self.represents()
        return self.topo


def _grown(known: np.ndarray, steps: int) -> np.ndarray:
    """`known`, or a copy doubled (NaN-padded) when it cannot hold `steps` step numbers."""
    size = len(known)
    if steps <= size:
        return known
    grown = np.full((max(steps, 2 * size), max(steps, 2 * size)), np.nan)
    grown[:size, :size] = known
    return grown


def raised_shortcut_threshold(topo: TopoMap, threshold: float) -> TopoMap:
    """The unsparsified PTM that `threshold` would build, from one built at a lower theta_shortcut.

    Without elimination every step stays a vertex, the temporal edges do not depend on theta_shortcut,
    and step t links vertex i exactly when L(O_t, O_i) > theta_shortcut (with the same R): the map at a
    higher threshold is the lower one's map less the shortcuts scoring at most `threshold`.
    """
    info = topo.info
    if info.get("sparsify_threshold") is not None or info.get("removed", 0):
        raise InputError("only an unsparsified PTM can be re-thresholded (elimination depends on its shortcuts)")
    if threshold < info["shortcut_threshold"]:
        raise InputError(
            f"theta_shortcut {threshold} is below the map's {info['shortcut_threshold']}: "
            "dropped pairs cannot be recovered"
        )
    graph = nx.Graph()  # what graph.copy() less the weak shortcuts gives (same adjacency order), in one pass
    graph.add_nodes_from(topo.graph.nodes(data=True))
    graph.add_edges_from(
        (u, v, data.copy())
        for u, neighbours in topo.graph.adjacency()
        for v, data in neighbours.items()
        if data["kind"] != "shortcut" or data["score"] > threshold
    )
    shortcuts = sum(1 for *_, kind in graph.edges(data="kind") if kind == "shortcut")
    return TopoMap(
        "ptm",
        graph,
        dict(topo.observations),
        {**info, "shortcut_threshold": threshold, "shortcuts": shortcuts},
        dict(topo.represents),
    )
