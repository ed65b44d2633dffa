"""Connectivity experiments (Table 2): connectivity of places that are close in space (within r), by one edge and by two hops.

Pairs are exploration observations (steps more than `memory.min_gap` apart, so temporal neighbours do
not count) whose true positions are at most r apart; each is mapped to the vertex that stands for it
(SPTM: its memory entry, one frame in four). A pair is connected when both map to one vertex or an
edge joins their vertices. PTM is measured on its unsparsified map (every observation a vertex,
temporal edges and shortcuts only), the graph whose shortcuts theta_shortcut decides: on a sparsified
map most close pairs collapse into one vertex and the table would measure sparsification instead.
"""

from __future__ import annotations

import networkx as nx
import numpy as np
import pandas as pd
from scipy.spatial import cKDTree

from ptm.data.observations import Step
from ptm.experiments.common import Evaluation
from ptm.experiments.context import HouseContext
from ptm.experiments.methods import method_maps
from ptm.experiments.result import Outcome, units_frame
from ptm.experiments.spec import ConnectivitySpec
from ptm.memory.graph import TopoMap


def pair_connectivity(topo: TopoMap, steps: list[Step], min_gap: int, radii: list[float]) -> list[dict]:
    """For each r: close observation pairs, and the shares that one vertex, an edge or two hops join."""
    xy = np.array([[step.observation.true_pose.x, step.observation.true_pose.y] for step in steps])
    vertices = topo.vertices
    column = {vertex: index for index, vertex in enumerate(vertices)}
    represents = topo.represents or {index: index for index in range(len(steps))}
    rep = np.array([column[represents[index]] for index in range(len(steps))])
    adjacency = nx.to_numpy_array(topo.graph, nodelist=vertices, weight=None) > 0
    np.fill_diagonal(adjacency, True)
    two_hops = (adjacency.astype(np.float32) @ adjacency.astype(np.float32)) > 0
    tree = cKDTree(xy)
    rows = []
    for radius in radii:
        pairs = tree.query_pairs(radius, output_type="ndarray")
        pairs = pairs[np.abs(pairs[:, 0] - pairs[:, 1]) > min_gap] if len(pairs) else pairs.reshape(0, 2)
        a, b = rep[pairs[:, 0]], rep[pairs[:, 1]]
        rows.append(
            {
                "r_m": radius,
                "pairs": int(len(pairs)),
                "same_vertex": int((a == b).sum()),
                "connected": int(adjacency[a, b].sum()),
                "two_hop": int(two_hops[a, b].sum()),
            }
        )
    return rows


def house_pairs(evaluation: Evaluation, context: HouseContext, spec: ConnectivitySpec, length: int) -> list[dict]:
    """One house's blocks of pairs: per sequence, method and r."""
    rows = []
    for sequence, steps in evaluation.sequences(context):
        maps = method_maps(context, steps, spec.methods, [length], turned=False)  # adjacency alone is read
        for method in spec.methods:
            for row in pair_connectivity(
                maps[(method.id, length)], steps[:length], evaluation.params.memory.min_gap, spec.radii_m
            ):
                rows.append({"method": method.id, "house": context.name, "sequence": sequence, **row})
            evaluation.advance()
    return rows


def connectivity(evaluation: Evaluation, spec: ConnectivitySpec, lengths: list[int]) -> Outcome:
    """The table (pairs pooled over houses and sequences, maps from the longest exploration) and its units
    (one block of pairs per house, sequence, method and r)."""
    params = evaluation.params
    length = max(lengths)
    evaluation.expect(spec.name, params.explore.sequences_per_house * len(spec.methods), "map")
    frame = pd.DataFrame(evaluation.per_house(house_pairs, spec, length, by_sequence=True).rows)
    table = frame.groupby(["method", "r_m"], sort=False)[["pairs", "same_vertex", "connected", "two_hop"]].sum()
    table = table.reset_index()
    pairs = table["pairs"].where(table["pairs"] > 0)
    for column in ("connected", "same_vertex", "two_hop"):
        table[f"{column}_pct"] = 100.0 * table[column] / pairs
    table["exploration_length"] = length
    table["pairs_min_gap_steps"] = params.memory.min_gap
    table["ptm_map"] = "unsparsified (temporal edges and shortcuts)"
    units = units_frame(
        [
            {
                "method": row.method,
                "setting": row.r_m,
                "house": row.house,
                "unit": str(row.sequence),
                "value": 100.0 * row.connected / row.pairs,
                "n": row.pairs,
            }
            for row in frame.itertuples()
            if row.pairs > 0
        ]
    )
    return Outcome(table.drop(columns=["connected", "two_hop", "same_vertex"]), units)
