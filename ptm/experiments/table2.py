"""Table 2: connectivity of places that are close in space (within r), by one edge and by two hops.

Pairs are exploration observations (steps more than `memory.min_gap` apart, so temporal neighbours do
not count) whose true positions are at most r apart; each is mapped to the vertex that stands for it
(SPTM: its memory entry, one frame in four). A pair is connected when both map to one vertex or an
edge joins their vertices. PTM is measured on its unsparsified map (every observation a vertex,
temporal edges and shortcuts only), the graph whose shortcuts theta_shortcut decides: on a sparsified
map most close pairs collapse into one vertex and the table would measure sparsification instead.
"""

from __future__ import annotations

from pathlib import Path

import networkx as nx
import numpy as np
import pandas as pd
from scipy.spatial import cKDTree

from ptm.config import Params
from ptm.data.observations import Step
from ptm.experiments.common import Evaluation, ptm_snapshots, sptm_map
from ptm.memory.graph import TopoMap

RADII_M = (0.2, 0.5, 1.0)
PAPER = {  # connected pairs (%) at r = 0.2 / 0.5 / 1.0 m
    "SPTM": (32.3, 21.0, 3.5),
    "Ours theta_shortcut=0.8": (97.5, 89.0, 78.3),
    "Ours theta_shortcut=0.9": (96.8, 87.5, 64.2),
    "Ours theta_shortcut=0.95": (96.3, 81.5, 42.0),
}


def pair_connectivity(topo: TopoMap, steps: list[Step], min_gap: int,
                      radii: tuple[float, ...] = RADII_M) -> list[dict]:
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
        rows.append({"r_m": radius, "pairs": int(len(pairs)), "same_vertex": int((a == b).sum()),
                     "connected": int(adjacency[a, b].sum()), "two_hop": int(two_hops[a, b].sum())})
    return rows


def table2(params: Params, data_dir: Path, progress: bool = False) -> pd.DataFrame:
    """Table 2 as a DataFrame: maps from the longest exploration, pairs pooled over houses and sequences."""
    evaluation = Evaluation(params, Path(data_dir), progress=progress)
    length = max(params.explore.lengths)
    evaluation.expect("table2", params.explore.sequences_per_house * (len(params.memory.shortcut_thresholds) + 1), "map")
    rows = []
    try:
        for context in evaluation.houses():
            for sequence, steps in evaluation.sequences(context):
                maps = {"SPTM": sptm_map(context, steps[:length], 1.0)}
                evaluation.advance()
                for shortcut in params.memory.shortcut_thresholds:
                    maps[f"Ours theta_shortcut={shortcut:g}"] = ptm_snapshots(context, steps, shortcut, None,
                                                                              [length])[length]
                    evaluation.advance()
                for method, topo in maps.items():
                    for row in pair_connectivity(topo, steps[:length], params.memory.min_gap):
                        rows.append({"method": method, "house": context.name, "sequence": sequence, **row})
    finally:
        evaluation.close()
    frame = pd.DataFrame(rows)
    table = frame.groupby(["method", "r_m"], sort=False)[["pairs", "same_vertex", "connected", "two_hop"]].sum()
    table = table.reset_index()
    pairs = table["pairs"].where(table["pairs"] > 0)
    for column in ("connected", "same_vertex", "two_hop"):
        table[f"{column}_pct"] = 100.0 * table[column] / pairs
    table["paper_connected_pct"] = [PAPER.get(method, (None,) * 3)[RADII_M.index(r)]
                                    for method, r in zip(table["method"], table["r_m"])]
    table["exploration_length"] = length
    table["pairs_min_gap_steps"] = params.memory.min_gap
    table["ptm_map"] = "unsparsified (temporal edges and shortcuts)"
    table["components"] = evaluation.label
    return table.drop(columns=["connected", "two_hop", "same_vertex"])
